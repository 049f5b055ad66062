#pragma once
// The cells one depth frame has seen: the single visibility test shared by the explored mask (M_exp,
// eq. 10) and the VLM score map (eqs. 7-9), so both layers agree on which cells a frame has seen.
//
// A grid cell is seen when the camera's rays reach it, as the depth image shows:
//  * its centre lies in the horizontal FOV sector within range_limit: horizontal distance
//    d <= range_limit and |theta_rel| <= hfov/2, theta_rel = atan2(left, forward) from the heading
//    (tested as |left| <= forward tan(hfov/2); the cell under the camera has theta_rel = 0), the domain
//    of eq. (7)'s c_inst; and
//  * either (a) its floor point (centre, z = 0) projects into a pixel whose return is a floor return
//    (world height < obstacle_z_min) no nearer than that floor point by more than the floor depth the
//    pixel's row spans plus one cell (depth noise and a floor a few cm off z = 0): the ray towards the
//    floor point reached the floor there, not a low face in front of it; or
//    (b) a return with world height <= obstacle_z_max lands in it (an object's face or top, a wall:
//    the ray reached something standing in the cell).
// A return between obstacle_z_min and obstacle_z_max in front of a floor point therefore hides it, and
// only as far as geometry says: a 0.5 m box 1.8 m ahead of a camera at 0.88 m hides the floor behind it
// up to where the ray over its top edge meets the floor (1.8 * 0.88 / (0.88 - 0.5) = 4.17 m), and the
// floor beyond is seen again. The floor below the lowest image row (within ~1.4 m of a level camera at
// 0.88 m) is not seen by that frame; it is, from farther back, on the way there. Pixels without a valid
// return (NaN: beyond max depth or inside the blind zone, inf, <= 0) reach nothing; returns above
// obstacle_z_max (the ceiling) reveal no cell. Pixel (v, u) covers the directions whose camera-frame
// x / z lies in [(u - W/2) / f, (u + 1 - W/2) / f) (pinhole.hpp), and likewise for rows.
//
// Visibility::Sector keeps the previous model: a cell of the FOV sector is seen up to the nearest return
// with a height in [obstacle_z_min, obstacle_z_max] in its image column (whatever lies behind that return,
// and with the floor seen from the camera's foot), a column without any return open up to
// empty_column_range. It is what the prior-building coverage tour measures its coverage with (so priors
// stay as built), and it lets a run config compare the two models on the same code.
//
// The frame's pixels are classified once; the seen cells are rasterised over the sector's bounding box
// only, never the whole map. tests/python/reference/mapping_reference.py evaluates the same definition
// over every cell of the map with numpy.
#include <cmath>
#include <cstdint>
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

// Which cells count as seen (see the header comment).
enum class Visibility { Rays, Sector };

// World heights (metres, floor at z = 0) that classify a return, and the visibility model.
struct WedgeOptions {
  double obstacle_z_min = 0.1;  // below: a floor return (above floor noise, below any obstacle that matters)
  double obstacle_z_max = 2.0;  // above: the ceiling (2.4-2.8 m), which reveals no cell
  Visibility visibility = Visibility::Rays;
  // Sector only: the range (m) of an image column without any valid return (+inf: open).
  double empty_column_range = std::numeric_limits<double>::infinity();
  // Rays only: h > 0 adds a second point to test (a), h above the cell's floor: whether a target h tall
  // standing in the cell would have been in view. It is reached when it projects into a pixel whose centre
  // ray crosses the plane z = h no farther than its return (any return: what the ray hits behind the point
  // does not matter). 0: the floor point alone.
  double probe_height = 0.0;
  // Throws std::invalid_argument unless the band is finite with z_min < z_max, empty_column_range >= 0,
  // empty_column_range is left infinite for Visibility::Rays (it has no meaning there), and probe_height is
  // finite, >= 0 and below obstacle_z_max (and 0 for Visibility::Sector).
  void validate() const;
  bool in_band(double z) const { return z >= obstacle_z_min && z <= obstacle_z_max; }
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
  // Throws std::invalid_argument for an invalid depth view, a non-finite pose, hfov not in (0, pi),
  // range_limit not finite and > 0, or bad options.
  VisibleWedge(const Grid2D& grid, const DepthView& depth, const CameraPose& pose, double hfov,
               double range_limit, const WedgeOptions& options = {});

  const Grid2D& grid() const { return grid_; }
  double hfov() const { return camera_.hfov(); }
  double range_limit() const { return range_limit_; }
  // The FOV sector's bounding box at range_limit, clipped to the grid (empty when it misses the grid).
  const CellBox& bounding_box() const { return box_; }
  // Whether the cell was seen within range_limit.
  bool seen(int row, int col) const;

  // atan2(left, forward) for a seen cell (forward > 0, or the camera's own cell, whose angle is 0).
  static double theta_rel(double forward, double left) {
    return forward > 0.0 ? std::atan(left / forward) : 0.0;
  }

  // Calls visit(row, col, forward, left) for every seen cell within range (0 < range <= range_limit;
  // std::invalid_argument otherwise), in row-major order. forward and left are the cell centre's offsets
  // along and to the left of the heading (m); theta_rel(forward, left) gives its angle.
  template <typename Visit>
  void for_each_visible_cell(double range, Visit&& visit) const;

 private:
  void check_range(double range) const;
  // Narrows [col_lo, col_hi] to the cells of the row at offset dy (from the camera) that can lie in the
  // sector: the circle's chord intersected with the FOV cone's two half-planes, padded by one cell (the
  // exact per-cell test follows). Returns false when the row misses the sector.
  bool row_span(double dy, int& col_lo, int& col_hi) const;
  CellBox sector_box() const;
  bool in_sector(double dx, double dy, double& forward, double& left) const;
  bool floor_reached(double dx, double dy) const;  // test (a): the floor point, or the probe point
  // The pixel (and its row) the cell centre's point `height` above the floor projects into, and its
  // z-buffer depth z; false when it lies behind the camera or off the image.
  bool project(double dx, double dy, double height, std::size_t& row, std::size_t& pixel, double& z) const;
  void mark_cells(const DepthView& depth, const WedgeOptions& options);
  void mark_sector(const DepthView& depth, const WedgeOptions& options);
  int column_of(double forward, double left) const;

  Grid2D grid_;
  PinholeCamera camera_;
  CameraPose pose_;
  CameraAxes axes_;
  double cos_yaw_;
  double sin_yaw_;
  double tan_half_fov_;
  double range_limit_;
  CellBox box_;
  std::vector<std::uint8_t> floor_pixel_;  // per pixel: 1 when its return is a floor return
  std::vector<double> row_tolerance_;      // per image row: the depth span of the floor it covers (m)
  double probe_height_ = 0.0;              // WedgeOptions::probe_height
  std::vector<double> probe_depth_;        // per image row: where its centre ray crosses z = probe_height
  const float* depth_ = nullptr;           // the frame, while mark_cells() runs
  std::vector<std::uint8_t> seen_;         // over box_, row-major
};

template <typename Visit>
void VisibleWedge::for_each_visible_cell(double range, Visit&& visit) const {
  check_range(range);
  if (box_.empty()) return;
  const double range2 = range * range;
  const int box_width = box_.col_max - box_.col_min + 1;
  for (int row = box_.row_min; row <= box_.row_max; ++row) {
    const double dy = cell_centre_y(grid_, row) - pose_.y;
    const std::uint8_t* seen_row = seen_.data() + static_cast<std::size_t>(row - box_.row_min) * box_width;
    for (int col = box_.col_min; col <= box_.col_max; ++col) {
      if (!seen_row[col - box_.col_min]) continue;
      const double dx = cell_centre_x(grid_, col) - pose_.x;
      if (dx * dx + dy * dy > range2) continue;
      visit(row, col, dx * cos_yaw_ + dy * sin_yaw_, -dx * sin_yaw_ + dy * cos_yaw_);
    }
  }
}

}  // namespace igv::mapping
