#pragma once
// Collision checking of tree edges against the navigable (inflated) grid, at grid resolution.
//
// A straight piece visits every cell it passes through (Amanatides-Woo traversal), so it cannot
// cut a blocked corner between two samples. Arcs are split into chords of at most half a cell
// (sagitta = chord^2 / 8r: below 1% of a cell for turning radii >= 0.2 m at 0.05 m cells) and each chord is
// traversed the same way. Cells outside the grid and non-navigable cells (obstacles, inflation, unknown)
// block.
#include <Eigen/Core>

#include "igv/planning/planner_types.hpp"
#include "igv/planning/steering.hpp"

namespace igv::planning {

class EdgeChecker {
 public:
  EdgeChecker() = default;
  EdgeChecker(const Grid2D& grid, GridView<std::uint8_t> navigable) : grid_(&grid), nav_(navigable) {}

  bool cell_free(int row, int col) const { return grid_->contains(row, col) && nav_.at(row, col) != 0; }
  bool point_free(double x, double y) const;
  bool segment_free(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const;
  bool edge_free(const Steering& steering, const Pose& from, const EdgeShape& edge) const;

 private:
  const Grid2D* grid_ = nullptr;
  GridView<std::uint8_t> nav_;
};

}  // namespace igv::planning
