// IGV-RRT planner: geometry, tree invariants on random maps, convergence, eq. (10) gating,
// eq. (13) escape, the global fallback, and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <queue>
#include <random>
#include <stdexcept>
#include <vector>

#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/info_gain_map.hpp"
#include "igv/mapping/vlm_score_map.hpp"
#include "igv/planning/escape.hpp"
#include "igv/planning/planner.hpp"
#include "igv/planning/spatial_hash.hpp"
#include "igv/planning/steering.hpp"
#include "igv/planning/utility.hpp"

namespace ip = igv::planning;
namespace im = igv::mapping;
using Eigen::Vector2d;

namespace {

// A navigable grid with axis-aligned blocked boxes (already "inflated": they are what the robot centre
// avoids).
struct World {
  im::Grid2D grid;
  std::vector<std::uint8_t> nav;
  std::vector<std::uint8_t> explored;

  World(double size, double res) : grid(im::Grid2D::covering(0, 0, size, size, res)) {
    nav.assign(grid.size(), 1);
    explored.assign(grid.size(), 0);
  }
  void block(double x0, double y0, double x1, double y1) {
    for (int r = 0; r < grid.height(); ++r) {
      for (int c = 0; c < grid.width(); ++c) {
        const Vector2d p = grid.cell_center(r, c);
        if (p.x() >= x0 && p.x() <= x1 && p.y() >= y0 && p.y() <= y1) nav[grid.index(r, c)] = 0;
      }
    }
  }
  bool free_at(const Vector2d& p) const {
    const auto c = grid.world_to_cell(p.x(), p.y());
    return grid.contains(c.row, c.col) && nav[grid.index(c.row, c.col)] != 0;
  }
  ip::PlannerInputs inputs(const ip::Pose& robot) const {
    ip::PlannerInputs in;
    in.grid = &grid;
    in.navigable = {nav.data(), grid.height(), grid.width()};
    in.explored = {explored.data(), grid.height(), grid.width()};
    in.robot = robot;
    return in;
  }
};

// A random map: a border wall and boxes, the start area kept clear.
World random_world(std::uint64_t seed, double size = 10.0) {
  World w(size, 0.05);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(0.5, size - 0.5), ext(0.2, 1.2);
  w.block(0, 0, size, 0.2);
  w.block(0, size - 0.2, size, size);
  w.block(0, 0, 0.2, size);
  w.block(size - 0.2, 0, size, size);
  for (int k = 0; k < 12; ++k) {
    const double x = pos(rng), y = pos(rng);
    if (std::hypot(x - 1.5, y - 1.5) < 1.5) continue;
    w.block(x, y, x + ext(rng), y + ext(rng));
  }
  return w;
}

// Independent edge check: dense samples along the stored edge, each looked up in the grid directly.
bool edge_clear_dense(const ip::Steering& steering, const ip::Pose& from, const ip::EdgeShape& edge,
                      const World& w) {
  bool clear = true;
  steering.sample(from, edge, 0.1 * w.grid.resolution(),
                  [&](const ip::Pose& p) { clear &= w.free_at(p.xy()); });
  return clear;
}

double polyline_length(const ip::Steering& steering, const ip::Pose& from, const ip::EdgeShape& edge) {
  double len = 0;
  Vector2d prev = from.xy();
  steering.sample(from, edge, 0.005, [&](const ip::Pose& p) {
    len += (p.xy() - prev).norm();
    prev = p.xy();
  });
  return len;
}

// Tree invariants checked from the node fields, without the tree's own checker.
void expect_tree_invariants(const ip::RrtTree& tree, const World& w, int max_nodes) {
  ASSERT_LE(tree.size(), max_nodes);
  const int root = tree.root();
  ASSERT_TRUE(tree.alive(root));
  EXPECT_EQ(tree.node(root).cost, 0.0);
  int alive = 0;
  for (int id = 0; id < tree.capacity(); ++id) {
    if (!tree.alive(id)) continue;
    ++alive;
    if (id == root) continue;
    const ip::TreeNode& n = tree.node(id);
    ASSERT_TRUE(tree.alive(n.parent)) << "node " << id;
    const ip::TreeNode& p = tree.node(n.parent);
    EXPECT_NEAR(n.cost, p.cost + n.edge_cost, 1e-6 * (1 + n.cost)) << "node " << id;
    EXPECT_NEAR(n.edge_cost, polyline_length(tree.steering(), p.pose, n.edge), 1e-3 + 1e-3 * n.edge_cost);
    const ip::Pose end = tree.steering().end_pose(p.pose, n.edge);
    EXPECT_NEAR(end.x, n.pose.x, 1e-6);
    EXPECT_NEAR(end.y, n.pose.y, 1e-6);
    EXPECT_TRUE(edge_clear_dense(tree.steering(), p.pose, n.edge, w))
        << "edge into node " << id << " is blocked";
    int v = id, hops = 0;
    while (v != root && hops <= tree.size()) {
      v = tree.node(v).parent;
      ++hops;
    }
    EXPECT_EQ(v, root) << "node " << id << " does not reach the root";
  }
  EXPECT_EQ(alive, tree.size());
}

// 8-connected grid geodesic (Dijkstra), the reference for the convergence test.
double grid_geodesic(const World& w, const Vector2d& a, const Vector2d& b) {
  const auto& g = w.grid;
  const auto ca = g.world_to_cell(a.x(), a.y()), cb = g.world_to_cell(b.x(), b.y());
  std::vector<double> dist(g.size(), std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  dist[g.index(ca.row, ca.col)] = 0;
  open.push({0, static_cast<int>(g.index(ca.row, ca.col))});
  while (!open.empty()) {
    const auto [d, i] = open.top();
    open.pop();
    if (d > dist[i]) continue;
    const int r = i / g.width(), c = i % g.width();
    if (r == cb.row && c == cb.col) return d;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        if ((dr == 0 && dc == 0) || !g.contains(r + dr, c + dc) || !w.nav[g.index(r + dr, c + dc)]) continue;
        const double nd = d + g.resolution() * std::hypot(dr, dc);
        const auto j = g.index(r + dr, c + dc);
        if (nd < dist[j]) {
          dist[j] = nd;
          open.push({nd, static_cast<int>(j)});
        }
      }
    }
  }
  return std::numeric_limits<double>::infinity();
}

ip::PlannerConfig small_config(double turning_radius) {
  ip::PlannerConfig cfg;
  cfg.max_nodes = 600;
  cfg.samples_per_cycle = 60;
  cfg.turning_radius = turning_radius;
  cfg.seed = 7;
  return cfg;
}

}  // namespace

TEST(Steering, DubinsConnectionEndsAtTheTargetPose) {
  const ip::Steering s(0.3);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-2, 2), a(-M_PI, M_PI);
  for (int k = 0; k < 200; ++k) {
    const ip::Pose from{u(rng), u(rng), a(rng)}, to{u(rng), u(rng), a(rng)};
    const ip::EdgeShape e = s.connect(from, to);
    const ip::Pose end = s.end_pose(from, e);
    EXPECT_NEAR(end.x, to.x, 1e-6);
    EXPECT_NEAR(end.y, to.y, 1e-6);
    EXPECT_NEAR(std::remainder(end.yaw - to.yaw, 2 * M_PI), 0.0, 1e-6);
    EXPECT_GE(e.total() + 1e-9, std::hypot(to.x - from.x, to.y - from.y));
    EXPECT_NEAR(e.total(), polyline_length(s, from, e), 1e-3);
  }
}

TEST(Steering, TurningRadiusIsRespected) {
  // A quarter turn to the left with radius r from the origin ends at (r, r) facing +y.
  const double r = 0.4;
  const ip::Steering s(r);
  const ip::EdgeShape e = s.connect({0, 0, 0}, {r, r, M_PI / 2});
  EXPECT_NEAR(e.total(), M_PI / 2 * r, 1e-9);
  // Curvature along any edge never exceeds 1/r: heading change per metre <= 1/r.
  const ip::EdgeShape loop = s.connect({0, 0, 0}, {0.1, 0.0, M_PI});
  double prev_yaw = 0;
  ip::Pose prev{0, 0, 0};
  s.sample({0, 0, 0}, loop, 0.01, [&](const ip::Pose& p) {
    const double ds = std::hypot(p.x - prev.x, p.y - prev.y);
    if (ds > 0) {
      // ds is the chord, slightly shorter than the arc: allow 0.1%.
      EXPECT_LE(std::abs(std::remainder(p.yaw - prev_yaw, 2 * M_PI)) / ds, 1.001 / r);
    }
    prev = p;
    prev_yaw = p.yaw;
  });
}

TEST(Steering, StraightModeAndTruncation) {
  const ip::Steering s(0.0);
  const ip::EdgeShape e = s.toward({1, 1, 0.3}, Vector2d(4, 5), 2.0);
  EXPECT_NEAR(e.total(), 2.0, 1e-12);
  const ip::Pose end = s.end_pose({1, 1, 0.3}, e);
  EXPECT_NEAR(end.x, 1 + 2 * 0.6, 1e-12);
  EXPECT_NEAR(end.y, 1 + 2 * 0.8, 1e-12);
  EXPECT_NEAR(end.yaw, std::atan2(4, 3), 1e-12);
  EXPECT_THROW(ip::Steering(-1.0), std::invalid_argument);
}

TEST(EdgeChecker, TraversalFindsEveryCellDenseSamplingFinds) {
  World w(5.0, 0.05);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 5.0);
  for (int k = 0; k < 40; ++k) {
    const double x = u(rng), y = u(rng);
    w.block(x, y, x + 0.06, y + 0.06);
  }
  const ip::EdgeChecker checker(w.grid, {w.nav.data(), w.grid.height(), w.grid.width()});
  int blocked = 0;
  for (int k = 0; k < 2000; ++k) {
    const Vector2d a(u(rng), u(rng)), b(u(rng), u(rng));
    bool dense_clear = true;
    for (int i = 0; i <= 4000; ++i) dense_clear &= w.free_at(a + (b - a) * (i / 4000.0));
    if (!dense_clear) {
      EXPECT_FALSE(checker.segment_free(a, b));
      ++blocked;
    }
  }
  EXPECT_GT(blocked, 100);
  // A diagonal that only clips the corner of a blocked cell is blocked.
  World corner(1.0, 0.1);
  corner.nav[corner.grid.index(5, 5)] = 0;
  const ip::EdgeChecker cc(corner.grid, {corner.nav.data(), corner.grid.height(), corner.grid.width()});
  EXPECT_FALSE(cc.segment_free({0.45, 0.58}, {0.58, 0.45}));
  EXPECT_TRUE(cc.segment_free({0.45, 0.45}, {0.45, 0.05}));
}

TEST(SpatialHash, MatchesBruteForce) {
  ip::SpatialHash h;
  h.reset(0, 0, 10, 10, 0.7);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 10);
  std::vector<Vector2d> pts;
  for (int i = 0; i < 500; ++i) {
    pts.emplace_back(u(rng), u(rng));
    h.insert(i, pts.back().x(), pts.back().y());
  }
  for (int i = 0; i < 500; i += 3) h.remove(i);
  for (int q = 0; q < 100; ++q) {
    const Vector2d p(u(rng), u(rng));
    int brute = -1;
    std::size_t within = 0;
    for (int i = 0; i < 500; ++i) {
      if (i % 3 == 0) continue;
      if (brute < 0 || (pts[i] - p).norm() < (pts[brute] - p).norm()) brute = i;
      within += (pts[i] - p).norm() <= 1.3;
    }
    EXPECT_EQ(h.nearest(p.x(), p.y(), [](int) { return true; }), brute);
    std::size_t found = 0;
    h.for_each_within(p.x(), p.y(), 1.3, [&](int, double) { ++found; });
    EXPECT_EQ(found, within);
  }
}

class TreeInvariants : public ::testing::TestWithParam<double> {};

TEST_P(TreeInvariants, HoldAfterEveryCycleWithMovingRobotAndMapUpdates) {
  for (std::uint64_t seed : {11u, 12u, 13u}) {
    World w = random_world(seed);
    ip::PlannerConfig cfg = small_config(GetParam());
    cfg.seed = seed;
    ip::IgvPlanner planner(cfg);
    ip::Pose robot{1.5, 1.5, 0.3};
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.5, 9.5);
    for (int cycle = 0; cycle < 25; ++cycle) {
      if (cycle % 5 == 4) {  // a map update: a new obstacle, somewhere away from the robot
        const double x = u(rng), y = u(rng);
        if (std::hypot(x - robot.x, y - robot.y) > 1.0) w.block(x, y, x + 0.6, y + 0.6);
      }
      const ip::PlanResult res = planner.plan(w.inputs(robot));
      expect_tree_invariants(planner.tree(), w, cfg.max_nodes);
      const ip::EdgeChecker checker(w.grid, {w.nav.data(), w.grid.height(), w.grid.width()});
      EXPECT_EQ(planner.tree().check_invariants(&checker), "");
      // The root is the robot.
      EXPECT_NEAR(planner.tree().node(planner.tree().root()).pose.x, robot.x, 1e-12);
      // Execute the prefix: the robot moves along the tree path.
      if (res.mode == ip::PlanMode::kLocal && res.prefix.size() >= 2) {
        const Vector2d next = res.prefix.back();
        const Vector2d before = res.prefix[res.prefix.size() - 2];
        robot = {next.x(), next.y(), std::atan2(next.y() - before.y(), next.x() - before.x())};
        for (const Vector2d& p : res.path) EXPECT_TRUE(w.free_at(p));
      }
    }
    EXPECT_GT(planner.tree().size(), 100);
  }
}

INSTANTIATE_TEST_SUITE_P(StraightAndDubins, TreeInvariants, ::testing::Values(0.0, 0.25));

TEST(Tree, TeleportedRootKeepsEveryNodeConnected) {
  World w = random_world(21);
  ip::PlannerConfig cfg = small_config(0.25);
  ip::IgvPlanner planner(cfg);
  for (int k = 0; k < 5; ++k) planner.plan(w.inputs({1.5, 1.5, 0.0}));
  // Jump to the far side of the tree, facing away: the old root's edge may be blocked and repaired.
  const auto& t = planner.tree();
  int far = t.root();
  for (int id : t.alive_ids()) {
    if (t.node(id).cost > t.node(far).cost) far = id;
  }
  const ip::Pose jump{t.node(far).pose.x, t.node(far).pose.y, t.node(far).pose.yaw + M_PI};
  planner.plan(w.inputs(jump));
  expect_tree_invariants(planner.tree(), w, cfg.max_nodes);
  EXPECT_GT(planner.tree().size(), 50);
}

TEST(Tree, NodeBudgetIsNeverExceeded) {
  World w = random_world(31);
  ip::PlannerConfig cfg = small_config(0.0);
  cfg.max_nodes = 80;
  cfg.samples_per_cycle = 100;
  ip::IgvPlanner planner(cfg);
  for (int k = 0; k < 15; ++k) {
    planner.plan(w.inputs({1.5 + 0.05 * k, 1.5, 0.0}));
    EXPECT_LE(planner.tree().size(), 80);
    expect_tree_invariants(planner.tree(), w, cfg.max_nodes);
  }
  EXPECT_GE(planner.tree().size(), 60);
}

TEST(Tree, RewiringConvergesToTheGridGeodesic) {
  // An open room with one wall in the middle: the shortest path bends around the wall's end.
  World w(10.0, 0.05);
  w.block(4.8, 0.0, 5.2, 7.0);
  const Vector2d start(2.0, 2.0), target(8.0, 2.0);
  for (double radius : {0.0, 0.2}) {
    ip::PlannerConfig cfg;
    cfg.max_nodes = 4000;
    cfg.samples_per_cycle = 300;
    cfg.local_radius = 0;  // the whole room
    cfg.turning_radius = radius;
    cfg.w_igm = cfg.w_vlm = cfg.w_frontier = 0;
    cfg.w_uniform = 1;
    ip::IgvPlanner planner(cfg);
    for (int cycle = 0; cycle < 25; ++cycle) planner.plan(w.inputs({start.x(), start.y(), M_PI / 2}));
    const auto& t = planner.tree();
    double best = std::numeric_limits<double>::infinity();
    for (int id : t.alive_ids()) {
      const Vector2d p = t.node(id).pose.xy();
      if ((p - target).norm() < 0.25) best = std::min(best, t.node(id).cost + (p - target).norm());
    }
    const double geodesic = grid_geodesic(w, start, target);
    EXPECT_LT(best, 1.10 * geodesic) << "turning radius " << radius;
    std::printf("turning radius %.2f: tree cost %.3f, grid geodesic %.3f\n", radius, best, geodesic);
    EXPECT_GT(best, 0.92 * geodesic) << "turning radius "
                                     << radius;  // the 8-connected grid overestimates <= 8%
  }
}

namespace {

// A real IGM with one anchor, an explored wedge from a camera, and VLM evidence on part of the map.
// The depth frame (z-depth) of a level pinhole camera at height z over an open floor: each pixel below
// the horizon returns the floor where its ray meets it, NaN (no return) beyond max_depth and above the
// horizon. Pixel centres as in pinhole.hpp (fx = fy = (W / 2) / tan(hfov / 2)).
std::vector<float> open_floor_depth(int height, int width, double hfov, double z, double max_depth) {
  const double f = 0.5 * width / std::tan(0.5 * hfov);
  std::vector<float> depth(static_cast<std::size_t>(height) * width, std::numeric_limits<float>::quiet_NaN());
  for (int v = 0; v < height; ++v) {
    const double down = (v + 0.5 - 0.5 * height) / f;  // camera y / z of the row
    if (down <= 0 || z / down > max_depth) continue;
    std::fill(depth.begin() + v * width, depth.begin() + (v + 1) * width, static_cast<float>(z / down));
  }
  return depth;
}

struct GainMaps {
  im::ExploredMask explored;
  im::VlmScoreMap vlm;
  im::InfoGainMap igm;
  // 60 x 80 at 1.38 rad: the lowest row meets the floor 1.45 m ahead of a camera at 0.88 m.
  std::vector<float> open_depth = open_floor_depth(60, 80, 1.38, 0.88, 5.6);

  explicit GainMaps(const im::Grid2D& grid) : explored(grid, 3.0), vlm(grid), igm(grid) {}
  void look(double x, double y, double yaw, double v_obs) {
    const im::DepthView depth{open_depth.data(), 60, 80};
    explored.update(depth, im::CameraPose{x, y, 0.88, yaw, 0.0}, 1.38);
    vlm.update(im::CameraPose{x, y, 0.88, yaw, 0.0}, depth, v_obs, 1.38, 5.0);
  }
  void refresh() { igm.refresh(explored, vlm); }
};

}  // namespace

TEST(Utility, TravelCostDiscountsFartherCandidates) {
  ip::PlannerConfig cfg;
  std::vector<ip::UtilityTerms> terms(3);
  terms[0].utility = 0.5;
  terms[1].utility = 0.5;
  terms[2].utility = 0.9;
  const std::vector<double> costs{1.0, 4.0, 2.0};
  ip::discount_travel_cost(cfg, costs, terms);  // lambda_c = 0 (the default): eq. (10) unchanged
  EXPECT_DOUBLE_EQ(terms[2].utility, 0.9);
  cfg.lambda_c = 0.4;
  ip::discount_travel_cost(cfg, costs, terms);  // U -= 0.4 * c / 4
  EXPECT_DOUBLE_EQ(terms[0].utility, 0.5 - 0.1);
  EXPECT_DOUBLE_EQ(terms[1].utility, 0.5 - 0.4);
  EXPECT_DOUBLE_EQ(terms[2].utility, 0.9 - 0.2);
  EXPECT_THROW(ip::discount_travel_cost(cfg, {1.0}, terms), std::invalid_argument);
}

TEST(Utility, ExploredNodesScoreOnlyTheDistanceTerm) {
  World w(10.0, 0.05);
  GainMaps maps(w.grid);
  maps.igm.set_anchors({{Vector2d(7.0, 5.0), Eigen::Matrix2d::Identity() * 0.5, 1.0},
                        {Vector2d(2.0, 5.0), Eigen::Matrix2d::Identity() * 0.5, 0.5}});
  maps.look(1.0, 5.0, 0.0, 0.8);  // explores x in [2.45, 4] around y = 5; V = 0.8 up to 5 m
  maps.refresh();
  ip::PlannerInputs in = w.inputs({1.0, 5.0, 0.0});
  in.explored = {maps.explored.data(), w.grid.height(), w.grid.width()};
  in.vlm_value = {maps.vlm.value_data(), w.grid.height(), w.grid.width()};
  in.igm = &maps.igm;
  std::vector<Vector2d> pts;
  for (double x = 0.5; x < 9.6; x += 0.5) {
    for (double y = 0.5; y < 9.6; y += 0.5) pts.emplace_back(x, y);
  }
  ip::PlannerConfig cfg;
  std::vector<ip::UtilityTerms> terms;
  ip::score_candidates(cfg, in, pts, terms);

  // Independent expectation from the IGM's single-point queries.
  const Vector2d mode = *maps.igm.best_unexplored_mode();
  double max_e = 0, max_s = 0, max_d = 0;
  for (const auto& p : pts) {
    max_d = std::max(max_d, (p - mode).norm());
    if (maps.explored.contains_world(p.x(), p.y())) continue;
    const auto g = maps.igm.query(p.x(), p.y(), cfg.gain_radius);
    max_e = std::max(max_e, g.entropy);
    max_s = std::max(max_s, g.semantic);
  }
  int explored_count = 0, with_gain = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const bool in_exp = maps.explored.contains_world(pts[i].x(), pts[i].y());
    const auto g = maps.igm.query(pts[i].x(), pts[i].y(), cfg.gain_radius);
    const double d_term = cfg.lambda_d * (1.0 - (pts[i] - mode).norm() / max_d);
    EXPECT_EQ(terms[i].explored, in_exp);
    EXPECT_EQ(terms[i].gated, in_exp);
    if (in_exp) {
      ++explored_count;
      EXPECT_NEAR(terms[i].utility, d_term, 1e-12);  // only λ_d (1 - D)
    } else {
      const double expected = d_term + cfg.lambda_e * g.entropy / max_e + cfg.lambda_s * g.semantic / max_s;
      EXPECT_NEAR(terms[i].utility, expected, 1e-9);
      with_gain += terms[i].utility > d_term + 1e-6;
    }
  }
  EXPECT_GT(explored_count, 5);
  EXPECT_GT(with_gain, 5);

  // Switches: each term off removes exactly its contribution; gating off restores the gains inside M_exp.
  for (int which = 0; which < 4; ++which) {
    ip::PlannerConfig c = cfg;
    c.use_distance = which != 0;
    c.use_entropy = which != 1;
    c.use_semantic = which != 2;
    c.use_gating = which != 3;
    std::vector<ip::UtilityTerms> t2;
    ip::score_candidates(c, in, pts, t2);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const ip::UtilityTerms& t = t2[i];
      const double gate = t.gated ? 0.0 : 1.0;
      const double expected = (c.use_distance ? c.lambda_d * (1 - t.distance) : 0.0) +
                              gate * ((c.use_entropy ? c.lambda_e * t.entropy : 0.0) +
                                      (c.use_semantic ? c.lambda_s * t.semantic : 0.0));
      EXPECT_NEAR(t.utility, expected, 1e-12);
      if (which == 3) {
        EXPECT_FALSE(t.gated);
      }
    }
  }
  // An explored node at the edge of M_exp has unexplored cells in Ω(v) (eq. 11 sums only those):
  // gated it scores the distance term alone, ungated it gains E and S.
  const std::vector<Vector2d> edge_point{Vector2d(3.9, 5.0), Vector2d(9.5, 9.5)};
  ip::PlannerConfig no_gate = cfg;
  no_gate.use_gating = false;
  std::vector<ip::UtilityTerms> gated, ungated;
  ip::score_candidates(cfg, in, edge_point, gated);
  ip::score_candidates(no_gate, in, edge_point, ungated);
  ASSERT_TRUE(gated[0].explored);
  EXPECT_TRUE(gated[0].gated);
  EXPECT_NEAR(gated[0].utility, cfg.lambda_d * (1 - gated[0].distance), 1e-12);
  EXPECT_FALSE(ungated[0].gated);
  EXPECT_GT(ungated[0].raw_entropy, 0.0);
  EXPECT_GT(ungated[0].raw_semantic, 0.0);
  EXPECT_GT(ungated[0].utility, gated[0].utility + 0.1);
}

TEST(Planner, SubGoalPrefersUnexploredGainAndHysteresisHoldsIt) {
  World w(10.0, 0.05);
  GainMaps maps(w.grid);
  maps.igm.set_anchors({{Vector2d(7.5, 7.5), Eigen::Matrix2d::Identity() * 0.3, 1.0}});
  maps.refresh();
  ip::PlannerConfig cfg = small_config(0.2);
  cfg.local_radius = 0;
  cfg.hysteresis_margin = 10.0;  // never switch while the sub-goal stays valid
  ip::IgvPlanner planner(cfg);
  ip::PlannerInputs in = w.inputs({2.0, 2.0, 0.0});
  in.igm = &maps.igm;
  in.vlm_value = {maps.vlm.value_data(), w.grid.height(), w.grid.width()};
  ip::PlanResult first;
  for (int k = 0; k < 8; ++k) {
    const ip::PlanResult r = planner.plan(in);
    ASSERT_EQ(r.mode, ip::PlanMode::kLocal);
    if (k == 0) first = r;
    EXPECT_DOUBLE_EQ(r.sub_goal.x, first.sub_goal.x);  // hysteresis keeps it
    EXPECT_DOUBLE_EQ(r.sub_goal.y, first.sub_goal.y);
    EXPECT_FALSE(r.terms.gated);
    EXPECT_NEAR(r.path.front().x(), 2.0, 1e-12);
    EXPECT_NEAR((r.path.back() - Vector2d(r.sub_goal.x, r.sub_goal.y)).norm(), 0.0, 1e-9);
    double prefix = 0;
    for (std::size_t i = 1; i < r.prefix.size(); ++i) prefix += (r.prefix[i] - r.prefix[i - 1]).norm();
    EXPECT_LE(prefix, cfg.prefix_length + 1e-9);
  }
  // Without hysteresis the sub-goal follows the best node: near the anchor once the tree reaches it.
  cfg.hysteresis_margin = 0.0;
  ip::IgvPlanner greedy(cfg);
  ip::PlanResult r;
  for (int k = 0; k < 10; ++k) r = greedy.plan(in);
  EXPECT_LT(std::hypot(r.sub_goal.x - 7.5, r.sub_goal.y - 7.5), 1.0);
  EXPECT_GT(r.terms.entropy, 0.5);
}

TEST(Escape, LeastOccupiedSectorOnHandBuiltGrids) {
  // Obstacles everywhere around the robot except a gap toward 135° (sector 3).
  World w(4.0, 0.05);
  const Vector2d c(2.0, 2.0);
  for (int r = 0; r < w.grid.height(); ++r) {
    for (int col = 0; col < w.grid.width(); ++col) {
      const Vector2d d = w.grid.cell_center(r, col) - c;
      const double ang = std::atan2(d.y(), d.x());
      const double rad = d.norm();
      if (rad > 0.5 && rad < 0.7 && std::abs(std::remainder(ang - 3 * M_PI / 4, 2 * M_PI)) > M_PI / 8) {
        w.nav[w.grid.index(r, col)] = 0;
      }
    }
  }
  ip::PlannerInputs in = w.inputs({c.x(), c.y(), 0.0});
  const auto counts = ip::sector_occupancy(in, c, 1.0);
  EXPECT_EQ(counts[3], 0);
  for (int i = 0; i < 8; ++i) {
    if (i != 3) {
      EXPECT_GT(counts[i], 10) << "sector " << i;
    }
  }
  EXPECT_EQ(ip::least_occupied_sector(counts, 0.0), 3);
  // Hand count: one occupied cell straight along +y (sector 2) and one at -x (sector 4).
  World tiny(2.0, 0.1);
  tiny.nav[tiny.grid.index(14, 10)] = 0;  // centre (1.05, 1.45): +y of (1.05, 1.05)
  tiny.nav[tiny.grid.index(10, 6)] = 0;   // centre (0.65, 1.05): -x
  ip::PlannerInputs tin = tiny.inputs({1.05, 1.05, 0.0});
  const auto tc = ip::sector_occupancy(tin, {1.05, 1.05}, 0.5);
  EXPECT_EQ(tc, (std::array<int, 8>{0, 0, 1, 0, 1, 0, 0, 0}));
  // Ties go to the smallest turn from the heading.
  EXPECT_EQ(ip::least_occupied_sector(tc, M_PI / 2 - 0.1), 1);
  EXPECT_EQ(ip::least_occupied_sector(tc, -M_PI / 2), 6);
}

TEST(Escape, PlannerEscapesAfterTheStuckWindow) {
  World w(4.0, 0.05);
  const Vector2d c(2.0, 2.0);
  w.block(0, 0, 4, 1.6);  // walls below, left and right: open only toward +y (sector 2)
  w.block(0, 0, 1.6, 4);
  w.block(2.4, 0, 4, 4);
  ip::PlannerConfig cfg = small_config(0.0);
  cfg.stuck_window = 5;
  ip::IgvPlanner planner(cfg);
  std::vector<ip::PlanMode> modes;
  ip::PlanResult r;
  for (int k = 0; k < 5; ++k) {
    r = planner.plan(w.inputs({c.x(), c.y() + 0.01 * k, 0.0}));
    modes.push_back(r.mode);
  }
  EXPECT_NE(modes[3], ip::PlanMode::kEscape);
  ASSERT_EQ(r.mode, ip::PlanMode::kEscape);
  EXPECT_EQ(r.escape_sector, 2);
  ASSERT_GE(r.path.size(), 2u);
  for (const auto& p : r.path) EXPECT_TRUE(w.free_at(p));
  EXPECT_GT(r.path.back().y(), r.path.front().y() + 0.3);
  // The escape lasts escape_cycles calls facing rho* (the first call, at yaw 0, was spent turning toward
  // +y), then normal planning resumes.
  for (int k = 0; k < cfg.escape_cycles; ++k)
    EXPECT_EQ(planner.plan(w.inputs({c.x(), 2.1, M_PI / 2})).mode, ip::PlanMode::kEscape);
  EXPECT_NE(planner.plan(w.inputs({c.x(), 2.2, M_PI / 2})).mode, ip::PlanMode::kEscape);
}

TEST(GlobalFallback, TriggersInADeadEndCorridor) {
  // A 1 m wide corridor along y = 1..2 from x = 0.2 (dead end) to a room at x >= 16.
  World w(20.0, 0.05);
  w.block(0, 0, 20, 1.0);
  w.block(0, 2.0, 16, 20);
  w.block(0, 0, 0.2, 20);
  GainMaps maps(w.grid);
  maps.igm.set_anchors({{Vector2d(18.0, 5.0), Eigen::Matrix2d::Identity() * 1.0, 1.0}});
  maps.refresh();
  // M_exp: the whole corridor, marked by hand (the planner reads M_exp through its view; the IGM copy is
  // unexplored, which only raises E for corridor nodes — the gate still suppresses them).
  for (int r = 0; r < w.grid.height(); ++r) {
    for (int c = 0; c < w.grid.width(); ++c) {
      if (w.grid.cell_center(r, c).x() < 16.0) w.explored[w.grid.index(r, c)] = 1;
    }
  }
  ip::PlannerConfig cfg = small_config(0.0);
  cfg.local_radius = 3.0;
  cfg.max_nodes = 300;
  ip::IgvPlanner planner(cfg);
  ip::PlanResult r;
  // Drive from the room end to the dead end; the graph remembers the way.
  for (double x = 17.0; x > 1.0; x -= 0.25) {
    ip::PlannerInputs in = w.inputs({x, 1.5, M_PI});
    in.igm = &maps.igm;
    r = planner.plan(in);
  }
  EXPECT_EQ(r.mode, ip::PlanMode::kGlobalFallback);
  EXPECT_LT(r.valid_subgoals, cfg.min_valid_subgoals);
  EXPECT_GT(r.sub_goal.x, 14.0);  // back toward the room with the unexplored IGM mass
  ASSERT_GE(r.path.size(), 2u);
  for (const auto& p : r.path) EXPECT_TRUE(w.free_at(p));
  EXPECT_GT(planner.graph().vertex_count(), 20);
}

TEST(BadInput, ClearErrorsOrDocumentedBehaviour) {
  World w(5.0, 0.05);
  ip::IgvPlanner planner(small_config(0.2));
  EXPECT_THROW(planner.plan(w.inputs({std::nan(""), 1.0, 0.0})), std::invalid_argument);
  EXPECT_THROW(planner.plan(w.inputs({1.0, 1.0, std::numeric_limits<double>::infinity()})),
               std::invalid_argument);
  EXPECT_THROW(planner.plan(w.inputs({7.0, 1.0, 0.0})), std::invalid_argument);  // outside the grid
  ip::PlannerInputs no_grid = w.inputs({1, 1, 0});
  no_grid.grid = nullptr;
  EXPECT_THROW(planner.plan(no_grid), std::invalid_argument);
  ip::PlannerInputs no_nav = w.inputs({1, 1, 0});
  no_nav.navigable = {};
  EXPECT_THROW(planner.plan(no_nav), std::invalid_argument);
  ip::PlannerInputs bad_shape = w.inputs({1, 1, 0});
  bad_shape.explored.width = 7;
  try {
    planner.plan(bad_shape);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("explored"), std::string::npos) << e.what();
  }
  ip::PlannerConfig zero = small_config(0.2);
  zero.max_nodes = 0;
  try {
    ip::IgvPlanner p(zero);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_nodes"), std::string::npos) << e.what();
  }
  // Robot inside an obstacle: escape along the least occupied sector, the tree untouched.
  World wall(5.0, 0.05);
  wall.block(0.0, 0.0, 5.0, 1.05);
  ip::IgvPlanner p2(small_config(0.2));
  const ip::PlanResult r = p2.plan(wall.inputs({2.5, 0.9, 0.0}));
  EXPECT_EQ(r.mode, ip::PlanMode::kEscape);
  EXPECT_EQ(r.escape_sector, 2);  // straight up, out of the wall
  EXPECT_TRUE(wall.free_at(r.path.back()));
  EXPECT_EQ(r.tree_size, 1);
  // Empty map (nothing navigable): the same documented escape, with nowhere to go.
  World blocked(5.0, 0.05);
  std::fill(blocked.nav.begin(), blocked.nav.end(), 0);
  const ip::PlanResult rb = ip::IgvPlanner(small_config(0.2)).plan(blocked.inputs({2.5, 2.5, 0.0}));
  EXPECT_EQ(rb.mode, ip::PlanMode::kEscape);
  EXPECT_EQ(rb.path.size(), 1u);
  // An obstacle-free map without any layer but navigable: local planning on distance alone is fine (idle D).
  World open(5.0, 0.05);
  const ip::PlanResult ro = ip::IgvPlanner(small_config(0.2)).plan(open.inputs({2.5, 2.5, 0.0}));
  EXPECT_EQ(ro.mode, ip::PlanMode::kLocal);
  EXPECT_GT(ro.tree_size, 10);
}

TEST(Sampler, SameSeedSameSamplesAndMassOnlyOnUnexploredCells) {
  World w(10.0, 0.05);
  GainMaps maps(w.grid);
  maps.igm.set_anchors({{Vector2d(5.0, 5.0), Eigen::Matrix2d::Identity() * 0.2, 1.0}});
  maps.look(3.0, 5.0, 0.0, 0.5);  // explores the anchor's left half
  maps.refresh();
  ip::PlannerInputs in = w.inputs({3.0, 5.0, 0.0});
  in.igm = &maps.igm;
  in.explored = {maps.explored.data(), w.grid.height(), w.grid.width()};
  ip::PlannerConfig cfg;
  cfg.w_vlm = cfg.w_frontier = cfg.w_uniform = 0;
  cfg.w_igm = 1;
  ip::MixtureSampler a(cfg), b(cfg);
  a.prepare(in);
  b.prepare(in);
  for (int k = 0; k < 2000; ++k) {
    const Vector2d p = a.sample();
    EXPECT_EQ(p, b.sample());
    const auto c = w.grid.world_to_cell(p.x(), p.y());
    EXPECT_FALSE(maps.explored.explored(c.row, c.col));
    EXPECT_GT(maps.igm.mass_data()[w.grid.index(c.row, c.col)], 0.0);
    EXPECT_LT((p - Vector2d(5.0, 5.0)).norm(), 2.0);
  }
}

TEST(ChildList, BehavesLikeAVectorAcrossTheInlineAndHeapStorage) {
  // Random appends, swap-removes (the tree's unlink), clears, copies and moves against std::vector.
  std::mt19937_64 rng(5);
  std::vector<ip::ChildList> lists(6);
  std::vector<std::vector<int>> ref(6);
  auto expect_same = [&](std::size_t k) {
    ASSERT_EQ(lists[k].size(), static_cast<int>(ref[k].size()));
    EXPECT_EQ(lists[k].empty(), ref[k].empty());
    EXPECT_TRUE(std::equal(ref[k].begin(), ref[k].end(), lists[k].begin(), lists[k].end()));
  };
  int largest = 0;
  for (int step = 0; step < 20000; ++step) {
    const std::size_t k = rng() % lists.size();
    const int op = static_cast<int>(rng() % 100);
    if (op < 55) {
      const int id = static_cast<int>(rng() % 1000);
      lists[k].push_back(id);
      ref[k].push_back(id);
    } else if (op < 90 && !ref[k].empty()) {
      const std::size_t at = rng() % ref[k].size();
      lists[k].begin()[at] = lists[k].back();
      lists[k].pop_back();
      ref[k][at] = ref[k].back();
      ref[k].pop_back();
    } else if (op < 93) {
      lists[k].clear();
      ref[k].clear();
    } else if (op < 97) {
      const std::size_t j = rng() % lists.size();
      lists[j] = lists[k];  // copy (self-assignment included)
      ref[j] = ref[k];
      expect_same(j);
    } else {
      const std::size_t j = rng() % lists.size();
      if (j != k) {
        lists[j] = std::move(lists[k]);
        ref[j] = std::move(ref[k]);
        ref[k].clear();
        expect_same(j);
      }
    }
    largest = std::max(largest, static_cast<int>(ref[k].size()));
    expect_same(k);
  }
  EXPECT_GT(largest, 3 * ip::ChildList::kInline);  // the heap storage was exercised
  ip::ChildList moved(std::move(lists[0]));
  EXPECT_TRUE(std::equal(ref[0].begin(), ref[0].end(), moved.begin(), moved.end()));
  EXPECT_TRUE(lists[0].empty());
}

namespace {

// A house-like episode for the incremental-scoring tests: a camera on the robot updates M_exp and the
// VLM-SM every cycle (a floor-only depth frame), the IGM is refreshed, obstacles appear, and half-way the
// prior changes (set_anchors: every entropy value changes).
struct Episode {
  World w = random_world(41);
  GainMaps maps{w.grid};
  std::mt19937_64 rng{41};
  ip::Pose robot{1.5, 1.5, 0.0};

  Episode() {
    maps.igm.set_anchors({{Vector2d(7.0, 7.0), Eigen::Matrix2d::Identity() * 0.6, 1.0},
                          {Vector2d(2.5, 8.0), Eigen::Matrix2d::Identity() * 0.4, 0.6}});
  }
  ip::PlannerInputs step(int cycle) {
    std::uniform_real_distribution<double> u(0.5, 9.5), v(0.1, 0.9);
    maps.look(robot.x, robot.y, robot.yaw, v(rng));
    if (cycle == 20) {
      maps.igm.set_anchors({{Vector2d(3.0, 7.0), Eigen::Matrix2d::Identity() * 0.5, 1.0},
                            {Vector2d(8.0, 3.0), Eigen::Matrix2d::Identity() * 0.8, 0.7}});
    }
    maps.refresh();
    if (cycle % 4 == 3) {
      const double x = u(rng), y = u(rng);
      if (std::hypot(x - robot.x, y - robot.y) > 1.0) w.block(x, y, x + 0.4, y + 0.4);
    }
    ip::PlannerInputs in = w.inputs(robot);
    in.explored = {maps.explored.data(), w.grid.height(), w.grid.width()};
    in.vlm_value = {maps.vlm.value_data(), w.grid.height(), w.grid.width()};
    in.igm = &maps.igm;
    return in;
  }
  void move(const ip::PlanResult& r) {
    if (r.prefix.size() >= 2) {
      const Vector2d a = r.prefix.front(), b = r.prefix.back();
      robot = {b.x(), b.y(), std::atan2(b.y() - a.y(), b.x() - a.x())};
    } else {
      robot.yaw += 0.7;  // idle or blocked: look around
    }
  }
};

}  // namespace

TEST(IncrementalGains, SameDecisionsTreeAndUtilitiesAsAFullRescoring) {
  for (const bool whole_map : {false, true}) {
    Episode ep;
    ip::PlannerConfig cfg = small_config(0.0);
    cfg.max_nodes = 900;
    cfg.local_radius = whole_map ? 0.0 : 3.0;
    ip::IgvPlanner incremental(cfg), full(cfg);
    full.set_incremental_gains(false);
    long queried_incremental = 0, queried_full = 0;
    int local_cycles = 0;
    for (int cycle = 0; cycle < 60; ++cycle) {
      const ip::PlannerInputs in = ep.step(cycle);
      const ip::PlanResult a = incremental.plan(in), b = full.plan(in);
      // Bit-for-bit: the decision, the chosen node's terms and every node of the tree.
      ASSERT_EQ(a.mode, b.mode) << "cycle " << cycle;
      EXPECT_EQ(a.sub_goal.x, b.sub_goal.x);
      EXPECT_EQ(a.sub_goal.y, b.sub_goal.y);
      EXPECT_EQ(a.path, b.path);
      EXPECT_EQ(a.valid_subgoals, b.valid_subgoals);
      EXPECT_EQ(a.terms.utility, b.terms.utility);
      EXPECT_EQ(a.terms.raw_entropy, b.terms.raw_entropy);
      EXPECT_EQ(a.terms.raw_semantic, b.terms.raw_semantic);
      const ip::RrtTree &ta = incremental.tree(), &tb = full.tree();
      ASSERT_EQ(ta.capacity(), tb.capacity());
      for (int id = 0; id < ta.capacity(); ++id) {
        ASSERT_EQ(ta.alive(id), tb.alive(id));
        if (!ta.alive(id)) continue;
        EXPECT_EQ(ta.node(id).pose.x, tb.node(id).pose.x);
        EXPECT_EQ(ta.node(id).parent, tb.node(id).parent);
        EXPECT_EQ(ta.node(id).utility, tb.node(id).utility) << "cycle " << cycle << " node " << id;
      }
      // Independently of the second planner: the stored utilities are what score_candidates gives the
      // same candidates now (eq. 10 from fresh IGM queries), and the chosen E, S are fresh queries.
      if (a.mode == ip::PlanMode::kLocal) {
        ++local_cycles;
        std::vector<int> ids;
        std::vector<Vector2d> pts;
        for (int id : ta.alive_ids()) {
          const Vector2d p = ta.node(id).pose.xy();
          if (id == ta.root() || (p - in.robot.xy()).norm() < cfg.min_subgoal_distance) continue;
          if (cfg.local_radius > 0 && (p - in.robot.xy()).cwiseAbs().maxCoeff() > cfg.local_radius) continue;
          ids.push_back(id);
          pts.push_back(p);
        }
        std::vector<ip::UtilityTerms> fresh;
        ip::score_candidates(cfg, in, pts, fresh);
        for (std::size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(ta.node(ids[i]).utility, fresh[i].utility);
        if (!a.terms.gated) {
          const auto g = ep.maps.igm.query(a.sub_goal.x, a.sub_goal.y, cfg.gain_radius);
          EXPECT_EQ(a.terms.raw_entropy, g.entropy);
          EXPECT_EQ(a.terms.raw_semantic, g.semantic);
        }
      }
      queried_incremental += a.gain_queries;
      queried_full += b.gain_queries;
      ep.move(a);
    }
    EXPECT_GT(local_cycles, 30);
    // The kept values are used: fewer IGM queries than the full rescoring (on this small map each frame
    // changes V_t in most of the tree's rows, so most values are re-queried anyway).
    EXPECT_LT(queried_incremental, 0.8 * queried_full) << "whole_map " << whole_map;
    EXPECT_GT(queried_full, 0);
  }
}

TEST(IncrementalGains, KeptValuesAreThoseAFreshQueryReturns) {
  // Nodes on a 0.5 m lattice, frames from random poses between cycles. After each update(), every value
  // the cache still gives is bit for bit the IGM's fresh answer; a node whose rows (of its disc) saw no
  // summand change keeps its value, one whose value changed is dropped.
  World w(10.0, 0.05);
  GainMaps maps(w.grid);
  maps.igm.set_anchors({{Vector2d(5.0, 5.0), Eigen::Matrix2d::Identity() * 2.0, 1.0}});
  maps.refresh();
  ip::PlannerConfig cfg;
  cfg.local_radius = 0;  // every node is a candidate wherever the robot is
  std::vector<ip::NodeKey> keys;
  std::vector<Vector2d> pts;
  for (int i = 0; i < 19; ++i) {
    for (int j = 0; j < 19; ++j) {
      keys.push_back({static_cast<int>(keys.size()), 1});
      pts.emplace_back(0.5 + 0.5 * i, 0.5 + 0.5 * j);
    }
  }
  const int reach = static_cast<int>(std::ceil(cfg.gain_radius / w.grid.resolution()));
  ip::GainCache cache;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.5, 9.5), yaw(-M_PI, M_PI), v(0.1, 0.9);
  std::vector<double> kept_e(pts.size());
  int kept = 0, dropped = 0, untouched_kept = 0;
  for (int cycle = 0; cycle < 25; ++cycle) {
    const std::vector<std::uint8_t> old_m(maps.explored.data(), maps.explored.data() + w.grid.size());
    const std::vector<float> old_v(maps.vlm.value_data(), maps.vlm.value_data() + w.grid.size());
    if (cycle > 0) maps.look(u(rng), u(rng), yaw(rng), v(rng));
    maps.refresh();
    // Rows with a changed summand (1 - M) V (the entropy field is fixed here).
    std::vector<char> row_changed(w.grid.height(), 0);
    for (std::size_t i = 0; i < w.grid.size(); ++i) {
      const bool open = maps.explored.data()[i] == 0, was_open = old_m[i] == 0;
      if (open != was_open || (open && maps.vlm.value_data()[i] != old_v[i]))
        row_changed[i / w.grid.width()] = 1;
    }
    ip::PlannerInputs in = w.inputs({5.0, 5.0, 0.0});
    in.explored = {maps.explored.data(), w.grid.height(), w.grid.width()};
    in.vlm_value = {maps.vlm.value_data(), w.grid.height(), w.grid.width()};
    in.igm = &maps.igm;
    cache.update(cfg, in);
    ASSERT_TRUE(cache.enabled());
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const auto fresh = maps.igm.query(pts[k].x(), pts[k].y(), cfg.gain_radius);
      double e = 0, s = 0;
      const bool found = cache.find(keys[k], e, s);
      if (cycle > 1) {  // from the third cycle on, every node has had a value stored and compared
        const im::Cell c = w.grid.world_to_cell(pts[k].x(), pts[k].y());
        bool rows_quiet = true;
        for (int r = std::max(0, c.row - reach - 1); r <= std::min(w.grid.height() - 1, c.row + reach + 1);
             ++r)
          rows_quiet &= !row_changed[r];
        if (rows_quiet) {
          EXPECT_TRUE(found) << "node " << k << " cycle " << cycle;
          untouched_kept += found;
        }
        if (fresh.entropy != kept_e[k]) {
          EXPECT_FALSE(found) << "node " << k << " cycle " << cycle;
        }
        kept += found;
        dropped += !found;
      }
      if (found) {
        EXPECT_EQ(e, fresh.entropy) << "node " << k << " cycle " << cycle;
        EXPECT_EQ(s, fresh.semantic) << "node " << k << " cycle " << cycle;
      } else {
        cache.store(keys[k], pts[k], fresh.entropy, fresh.semantic);
      }
      kept_e[k] = fresh.entropy;
    }
  }
  EXPECT_GT(kept, 1000);
  EXPECT_GT(dropped, 500);
  EXPECT_GT(untouched_kept, 100);
  // A new IGM object drops everything.
  im::InfoGainMap other(w.grid);
  other.set_anchors({{Vector2d(5.0, 5.0), Eigen::Matrix2d::Identity() * 2.0, 1.0}});
  ip::PlannerInputs in = w.inputs({5.0, 5.0, 0.0});
  in.explored = {maps.explored.data(), w.grid.height(), w.grid.width()};
  in.vlm_value = {maps.vlm.value_data(), w.grid.height(), w.grid.width()};
  in.igm = &other;
  cache.update(cfg, in);
  double e = 0, s = 0;
  EXPECT_FALSE(cache.find(keys[0], e, s));
  // Without an explored or vlm_value layer the cache is off (the planner then queries every candidate).
  in.vlm_value = {};
  cache.update(cfg, in);
  EXPECT_FALSE(cache.enabled());
}
