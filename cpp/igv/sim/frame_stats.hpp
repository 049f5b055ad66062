#pragma once
// Per-instance statistics of a rendered frame: what the simulated perception backends read every step
// (the detector's area / distance error model and the captioner's nameable objects).

#include <cstddef>
#include <cstdint>
#include <vector>

namespace igv::sim {

// One entry per instance id >= 0 present in the frame, ids ascending.
struct InstanceStats {
  std::vector<std::int32_t> ids;
  std::vector<std::int32_t> categories;  // the category layer at the instance's first pixel (row-major)
  std::vector<std::int64_t> pixels;
  // Median of the instance's finite depths, NaN when it has none. For an even count it is the mean of
  // the two middle values computed in float32, as numpy's median of a float32 array computes it.
  std::vector<float> median_depth;
};

// instance, category, depth: n pixels each (row-major H x W layers).
InstanceStats instance_stats(const std::int32_t* instance, const std::int32_t* category, const float* depth,
                             std::size_t n);

}  // namespace igv::sim
