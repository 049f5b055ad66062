#pragma once
// The robot's navigable mask on the shared grid, kept up to date from the cells each frame changes
// (DESIGN.md, "Maps"; python/igv/mapping/state.py's MapState runs it). After every update():
//
//   navigable = (free in the band's projection, no occupied cell within robot_radius, not bumped)
//               OR within robot_radius of the robot (its own footprint is traversable whatever the
//               camera missed)
//
// The first term is navigable_mask() (occupancy_map.hpp, an exact distance transform over the whole
// map) with the same predicate: a cell is blocked when an occupied cell lies at squared distance
// <= (robot_radius / resolution)^2 cells. Here every cell keeps the count of occupied cells in that
// disc, so a frame costs O(changed cells x disc) plus a rescan of the box around them, whatever the size
// of the house; a test compares the result with the whole-map pass after every frame.
//
// add_bump() records a blocked forward move: the disc ahead becomes bumped (never navigable) except the
// robot's own disc, and the mask loses every bumped cell at once (as MapState did with a whole-map
// `navigable[bumped] = 0`; the next update() rebuilds the affected cells from the rule above).
//
// Discs are those of MapState's disc_offsets(): cells whose centre offset (drow, dcol) satisfies
// hypot(drow, dcol) * resolution <= radius around the cell containing the point.
#include <cstdint>
#include <vector>

#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/occupancy_map.hpp"

namespace igv::mapping {

class NavigableMap {
 public:
  // Throws std::invalid_argument for robot_radius not finite and >= 0 or a bad band.
  NavigableMap(const Grid2D& grid, double robot_radius, double z_min = kDefaultBandMin,
               double z_max = kDefaultBandMax);

  const Grid2D& grid() const { return grid_; }
  double robot_radius() const { return robot_radius_; }

  // Takes the band's changed cells from `occupancy` (one NavigableMap per OccupancyMap band: see
  // OccupancyMap::take_changes), updates the projection copy and the mask, and forces the robot's
  // footprint around (robot_x, robot_y) navigable (the previous footprint reverts to the rule).
  // Throws std::invalid_argument when occupancy's grid differs or the position is not finite.
  void update(OccupancyMap& occupancy, double robot_x, double robot_y);
  // A forward move from near (keep_x, keep_y) was blocked: cells within `radius` of (x, y) become bumped,
  // those within robot_radius of (keep_x, keep_y) stop being bumped, and no bumped cell stays navigable.
  void add_bump(double x, double y, double radius, double keep_x, double keep_y);

  // The mask the rule gives for the current projection copy, bumps and footprint, computed from scratch
  // with navigable_mask() (the reference for the incremental path; O(map)).
  std::vector<std::uint8_t> recompute() const;

  // Row-major (height, width) arrays with stable addresses for the object's lifetime: 1 = navigable;
  // the band's projection (CellState values) as of the last update(); 1 = bumped.
  std::uint8_t* navigable_data() { return navigable_.data(); }
  std::int8_t* projection_data() { return projection_.data(); }
  const std::uint8_t* bumped_data() const { return bumped_.data(); }

 private:
  struct Box {
    int row_min, row_max, col_min, col_max;  // inclusive; empty when row_max < row_min
  };
  std::vector<Cell> disc_cells(double x, double y, double radius) const;
  void count_occupied(int row, int col, int delta);
  void recompute_box(const Box& box);
  Box disc_box(const std::vector<Cell>& cells) const;

  Grid2D grid_;
  double robot_radius_;
  double z_min_, z_max_;
  int reach_;                        // cells of the blocking disc's half-width
  std::vector<Cell> block_offsets_;  // (drow, dcol) with drow^2 + dcol^2 <= (radius / res)^2
  std::vector<std::int8_t> projection_;
  std::vector<std::uint32_t> occupied_near_;  // occupied cells within the blocking disc
  std::vector<std::uint8_t> bumped_;
  std::vector<std::uint8_t> navigable_;
  std::vector<Cell> footprint_;  // cells forced navigable at the last update
  std::vector<Box> pending_;     // boxes to rebuild at the next update (bumps since the last one)
  bool initialised_ = false;
};

}  // namespace igv::mapping
