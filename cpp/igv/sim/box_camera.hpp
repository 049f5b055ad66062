#pragma once
// The benchmark's RGB-D + semantic camera: one ray per pixel through the box
// world, using the shared pinhole model (igv/mapping/pinhole.hpp) so that the
// mapping layers back-project the rendered depth exactly.
#include <cstdint>

#include "igv/mapping/pinhole.hpp"
#include "igv/sim/box_world.hpp"

namespace igv::sim {

struct DepthRange {
  double min_depth;  // nearer returns are reported as "no return" (sensor blind zone)
  double max_depth;  // farther returns are reported as "no return"
  // Throws std::invalid_argument unless 0 <= min_depth < max_depth, both finite.
  void validate() const;
};

// Caller-owned (H, W) row-major output buffers, so per-frame rendering need not allocate.
struct FrameBuffers {
  float* depth;            // z-buffer depth along the optical axis (m); NaN = no return
  std::int32_t* instance;  // instance id of the surface seen; -1 where depth is NaN
  std::int32_t* category;  // category id of the surface seen; -1 where depth is NaN
};

class BoxCamera {
 public:
  // Throws std::invalid_argument naming width, height, hfov, min_depth or max_depth when out of range.
  BoxCamera(int width, int height, double hfov, DepthRange range);

  const mapping::PinholeCamera& pinhole() const { return pinhole_; }
  const DepthRange& range() const { return range_; }

  // Renders the world from a camera pose into width*height buffers. accelerated = false tests every
  // box per pixel (the reference the benchmark compares against). Thread-safe (const, no scratch).
  void render(const BoxWorld& world, const mapping::CameraPose& pose, const FrameBuffers& out,
              bool accelerated = true) const;

 private:
  static mapping::PinholeCamera checked_pinhole(int width, int height, double hfov);
  mapping::PinholeCamera pinhole_;
  DepthRange range_;
};

}  // namespace igv::sim
