#include "igv/mapping/grid2d.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::mapping {

Grid2D::Grid2D(double origin_x, double origin_y, double resolution, int width, int height)
    : origin_x_(origin_x), origin_y_(origin_y), resolution_(resolution), width_(width), height_(height) {
  if (!std::isfinite(origin_x) || !std::isfinite(origin_y)) {
    throw std::invalid_argument("grid origin must be finite, got (" + std::to_string(origin_x) + ", " +
                                std::to_string(origin_y) + ")");
  }
  if (!(resolution > 0.0) || !std::isfinite(resolution)) {
    throw std::invalid_argument("grid resolution must be > 0, got " + std::to_string(resolution));
  }
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("grid width and height must be > 0, got " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
}

Grid2D Grid2D::covering(double x_min, double y_min, double size_x, double size_y, double resolution) {
  if (!(resolution > 0.0) || !std::isfinite(resolution)) {
    throw std::invalid_argument("grid resolution must be > 0, got " + std::to_string(resolution));
  }
  if (!(size_x > 0.0) || !(size_y > 0.0) || !std::isfinite(size_x) || !std::isfinite(size_y)) {
    throw std::invalid_argument("grid extent must be > 0, got " + std::to_string(size_x) + " x " +
                                std::to_string(size_y) + " m");
  }
  // A small tolerance so that 20.0 m / 0.05 m gives 400 cells, not 401.
  const int width = static_cast<int>(std::ceil(size_x / resolution - 1e-9));
  const int height = static_cast<int>(std::ceil(size_y / resolution - 1e-9));
  return Grid2D(x_min, y_min, resolution, width, height);
}

namespace {
// floor(v) as an int; values beyond the int range (or NaN) map to a far-outside index instead of
// the undefined behaviour of casting them.
int floor_to_index(double v) {
  constexpr double kLimit = 1 << 30;
  if (!(v > -kLimit)) return -(1 << 30);
  if (!(v < kLimit)) return 1 << 30;
  return static_cast<int>(std::floor(v));
}
}  // namespace

Cell Grid2D::world_to_cell(double x, double y) const {
  return Cell{floor_to_index((y - origin_y_) / resolution_), floor_to_index((x - origin_x_) / resolution_)};
}

Eigen::Vector2d Grid2D::cell_center(int row, int col) const {
  return {origin_x_ + (col + 0.5) * resolution_, origin_y_ + (row + 0.5) * resolution_};
}

bool Grid2D::contains_world(double x, double y) const {
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  const Cell c = world_to_cell(x, y);
  return contains(c.row, c.col);
}

bool Grid2D::operator==(const Grid2D& o) const {
  return origin_x_ == o.origin_x_ && origin_y_ == o.origin_y_ && resolution_ == o.resolution_ &&
         width_ == o.width_ && height_ == o.height_;
}

}  // namespace igv::mapping
