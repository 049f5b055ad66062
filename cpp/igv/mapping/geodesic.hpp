#pragma once
// Geodesic (shortest navigable path) distances on a 2D grid: the agent's approach fields and
// frontier distances on its own map, and the simulator's episode generation (start at geodesic
// distance >= 1 m) and SPL (SPL = S * l / max(p, l), l geodesic) on the ground-truth map.
//
// Method: Dijkstra over a 32-connected neighbourhood: the moves (dr, dc) with
// |dr|, |dc| <= 3 and gcd(|dr|, |dc|) = 1, costed by their Euclidean length.
// Consecutive move directions (angles 0, 18.4, 26.6, 33.7, 45 deg, mirrored)
// are Farey neighbours (det = 1), so every lattice displacement is a
// non-negative integer combination of the two moves bracketing it, and in open
// space the grid distance exceeds the Euclidean one by at most
// 1 / cos(18.43 deg / 2) - 1 = 1.31 % (the widest gap, between 0 and atan(1/3)),
// at every distance. (8-connected: 8.2 %, 16-connected: 2.7 %.)
// A move is allowed only when every cell whose closed square the segment between
// the two cell centres touches is free, so paths never cut an obstacle corner.
#include <cstdint>
#include <vector>

#include "igv/mapping/grid2d.hpp"

namespace igv::mapping {

// Size limit: Dijkstra keeps ~24 bytes per cell (distance, parent, heap entries) and visits each free cell
// with 32 moves, so a grid is refused above 2^24 cells (4096 x 4096, a 205 m square at 0.05 m: far above
// any indoor map; about 0.4 GB and tens of seconds at the limit). A 20000 x 20000 grid would need ~10 GB
// and minutes instead of failing fast.
inline constexpr long long kMaxGeodesicCells = 1LL << 24;

// Throws std::invalid_argument for height * width > kMaxGeodesicCells (naming the shape and the limit).
void check_geodesic_grid_size(long long height, long long width);

// A navigability mask: free[row * width + col] != 0 means the robot centre may be there.
struct NavGrid {
  const std::uint8_t* free;
  int height;
  int width;
  double resolution;  // metres per cell
  // Throws std::invalid_argument for an empty grid, more than kMaxGeodesicCells cells or a resolution
  // that is not finite and > 0.
  void validate() const;
  bool is_free(int row, int col) const {
    return row >= 0 && col >= 0 && row < height && col < width &&
           free[static_cast<std::size_t>(row) * width + col];
  }
};

// Distance (m) from the nearest source to every cell, +inf where unreachable or blocked. Throws
// std::invalid_argument naming the source index when a source lies outside the grid or on a blocked cell.
std::vector<float> geodesic_distance(const NavGrid& grid, const std::vector<Cell>& sources);

// The same distances, settled only as far as one cell needs them: once `until` is settled at distance d,
// the search stops at the first cell farther than d + margin (metres). Every cell within d + margin of the
// sources gets exactly (bit for bit) the value geodesic_distance() gives it, every other cell +inf; when
// `until` is unreachable or blocked the whole reachable region is settled, as in geodesic_distance().
// So a caller that reads the field only around `until` (the robot's cell) gets the full field's
// answer there at a fraction of the cost. Throws like geodesic_distance, and std::invalid_argument for
// `until` off the grid or a margin that is not finite and >= 0.
std::vector<float> geodesic_distance_until(const NavGrid& grid, const std::vector<Cell>& sources, Cell until,
                                           double margin);

// A shortest path from start to goal as waypoint cells (start first, goal last); consecutive
// waypoints are one move apart (at most 3 cells), the straight segment between them free.
// Empty when the goal is unreachable. Throws like geodesic_distance for bad start/goal.
std::vector<Cell> geodesic_path(const NavGrid& grid, Cell start, Cell goal);

}  // namespace igv::mapping
