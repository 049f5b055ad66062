#pragma once
// Inline cell-centre and lookup helpers for the hot loops of the map layers. They use exactly the formulas of
// Grid2D::cell_center / world_to_cell (grid2d.hpp), so results agree bit for bit; Grid2D stays the one
// definition of the geometry.
#include <cmath>

#include "igv/mapping/grid2d.hpp"

namespace igv::mapping {

inline double cell_centre_x(const Grid2D& grid, int col) {
  return grid.origin_x() + (col + 0.5) * grid.resolution();
}
inline double cell_centre_y(const Grid2D& grid, int row) {
  return grid.origin_y() + (row + 0.5) * grid.resolution();
}

// floor and ceil to int for values the caller has already clamped to a small range (cheaper than the SSE2
// emulation of std::floor the compiler emits without SSE4.1).
inline int floor_to_int(double x) {
  const int i = static_cast<int>(x);
  return i - (x < i);
}
inline int ceil_to_int(double x) {
  const int i = static_cast<int>(x);
  return i + (x > i);
}

// The in-grid cell containing a world point, or false when the point is outside the grid or not finite.
// Range-checks in floating point before any int conversion, so huge coordinates are safe.
inline bool find_cell(const Grid2D& grid, double x, double y, Cell& cell) {
  const double col = std::floor((x - grid.origin_x()) / grid.resolution());
  const double row = std::floor((y - grid.origin_y()) / grid.resolution());
  if (!(col >= 0.0 && col < grid.width() && row >= 0.0 && row < grid.height()))
    return false;  // NaN fails too
  cell = Cell{static_cast<int>(row), static_cast<int>(col)};
  return true;
}

}  // namespace igv::mapping
