#pragma once
// The one 2D grid geometry shared by every map layer (occupancy projection,
// explored mask, VLM score map, information gain map).
//
// Convention: cell (row, col) covers world x in [origin_x + col*res, origin_x + (col+1)*res)
// and y in [origin_y + row*res, origin_y + (row+1)*res). Arrays are row-major
// (height, width), so a numpy view indexes as a[row, col] = a[y, x].
#include <Eigen/Core>
#include <cstddef>

namespace igv::mapping {

struct Cell {
  int row;
  int col;
};

class Grid2D {
 public:
  // Throws std::invalid_argument for a non-finite origin, resolution <= 0 or an empty size.
  Grid2D(double origin_x, double origin_y, double resolution, int width, int height);
  // A grid covering [x_min, x_min + size_x) x [y_min, y_min + size_y), rounded up to whole cells.
  static Grid2D covering(double x_min, double y_min, double size_x, double size_y, double resolution);

  double origin_x() const { return origin_x_; }
  double origin_y() const { return origin_y_; }
  double resolution() const { return resolution_; }
  int width() const { return width_; }
  int height() const { return height_; }
  std::size_t size() const { return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_); }

  // The cell containing a world point; the result may lie outside the grid (check with contains()).
  // Coordinates too far away for an int index (or NaN) give an index far outside the grid.
  Cell world_to_cell(double x, double y) const;
  Eigen::Vector2d cell_center(int row, int col) const;
  bool contains(int row, int col) const { return row >= 0 && col >= 0 && row < height_ && col < width_; }
  bool contains_world(double x, double y) const;
  std::size_t index(int row, int col) const { return static_cast<std::size_t>(row) * width_ + col; }
  bool operator==(const Grid2D& other) const;

 private:
  double origin_x_;
  double origin_y_;
  double resolution_;
  int width_;
  int height_;
};

}  // namespace igv::mapping
