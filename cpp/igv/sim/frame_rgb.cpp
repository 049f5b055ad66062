#include "igv/sim/frame_rgb.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::sim {

void shade_by_category(const std::int32_t* category, const float* depth, std::size_t n, const float* table,
                       std::int32_t background, double max_depth, std::uint8_t* rgb) {
  if (!(max_depth > 0.0))
    throw std::invalid_argument("max_depth must be > 0, got " + std::to_string(max_depth));
  for (std::size_t i = 0; i < n; ++i) {                          // before any pixel is written
    if (category[i] >= background && std::isfinite(depth[i])) {  // a pixel that would be coloured
      throw std::invalid_argument("palette has " + std::to_string(background) + " colours but category id " +
                                  std::to_string(category[i]) + " is drawn");
    }
  }
  // Both constants rounded to float32 once, as numpy rounds a Python float meeting a float32 array.
  const float slope = static_cast<float>(0.6 / max_depth);  // to 40 % at max_depth
  const float far = static_cast<float>(max_depth);
  for (std::size_t i = 0; i < n; ++i) {
    const bool valid = category[i] >= 0 && std::isfinite(depth[i]);
    const std::int32_t k = valid ? category[i] : background;
    // Each product is rounded to float32 before the add (volatile: no fused multiply-add on any CPU).
    volatile float scaled = slope * std::clamp(depth[i], 0.0f, far);
    const float shade = valid ? 1.0f - scaled : 1.0f;
    for (int c = 0; c < 3; ++c) {
      volatile float lit = table[3 * k + c] * shade;
      rgb[3 * i + c] = static_cast<std::uint8_t>(lit + 0.5f);
    }
  }
}

}  // namespace igv::sim
