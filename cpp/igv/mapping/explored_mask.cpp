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

bool ExploredMask::contains_world(double x, double y) const {
  Cell c{};
  return find_cell(grid_, x, y, c) && explored(c.row, c.col);
}

std::size_t ExploredMask::explored_count() const {
  return static_cast<std::size_t>(std::count(cells_.begin(), cells_.end(), std::uint8_t{1}));
}

void ExploredMask::clear() { std::fill(cells_.begin(), cells_.end(), std::uint8_t{0}); }

}  // namespace igv::mapping
