// Planner speed benchmark core (driven by benchmarks/bench_planner.py; prints one JSON object).
//
// On one seeded 20 x 20 m map (0.05 m cells, border walls and random boxes):
//  1. tree insertion + rewiring throughput (vertices/s) of our RrtTree, straight (R^2) and Dubins edges,
//     against OMPL's geometric::RRTstar in R^2 with the same validity checker (a navigable-grid lookup),
//     both grown from one start to the same vertex count;
//  2. full IgvPlanner::plan() latency with a 2,000-node tree (IGM, M_exp, VLM-SM, frontiers all set).
#include <ompl/base/goals/GoalRegion.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/info_gain_map.hpp"
#include "igv/mapping/vlm_score_map.hpp"
#include "igv/planning/planner.hpp"

namespace ob = ompl::base;
namespace og = ompl::geometric;
namespace ip = igv::planning;
namespace im = igv::mapping;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double kSize = 20.0;
constexpr double kRes = 0.05;
constexpr double kStep = 0.5;

// Thread CPU time: on a shared machine it excludes the time the scheduler gives to other processes.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * ts.tv_sec + 1e-6 * ts.tv_nsec;
}

double seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Map {
  im::Grid2D grid = im::Grid2D::covering(0, 0, kSize, kSize, kRes);
  std::vector<std::uint8_t> nav = std::vector<std::uint8_t>(grid.size(), 1);
  void block(double x0, double y0, double x1, double y1) {
    const auto lo = grid.world_to_cell(x0, y0), hi = grid.world_to_cell(x1, y1);
    for (int r = std::max(0, lo.row); r <= std::min(grid.height() - 1, hi.row); ++r) {
      for (int c = std::max(0, lo.col); c <= std::min(grid.width() - 1, hi.col); ++c)
        nav[grid.index(r, c)] = 0;
    }
  }
  bool free_at(double x, double y) const {
    const auto c = grid.world_to_cell(x, y);
    return grid.contains(c.row, c.col) && nav[grid.index(c.row, c.col)];
  }
  ip::GridView<std::uint8_t> view() const { return {nav.data(), grid.height(), grid.width()}; }
};

Map make_map(std::uint64_t seed) {
  Map m;
  m.block(0, 0, kSize, 0.2);
  m.block(0, kSize - 0.2, kSize, kSize);
  m.block(0, 0, 0.2, kSize);
  m.block(kSize - 0.2, 0, kSize, kSize);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(0.5, kSize - 1.5), ext(0.3, 1.5);
  for (int k = 0; k < 60; ++k) {
    const double x = pos(rng), y = pos(rng);
    if (std::hypot(x - 10, y - 10) < 1.5) continue;  // keep the start clear
    m.block(x, y, x + ext(rng), y + ext(rng));
  }
  return m;
}

class NeverSatisfied : public ob::GoalRegion {
 public:
  explicit NeverSatisfied(const ob::SpaceInformationPtr& si) : ob::GoalRegion(si) { setThreshold(0.0); }
  double distanceGoal(const ob::State*) const override { return std::numeric_limits<double>::infinity(); }
};

struct OmplRun {
  unsigned vertices;
  double seconds;
};

OmplRun run_ompl(const Map& map, double time_limit, std::uint64_t seed) {
  auto space = std::make_shared<ob::RealVectorStateSpace>(2);
  ob::RealVectorBounds bounds(2);
  bounds.setLow(0.0);
  bounds.setHigh(kSize);
  space->setBounds(bounds);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker([&map](const ob::State* s) {
    const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
    return map.free_at(v->values[0], v->values[1]);
  });
  // Discrete motion checks at half a cell (OMPL's resolution is a fraction of the space extent).
  si->setStateValidityCheckingResolution(0.5 * kRes / space->getMaximumExtent());
  si->setup();
  ompl::RNG::setSeed(seed);
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  ob::ScopedState<> start(space);
  start[0] = 10.0;
  start[1] = 10.0;
  pdef->addStartState(start);
  pdef->setGoal(std::make_shared<NeverSatisfied>(si));
  og::RRTstar planner(si);
  planner.setRange(kStep);
  planner.setProblemDefinition(pdef);
  planner.setup();
  const auto t0 = Clock::now();
  planner.solve(ob::timedPlannerTerminationCondition(time_limit));
  const double elapsed = seconds(t0);
  ob::PlannerData data(si);
  planner.getPlannerData(data);
  return {data.numVertices(), elapsed};
}

struct OursRun {
  int vertices;
  double seconds;
  long samples;
};

OursRun run_ours(const Map& map, int target_vertices, double turning_radius, std::uint64_t seed) {
  ip::PlannerConfig cfg;
  cfg.max_nodes = target_vertices + 1;
  cfg.step_size = kStep;
  cfg.rewire_radius = 1.0;
  cfg.turning_radius = turning_radius;
  ip::RrtTree tree(cfg);
  tree.reset(map.grid, {10.0, 10.0, 0.0});
  const ip::EdgeChecker checker(map.grid, map.view());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, kSize);
  long samples = 0;
  const auto t0 = Clock::now();
  while (tree.size() < target_vertices && samples < 50L * target_vertices) {
    tree.extend({u(rng), u(rng)}, checker);
    ++samples;
  }
  return {tree.size(), seconds(t0), samples};
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - lo) * (v[hi] - v[lo]);
}

struct CycleStats {
  std::vector<double> ms, cpu_ms, upkeep, expand, graph, select;
  double mean_tree = 0;
  int min_tree = std::numeric_limits<int>::max();
};

CycleStats run_cycles(Map map, int warmup, int cycles, std::uint64_t seed) {
  const im::Grid2D& grid = map.grid;
  im::ExploredMask explored(grid, 3.0);
  im::VlmScoreMap vlm(grid);
  im::InfoGainMap igm(grid);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(1.0, kSize - 1.0), yaw(-M_PI, M_PI);
  std::vector<im::GaussianAnchor> anchors;
  for (int k = 0; k < 40; ++k)
    anchors.push_back({{pos(rng), pos(rng)}, Eigen::Matrix2d::Identity() * 0.4, 0.2 + pos(rng)});
  igm.set_anchors(anchors);
  std::vector<float> depth(60 * 80, std::numeric_limits<float>::quiet_NaN());
  const im::DepthView dv{depth.data(), 60, 80};
  for (int k = 0; k < 6; ++k) {
    const im::CameraPose pose{10.0 + 0.3 * k, 10.0, 0.88, yaw(rng), 0.0};
    explored.update(dv, pose, 1.38);
    vlm.update(pose, dv, 0.3 + 0.1 * k, 1.38, 5.0);
  }
  igm.refresh(explored, vlm);
  // Frontier-like cells: explored cells next to unexplored ones (the benchmark map has no unknown space).
  std::vector<im::Cell> frontiers;
  for (int r = 1; r + 1 < grid.height(); ++r) {
    for (int c = 1; c + 1 < grid.width(); ++c) {
      if (explored.explored(r, c) && map.nav[grid.index(r, c)] &&
          (!explored.explored(r + 1, c) || !explored.explored(r - 1, c) || !explored.explored(r, c + 1) ||
           !explored.explored(r, c - 1))) {
        frontiers.push_back({r, c});
      }
    }
  }
  ip::PlannerConfig cfg;  // defaults: 2,000 nodes, 100 samples per cycle, Dubins radius 0.2 m
  cfg.seed = seed;
  ip::IgvPlanner planner(cfg);
  ip::PlannerInputs in;
  in.grid = &grid;
  in.navigable = map.view();
  in.explored = {explored.data(), grid.height(), grid.width()};
  in.vlm_value = {vlm.value_data(), grid.height(), grid.width()};
  in.igm = &igm;
  in.frontiers = frontiers;
  in.robot = {10.0, 10.0, 0.0};
  for (int k = 0; k < warmup || planner.tree().size() < cfg.max_nodes - cfg.samples_per_cycle; ++k) {
    planner.plan(in);
    if (k > 50 * warmup) break;
  }
  CycleStats stats;
  for (int k = 0; k < cycles; ++k) {
    if (k % 10 == 9) {  // a map update: a new obstacle somewhere (exercises cut-and-repair)
      const double x = pos(rng), y = pos(rng);
      if (std::hypot(x - in.robot.x, y - in.robot.y) > 1.0) map.block(x, y, x + 0.3, y + 0.3);
    }
    const double cpu0 = thread_cpu_ms();
    const ip::PlanResult r = planner.plan(in);
    stats.cpu_ms.push_back(thread_cpu_ms() - cpu0);
    if (std::getenv("IGV_BENCH_TRACE")) {
      std::fprintf(
          stderr, "cycle %d mode %s tree %d total %.2f upkeep %.2f expand %.2f graph %.2f select %.2f\n", k,
          ip::to_string(r.mode), r.tree_size, r.cycle_ms, r.upkeep_ms, r.expand_ms, r.graph_ms, r.select_ms);
    }
    stats.ms.push_back(r.cycle_ms);
    stats.upkeep.push_back(r.upkeep_ms);
    stats.expand.push_back(r.expand_ms);
    stats.graph.push_back(r.graph_ms);
    stats.select.push_back(r.select_ms);
    stats.mean_tree += r.tree_size;
    stats.min_tree = std::min(stats.min_tree, r.tree_size);
    // The robot executes a short piece of the prefix (<= 0.25 m per decision step, as in the simulator).
    if (r.prefix.size() >= 2) {
      Eigen::Vector2d next = r.prefix.back();
      const Eigen::Vector2d from = r.prefix.front();
      if ((next - from).norm() > 0.25) next = from + 0.25 * (next - from).normalized();
      if (map.free_at(next.x(), next.y())) {
        in.robot = {next.x(), next.y(), std::atan2(next.y() - from.y(), next.x() - from.x())};
      }
    }
  }
  stats.mean_tree /= cycles;
  return stats;
}

}  // namespace

int main(int argc, char** argv) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  double ompl_seconds = 1.0;
  int cycles = 200;
  int repeats = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--ompl-seconds") ompl_seconds = std::atof(argv[i + 1]);
    if (flag == "--cycles") cycles = std::atoi(argv[i + 1]);
    if (flag == "--repeats") repeats = std::atoi(argv[i + 1]);
  }
  const Map map = make_map(42);
  std::printf("{\n  \"map\": {\"size_m\": %.1f, \"resolution\": %.2f, \"navigable_fraction\": %.3f},\n",
              kSize, kRes,
              std::count(map.nav.begin(), map.nav.end(), 1) / static_cast<double>(map.nav.size()));
  std::printf("  \"throughput\": [\n");
  for (int rep = 0; rep < repeats; ++rep) {
    const OmplRun o = run_ompl(map, ompl_seconds, 100 + rep);
    const OursRun straight = run_ours(map, static_cast<int>(o.vertices), 0.0, 200 + rep);
    const OursRun dubins = run_ours(map, static_cast<int>(o.vertices), 0.2, 300 + rep);
    std::printf(
        "    {\"vertices\": %u, \"ompl_rrtstar_s\": %.4f, \"ompl_vertices_per_s\": %.1f, "
        "\"ours_r2_s\": %.4f, \"ours_r2_vertices\": %d, \"ours_r2_vertices_per_s\": %.1f, "
        "\"ours_dubins_s\": %.4f, \"ours_dubins_vertices\": %d, \"ours_dubins_vertices_per_s\": %.1f}%s\n",
        o.vertices, o.seconds, o.vertices / o.seconds, straight.seconds, straight.vertices,
        straight.vertices / straight.seconds, dubins.seconds, dubins.vertices,
        dubins.vertices / dubins.seconds, rep + 1 < repeats ? "," : "");
  }
  std::printf("  ],\n");
  const CycleStats c = run_cycles(map, 30, cycles, 7);
  std::printf(
      "  \"cycle\": {\"cycles\": %d, \"median_ms\": %.4f, \"cpu_median_ms\": %.4f, \"cpu_p90_ms\": %.4f, "
      "\"p90_ms\": %.4f, \"p99_ms\": %.4f, \"max_ms\": %.4f, \"mean_tree_size\": %.1f, \"min_tree_size\": "
      "%d,\n"
      "    \"stage_median_ms\": {\"upkeep\": %.4f, \"expand\": %.4f, \"graph\": %.4f, \"select\": "
      "%.4f}}\n}\n",
      cycles, percentile(c.ms, 0.5), percentile(c.cpu_ms, 0.5), percentile(c.cpu_ms, 0.9),
      percentile(c.ms, 0.9), percentile(c.ms, 0.99), percentile(c.ms, 1.0), c.mean_tree, c.min_tree,
      percentile(c.upkeep, 0.5), percentile(c.expand, 0.5), percentile(c.graph, 0.5),
      percentile(c.select, 0.5));
  return 0;
}
