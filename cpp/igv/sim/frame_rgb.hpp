#pragma once
// The simulator's picture of a frame (for figures and image-based backends): each pixel its category's
// palette colour, darkened linearly with distance.

#include <cstddef>
#include <cstdint>

namespace igv::sim {

// rgb[3 * i + c] = uint8(table[3 * k + c] * shade + 0.5) with k the pixel's category (or `background`,
// the table's last row, when the category is < 0 or the depth is not finite) and
// shade = 1 - (0.6 / max_depth) * clamp(depth, 0, max_depth) (1 for background), all in float32.
// table: (background + 1) x 3 float32. Throws std::invalid_argument (writing nothing) when max_depth <= 0
// or a pixel that would be coloured has a category id >= background (no colour for it).
void shade_by_category(const std::int32_t* category, const float* depth, std::size_t n, const float* table,
                       std::int32_t background, double max_depth, std::uint8_t* rgb);

}  // namespace igv::sim
