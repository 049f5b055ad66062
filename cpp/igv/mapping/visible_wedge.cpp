#include "igv/mapping/visible_wedge.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace igv::mapping {

void DepthView::validate() const {
  if (data == nullptr || height <= 0 || width <= 0) {
    throw std::invalid_argument("depth must be a non-empty (H, W) float32 image, got " +
                                std::to_string(height) + "x" + std::to_string(width));
  }
}

void WedgeOptions::validate() const {
  if (!std::isfinite(obstacle_z_min) || !std::isfinite(obstacle_z_max) ||
      !(obstacle_z_min < obstacle_z_max)) {
    throw std::invalid_argument("obstacle band must be finite with obstacle_z_min < obstacle_z_max, got [" +
                                std::to_string(obstacle_z_min) + ", " + std::to_string(obstacle_z_max) +
                                "] m");
  }
  if (!(empty_column_range >= 0.0)) {
    throw std::invalid_argument("empty_column_range must be >= 0 m (inf allowed), got " +
                                std::to_string(empty_column_range));
  }
}

namespace {
// Validates before the PinholeCamera member is built, so that the first error names the real culprit.
const DepthView& checked(const DepthView& depth, const CameraPose& pose, const WedgeOptions& options) {
  depth.validate();
  pose.validate();
  options.validate();
  return depth;
}
}  // namespace

VisibleWedge::VisibleWedge(const DepthView& depth, const CameraPose& pose, double hfov,
                           const WedgeOptions& options)
    : camera_(checked(depth, pose, options).width, depth.height, hfov),
      pose_(pose),
      cos_yaw_(std::cos(pose.yaw)),
      sin_yaw_(std::sin(pose.yaw)),
      tan_half_fov_(std::tan(0.5 * hfov)),
      max_obstacle_range_(0.0),
      column_range_(static_cast<std::size_t>(depth.width), std::numeric_limits<double>::infinity()) {
  collect_obstacle_ranges(depth, options);
}

int VisibleWedge::column_of(double forward, double left) const {
  // left / forward = tan(theta_rel); the camera cell itself (0, 0) maps to the optical axis.
  const double tan_theta = forward > 0.0 ? left / forward : 0.0;
  const double u =
      std::clamp(0.5 * camera_.width() - camera_.focal() * tan_theta, 0.0, camera_.width() - 1.0);
  return static_cast<int>(u);  // u >= 0: truncation is floor
}

void VisibleWedge::collect_obstacle_ranges(const DepthView& depth, const WedgeOptions& options) {
  // Pixel (v, u) has the world ray rx(u) right + ry(v) down + forward (pinhole.hpp). `right` is horizontal
  // and perpendicular to the heading; `forward` and `down` lie in the heading's vertical plane. So per unit
  // depth the ray advances
  //   along the heading  F(v) = ry(v) (down . heading) + (forward . heading)    one value per image row,
  //   to the left        L(u) = -rx(u)                                          one value per image column,
  //   upwards            Z(v) = ry(v) down.z + forward.z                        one value per image row.
  // A return at depth d lies at height z + d Z(v) and horizontal distance d sqrt(F^2 + L^2), and its
  // horizontal direction, hence its bin floor(W/2 - f L / F), does not depend on d.
  const CameraAxes axes = camera_axes(pose_);
  const double down_along = axes.down.x() * cos_yaw_ + axes.down.y() * sin_yaw_;
  const double forward_along = axes.forward.x() * cos_yaw_ + axes.forward.y() * sin_yaw_;
  const int width = depth.width;
  const double half_width = 0.5 * width, focal = camera_.focal();
  std::vector<double> left(static_cast<std::size_t>(width));
  for (int u = 0; u < width; ++u) left[u] = -camera_.camera_ray(0, u).x();
  std::vector<bool> column_has_return(static_cast<std::size_t>(width), false);
  for (int v = 0; v < depth.height; ++v) {
    const double ry = camera_.camera_ray(v, 0).y();
    const double along = ry * down_along + forward_along, up = ry * axes.down.z() + axes.forward.z();
    const double bin_scale = focal / along;
    const float* row = depth.data + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      const double d = row[u];
      if (!(d > 0.0) || !std::isfinite(d)) continue;  // no return: the bin stays open
      column_has_return[u] = true;
      if (!(along > 0.0) || !options.is_obstacle(pose_.z + d * up)) continue;  // floor/ceiling never occlude
      const double bin = half_width - bin_scale * left[u];                     // floor() of this is the bin
      if (!(bin >= 0.0 && bin < width)) continue;  // outside the horizontal FOV: occludes no visible cell
      double& range2 = column_range_[static_cast<std::size_t>(bin)];  // squared until the loop ends
      range2 = std::min(range2, d * d * (along * along + left[u] * left[u]));
    }
  }
  for (double& r : column_range_) r = std::sqrt(r);
  for (int u = 0; u < width; ++u) {
    if (!column_has_return[u]) column_range_[u] = std::min(column_range_[u], options.empty_column_range);
  }
  for (double r : column_range_) max_obstacle_range_ = std::max(max_obstacle_range_, r);
}

void VisibleWedge::validate_range(double range_limit) {
  if (!(range_limit > 0.0) || !std::isfinite(range_limit)) {
    throw std::invalid_argument("range limit must be finite and > 0 m, got " + std::to_string(range_limit));
  }
}

bool VisibleWedge::row_span(const Grid2D& grid, double dy, double radius, int& col_lo, int& col_hi) const {
  if (dy * dy > radius * radius) return false;
  const double chord = std::sqrt(radius * radius - dy * dy);
  double lo = -chord, hi = chord;  // dx bounds
  // The cone |theta_rel| <= hfov/2 (< pi/2) is the intersection of two half-planes a * dx + b * dy <= 0:
  // left - t * forward <= 0 and -left - t * forward <= 0 with t = tan(hfov/2).
  const double t = tan_half_fov_, c = cos_yaw_, s = sin_yaw_;
  const double half_planes[2][2] = {{-s - t * c, c - t * s}, {s - t * c, -c - t * s}};
  for (const auto& hp : half_planes) {
    const double a = hp[0], b = hp[1] * dy;
    if (a > 0.0) {
      hi = std::min(hi, -b / a);
    } else if (a < 0.0) {
      lo = std::max(lo, -b / a);
    } else if (b > 0.0) {
      return false;
    }
  }
  if (lo > hi + grid.resolution()) return false;
  const double res = grid.resolution(), x0 = pose_.x - grid.origin_x();
  const double first = std::floor((x0 + lo) / res - 0.5) - 1.0, last = std::ceil((x0 + hi) / res - 0.5) + 1.0;
  col_lo = std::max(col_lo, static_cast<int>(std::clamp(first, -1.0, static_cast<double>(grid.width()))));
  col_hi = std::min(col_hi, static_cast<int>(std::clamp(last, -1.0, static_cast<double>(grid.width()))));
  return col_lo <= col_hi;
}

CellBox VisibleWedge::bounding_box(const Grid2D& grid, double range_limit) const {
  const double radius = std::min(range_limit, max_obstacle_range_);
  const double half_fov = 0.5 * camera_.hfov();
  // The sector's extreme points: the apex, the two arc ends and any axis direction inside the FOV.
  double x_min = pose_.x, x_max = pose_.x, y_min = pose_.y, y_max = pose_.y;
  auto include_direction = [&](double angle) {
    const double x = pose_.x + radius * std::cos(angle), y = pose_.y + radius * std::sin(angle);
    x_min = std::min(x_min, x), x_max = std::max(x_max, x);
    y_min = std::min(y_min, y), y_max = std::max(y_max, y);
  };
  include_direction(pose_.yaw - half_fov);
  include_direction(pose_.yaw + half_fov);
  for (int k = -4; k <= 4; ++k) {
    const double axis = k * 0.5 * M_PI;
    if (std::remainder(axis - pose_.yaw, 2.0 * M_PI) >= -half_fov &&
        std::remainder(axis - pose_.yaw, 2.0 * M_PI) <= half_fov) {
      include_direction(axis);
    }
  }
  // One cell of margin: the exact visibility test runs on cell centres inside the box. Indices are
  // clamped in floating point first so that a camera far outside the grid cannot overflow an int.
  auto index = [](double world, double origin, double res, int size) {
    return static_cast<int>(std::clamp(std::floor((world - origin) / res), -2.0, size + 1.0));
  };
  const double res = grid.resolution();
  return CellBox{std::max(index(y_min, grid.origin_y(), res, grid.height()) - 1, 0),
                 std::min(index(y_max, grid.origin_y(), res, grid.height()) + 1, grid.height() - 1),
                 std::max(index(x_min, grid.origin_x(), res, grid.width()) - 1, 0),
                 std::min(index(x_max, grid.origin_x(), res, grid.width()) + 1, grid.width() - 1)};
}

}  // namespace igv::mapping
