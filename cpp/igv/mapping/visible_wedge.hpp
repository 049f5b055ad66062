#pragma once
// The visible, unoccluded floor wedge of one depth frame: the single
// implementation shared by the explored mask (M_exp) and the VLM score map
// (eqs. 7-9), so both layers agree on which cells a frame has seen.
//
// Definition (per horizontal angular bin, one bin per image column):
//  * Every valid depth pixel (finite, > 0) is back-projected with the shared
//    pinhole model (pinhole.hpp). Only points whose world height lies in the
//    obstacle band [z_min, z_max] (default 0.1..2.0 m above the floor z = 0)
//    can occlude: floor returns and ceiling returns do not hide the floor
//    behind them.
//  * A point falls in the bin of its horizontal direction relative to the
//    camera heading: u = floor(W/2 - f * left / forward). For zero pitch this
//    is exactly the pixel's own column; for a pitched camera it is the column
//    the direction would have at zero pitch, so the occlusion test stays
//    consistent with the cell-to-bin mapping below.
//  * column_range(u) = smallest horizontal distance of an obstacle point in
//    bin u, +inf when there is none (NaN depth = no return = open).
//    Exception: an image column in which no pixel has a valid return at all
//    gets options.empty_column_range (default +inf, i.e. open). Such a column
//    is either open beyond the sensor's max depth or blocked inside its near
//    blind zone (the simulator reports both as NaN); a level camera at 0.88 m
//    always sees the floor within ~1.5 m, so for it an all-NaN column means a
//    blind-zone obstacle, and callers can set empty_column_range to the
//    camera's min_depth to stop the wedge from looking through a close wall.
//  * A grid cell is visible when its centre's angle from the heading,
//    theta_rel = atan2(left, forward), satisfies |theta_rel| <= hfov/2 (tested
//    as |left| <= forward tan(hfov/2), the same set without trigonometry) and its
//    horizontal distance d <= min(column_range(bin of theta_rel), range_limit).
//    The cell whose centre coincides with the camera has theta_rel = 0.
// Only the wedge's bounding box is rasterised, never the whole map.
#include <cmath>
#include <limits>
#include <vector>

#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/grid_cells.hpp"
#include "igv/mapping/pinhole.hpp"

namespace igv::mapping {

// A read-only (height, width) row-major float32 depth image: z-buffer metres; NaN, inf or <= 0 = no return.
struct DepthView {
  const float* data = nullptr;
  int height = 0;
  int width = 0;
  // Throws std::invalid_argument for a null buffer or an empty size.
  void validate() const;
  float at(int v, int u) const { return data[static_cast<std::size_t>(v) * width + u]; }
};

// Which returns occlude, and what an image column without any return means.
struct WedgeOptions {
  // World heights (metres, floor at z = 0) of returns that count as obstacles.
  double obstacle_z_min = 0.1;  // above floor noise, so the floor never occludes
  double obstacle_z_max = 2.0;  // below typical ceilings (2.4-2.8 m), so the ceiling never occludes
  // Range (m) of a column with no valid return in any pixel; see the header comment.
  double empty_column_range = std::numeric_limits<double>::infinity();
  // Throws std::invalid_argument unless the band is finite with z_min < z_max and empty_column_range >= 0.
  void validate() const;
  bool is_obstacle(double z) const { return z >= obstacle_z_min && z <= obstacle_z_max; }
};

// An inclusive rectangle of grid cells; empty when row_max < row_min or col_max < col_min.
struct CellBox {
  int row_min;
  int row_max;
  int col_min;
  int col_max;
  bool empty() const { return row_max < row_min || col_max < col_min; }
};

class VisibleWedge {
 public:
  // Throws std::invalid_argument for an invalid depth view, non-finite pose, hfov not in (0, pi) or bad
  // options.
  VisibleWedge(const DepthView& depth, const CameraPose& pose, double hfov, const WedgeOptions& options = {});

  int columns() const { return static_cast<int>(column_range_.size()); }
  double hfov() const { return camera_.hfov(); }
  // Horizontal distance (m) of the nearest obstacle return in bin u; +inf when the bin is open.
  double column_range(int u) const { return column_range_[u]; }
  // The bin of a horizontal direction given by its forward and left components (forward > 0, or both 0).
  int column_of(double forward, double left) const;
  // atan2(left, forward) for a visible cell (forward > 0, or the camera's own cell, whose angle is 0).
  static double theta_rel(double forward, double left) {
    return forward > 0.0 ? std::atan(left / forward) : 0.0;
  }

  // Cells that may be visible within range_limit: the sector's bounding box clipped to the grid.
  CellBox bounding_box(const Grid2D& grid, double range_limit) const;

  // Calls visit(row, col, forward, left) for every visible cell within range_limit (> 0, finite; throws
  // otherwise). forward and left are the cell centre's offsets along and to the left of the heading (m);
  // theta_rel(forward, left) gives its angle.
  template <typename Visit>
  void for_each_visible_cell(const Grid2D& grid, double range_limit, Visit&& visit) const;

 private:
  void collect_obstacle_ranges(const DepthView& depth, const WedgeOptions& options);
  static void validate_range(double range_limit);
  // Narrows [col_lo, col_hi] to the cells of the row at offset dy (from the camera) that can lie in the
  // sector of this radius: the circle's chord intersected with the FOV cone's two half-planes, padded by one
  // cell (the exact per-cell test follows). Returns false when the row misses the sector.
  bool row_span(const Grid2D& grid, double dy, double radius, int& col_lo, int& col_hi) const;

  PinholeCamera camera_;
  CameraPose pose_;
  double cos_yaw_;
  double sin_yaw_;
  double tan_half_fov_;
  double max_obstacle_range_;  // largest finite column range, or +inf when some bin is open
  std::vector<double> column_range_;
};

template <typename Visit>
void VisibleWedge::for_each_visible_cell(const Grid2D& grid, double range_limit, Visit&& visit) const {
  validate_range(range_limit);
  const CellBox box = bounding_box(grid, range_limit);
  const double radius = std::min(range_limit, max_obstacle_range_);
  const double limit2 = range_limit * range_limit;
  for (int row = box.row_min; row <= box.row_max; ++row) {
    const double dy = cell_centre_y(grid, row) - pose_.y;
    int col_lo = box.col_min, col_hi = box.col_max;
    if (!row_span(grid, dy, radius, col_lo, col_hi)) continue;
    for (int col = col_lo; col <= col_hi; ++col) {
      const double dx = cell_centre_x(grid, col) - pose_.x;
      const double dist2 = dx * dx + dy * dy;
      if (dist2 > limit2) continue;
      const double forward = dx * cos_yaw_ + dy * sin_yaw_;
      const double left = -dx * sin_yaw_ + dy * cos_yaw_;
      // |theta_rel| <= hfov/2 < pi/2, tested without trigonometry (the camera's own cell passes).
      if (std::abs(left) > forward * tan_half_fov_ && !(forward == 0.0 && left == 0.0)) continue;
      const double range = column_range_[column_of(forward, left)];
      if (dist2 > range * range) continue;
      visit(row, col, forward, left);
    }
  }
}

}  // namespace igv::mapping
