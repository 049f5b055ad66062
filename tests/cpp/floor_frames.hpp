#pragma once
// Depth frames of a floor (z = 0) with optional axis-aligned boxes, ray-cast with the shared pinhole model
// (z-buffer depth = the ray parameter, the rays having a unit forward component), for the map-layer tests.
// Pixels whose first hit is beyond max_depth, nearer than min_depth, or missing are NaN, as the simulator
// reports them.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "igv/mapping/pinhole.hpp"

namespace igv::test {

struct Box3 {
  double x0, y0, z0, x1, y1, z1;
};

struct FrameSpec {
  int width = 160;
  int height = 120;
  double hfov = 79.0 * M_PI / 180.0;
  double min_depth = 0.5;
  double max_depth = 5.0;
  bool floor = true;
  double ceiling = std::numeric_limits<double>::infinity();  // a ceiling plane z = ceiling when finite
};

// Slab test: the entry parameter of the ray into the box, +inf when it misses (or starts inside).
inline double ray_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box3& b) {
  const double lo[3] = {b.x0, b.y0, b.z0}, hi[3] = {b.x1, b.y1, b.z1};
  double t_near = -std::numeric_limits<double>::infinity(), t_far = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (o[a] < lo[a] || o[a] > hi[a]) return std::numeric_limits<double>::infinity();
      continue;
    }
    const double t1 = (lo[a] - o[a]) / d[a], t2 = (hi[a] - o[a]) / d[a];
    t_near = std::max(t_near, std::min(t1, t2));
    t_far = std::min(t_far, std::max(t1, t2));
  }
  return (t_near <= t_far && t_near > 0.0) ? t_near : std::numeric_limits<double>::infinity();
}

inline std::vector<float> render(const igv::mapping::CameraPose& pose, const std::vector<Box3>& boxes,
                                 const FrameSpec& spec = {}) {
  const igv::mapping::PinholeCamera camera(spec.width, spec.height, spec.hfov);
  std::vector<float> depth(static_cast<std::size_t>(spec.width) * spec.height,
                           std::numeric_limits<float>::quiet_NaN());
  const Eigen::Vector3d o = pose.origin();
  for (int v = 0; v < spec.height; ++v) {
    for (int u = 0; u < spec.width; ++u) {
      const Eigen::Vector3d d = camera.world_ray(pose, v, u);
      double t = std::numeric_limits<double>::infinity();
      if (spec.floor && d.z() < 0.0) t = -o.z() / d.z();
      if (std::isfinite(spec.ceiling) && d.z() > 0.0) t = std::min(t, (spec.ceiling - o.z()) / d.z());
      for (const Box3& b : boxes) t = std::min(t, ray_box(o, d, b));
      if (t >= spec.min_depth && t <= spec.max_depth)
        depth[static_cast<std::size_t>(v) * spec.width + u] = static_cast<float>(t);
    }
  }
  return depth;
}

}  // namespace igv::test
