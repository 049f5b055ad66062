#include "igv/mapping/explored_mask.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::mapping {

namespace {
double checked_explore_range(double explore_range) {
  if (!(explore_range > 0.0) || !std::isfinite(explore_range)) {
    throw std::invalid_argument("explore_range must be finite and > 0 m, got " +
                                std::to_string(explore_range));
  }
  return explore_range;
}
}  // namespace

ExploredMask::ExploredMask(const Grid2D& grid, double explore_range, const WedgeOptions& options)
    : grid_(grid),
      explore_range_(checked_explore_range(explore_range)),
      options_(options),
      cells_(grid.size(), 0) {
  options_.validate();
}

std::size_t ExploredMask::update(const DepthView& depth, const CameraPose& pose, double hfov) {
  return update(VisibleWedge(grid_, depth, pose, hfov, explore_range_, options_));
}

std::size_t ExploredMask::update(const VisibleWedge& wedge) {
  if (!(wedge.grid() == grid_))
    throw std::invalid_argument("wedge grid differs from the explored mask's grid");
  std::size_t newly_explored = 0;
  wedge.for_each_visible_cell(explore_range_, [&](int row, int col, double /*forward*/, double /*left*/) {
    std::uint8_t& cell = cells_[grid_.index(row, col)];
    newly_explored += (cell == 0);
    cell = 1;
  });
  return newly_explored;
}

namespace {
constexpr std::int8_t kUnknown = -1;
constexpr std::int8_t kOccupied = 1;
}  // namespace

std::size_t ExploredMask::close_enclosed(const std::int8_t* projection, const CellBox& window,
                                         int max_gap_cells) {
  if (max_gap_cells < 1)
    throw std::invalid_argument("max_gap_cells must be >= 1, got " + std::to_string(max_gap_cells));
  const int height = grid_.height();
  const int width = grid_.width();
  const int row_lo = std::max(window.row_min, 0);
  const int row_hi = std::min(window.row_max, height - 1);
  const int col_lo = std::max(window.col_min, 0);
  const int col_hi = std::min(window.col_max, width - 1);
  // Steps from (row, col) along (d_row, d_col) to the first known cell, at most max_steps: its distance
  // in cells when it is occupied (its index in `end`), 0 otherwise (free, too far, or off the grid).
  auto occupied_end = [&](int row, int col, int d_row, int d_col, int max_steps, std::size_t& end) {
    for (int k = 1; k <= max_steps; ++k) {
      const int r = row + k * d_row;
      const int c = col + k * d_col;
      if (r < 0 || r >= height || c < 0 || c >= width) return 0;
      end = grid_.index(r, c);
      if (projection[end] == kUnknown) continue;
      return projection[end] == kOccupied ? k : 0;
    }
    return 0;
  };
  // The unknown run through the cell spans a + b - 1 cells between its occupied ends.
  auto enclosed_along = [&](int row, int col, int d_row, int d_col) {
    std::size_t end_a = 0, end_b = 0;
    const int a = occupied_end(row, col, d_row, d_col, max_gap_cells, end_a);
    if (a == 0) return false;
    const int b = occupied_end(row, col, -d_row, -d_col, max_gap_cells + 1 - a, end_b);
    return b != 0 && (cells_[end_a] != 0 || cells_[end_b] != 0);
  };
  std::size_t newly_explored = 0;
  for (int row = row_lo; row <= row_hi; ++row) {
    for (int col = col_lo; col <= col_hi; ++col) {
      const std::size_t i = grid_.index(row, col);
      if (cells_[i] != 0 || projection[i] != kUnknown) continue;
      if (enclosed_along(row, col, 0, 1) || enclosed_along(row, col, 1, 0)) {
        cells_[i] = 1;
        ++newly_explored;
      }
    }
  }
  return newly_explored;
}

bool ExploredMask::contains_world(double x, double y) const {
  Cell c{};
  return find_cell(grid_, x, y, c) && explored(c.row, c.col);
}

std::size_t ExploredMask::explored_count() const {
  return static_cast<std::size_t>(std::count(cells_.begin(), cells_.end(), std::uint8_t{1}));
}

void ExploredMask::clear() { std::fill(cells_.begin(), cells_.end(), std::uint8_t{0}); }

}  // namespace igv::mapping
