#include "igv/planning/escape.hpp"

#include <cmath>

namespace igv::planning {

bool StuckDetector::update(const Eigen::Vector2d& position) {
  history_.push_back(position);
  while (static_cast<int>(history_.size()) > window_) history_.pop_front();
  return static_cast<int>(history_.size()) == window_ &&
         (history_.back() - history_.front()).norm() < min_displacement_;
}

std::array<int, 8> sector_occupancy(const PlannerInputs& in, const Eigen::Vector2d& centre, double radius) {
  const Grid2D& g = *in.grid;
  std::array<int, 8> counts{};
  const Cell lo = g.world_to_cell(centre.x() - radius, centre.y() - radius);
  const Cell hi = g.world_to_cell(centre.x() + radius, centre.y() + radius);
  const Cell own = g.world_to_cell(centre.x(), centre.y());
  const double sector = M_PI / 4;
  for (int r = lo.row; r <= hi.row; ++r) {
    for (int c = lo.col; c <= hi.col; ++c) {
      if (r == own.row && c == own.col) continue;
      const Eigen::Vector2d d = g.cell_center(r, c) - centre;
      if (d.squaredNorm() > radius * radius) continue;
      bool occupied = true;
      if (g.contains(r, c)) {
        occupied = in.occupancy.empty() ? in.navigable.at(r, c) == 0 : in.occupancy.at(r, c) == 1;
      }
      if (!occupied) continue;
      // Sector i is centred on i·45°: shift by half a sector before flooring.
      double angle = std::atan2(d.y(), d.x()) + sector / 2;
      if (angle < 0) angle += 2 * M_PI;
      counts[static_cast<int>(std::floor(angle / sector)) % 8] += 1;
    }
  }
  return counts;
}

int least_occupied_sector(const std::array<int, 8>& counts, double heading, unsigned allowed) {
  if ((allowed & 0xFFu) == 0) allowed = 0xFFu;
  int best = -1;
  double best_turn = 1e9;
  for (int i = 0; i < 8; ++i) {
    if (!(allowed & (1u << i))) continue;
    const double turn = std::abs(std::remainder(i * M_PI / 4 - heading, 2 * M_PI));
    if (best < 0 || counts[i] < counts[best] || (counts[i] == counts[best] && turn < best_turn - 1e-12)) {
      best = i;
      best_turn = turn;
    }
  }
  return best;
}

std::vector<Eigen::Vector2d> escape_path(const PlannerInputs& in, const Eigen::Vector2d& start, int sector,
                                         double length, double spacing) {
  const Grid2D& g = *in.grid;
  const Eigen::Vector2d dir(std::cos(sector * M_PI / 4), std::sin(sector * M_PI / 4));
  const double step = std::min(spacing, 0.5 * g.resolution());
  auto cell_of = [&](const Eigen::Vector2d& p, Cell& c) {
    c = g.world_to_cell(p.x(), p.y());
    return g.contains(c.row, c.col);
  };
  auto free_at = [&](const Eigen::Vector2d& p) {
    Cell c;
    return cell_of(p, c) && in.navigable.at(c.row, c.col) != 0;
  };
  // Known free but not navigable: inflation or a bump mark (crossable toward navigable space beyond).
  auto band_at = [&](const Eigen::Vector2d& p) {
    Cell c;
    return !in.occupancy.empty() && cell_of(p, c) && in.navigable.at(c.row, c.col) == 0 &&
           in.occupancy.at(c.row, c.col) == 0;
  };
  // Waypoints every `spacing`; the blocked cells the robot starts in are crossed, and so is a free band
  // with navigable space beyond it; other blocked cells end the path.
  std::vector<Eigen::Vector2d> path{start};
  bool reached_free = free_at(start);
  bool in_band = false;
  std::size_t committed = 1;  // waypoints known to end in navigable space
  double since_waypoint = 0;
  for (double s = step; s <= length + 1e-12; s += step) {
    const Eigen::Vector2d p = start + s * dir;
    const bool free = free_at(p);
    if (!free && reached_free) {
      if (!band_at(p)) break;
      in_band = true;  // committed only once navigable space follows
    } else if (free) {
      in_band = false;
    }
    reached_free = reached_free || free;
    since_waypoint += step;
    if (since_waypoint >= spacing - 1e-12) {
      path.push_back(p);
      since_waypoint = 0;
      if (reached_free && !in_band) committed = path.size();
    }
  }
  path.resize(committed);  // never end inside an obstacle (an all-blocked ray leaves only the start)
  return path;
}

}  // namespace igv::planning
