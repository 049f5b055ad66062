#include "igv/mapping/visible_wedge.hpp"

#include <algorithm>
#include <cmath>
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
  if (visibility == Visibility::Rays && std::isfinite(empty_column_range)) {
    throw std::invalid_argument("empty_column_range applies to visibility 'sector' only, got " +
                                std::to_string(empty_column_range) + " m with visibility 'rays'");
  }
  if (!std::isfinite(probe_height) || probe_height < 0.0 || !(probe_height < obstacle_z_max)) {
    throw std::invalid_argument("probe_height must be finite, >= 0 and below obstacle_z_max " +
                                std::to_string(obstacle_z_max) + " m, got " + std::to_string(probe_height));
  }
  if (visibility == Visibility::Sector && probe_height != 0.0) {
    throw std::invalid_argument("probe_height applies to visibility 'rays' only, got " +
                                std::to_string(probe_height) + " m with visibility 'sector'");
  }
}

namespace {
// Validates before the PinholeCamera member is built, so that the first error names the real culprit.
const DepthView& checked(const DepthView& depth, const CameraPose& pose, double range_limit,
                         const WedgeOptions& options) {
  depth.validate();
  pose.validate();
  options.validate();
  if (!(range_limit > 0.0) || !std::isfinite(range_limit)) {
    throw std::invalid_argument("range limit must be finite and > 0 m, got " + std::to_string(range_limit));
  }
  return depth;
}
}  // namespace

VisibleWedge::VisibleWedge(const Grid2D& grid, const DepthView& depth, const CameraPose& pose, double hfov,
                           double range_limit, const WedgeOptions& options)
    : grid_(grid),
      camera_(checked(depth, pose, range_limit, options).width, depth.height, hfov),
      pose_(pose),
      axes_(camera_axes(pose)),
      cos_yaw_(std::cos(pose.yaw)),
      sin_yaw_(std::sin(pose.yaw)),
      tan_half_fov_(std::tan(0.5 * hfov)),
      range_limit_(range_limit),
      box_(sector_box()) {
  mark_cells(depth, options);
}

void VisibleWedge::check_range(double range) const {
  if (!(range > 0.0) || !(range <= range_limit_)) {
    throw std::invalid_argument("range must be in (0, " + std::to_string(range_limit_) +
                                "] m (the wedge's range limit), got " + std::to_string(range));
  }
}

bool VisibleWedge::seen(int row, int col) const {
  if (row < box_.row_min || row > box_.row_max || col < box_.col_min || col > box_.col_max) return false;
  const int box_width = box_.col_max - box_.col_min + 1;
  return seen_[static_cast<std::size_t>(row - box_.row_min) * box_width + (col - box_.col_min)] != 0;
}

bool VisibleWedge::in_sector(double dx, double dy, double& forward, double& left) const {
  if (dx * dx + dy * dy > range_limit_ * range_limit_) return false;
  forward = dx * cos_yaw_ + dy * sin_yaw_;
  left = -dx * sin_yaw_ + dy * cos_yaw_;
  // |theta_rel| <= hfov/2 < pi/2, tested without trigonometry (the camera's own cell passes).
  return !(std::abs(left) > forward * tan_half_fov_) || (forward == 0.0 && left == 0.0);
}

bool VisibleWedge::floor_reached(double dx, double dy) const {
  std::size_t row = 0, pixel = 0;
  double z = 0.0;
  // A floor return no nearer than the floor point by more than the pixel's floor span plus a cell.
  if (project(dx, dy, 0.0, row, pixel, z) && floor_pixel_[pixel] != 0 &&
      depth_[pixel] >= z - row_tolerance_[row] - grid_.resolution()) {
    return true;
  }
  if (!(probe_height_ > 0.0) || !project(dx, dy, probe_height_, row, pixel, z)) return false;
  // A target probe_height_ tall there would have been in view: the pixel's centre ray crossed the probe
  // plane (within a cell) before its return. A pixel without a return proves nothing (NaN is also the
  // blind zone), so the probe reaches only as far as what lies behind it is within the sensor's range.
  const double d = depth_[pixel];
  return d > 0.0 && std::isfinite(d) && std::isfinite(probe_depth_[row]) &&
         d >= probe_depth_[row] - grid_.resolution();
}

bool VisibleWedge::project(double dx, double dy, double height, std::size_t& row, std::size_t& pixel,
                           double& z) const {
  // The cell centre's point at `height` above the floor in camera coordinates (x right, y down, z forward
  // = z-buffer).
  const double dz = height - pose_.z;
  z = dx * axes_.forward.x() + dy * axes_.forward.y() + dz * axes_.forward.z();
  if (!(z > 0.0)) return false;  // behind the image plane
  const double x = dx * axes_.right.x() + dy * axes_.right.y() + dz * axes_.right.z();
  const double y = dx * axes_.down.x() + dy * axes_.down.y() + dz * axes_.down.z();
  const double u = 0.5 * camera_.width() + camera_.focal() * x / z;
  const double v = 0.5 * camera_.height() + camera_.focal() * y / z;
  if (!(u >= 0.0 && u < camera_.width() && v >= 0.0 && v < camera_.height())) return false;  // off the image
  row = static_cast<std::size_t>(v);
  pixel = row * camera_.width() + static_cast<std::size_t>(u);
  return true;
}

void VisibleWedge::mark_cells(const DepthView& depth, const WedgeOptions& options) {
  const int width = depth.width, height = depth.height;
  const int box_width = box_.col_max - box_.col_min + 1;
  if (box_.empty()) return;
  seen_.assign(static_cast<std::size_t>(box_.row_max - box_.row_min + 1) * box_width, 0);
  if (options.visibility == Visibility::Sector) {
    mark_sector(depth, options);
    return;
  }
  floor_pixel_.assign(static_cast<std::size_t>(width) * height, 0);
  depth_ = depth.data;
  // Per image row, the depth span of the floor it covers: the floor depth along a ray of row coordinate
  // r is -z / (((r - H/2) / f) down.z + forward.z) (unit forward component; right is horizontal), and the
  // row spans r in [v, v + 1]. Infinite when its upper edge does not point below the horizon.
  row_tolerance_.assign(static_cast<std::size_t>(height), std::numeric_limits<double>::infinity());
  auto floor_depth = [&](double r) {
    const double ray_z = (r - 0.5 * height) / camera_.focal() * axes_.down.z() + axes_.forward.z();
    return ray_z < 0.0 ? -pose_.z / ray_z : std::numeric_limits<double>::infinity();
  };
  for (int v = 0; v < height; ++v) {
    const double upper = floor_depth(v), lower = floor_depth(v + 1.0);
    if (std::isfinite(upper) && std::isfinite(lower)) row_tolerance_[v] = upper - lower;
  }
  probe_height_ = options.probe_height;
  if (probe_height_ > 0.0) {  // (the table is read only when a probe is set)
    probe_depth_.assign(static_cast<std::size_t>(height), std::numeric_limits<double>::infinity());
    for (int v = 0; v < height; ++v) {  // the row's centre ray (right is horizontal: no column term)
      const double ray_z = (v + 0.5 - 0.5 * height) / camera_.focal() * axes_.down.z() + axes_.forward.z();
      const double t = (probe_height_ - pose_.z) / ray_z;  // along a unit-forward ray, as the depth
      if (t > 0.0 && std::isfinite(t)) probe_depth_[v] = t;
    }
  }
  const Eigen::Vector3d origin = pose_.origin();
  double forward = 0.0, left = 0.0;
  // (b) returns standing in a cell; and the floor returns that (a) looks up. A pixel's world ray is
  // rx(u) right + ry(v) down + forward (pinhole.hpp), evaluated here per coordinate in that order (the
  // products hoisted out of the loops), so the points are those of world_ray() and of the numpy reference.
  std::vector<double> right_x(width), right_y(width), right_z(width);
  for (int u = 0; u < width; ++u) {
    const double rx = camera_.camera_ray(0, u).x();
    right_x[u] = rx * axes_.right.x(), right_y[u] = rx * axes_.right.y(), right_z[u] = rx * axes_.right.z();
  }
  const double min_cell_x = grid_.origin_x() + box_.col_min * grid_.resolution();  // for a quick reject
  for (int v = 0; v < height; ++v) {
    const double ry = camera_.camera_ray(v, 0).y();
    const double down_x = ry * axes_.down.x(), down_y = ry * axes_.down.y(), down_z = ry * axes_.down.z();
    const float* row = depth.data + static_cast<std::size_t>(v) * width;
    std::uint8_t* floor_row = floor_pixel_.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      const double d = row[u];
      if (!(d > 0.0) || !std::isfinite(d)) continue;  // no return: the ray reached nothing we know of
      const double z = origin.z() + d * ((right_z[u] + down_z) + axes_.forward.z());
      if (z < options.obstacle_z_min) floor_row[u] = 1;
      if (!(z <= options.obstacle_z_max)) continue;  // the ceiling reveals no cell
      const double x = origin.x() + d * ((right_x[u] + down_x) + axes_.forward.x());
      if (!(x >= min_cell_x - grid_.resolution())) continue;  // left of the box: not in the sector
      const double y = origin.y() + d * ((right_y[u] + down_y) + axes_.forward.y());
      Cell cell{};
      if (!find_cell(grid_, x, y, cell)) continue;
      if (cell.row < box_.row_min || cell.row > box_.row_max || cell.col < box_.col_min ||
          cell.col > box_.col_max) {
        continue;
      }
      std::uint8_t& mark =
          seen_[static_cast<std::size_t>(cell.row - box_.row_min) * box_width + (cell.col - box_.col_min)];
      if (mark) continue;  // many returns land in one cell near the camera
      if (in_sector(cell_centre_x(grid_, cell.col) - pose_.x, cell_centre_y(grid_, cell.row) - pose_.y,
                    forward, left)) {
        mark = 1;
      }
    }
  }
  // (a) cells of the sector whose floor point the camera's rays reach (depth_ is valid until we return).
  for (int row = box_.row_min; row <= box_.row_max; ++row) {
    const double dy = cell_centre_y(grid_, row) - pose_.y;
    int col_lo = box_.col_min, col_hi = box_.col_max;
    if (!row_span(dy, col_lo, col_hi)) continue;
    std::uint8_t* seen_row = seen_.data() + static_cast<std::size_t>(row - box_.row_min) * box_width;
    for (int col = col_lo; col <= col_hi; ++col) {
      if (seen_row[col - box_.col_min]) continue;
      const double dx = cell_centre_x(grid_, col) - pose_.x;
      if (in_sector(dx, dy, forward, left) && floor_reached(dx, dy)) seen_row[col - box_.col_min] = 1;
    }
  }
  depth_ = nullptr;
}

int VisibleWedge::column_of(double forward, double left) const {
  // left / forward = tan(theta_rel); the camera cell itself (0, 0) maps to the optical axis.
  const double tan_theta = forward > 0.0 ? left / forward : 0.0;
  const double u =
      std::clamp(0.5 * camera_.width() - camera_.focal() * tan_theta, 0.0, camera_.width() - 1.0);
  return static_cast<int>(u);  // u >= 0: truncation is floor
}

void VisibleWedge::mark_sector(const DepthView& depth, const WedgeOptions& options) {
  // Per horizontal bin (one per image column) the horizontal distance of the nearest return in the band.
  // Pixel (v, u) has the world ray rx(u) right + ry(v) down + forward (pinhole.hpp). `right` is horizontal
  // and perpendicular to the heading; `forward` and `down` lie in the heading's vertical plane. So per unit
  // depth the ray advances
  //   along the heading  F(v) = ry(v) (down . heading) + (forward . heading)    one value per image row,
  //   to the left        L(u) = -rx(u)                                          one value per image column,
  //   upwards            Z(v) = ry(v) down.z + forward.z                        one value per image row.
  // A return at depth d lies at height z + d Z(v) and horizontal distance d sqrt(F^2 + L^2), and its
  // horizontal direction, hence its bin floor(W/2 - f L / F), does not depend on d.
  const int width = depth.width;
  std::vector<double> range(static_cast<std::size_t>(width), std::numeric_limits<double>::infinity());
  const double down_along = axes_.down.x() * cos_yaw_ + axes_.down.y() * sin_yaw_;
  const double forward_along = axes_.forward.x() * cos_yaw_ + axes_.forward.y() * sin_yaw_;
  const double half_width = 0.5 * width, focal = camera_.focal();
  std::vector<double> left_of(static_cast<std::size_t>(width));
  for (int u = 0; u < width; ++u) left_of[u] = -camera_.camera_ray(0, u).x();
  std::vector<bool> column_has_return(static_cast<std::size_t>(width), false);
  for (int v = 0; v < depth.height; ++v) {
    const double ry = camera_.camera_ray(v, 0).y();
    const double along = ry * down_along + forward_along, up = ry * axes_.down.z() + axes_.forward.z();
    const double bin_scale = focal / along;
    const float* row = depth.data + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      const double d = row[u];
      if (!(d > 0.0) || !std::isfinite(d)) continue;  // no return: the bin stays open
      column_has_return[u] = true;
      if (!(along > 0.0) || !options.in_band(pose_.z + d * up)) continue;  // floor/ceiling never occlude
      const double bin = half_width - bin_scale * left_of[u];              // floor() of this is the bin
      if (!(bin >= 0.0 && bin < width)) continue;  // outside the horizontal FOV: occludes no visible cell
      double& range2 = range[static_cast<std::size_t>(bin)];  // squared until the loop ends
      range2 = std::min(range2, d * d * (along * along + left_of[u] * left_of[u]));
    }
  }
  for (double& r : range) r = std::sqrt(r);
  for (int u = 0; u < width; ++u) {
    if (!column_has_return[u]) range[u] = std::min(range[u], options.empty_column_range);
  }
  // A cell of the sector is seen up to its bin's range.
  const int box_width = box_.col_max - box_.col_min + 1;
  double forward = 0.0, left = 0.0;
  for (int row = box_.row_min; row <= box_.row_max; ++row) {
    const double dy = cell_centre_y(grid_, row) - pose_.y;
    int col_lo = box_.col_min, col_hi = box_.col_max;
    if (!row_span(dy, col_lo, col_hi)) continue;
    std::uint8_t* seen_row = seen_.data() + static_cast<std::size_t>(row - box_.row_min) * box_width;
    for (int col = col_lo; col <= col_hi; ++col) {
      const double dx = cell_centre_x(grid_, col) - pose_.x;
      if (!in_sector(dx, dy, forward, left)) continue;
      const double r = range[column_of(forward, left)];
      if (dx * dx + dy * dy <= r * r) seen_row[col - box_.col_min] = 1;
    }
  }
}

bool VisibleWedge::row_span(double dy, int& col_lo, int& col_hi) const {
  const double radius = range_limit_;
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
  if (lo > hi + grid_.resolution()) return false;
  const double res = grid_.resolution(), x0 = pose_.x - grid_.origin_x();
  const double first = std::floor((x0 + lo) / res - 0.5) - 1.0, last = std::ceil((x0 + hi) / res - 0.5) + 1.0;
  col_lo = std::max(col_lo, static_cast<int>(std::clamp(first, -1.0, static_cast<double>(grid_.width()))));
  col_hi = std::min(col_hi, static_cast<int>(std::clamp(last, -1.0, static_cast<double>(grid_.width()))));
  return col_lo <= col_hi;
}

CellBox VisibleWedge::sector_box() const {
  const double radius = range_limit_;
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
  const double res = grid_.resolution();
  return CellBox{std::max(index(y_min, grid_.origin_y(), res, grid_.height()) - 1, 0),
                 std::min(index(y_max, grid_.origin_y(), res, grid_.height()) + 1, grid_.height() - 1),
                 std::max(index(x_min, grid_.origin_x(), res, grid_.width()) - 1, 0),
                 std::min(index(x_max, grid_.origin_x(), res, grid_.width()) + 1, grid_.width() - 1)};
}

}  // namespace igv::mapping
