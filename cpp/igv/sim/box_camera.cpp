#include "igv/sim/box_camera.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace igv::sim {

void DepthRange::validate() const {
  if (!std::isfinite(min_depth) || min_depth < 0.0) {
    throw std::invalid_argument("min_depth must be finite and >= 0, got " + std::to_string(min_depth));
  }
  if (!std::isfinite(max_depth) || !(min_depth < max_depth)) {
    throw std::invalid_argument("max_depth must be finite and > min_depth (" + std::to_string(min_depth) +
                                "), got " + std::to_string(max_depth));
  }
}

mapping::PinholeCamera BoxCamera::checked_pinhole(int width, int height, double hfov) {
  if (width <= 0) throw std::invalid_argument("width must be > 0, got " + std::to_string(width));
  if (height <= 0) throw std::invalid_argument("height must be > 0, got " + std::to_string(height));
  return mapping::PinholeCamera(width, height, hfov);  // validates hfov in (0, pi)
}

BoxCamera::BoxCamera(int width, int height, double hfov, DepthRange range)
    : pinhole_(checked_pinhole(width, height, hfov)), range_(range) {
  range_.validate();
}

void BoxCamera::render(const BoxWorld& world, const mapping::CameraPose& pose, const FrameBuffers& out,
                       bool accelerated) const {
  pose.validate();
  const Eigen::Vector3d origin = pose.origin();
  const int w = pinhole_.width(), h = pinhole_.height();
  const float no_return = std::numeric_limits<float>::quiet_NaN();
  // world_ray has a unit component along the optical axis, so the ray parameter of a hit is its
  // z-buffer depth and max_depth bounds the search directly. The axes are computed once per frame;
  // the ray expression is the one in PinholeCamera::world_ray, term for term.
  const mapping::CameraAxes axes = mapping::camera_axes(pose);
  auto write = [&](std::size_t k, const RayHit& hit) {
    if (hit.box < 0 || hit.t < range_.min_depth) {
      out.depth[k] = no_return;
      out.instance[k] = -1;
      out.category[k] = -1;
    } else {
      out.depth[k] = static_cast<float>(hit.t);
      out.instance[k] = world.instance_ids()[hit.box];
      out.category[k] = world.category_ids()[hit.box];
    }
  };
  // Level camera: the image's "down" axis is vertical, so every ray of a column has the same horizontal
  // part and the column's candidate boxes are found once (BoxWorld::footprint_spans).
  if (accelerated && axes.down.x() == 0.0 && axes.down.y() == 0.0) {
    std::vector<FootprintSpan> spans;
    std::vector<char> seen;
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector3d top = pinhole_.camera_ray(0, u);
      const Eigen::Vector3d column_dir = top.x() * axes.right + top.y() * axes.down + top.z() * axes.forward;
      world.footprint_spans(origin, column_dir, range_.max_depth, spans, seen);
      for (int v = 0; v < h; ++v) {
        const Eigen::Vector3d r = pinhole_.camera_ray(v, u);
        const double dir_z = r.x() * axes.right.z() + r.y() * axes.down.z() + r.z() * axes.forward.z();
        write(static_cast<std::size_t>(v) * w + u,
              world.raycast_spans(spans, origin.z(), dir_z, range_.max_depth));
      }
    }
    return;
  }
  auto ray = [&](int v, int u) {
    const Eigen::Vector3d r = pinhole_.camera_ray(v, u);
    return Eigen::Vector3d(r.x() * axes.right + r.y() * axes.down + r.z() * axes.forward);
  };
  // Pitched camera: the rays of a column fan out horizontally, but every ray still has a horizontal
  // direction, and only boxes whose footprints cover that direction can be hit. The boxes within reach
  // are binned by direction once per frame (BoxWorld::bin_directions), so a ray tests a handful of boxes
  // in increasing distance. A ray's slope and horizontal length are linear-fractional and convex in the
  // pixel coordinates, so the image corners bound both.
  const Eigen::Vector2d heading(axes.forward.x(), axes.forward.y());
  if (accelerated && heading.norm() > 1e-3) {
    const Eigen::Vector2d fwd = heading.normalized(), right(fwd.y(), -fwd.x());
    double s_lo = std::numeric_limits<double>::infinity(), s_hi = -s_lo, min_ahead = s_lo, max_h = 0.0;
    for (int v : {0, h - 1}) {
      for (int u : {0, w - 1}) {
        const Eigen::Vector3d d = ray(v, u);
        const Eigen::Vector2d dh(d.x(), d.y());
        const double ahead = dh.dot(fwd), slope = dh.dot(right) / ahead;
        min_ahead = std::min(min_ahead, ahead / dh.norm());
        s_lo = std::min(s_lo, slope);
        s_hi = std::max(s_hi, slope);
        max_h = std::max(max_h, dh.norm());
      }
    }
    if (min_ahead > 0.05) {  // every ray goes forward (else: the grid walk below)
      const double pad = 1e-9 * (1.0 + s_hi - s_lo);
      DirectionBins bins;
      world.bin_directions(origin.head<2>(), fwd, s_lo - pad, s_hi + pad, 2 * w, range_.max_depth * max_h,
                           bins);
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) {
          write(static_cast<std::size_t>(v) * w + u,
                world.raycast_bin(bins, origin, ray(v, u), range_.max_depth));
        }
      }
      return;
    }
  }
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      write(static_cast<std::size_t>(v) * w + u,
            world.raycast(origin, ray(v, u), range_.max_depth, accelerated));
    }
  }
}

}  // namespace igv::sim
