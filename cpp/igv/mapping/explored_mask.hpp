#pragma once
// The explored-region mask M_exp of eq. (10): cells the camera's rays have reached (the shared
// VisibleWedge: inside the horizontal FOV, within explore_range, default 3 m: close enough that a target
// there would have been detected). Accumulates over frames.
#include <cstdint>
#include <vector>

#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/grid_cells.hpp"
#include "igv/mapping/visible_wedge.hpp"

namespace igv::mapping {

class ExploredMask {
 public:
  // Throws std::invalid_argument for explore_range not finite and > 0 or bad wedge options.
  explicit ExploredMask(const Grid2D& grid, double explore_range = 3.0, const WedgeOptions& options = {});

  const Grid2D& grid() const { return grid_; }
  double explore_range() const { return explore_range_; }
  const WedgeOptions& wedge_options() const { return options_; }

  // Marks the cells this frame has seen within explore_range; returns how many were new.
  std::size_t update(const DepthView& depth, const CameraPose& pose, double hfov);
  // The same from a wedge shared with other layers (its grid must be this one and its range_limit at
  // least explore_range; std::invalid_argument otherwise): the same cells as the call above.
  std::size_t update(const VisibleWedge& wedge);

  // Marks as explored the cells a target could not be in although no ray reached them: the inside of
  // an obstacle whose faces were seen (eq. 10's M_exp means "a target there would have been seen"; a
  // target is never inside furniture or a wall, it stands on its faces or top, which were in view).
  // A cell of `window` (clipped to the grid) is closed when it is unknown in `projection` (row-major
  // (height, width) CellState values: -1 unknown, 0 free, 1 occupied), not explored, and lies in a run
  // of at most max_gap_cells unknown cells along a grid axis whose two ends are occupied cells, at
  // least one of them explored. The rule reads only unknown cells' runs and occupied cells' explored
  // state and closes unknown cells only, so the result does not depend on the visiting order. Changes
  // cells of `window` only (O(window area * max_gap_cells)); returns how many were new.
  // std::invalid_argument for max_gap_cells < 1.
  std::size_t close_enclosed(const std::int8_t* projection, const CellBox& window, int max_gap_cells);

  bool explored(int row, int col) const { return cells_[grid_.index(row, col)] != 0; }
  // Whether the world point lies in an explored cell; points outside the grid (or non-finite) are not
  // explored.
  bool contains_world(double x, double y) const;
  std::size_t explored_count() const;
  void clear();

  // Row-major (height, width), 1 = explored, 0 = not; stable address for the object's lifetime.
  const std::uint8_t* data() const { return cells_.data(); }

 private:
  Grid2D grid_;
  double explore_range_;
  WedgeOptions options_;
  std::vector<std::uint8_t> cells_;
};

}  // namespace igv::mapping
