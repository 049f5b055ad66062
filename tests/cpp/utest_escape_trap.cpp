// eq. (13) escape when the map closes around the robot: the footprint is the only navigable island, ringed
// by known-free cells that the robot-radius inflation (or bump marks) made non-navigable. Checks that the
// escape motion crosses such a band (never an occupied cell), that the escape starts at once when the tree
// has no node to go to, that a sector whose escape did not move the robot is not tried again from the same
// spot, and that calls spent turning toward rho* do not use up the escape.
#include <gtest/gtest.h>

#include <cmath>
#include <utility>
#include <vector>

#include "igv/planning/escape.hpp"
#include "igv/planning/planner.hpp"

namespace ip = igv::planning;
namespace im = igv::mapping;
using Eigen::Vector2d;

namespace {

// A 6 m square map, robot at the centre (3, 3). Navigable: the footprint disc r <= 0.15 and everything at
// r >= 0.5; the ring 0.15 < r < 0.5 is known free but not navigable. Occupied (an obstacle, r in
// [0.35, 0.45]) in every direction except the gaps listed (sector indices, +-22.5° each); `far_clutter`
// sectors also get occupied cells at r in [0.7, 0.9], beyond the escape's reach but inside its count radius.
struct Trap {
  im::Grid2D grid = im::Grid2D::covering(0, 0, 6, 6, 0.05);
  std::vector<std::uint8_t> nav, explored;
  std::vector<std::int8_t> occ;
  Vector2d c{3.0, 3.0};

  Trap(const std::vector<int>& gaps, const std::vector<int>& far_clutter) {
    nav.assign(grid.size(), 1);
    explored.assign(grid.size(), 0);
    occ.assign(grid.size(), 0);
    for (int r = 0; r < grid.height(); ++r) {
      for (int col = 0; col < grid.width(); ++col) {
        const Vector2d d = grid.cell_center(r, col) - c;
        const double rad = d.norm();
        const std::size_t i = grid.index(r, col);
        if (rad > 0.15 && rad < 0.5) nav[i] = 0;
        const int sector =
            static_cast<int>(std::floor((std::atan2(d.y(), d.x()) + M_PI / 8 + 2 * M_PI) / (M_PI / 4))) % 8;
        bool gap = false, far = false;
        for (int g : gaps) gap = gap || g == sector;
        for (int g : far_clutter) far = far || g == sector;
        if ((!gap && rad >= 0.35 && rad <= 0.45) || (far && rad >= 0.7 && rad <= 0.9)) {
          occ[i] = 1;
          nav[i] = 0;
        }
      }
    }
  }
  bool navigable_at(const Vector2d& p) const {
    const auto cell = grid.world_to_cell(p.x(), p.y());
    return grid.contains(cell.row, cell.col) && nav[grid.index(cell.row, cell.col)] != 0;
  }
  bool occupied_at(const Vector2d& p) const {
    const auto cell = grid.world_to_cell(p.x(), p.y());
    return !grid.contains(cell.row, cell.col) || occ[grid.index(cell.row, cell.col)] == 1;
  }
  ip::PlannerInputs inputs(double yaw, bool with_occupancy = true) const {
    ip::PlannerInputs in;
    in.grid = &grid;
    in.navigable = {nav.data(), grid.height(), grid.width()};
    in.explored = {explored.data(), grid.height(), grid.width()};
    if (with_occupancy) in.occupancy = {occ.data(), grid.height(), grid.width()};
    in.robot = {c.x(), c.y(), yaw};
    return in;
  }
};

ip::PlannerConfig trap_config() {
  ip::PlannerConfig cfg;
  cfg.max_nodes = 300;
  cfg.samples_per_cycle = 60;
  cfg.seed = 3;
  return cfg;  // escape_distance 0.6 > the 0.5 m band, stuck_displacement 0.2 > the 0.15 m footprint
}

// Every straight piece of the path, sampled densely, stays off occupied cells; returns the start-end gap.
double dense_length_check(const Trap& t, const std::vector<Vector2d>& path) {
  for (std::size_t i = 1; i < path.size(); ++i) {
    for (int k = 0; k <= 100; ++k) {
      EXPECT_FALSE(t.occupied_at(path[i - 1] + (path[i] - path[i - 1]) * (k / 100.0)));
    }
  }
  return (path.back() - path.front()).norm();
}

}  // namespace

TEST(EscapeTrap, PathCrossesAFreeBandToNavigableSpaceButNeverAnObstacle) {
  const Trap t({3}, {});
  const auto in = t.inputs(0.0);
  // Through the gap (sector 3, 135°): across the free band to navigable space beyond r = 0.5.
  const auto out = ip::escape_path(in, t.c, 3, 0.6, 0.1);
  EXPECT_TRUE(t.navigable_at(out.back()));
  EXPECT_GE((out.back() - t.c).norm(), 0.5 - 1e-9);
  EXPECT_LE((out.back() - t.c).norm(), 0.6 + 1e-9);
  dense_length_check(t, out);
  // Toward the obstacle ring (sector 0): the band ends at an occupied cell, so it is not crossed and the
  // path stays inside the footprint.
  const auto blocked = ip::escape_path(in, t.c, 0, 0.6, 0.1);
  EXPECT_LE(dense_length_check(t, blocked), 0.15 + 1e-9);
  for (const auto& p : blocked) EXPECT_TRUE(t.navigable_at(p));
  // Without an occupancy layer the band cannot be told from an obstacle: nothing is crossed.
  const auto no_occ = ip::escape_path(t.inputs(0.0, false), t.c, 3, 0.6, 0.1);
  EXPECT_LE((no_occ.back() - t.c).norm(), 0.15 + 1e-9);
  // A band wider than the escape length is not entered either (no navigable space within reach).
  const auto short_ray = ip::escape_path(in, t.c, 3, 0.4, 0.1);
  EXPECT_LE((short_ray.back() - t.c).norm(), 0.15 + 1e-9);
}

TEST(EscapeTrap, TrappedRobotEscapesAtOnceInsteadOfIdling) {
  const Trap t({3}, {});
  ip::IgvPlanner planner(trap_config());
  // First call: the tree cannot leave the footprint (every node is within min_subgoal_distance), so there
  // is no sub-goal; the stuck window (15 calls) has not filled, yet the planner escapes now.
  const ip::PlanResult r = planner.plan(t.inputs(3 * M_PI / 4));
  ASSERT_EQ(r.mode, ip::PlanMode::kEscape);
  EXPECT_EQ(r.escape_sector, 3);  // the only gap
  EXPECT_TRUE(t.navigable_at(r.path.back()));
  EXPECT_GE((r.path.back() - t.c).norm(), 0.5 - 1e-9);
  ASSERT_FALSE(r.prefix.empty());
}

// Run lengths of consecutive equal sectors.
static std::vector<std::pair<int, int>> runs_of(const std::vector<int>& sectors) {
  std::vector<std::pair<int, int>> runs;
  for (int s : sectors) {
    if (runs.empty() || runs.back().first != s) runs.push_back({s, 0});
    ++runs.back().second;
  }
  return runs;
}

TEST(EscapeTrap, AFailedSectorIsNotTriedAgainFromTheSameSpot) {
  // Two gaps: sector 3 (nothing else in its count disc) and sector 6 (clutter beyond the band), so eq. (13)
  // takes 3 first. The robot does not move (the world blocks it there): after that escape, 6 is next, and
  // after both failed, neither is taken again from this spot.
  const Trap t({3, 6}, {6});
  const auto counts = ip::sector_occupancy(t.inputs(0.0), t.c, trap_config().escape_radius);
  ASSERT_EQ(counts[3], 0);
  ASSERT_GT(counts[6], 0);
  const ip::PlannerConfig cfg = trap_config();
  ip::IgvPlanner planner(cfg);
  std::vector<int> sectors;
  double yaw = 3 * M_PI / 4;
  for (int k = 0; k < 3 * cfg.escape_cycles + 2; ++k) {
    const ip::PlanResult r = planner.plan(t.inputs(yaw));
    ASSERT_EQ(r.mode, ip::PlanMode::kEscape) << "call " << k;
    sectors.push_back(r.escape_sector);
    yaw = r.escape_sector * M_PI / 4;  // the robot turns toward rho* after each call (but cannot drive)
  }
  const auto runs = runs_of(sectors);
  ASSERT_GE(runs.size(), 3u);
  EXPECT_EQ(runs[0], std::make_pair(3, cfg.escape_cycles));
  // The first call of the second escape still faced sector 3: it does not count.
  EXPECT_EQ(runs[1], std::make_pair(6, cfg.escape_cycles + 1));
  EXPECT_NE(runs[2].first, 3);
  EXPECT_NE(runs[2].first, 6);
}

TEST(EscapeTrap, TurningTowardTheSectorDoesNotUseUpTheEscape) {
  const Trap t({3}, {});
  const ip::PlannerConfig cfg = trap_config();
  // Facing away from sector 3 (yaw -45°, 180° off) on every call: the escape keeps its direction past
  // escape_cycles calls, and still ends within a half turn's worth (6 calls of 30°) of extra calls.
  ip::IgvPlanner away(cfg);
  std::vector<int> sectors;
  for (int k = 0; k < 3 * cfg.escape_cycles + 6; ++k) {
    const ip::PlanResult r = away.plan(t.inputs(-M_PI / 4));
    ASSERT_EQ(r.mode, ip::PlanMode::kEscape);
    sectors.push_back(r.escape_sector);
  }
  const auto runs = runs_of(sectors);
  ASSERT_GE(runs.size(), 2u);
  EXPECT_EQ(runs[0].first, 3);
  EXPECT_GT(runs[0].second, cfg.escape_cycles);
  EXPECT_LE(runs[0].second, cfg.escape_cycles + 6);
}
