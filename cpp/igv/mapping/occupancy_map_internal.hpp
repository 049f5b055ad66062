#pragma once
// Private to OccupancyMap's implementation files (occupancy_map.cpp, octree_insertion.cpp,
// band_projection.cpp, projection_masks.cpp); not installed. Holds the helpers more than one of them
// needs and the definition of OccupancyMap::BandCache.
#include <octomap/OcTree.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "igv/mapping/occupancy_map.hpp"

namespace igv::mapping::occupancy_detail {

inline std::string num(double v) { return std::to_string(v); }

// As an ostream writes it (6 significant digits, no trailing zeros): for messages quoting metres.
inline std::string short_num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Whether coordinate c has an OctoMap key at this resolution: floor(c / resolution) in
// [-kOctreeKeyHalfRange, kOctreeKeyHalfRange), as coordToKeyChecked() decides, but without its int
// conversion (undefined for huge or infinite c).
inline bool coord_in_key_range(double c, double resolution) {
  const double voxel = std::floor(c * (1.0 / resolution));
  return voxel >= -kOctreeKeyHalfRange && voxel < kOctreeKeyHalfRange;  // false for NaN
}

// CellState of an existing octree node.
inline std::int8_t node_state(const octomap::OcTree& tree, const octomap::OcTreeNode* node) {
  return static_cast<std::int8_t>(tree.isNodeOccupied(node) ? CellState::Occupied : CellState::Free);
}

// Whether cell (r, c) of a projection is a frontier: free with an unknown 4-neighbour inside the grid.
inline bool frontier_at(const std::vector<std::int8_t>& projection, int height, int width, int r, int c) {
  const auto unknown = static_cast<std::int8_t>(CellState::Unknown);
  auto at = [&](int rr, int cc) { return projection[static_cast<std::size_t>(rr) * width + cc]; };
  if (at(r, c) != static_cast<std::int8_t>(CellState::Free)) return false;
  return (r > 0 && at(r - 1, c) == unknown) || (r + 1 < height && at(r + 1, c) == unknown) ||
         (c > 0 && at(r, c - 1) == unknown) || (c + 1 < width && at(r, c + 1) == unknown);
}

// Visits every octree leaf that overlaps the box of voxel indices [lo, hi] (inclusive, per axis x, y, z;
// voxel index 0 covers [0, resolution)) as visit(x0, y0, z0, span, leaf): the voxel index of the leaf's
// corner and its size in voxels per axis. A pruned leaf covers 2^(depth - its depth) keys per axis from
// its corner key, so it may reach outside the box: the caller clips.
template <typename Visit>
void for_each_leaf_in_box(const octomap::OcTree& tree, const int (&lo)[3], const int (&hi)[3],
                          Visit&& visit) {
  const int key_offset = tree.coordToKey(0.0);
  auto key = [key_offset](int x, int y, int z) {
    return octomap::OcTreeKey(static_cast<octomap::key_type>(x + key_offset),
                              static_cast<octomap::key_type>(y + key_offset),
                              static_cast<octomap::key_type>(z + key_offset));
  };
  const octomap::OcTreeKey bbx_min = key(lo[0], lo[1], lo[2]);
  const octomap::OcTreeKey bbx_max = key(hi[0], hi[1], hi[2]);
  const int depth = static_cast<int>(tree.getTreeDepth());
  for (auto it = tree.begin_leafs_bbx(bbx_min, bbx_max), end = tree.end_leafs_bbx(); it != end; ++it) {
    const octomap::OcTreeKey corner = it.getIndexKey();
    const int span = 1 << (depth - static_cast<int>(it.getDepth()));
    visit(static_cast<int>(corner[0]) - key_offset, static_cast<int>(corner[1]) - key_offset,
          static_cast<int>(corner[2]) - key_offset, span, *it);
  }
}

}  // namespace igv::mapping::occupancy_detail

namespace igv::mapping {

// One band's projection kept up to date from the changed voxels: per octree column the number of band
// voxels that are occupied and that are known give the column's state (the projection rule's maximum),
// and a column whose state changes re-evaluates the grid cells it overlaps.
struct OccupancyMap::BandCache {
  BandKeys band{0, 0};
  bool pinned = false;
  bool stale = true;                      // recompute from the octree at the next refresh
  std::vector<std::uint32_t> occupied;    // per column: band voxels occupied
  std::vector<std::uint32_t> known;       // per column: band voxels known (free or occupied)
  std::vector<std::int8_t> column_state;  // per column: CellState from the two counts
  std::vector<int> dirty;                 // columns whose counts changed since the last refresh
  std::vector<std::uint8_t> is_dirty;     // per column
  std::vector<std::int8_t> projection;    // grid; allocated once (stable address)
  std::vector<std::uint8_t> frontier;     // grid: free with an unknown 4-neighbour
  std::vector<int> frontier_row_count;    // per grid row
  bool all_changed = true;                // for take_changes()
  std::vector<int> changed_cells;
  std::vector<std::uint8_t> cell_listed;  // per cell: already in changed_cells
};

}  // namespace igv::mapping
