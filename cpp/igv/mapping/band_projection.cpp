// OccupancyMap's band projections (see occupancy_map.hpp, "Projection rule" and "Projection caches"):
// per band the column counts fed by the changed voxels, the cells and frontier they re-evaluate, the
// pinned/recent band caches and their public accessors, and project_full(), the from-scratch reference.
#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "igv/mapping/occupancy_map.hpp"
#include "igv/mapping/occupancy_map_internal.hpp"

namespace igv::mapping {

using occupancy_detail::coord_in_key_range;
using occupancy_detail::frontier_at;
using occupancy_detail::node_state;
using occupancy_detail::num;

namespace {

std::int8_t state_from_counts(std::uint32_t occupied, std::uint32_t known) {
  return static_cast<std::int8_t>(occupied > 0 ? CellState::Occupied
                                               : (known > 0 ? CellState::Free : CellState::Unknown));
}

// Throws when no more bands can be pinned (kMaxPinnedBands).
template <typename Bands>
void require_pin_slot(const Bands& bands) {
  const auto pinned = std::count_if(bands.begin(), bands.end(), [](const auto& c) { return c->pinned; });
  if (pinned >= kMaxPinnedBands) {
    throw std::invalid_argument("at most " + std::to_string(kMaxPinnedBands) +
                                " height bands can be tracked per OccupancyMap");
  }
}

}  // namespace

void OccupancyMap::note_voxel_change(const octomap::OcTreeKey& key, std::int8_t before, std::int8_t after) {
  const int key_offset = tree_->coordToKey(0.0);  // voxel index 0 covers [0, resolution)
  const int ix = static_cast<int>(key[0]) - key_offset - column_x0_;
  const int iy = static_cast<int>(key[1]) - key_offset - column_y0_;
  if (ix < 0 || iy < 0 || ix >= columns_x_ || iy >= columns_y_) return;  // outside the grid
  const int iz = static_cast<int>(key[2]) - key_offset;
  const int column = iy * columns_x_ + ix;
  const auto occupied = static_cast<std::int8_t>(CellState::Occupied);
  const auto unknown = static_cast<std::int8_t>(CellState::Unknown);
  for (auto& cache_ptr : bands_) {
    BandCache& cache = *cache_ptr;
    if (cache.stale || iz < cache.band.z_lo || iz > cache.band.z_hi) continue;
    cache.occupied[column] += (after == occupied) - (before == occupied);
    cache.known[column] += (after != unknown) - (before != unknown);
    if (!cache.is_dirty[column]) {
      cache.is_dirty[column] = 1;
      cache.dirty.push_back(column);
    }
  }
}

OccupancyMap::BandKeys OccupancyMap::band_keys(double z_min, double z_max) const {
  if (!std::isfinite(z_min) || !std::isfinite(z_max) || z_min > z_max) {
    throw std::invalid_argument("height band must satisfy finite z_min <= z_max, got z_min=" + num(z_min) +
                                ", z_max=" + num(z_max));
  }
  octomap::OcTreeKey lo, hi;
  const double res = tree_->getResolution();
  if (!coord_in_key_range(z_min, res) || !coord_in_key_range(z_max, res) ||
      !tree_->coordToKeyChecked(0.0, 0.0, z_min, lo) || !tree_->coordToKeyChecked(0.0, 0.0, z_max, hi)) {
    throw std::invalid_argument("height band [" + num(z_min) + ", " + num(z_max) +
                                "] exceeds the octree key range");
  }
  const int key_offset = tree_->coordToKey(0.0);
  return BandKeys{static_cast<int>(lo[2]) - key_offset, static_cast<int>(hi[2]) - key_offset};
}

OccupancyMap::BandCache& OccupancyMap::band_cache(const BandKeys& band, bool pin) {
  for (auto& cache : bands_) {
    if (cache->band == band) {
      if (pin && !cache->pinned) {
        require_pin_slot(bands_);
        cache->pinned = true;
      }
      return *cache;
    }
  }
  BandCache* target = nullptr;
  if (!pin) {
    for (auto& cache : bands_) {
      if (!cache->pinned) target = cache.get();  // the one recent band: replaced
    }
  } else {
    require_pin_slot(bands_);
  }
  if (target == nullptr) {
    bands_.push_back(std::make_unique<BandCache>());
    target = bands_.back().get();
    target->projection.assign(grid_.size(), static_cast<std::int8_t>(CellState::Unknown));
  }
  target->band = band;
  target->pinned = pin;
  target->stale = true;
  return *target;
}

void OccupancyMap::full_column_counts(BandCache& cache) const {
  const std::size_t columns = static_cast<std::size_t>(columns_x_) * columns_y_;
  cache.occupied.assign(columns, 0);
  cache.known.assign(columns, 0);
  const BandKeys band = cache.band;
  const int lo[3] = {column_x0_, column_y0_, band.z_lo};
  const int hi[3] = {column_x0_ + columns_x_ - 1, column_y0_ + columns_y_ - 1, band.z_hi};
  occupancy_detail::for_each_leaf_in_box(
      *tree_, lo, hi, [&](int x0, int y0, int z0, int span, const octomap::OcTreeNode& leaf) {
        const int in_band = std::min(z0 + span - 1, band.z_hi) - std::max(z0, band.z_lo) + 1;
        if (in_band <= 0) return;
        const bool occupied = tree_->isNodeOccupied(leaf);
        x0 -= column_x0_;
        y0 -= column_y0_;
        for (int y = std::max(0, y0); y < std::min(columns_y_, y0 + span); ++y) {
          for (int x = std::max(0, x0); x < std::min(columns_x_, x0 + span); ++x) {
            const std::size_t c = static_cast<std::size_t>(y) * columns_x_ + x;
            cache.known[c] += static_cast<std::uint32_t>(in_band);
            if (occupied) cache.occupied[c] += static_cast<std::uint32_t>(in_band);
          }
        }
      });
}

std::int8_t OccupancyMap::cell_state(const std::vector<std::int8_t>& column_state, int row, int col) const {
  const IndexRange ys = columns_of_grid_row_[row], xs = columns_of_grid_col_[col];
  auto s = static_cast<std::int8_t>(CellState::Unknown);
  for (int y = ys.lo; y <= ys.hi; ++y) {
    for (int x = xs.lo; x <= xs.hi; ++x)
      s = std::max(s, column_state[static_cast<std::size_t>(y) * columns_x_ + x]);
  }
  return s;
}

void OccupancyMap::set_frontier(BandCache& cache, int row, int col) const {
  const std::uint8_t is_frontier =
      frontier_at(cache.projection, grid_.height(), grid_.width(), row, col) ? 1 : 0;
  std::uint8_t& f = cache.frontier[grid_.index(row, col)];
  if (f == is_frontier) return;
  cache.frontier_row_count[row] += is_frontier ? 1 : -1;
  f = is_frontier;
}

void OccupancyMap::update_cell(BandCache& cache, int row, int col) const {
  const std::size_t i = grid_.index(row, col);
  const std::int8_t s = cell_state(cache.column_state, row, col);
  if (cache.projection[i] == s) return;
  cache.projection[i] = s;
  if (cache.pinned && !cache.all_changed && !cache.cell_listed[i]) {
    cache.cell_listed[i] = 1;
    cache.changed_cells.push_back(static_cast<int>(i));
  }
  // A frontier depends on the cell and its 4-neighbours.
  set_frontier(cache, row, col);
  if (row > 0) set_frontier(cache, row - 1, col);
  if (row + 1 < grid_.height()) set_frontier(cache, row + 1, col);
  if (col > 0) set_frontier(cache, row, col - 1);
  if (col + 1 < grid_.width()) set_frontier(cache, row, col + 1);
}

void OccupancyMap::rebuild(BandCache& cache) const {
  full_column_counts(cache);
  const std::size_t columns = cache.occupied.size();
  cache.column_state.resize(columns);
  for (std::size_t c = 0; c < columns; ++c)
    cache.column_state[c] = state_from_counts(cache.occupied[c], cache.known[c]);
  cache.dirty.clear();
  cache.is_dirty.assign(columns, 0);
  for (int r = 0; r < grid_.height(); ++r) {
    for (int c = 0; c < grid_.width(); ++c)
      cache.projection[grid_.index(r, c)] = cell_state(cache.column_state, r, c);
  }
  const std::vector<std::uint8_t> frontier =
      igv::mapping::frontier_mask(cache.projection, grid_.height(), grid_.width());
  cache.frontier = frontier;
  cache.frontier_row_count.assign(grid_.height(), 0);
  for (int r = 0; r < grid_.height(); ++r) {
    cache.frontier_row_count[r] = static_cast<int>(
        std::count(frontier.begin() + static_cast<std::ptrdiff_t>(grid_.index(r, 0)),
                   frontier.begin() + static_cast<std::ptrdiff_t>(grid_.index(r, 0) + grid_.width()), 1));
  }
  cache.all_changed = true;
  cache.changed_cells.clear();
  cache.cell_listed.assign(grid_.size(), 0);
  cache.stale = false;
}

void OccupancyMap::refresh(BandCache& cache) {
  if (cache.stale) {
    rebuild(cache);
    return;
  }
  for (const int column : cache.dirty) {
    cache.is_dirty[column] = 0;
    const std::int8_t s = state_from_counts(cache.occupied[column], cache.known[column]);
    if (s == cache.column_state[column]) continue;
    cache.column_state[column] = s;
    const int x = column % columns_x_, y = column / columns_x_;
    const IndexRange rows = grid_rows_of_column_[y], cols = grid_cols_of_column_[x];
    for (int r = rows.lo; r <= rows.hi; ++r) {
      for (int c = cols.lo; c <= cols.hi; ++c) update_cell(cache, r, c);
    }
  }
  cache.dirty.clear();
}

const std::vector<std::int8_t>& OccupancyMap::project(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/false);
  refresh(cache);
  return cache.projection;
}

const std::vector<std::int8_t>& OccupancyMap::pin_band(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/true);
  refresh(cache);
  return cache.projection;
}

ProjectionChanges OccupancyMap::take_changes(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/true);
  refresh(cache);
  ProjectionChanges out;
  out.projection = &cache.projection;
  out.all = cache.all_changed;
  out.cells.swap(cache.changed_cells);
  for (const int i : out.cells) cache.cell_listed[i] = 0;
  cache.all_changed = false;
  return out;
}

std::vector<std::int8_t> OccupancyMap::project_full(double z_min, double z_max) const {
  // Independent of the band caches: the maximum voxel state per column straight from the octree's leaves.
  const BandKeys band = band_keys(z_min, z_max);
  std::vector<std::int8_t> states(static_cast<std::size_t>(columns_x_) * columns_y_,
                                  static_cast<std::int8_t>(CellState::Unknown));
  const int lo[3] = {column_x0_, column_y0_, band.z_lo};
  const int hi[3] = {column_x0_ + columns_x_ - 1, column_y0_ + columns_y_ - 1, band.z_hi};
  occupancy_detail::for_each_leaf_in_box(
      *tree_, lo, hi, [&](int x0, int y0, int z0, int span, const octomap::OcTreeNode& leaf) {
        if (z0 + span - 1 < band.z_lo || z0 > band.z_hi) return;
        const std::int8_t state = node_state(*tree_, &leaf);
        x0 -= column_x0_;
        y0 -= column_y0_;
        for (int y = std::max(0, y0); y < std::min(columns_y_, y0 + span); ++y) {
          for (int x = std::max(0, x0); x < std::min(columns_x_, x0 + span); ++x) {
            std::int8_t& s = states[static_cast<std::size_t>(y) * columns_x_ + x];
            s = std::max(s, state);
          }
        }
      });
  std::vector<std::int8_t> out(grid_.size());
  for (int r = 0; r < grid_.height(); ++r) {
    for (int c = 0; c < grid_.width(); ++c) out[grid_.index(r, c)] = cell_state(states, r, c);
  }
  return out;
}

std::vector<std::uint8_t> OccupancyMap::navigable(double robot_radius, double z_min, double z_max) {
  return navigable_mask(project(z_min, z_max), grid_, robot_radius);
}

std::vector<std::uint8_t> OccupancyMap::frontier_mask(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/false);
  refresh(cache);
  return cache.frontier;
}

std::vector<Cell> OccupancyMap::frontiers(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/false);
  refresh(cache);
  std::vector<Cell> cells;
  for (int r = 0; r < grid_.height(); ++r) {
    if (cache.frontier_row_count[r] == 0) continue;  // most rows of a large map have none
    const std::uint8_t* row = cache.frontier.data() + grid_.index(r, 0);
    for (int c = 0; c < grid_.width(); ++c) {
      if (row[c]) cells.push_back(Cell{r, c});
    }
  }
  return cells;
}

}  // namespace igv::mapping
