#pragma once
// Stuck detection and escape, eq. (13): when the displacement over a window of plan() calls falls
// below a threshold, count the occupied cells in 8 sectors of 45° around the robot and move along
// the least occupied direction ρ* = argmin N_obs(ρ_i).
#include <Eigen/Core>
#include <array>
#include <deque>
#include <vector>

#include "igv/planning/planner_types.hpp"

namespace igv::planning {

class StuckDetector {
 public:
  StuckDetector(int window, double min_displacement) : window_(window), min_displacement_(min_displacement) {}
  // Records a position; true when the window is full and the robot moved less than the threshold over it.
  bool update(const Eigen::Vector2d& position);
  void clear() { history_.clear(); }

 private:
  int window_;
  double min_displacement_;
  std::deque<Eigen::Vector2d> history_;
};

// N_obs(ρ_i) for ρ_i = i·45° (i = 0 is +x, counter-clockwise): cells whose centre lies within `radius`
// of `centre` and in [ρ_i - 22.5°, ρ_i + 22.5°). A cell is occupied when occupancy == 1 (or, without an
// occupancy layer, when it is not navigable); cells outside the grid count as occupied.
std::array<int, 8> sector_occupancy(const PlannerInputs& in, const Eigen::Vector2d& centre, double radius);

// eq. (13); ties go to the sector closest to `heading` (the smallest turn), then the lower index.
// `allowed` (bit i = sector i) is the candidate set R; an empty set means all eight.
int least_occupied_sector(const std::array<int, 8>& counts, double heading, unsigned allowed = 0xFFu);

// A straight escape path from `start` along sector `sector`, at most `length` long: it leaves any
// non-navigable cells the robot starts in and stops before the next non-navigable cell, except that it
// crosses a band of non-navigable cells that are known free (occupancy == 0: the robot-radius inflation
// or a bump mark, not an obstacle) when navigable space lies beyond the band within `length`. That band is
// what walls a robot in when the map's inflated obstacles close around the spot it stands on (its own
// footprint is the only navigable cell left); the sector count of eq. (13) sees only occupied cells, so
// the motion along rho* may cross it. Occupied and unknown cells are never crossed; without an occupancy
// layer nothing is crossed.
std::vector<Eigen::Vector2d> escape_path(const PlannerInputs& in, const Eigen::Vector2d& start, int sector,
                                         double length, double spacing);

}  // namespace igv::planning
