#include "igv/planning/edge_checker.hpp"

#include <cmath>
#include <limits>

namespace igv::planning {

bool EdgeChecker::point_free(double x, double y) const {
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  const Cell c = grid_->world_to_cell(x, y);
  return cell_free(c.row, c.col);
}

bool EdgeChecker::segment_free(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const {
  const double res = grid_->resolution();
  const double fx0 = (a.x() - grid_->origin_x()) / res, fy0 = (a.y() - grid_->origin_y()) / res;
  const double fx1 = (b.x() - grid_->origin_x()) / res, fy1 = (b.y() - grid_->origin_y()) / res;
  int col = static_cast<int>(std::floor(fx0)), row = static_cast<int>(std::floor(fy0));
  const int col_end = static_cast<int>(std::floor(fx1)), row_end = static_cast<int>(std::floor(fy1));
  if (!cell_free(row, col)) return false;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double dx = fx1 - fx0, dy = fy1 - fy0;
  const int step_col = dx > 0 ? 1 : -1, step_row = dy > 0 ? 1 : -1;
  const double t_delta_col = dx != 0 ? 1.0 / std::abs(dx) : kInf;
  const double t_delta_row = dy != 0 ? 1.0 / std::abs(dy) : kInf;
  // Parameter t in [0, 1] at which the ray crosses the next column / row boundary.
  double t_col = dx > 0 ? (col + 1 - fx0) / dx : dx < 0 ? (fx0 - col) / -dx : kInf;
  double t_row = dy > 0 ? (row + 1 - fy0) / dy : dy < 0 ? (fy0 - row) / -dy : kInf;
  const int steps = std::abs(col_end - col) + std::abs(row_end - row);
  for (int i = 0; i < steps; ++i) {
    if (t_col < t_row) {
      col += step_col;
      t_col += t_delta_col;
    } else {
      row += step_row;
      t_row += t_delta_row;
    }
    if (!cell_free(row, col)) return false;
  }
  return true;
}

bool EdgeChecker::edge_free(const Steering& steering, const Pose& from, const EdgeShape& edge) const {
  Pose p{from.x, from.y, edge.heading};
  const double chord = 0.5 * grid_->resolution();
  for (int i = 0; i < 3; ++i) {
    if (edge.length[i] <= 0) continue;
    EdgeShape piece;  // one segment at a time, starting from the pose reached so far
    piece.heading = p.yaw;
    piece.segment[0] = edge.segment[i];
    piece.length[0] = edge.length[i];
    const int n = edge.segment[i] == kStraight ? 1 : static_cast<int>(std::ceil(edge.length[i] / chord));
    Pose prev = p;
    for (int k = 1; k <= n; ++k) {
      const Pose next = steering.pose_at(p, piece, edge.length[i] * k / n);
      if (!segment_free(prev.xy(), next.xy())) return false;
      prev = next;
    }
    p = prev;
  }
  return cell_free(grid_->world_to_cell(p.x, p.y).row, grid_->world_to_cell(p.x, p.y).col);
}

}  // namespace igv::planning
