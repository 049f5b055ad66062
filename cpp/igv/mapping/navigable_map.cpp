#include "igv/mapping/navigable_map.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::mapping {

namespace {
constexpr auto kOccupied = static_cast<std::int8_t>(CellState::Occupied);
constexpr auto kFree = static_cast<std::int8_t>(CellState::Free);

double checked_radius(double robot_radius) {
  if (!std::isfinite(robot_radius) || robot_radius < 0.0) {
    throw std::invalid_argument("robot_radius must be finite and >= 0, got " + std::to_string(robot_radius));
  }
  return robot_radius;
}
}  // namespace

NavigableMap::NavigableMap(const Grid2D& grid, double robot_radius, double z_min, double z_max)
    : grid_(grid),
      robot_radius_(checked_radius(robot_radius)),
      z_min_(z_min),
      z_max_(z_max),
      projection_(grid.size(), static_cast<std::int8_t>(CellState::Unknown)),
      occupied_near_(grid.size(), 0),
      bumped_(grid.size(), 0),
      navigable_(grid.size(), 0) {
  if (!std::isfinite(z_min) || !std::isfinite(z_max) || z_min > z_max) {
    throw std::invalid_argument("height band must satisfy finite z_min <= z_max, got z_min=" +
                                std::to_string(z_min) + ", z_max=" + std::to_string(z_max));
  }
  // navigable_mask()'s predicate: blocked when squared distance (cells) <= (radius / resolution)^2.
  const double radius_cells = robot_radius_ / grid_.resolution();
  reach_ = static_cast<int>(std::floor(radius_cells));
  for (int dr = -reach_; dr <= reach_; ++dr) {
    for (int dc = -reach_; dc <= reach_; ++dc) {
      if (static_cast<double>(dr * dr + dc * dc) <= radius_cells * radius_cells)
        block_offsets_.push_back({dr, dc});
    }
  }
}

std::vector<Cell> NavigableMap::disc_cells(double x, double y, double radius) const {
  if (!std::isfinite(x) || !std::isfinite(y)) {
    throw std::invalid_argument("position must be finite, got (" + std::to_string(x) + ", " +
                                std::to_string(y) + ")");
  }
  const Cell centre = grid_.world_to_cell(x, y);
  const int r = static_cast<int>(std::ceil(radius / grid_.resolution()));
  std::vector<Cell> cells;
  for (int dr = -r; dr <= r; ++dr) {
    for (int dc = -r; dc <= r; ++dc) {
      if (!(std::hypot(static_cast<double>(dr), static_cast<double>(dc)) * grid_.resolution() <= radius))
        continue;
      const long long row = static_cast<long long>(centre.row) + dr,
                      col = static_cast<long long>(centre.col) + dc;
      if (row >= 0 && col >= 0 && row < grid_.height() && col < grid_.width()) {
        cells.push_back({static_cast<int>(row), static_cast<int>(col)});
      }
    }
  }
  return cells;
}

NavigableMap::Box NavigableMap::disc_box(const std::vector<Cell>& cells) const {
  Box box{grid_.height(), -1, grid_.width(), -1};
  for (const Cell& c : cells) {
    box.row_min = std::min(box.row_min, c.row), box.row_max = std::max(box.row_max, c.row);
    box.col_min = std::min(box.col_min, c.col), box.col_max = std::max(box.col_max, c.col);
  }
  return box;
}

void NavigableMap::count_occupied(int row, int col, int delta) {
  for (const Cell& o : block_offsets_) {
    const int r = row + o.row, c = col + o.col;
    if (r >= 0 && c >= 0 && r < grid_.height() && c < grid_.width()) {
      occupied_near_[grid_.index(r, c)] += static_cast<std::uint32_t>(delta);
    }
  }
}

void NavigableMap::recompute_box(const Box& box) {
  for (int r = std::max(box.row_min, 0); r <= std::min(box.row_max, grid_.height() - 1); ++r) {
    for (int c = std::max(box.col_min, 0); c <= std::min(box.col_max, grid_.width() - 1); ++c) {
      const std::size_t i = grid_.index(r, c);
      navigable_[i] = projection_[i] == kFree && occupied_near_[i] == 0 && bumped_[i] == 0;
    }
  }
}

void NavigableMap::update(OccupancyMap& occupancy, double robot_x, double robot_y) {
  if (!(occupancy.grid() == grid_))
    throw std::invalid_argument("occupancy grid differs from the navigable grid");
  std::vector<Cell> footprint = disc_cells(robot_x, robot_y, robot_radius_);  // validates the position
  const ProjectionChanges changes = occupancy.take_changes(z_min_, z_max_);
  const std::vector<std::int8_t>& projection = *changes.projection;
  if (changes.all || !initialised_) {
    projection_ = projection;
    std::fill(occupied_near_.begin(), occupied_near_.end(), 0U);
    for (int r = 0; r < grid_.height(); ++r) {
      for (int c = 0; c < grid_.width(); ++c) {
        if (projection_[grid_.index(r, c)] == kOccupied) count_occupied(r, c, +1);
      }
    }
    recompute_box({0, grid_.height() - 1, 0, grid_.width() - 1});
    pending_.clear();
    initialised_ = true;
  } else {
    // Cells whose occupancy flipped move the counts of their disc; the navigable rule can then change
    // within one disc radius of any changed cell.
    Box changed{grid_.height(), -1, grid_.width(), -1};
    for (const int i : changes.cells) {
      const std::int8_t now = projection[i];
      const std::int8_t before = projection_[i];
      if (now == before) continue;
      projection_[i] = now;
      const int r = i / grid_.width(), c = i % grid_.width();
      if ((now == kOccupied) != (before == kOccupied)) count_occupied(r, c, now == kOccupied ? +1 : -1);
      changed.row_min = std::min(changed.row_min, r), changed.row_max = std::max(changed.row_max, r);
      changed.col_min = std::min(changed.col_min, c), changed.col_max = std::max(changed.col_max, c);
    }
    if (changed.row_max >= changed.row_min) {
      recompute_box({changed.row_min - reach_, changed.row_max + reach_, changed.col_min - reach_,
                     changed.col_max + reach_});
    }
    for (const Box& box : pending_) recompute_box(box);
    pending_.clear();
    recompute_box(disc_box(footprint_));  // the previous footprint reverts to the rule
  }
  footprint_ = std::move(footprint);
  for (const Cell& c : footprint_) navigable_[grid_.index(c.row, c.col)] = 1;
}

void NavigableMap::add_bump(double x, double y, double radius, double keep_x, double keep_y) {
  if (!std::isfinite(radius) || radius < 0.0) {
    throw std::invalid_argument("bump radius must be finite and >= 0, got " + std::to_string(radius));
  }
  const std::vector<Cell> bump = disc_cells(x, y, radius);
  const std::vector<Cell> mine = disc_cells(keep_x, keep_y, robot_radius_);
  for (const Cell& c : bump) bumped_[grid_.index(c.row, c.col)] = 1;
  for (const Cell& c : mine) bumped_[grid_.index(c.row, c.col)] = 0;  // never wall the robot in where it is
  // Bumped cells outside these two discs are already not navigable (the rule excludes them, and only the
  // footprint overrides it).
  for (const std::vector<Cell>* cells : {&bump, static_cast<const std::vector<Cell>*>(&footprint_)}) {
    for (const Cell& c : *cells) {
      const std::size_t i = grid_.index(c.row, c.col);
      if (bumped_[i]) navigable_[i] = 0;
    }
  }
  pending_.push_back(disc_box(bump));
  pending_.push_back(disc_box(mine));
}

std::vector<std::uint8_t> NavigableMap::recompute() const {
  std::vector<std::uint8_t> mask = navigable_mask(projection_, grid_, robot_radius_);
  for (std::size_t i = 0; i < mask.size(); ++i) mask[i] = mask[i] && !bumped_[i];
  for (const Cell& c : footprint_) mask[grid_.index(c.row, c.col)] = 1;
  return mask;
}

}  // namespace igv::mapping
