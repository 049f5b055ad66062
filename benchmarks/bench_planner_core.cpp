// Planner speed benchmark core (driven by benchmarks/bench_planner.py; prints one JSON object).
//
// On one seeded 20 x 20 m map (0.05 m cells, border walls and random boxes):
//  1. tree insertion + rewiring throughput (vertices/s), every tree grown from one start to the same
//     vertex count with the same grid-lookup validity checker: our RrtTree with straight (R^2) and Dubins
//     edges; OMPL's geometric::RRTstar in R^2 with its defaults (k-nearest rewiring, k = ceil(k_rrt log n),
//     about 35.9 ln n neighbours); and OMPL's RRTstar with our neighbourhood (the 20 nearest within 1 m,
//     through a capped nearest-neighbour structure), so the ratio compares the same amount of rewiring.
//     Each repeat reports wall and thread-CPU seconds and the mean neighbourhood size.
//  2. full IgvPlanner::plan() cycles at several node budgets (--nodes), the maps changing every cycle as
//     in an episode (M_exp and the VLM-SM updated from the robot's camera and the IGM refreshed between
//     cycles, untimed; a new obstacle every 10 cycles). Two planners run the same sequence one after the
//     other (neither evicts the other's tree from the caches): the default one (incremental E/S,
//     GainCache) and the reference that re-queries every candidate. Their decisions are compared cycle by
//     cycle (they must be identical); per cycle wall and thread-CPU time, the stage split and the share of
//     candidates queried on the IGM are recorded.
// Flags: --vertices N (throughput target), --ompl-seconds S (time limit of each OMPL run), --repeats R,
// --cycles C (timed cycles per budget), --nodes a,b,c.
#include <ompl/base/goals/GoalRegion.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/datastructures/NearestNeighborsGNATNoThreadSafety.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <sstream>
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
constexpr double kRewireRadius = 1.0;  // our default neighbourhood: rewire_radius ...
constexpr int kNeighbours = 20;        // ... and max_neighbors

// Thread CPU time: on a shared machine it excludes the time the scheduler gives to other processes.
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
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

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - lo) * (v[hi] - v[lo]);
}

// {"median": .., "p10": .., "p90": .., "min": .., "max": ..} of a sample.
std::string spread(const std::vector<double>& v) {
  char buf[200];
  std::snprintf(
      buf, sizeof buf, "{\"median\": %.4f, \"p10\": %.4f, \"p90\": %.4f, \"min\": %.4f, \"max\": %.4f}",
      percentile(v, 0.5), percentile(v, 0.1), percentile(v, 0.9), percentile(v, 0.0), percentile(v, 1.0));
  return buf;
}

// --- throughput -------------------------------------------------------------------------------------

// OMPL's default nearest-neighbour structure for RRTstar in R^2, optionally cut to our neighbourhood (the
// `cap` nearest within `radius`), counting the neighbourhood sizes it hands out. RRTstar constructs it
// itself (setNearestNeighbors<>), hence the static settings.
struct NeighbourStats {
  static inline std::size_t cap = 0;  // 0 = OMPL's k unchanged
  static inline double radius = std::numeric_limits<double>::infinity();
  static inline double handed_out = 0;
  static inline double queries = 0;
  static inline const void* live = nullptr;  // the structure of the running planner (its size = vertices)
  static inline std::size_t (*size_of)(const void*) = nullptr;
};

template <typename T>
class CountedNN : public ompl::NearestNeighborsGNATNoThreadSafety<T> {
 public:
  CountedNN() {
    NeighbourStats::live = this;
    NeighbourStats::size_of = [](const void* p) { return static_cast<const CountedNN*>(p)->size(); };
  }
  ~CountedNN() override {
    if (NeighbourStats::live == this) NeighbourStats::live = nullptr;
  }
  void nearestK(const T& data, std::size_t k, std::vector<T>& nbh) const override {
    if (NeighbourStats::cap > 0) k = std::min(k, NeighbourStats::cap);
    ompl::NearestNeighborsGNATNoThreadSafety<T>::nearestK(data, k, nbh);
    if (std::isfinite(NeighbourStats::radius)) {
      nbh.erase(std::remove_if(nbh.begin(), nbh.end(),
                               [&](const T& m) { return this->distFun_(data, m) > NeighbourStats::radius; }),
                nbh.end());
    }
    NeighbourStats::handed_out += nbh.size();
    NeighbourStats::queries += 1;
  }
};

class NeverSatisfied : public ob::GoalRegion {
 public:
  explicit NeverSatisfied(const ob::SpaceInformationPtr& si) : ob::GoalRegion(si) { setThreshold(0.0); }
  double distanceGoal(const ob::State*) const override { return std::numeric_limits<double>::infinity(); }
};

struct GrowthRun {
  std::size_t vertices = 0;
  double wall_s = 0, cpu_s = 0;
  double mean_neighbours = 0;
};

// OMPL RRTstar grown to `target` vertices (or until time_limit): matched = our neighbourhood.
GrowthRun run_ompl(const Map& map, std::size_t target, double time_limit, bool matched, std::uint64_t seed) {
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
  NeighbourStats::cap = matched ? kNeighbours : 0;
  NeighbourStats::radius = matched ? kRewireRadius : std::numeric_limits<double>::infinity();
  NeighbourStats::handed_out = NeighbourStats::queries = 0;
  og::RRTstar planner(si);
  planner.setRange(kStep);
  planner.setProblemDefinition(pdef);
  planner.setNearestNeighbors<CountedNN>();
  planner.setup();
  const auto t0 = Clock::now();
  const double cpu0 = thread_cpu_s();
  const ob::PlannerTerminationCondition grown([&] {
    return NeighbourStats::live != nullptr && NeighbourStats::size_of(NeighbourStats::live) >= target;
  });
  planner.solve(ob::plannerOrTerminationCondition(grown, ob::timedPlannerTerminationCondition(time_limit)));
  GrowthRun run;
  run.cpu_s = thread_cpu_s() - cpu0;
  run.wall_s = seconds(t0);
  ob::PlannerData data(si);
  planner.getPlannerData(data);
  run.vertices = data.numVertices();
  run.mean_neighbours =
      NeighbourStats::queries > 0 ? NeighbourStats::handed_out / NeighbourStats::queries : 0;
  return run;
}

GrowthRun run_ours(const Map& map, std::size_t target, double turning_radius, std::uint64_t seed) {
  ip::PlannerConfig cfg;
  cfg.max_nodes = static_cast<int>(target) + 1;
  cfg.step_size = kStep;
  cfg.rewire_radius = kRewireRadius;
  cfg.max_neighbors = kNeighbours;
  cfg.turning_radius = turning_radius;
  ip::RrtTree tree(cfg);
  tree.reset(map.grid, {10.0, 10.0, 0.0});
  const ip::EdgeChecker checker(map.grid, map.view());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, kSize);
  long samples = 0;
  const auto t0 = Clock::now();
  const double cpu0 = thread_cpu_s();
  while (tree.size() < static_cast<int>(target) && samples < 50L * static_cast<long>(target)) {
    tree.extend({u(rng), u(rng)}, checker);
    ++samples;
  }
  GrowthRun run;
  run.cpu_s = thread_cpu_s() - cpu0;
  run.wall_s = seconds(t0);
  run.vertices = tree.size();
  run.mean_neighbours = kNeighbours;  // at most: the 20 nearest within 1 m
  return run;
}

std::string growth_json(const GrowthRun& r) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "{\"vertices\": %zu, \"wall_s\": %.5f, \"cpu_s\": %.5f, \"vertices_per_s\": %.1f, "
                "\"vertices_per_cpu_s\": %.1f, \"mean_neighbours\": %.1f}",
                r.vertices, r.wall_s, r.cpu_s, r.vertices / r.wall_s, r.vertices / r.cpu_s,
                r.mean_neighbours);
  return buf;
}

// --- planning cycles --------------------------------------------------------------------------------

struct Series {
  std::vector<double> wall_ms, cpu_ms, upkeep, expand, graph, select, queried_share, tree_size;
};

void record(Series& s, const ip::PlanResult& r, double cpu_ms) {
  s.wall_ms.push_back(r.cycle_ms);
  s.cpu_ms.push_back(cpu_ms);
  s.upkeep.push_back(r.upkeep_ms);
  s.expand.push_back(r.expand_ms);
  s.graph.push_back(r.graph_ms);
  s.select.push_back(r.select_ms);
  s.tree_size.push_back(r.tree_size);
  if (r.mode == ip::PlanMode::kLocal || r.mode == ip::PlanMode::kGlobalFallback) {
    s.queried_share.push_back(r.tree_size > 1 ? static_cast<double>(r.gain_queries) / (r.tree_size - 1)
                                              : 0.0);
  }
}

std::string series_json(const Series& s) {
  std::ostringstream o;
  o << "{\"wall_ms\": " << spread(s.wall_ms) << ", \"cpu_ms\": " << spread(s.cpu_ms)
    << ", \"stage_median_ms\": {\"upkeep\": " << percentile(s.upkeep, 0.5)
    << ", \"expand\": " << percentile(s.expand, 0.5) << ", \"graph\": " << percentile(s.graph, 0.5)
    << ", \"select\": " << percentile(s.select, 0.5)
    << "}, \"queried_share_median\": " << percentile(s.queried_share, 0.5) << "}";
  return o.str();
}

// A fingerprint of one cycle's decision: mode, sub-goal, tree size, valid sub-goals, utility and path.
std::uint64_t decision_hash(const ip::PlanResult& r) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ c[i]) * 1099511628211ull;
  };
  mix(&r.mode, sizeof r.mode);
  mix(&r.sub_goal, sizeof r.sub_goal);
  mix(&r.tree_size, sizeof r.tree_size);
  mix(&r.valid_subgoals, sizeof r.valid_subgoals);
  mix(&r.terms.utility, sizeof r.terms.utility);
  for (const auto& p : r.path) mix(p.data(), 2 * sizeof(double));
  return h;
}

struct Pass {
  Series series;
  std::vector<std::uint64_t> decisions;  // every cycle's, warm-up included
  int warmup = 0;
};

// The depth frame (z-depth, metres) of a level camera at 0.88 m on the robot: floor returns, and walls
// 2.5 m high wherever the map is blocked; NaN (no return) beyond 5.6 m. Pixel centres follow pinhole.hpp.
constexpr int kDepthH = 60, kDepthW = 80;
constexpr double kHfov = 1.38, kCameraZ = 0.88, kMaxDepth = 5.6, kWallZ = 2.5;

void render_depth(const Map& map, const ip::Pose& robot, std::vector<float>& depth) {
  const double f = 0.5 * kDepthW / std::tan(0.5 * kHfov);
  depth.assign(kDepthH * kDepthW, std::numeric_limits<float>::quiet_NaN());
  for (int u = 0; u < kDepthW; ++u) {
    const double xn = (u + 0.5 - 0.5 * kDepthW) / f;  // camera x / z of the column (x to the right)
    const double bearing = robot.yaw - std::atan(xn), stretch = std::sqrt(1.0 + xn * xn);
    double wall = std::numeric_limits<double>::infinity();  // horizontal distance to the first blocked cell
    for (double d = 0.0; d <= kMaxDepth * stretch; d += 0.5 * kRes) {
      if (!map.free_at(robot.x + d * std::cos(bearing), robot.y + d * std::sin(bearing))) {
        wall = d;
        break;
      }
    }
    for (int v = 0; v < kDepthH; ++v) {
      const double yn = (v + 0.5 - 0.5 * kDepthH) / f;  // camera y / z (y down)
      double z = std::numeric_limits<double>::infinity();
      if (yn > 0) z = kCameraZ / yn;          // the ray meets the floor
      const double at_wall = wall / stretch;  // z-depth of the wall along this column
      if (at_wall < z && kCameraZ - at_wall * yn < kWallZ) z = at_wall;
      if (z <= kMaxDepth) depth[v * kDepthW + u] = static_cast<float>(z);
    }
  }
}

// One planner through the episode-like sequence: grown to the budget, then `cycles` timed cycles.
Pass run_pass(Map map, int max_nodes, int cycles, std::uint64_t seed, bool incremental) {
  const im::Grid2D& grid = map.grid;
  im::ExploredMask explored(grid, 3.0);
  im::VlmScoreMap vlm(grid);
  im::InfoGainMap igm(grid);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(1.0, kSize - 1.0), score(0.2, 0.9);
  std::vector<im::GaussianAnchor> anchors;
  for (int k = 0; k < 40; ++k)
    anchors.push_back({{pos(rng), pos(rng)}, Eigen::Matrix2d::Identity() * 0.4, 0.2 + pos(rng)});
  igm.set_anchors(anchors);
  std::vector<float> depth;
  ip::PlannerConfig cfg;  // defaults (100 samples per cycle, straight edges) at this node budget
  cfg.max_nodes = max_nodes;
  cfg.seed = seed;
  ip::IgvPlanner planner(cfg);
  planner.set_incremental_gains(incremental);
  ip::PlannerInputs in;
  in.grid = &grid;
  in.navigable = map.view();
  in.explored = {explored.data(), grid.height(), grid.width()};
  in.vlm_value = {vlm.value_data(), grid.height(), grid.width()};
  in.igm = &igm;
  in.robot = {10.0, 10.0, 0.0};
  Pass pass;
  const int max_warmup = 20 + 3 * max_nodes / cfg.samples_per_cycle;
  for (int k = 0;; ++k) {
    if (pass.warmup == 0 && (planner.tree().size() >= max_nodes - cfg.samples_per_cycle || k >= max_warmup)) {
      pass.warmup = k;  // this cycle is the first timed one
    }
    if (pass.warmup > 0 && k - pass.warmup >= cycles) break;
    // The frame of this step: M_exp and VLM-SM from the robot's camera, then the IGM's E/S sums (the
    // mapping stage's work, not timed here).
    render_depth(map, in.robot, depth);
    const im::DepthView dv{depth.data(), kDepthH, kDepthW};
    const im::CameraPose camera{in.robot.x, in.robot.y, kCameraZ, in.robot.yaw, 0.0};
    explored.update(dv, camera, kHfov);
    vlm.update(camera, dv, score(rng), kHfov, 5.0);
    igm.refresh(explored, vlm);
    if (k % 10 == 9) {  // a map update: a new obstacle somewhere (exercises cut-and-repair)
      const double x = pos(rng), y = pos(rng);
      if (std::hypot(x - in.robot.x, y - in.robot.y) > 1.0) map.block(x, y, x + 0.3, y + 0.3);
    }
    const double cpu0 = thread_cpu_s();
    const ip::PlanResult r = planner.plan(in);
    const double cpu_ms = 1e3 * (thread_cpu_s() - cpu0);
    pass.decisions.push_back(decision_hash(r));
    if (pass.warmup > 0) record(pass.series, r, cpu_ms);
    // The robot executes a short piece of the prefix (<= 0.25 m per decision step, as in the simulator).
    if (r.prefix.size() >= 2) {
      Eigen::Vector2d next = r.prefix.back();
      const Eigen::Vector2d from = r.prefix.front();
      if ((next - from).norm() > 0.25) next = from + 0.25 * (next - from).normalized();
      if (map.free_at(next.x(), next.y())) {
        in.robot = {next.x(), next.y(), std::atan2(next.y() - from.y(), next.x() - from.x())};
      }
    } else {
      in.robot.yaw = std::remainder(in.robot.yaw + 0.5, 2 * M_PI);  // idle: turn to look around
    }
  }
  return pass;
}

// The default planner and the full-rescoring reference on the same sequence, one after the other (so
// neither evicts the other's tree from the caches); returns the JSON object of one node budget.
std::string run_budget(const Map& map, int max_nodes, int cycles, std::uint64_t seed) {
  const Pass inc = run_pass(map, max_nodes, cycles, seed, true);
  const Pass full = run_pass(map, max_nodes, cycles, seed, false);
  int differing = 0;
  const std::size_t n = std::min(inc.decisions.size(), full.decisions.size());
  for (std::size_t i = 0; i < n; ++i) differing += inc.decisions[i] != full.decisions[i];
  differing += static_cast<int>(std::max(inc.decisions.size(), full.decisions.size()) - n);
  std::ostringstream o;
  o << "{\"max_nodes\": " << max_nodes << ", \"warmup_cycles\": " << inc.warmup << ", \"cycles\": " << cycles
    << ", \"tree_size_median\": " << percentile(inc.series.tree_size, 0.5)
    << ", \"decisions_compared\": " << n << ", \"differing_decisions\": " << differing
    << ",\n      \"incremental\": " << series_json(inc.series)
    << ",\n      \"full_rescoring\": " << series_json(full.series) << "}";
  return o.str();
}

std::vector<int> parse_list(const std::string& s) {
  std::vector<int> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) out.push_back(std::atoi(item.c_str()));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  double ompl_seconds = 10.0;
  std::size_t vertices = 4000;
  int cycles = 200;
  int repeats = 3;
  std::vector<int> budgets{2000, 8000, 32000};
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--ompl-seconds") {
      ompl_seconds = std::atof(argv[i + 1]);
    } else if (flag == "--vertices") {
      vertices = static_cast<std::size_t>(std::atol(argv[i + 1]));
    } else if (flag == "--cycles") {
      cycles = std::atoi(argv[i + 1]);
    } else if (flag == "--repeats") {
      repeats = std::atoi(argv[i + 1]);
    } else if (flag == "--nodes") {
      budgets = parse_list(argv[i + 1]);
    } else {
      std::fprintf(stderr, "bench_planner_core: unknown flag %s\n", flag.c_str());
      return 2;
    }
  }
  const Map map = make_map(42);
  std::printf("{\n  \"map\": {\"size_m\": %.1f, \"resolution\": %.2f, \"navigable_fraction\": %.3f},\n",
              kSize, kRes,
              std::count(map.nav.begin(), map.nav.end(), 1) / static_cast<double>(map.nav.size()));
  std::printf("  \"throughput\": [\n");
  for (int rep = 0; rep < repeats; ++rep) {
    const GrowthRun def = run_ompl(map, vertices, ompl_seconds, false, 100 + rep);
    const GrowthRun matched = run_ompl(map, vertices, ompl_seconds, true, 100 + rep);
    const GrowthRun straight = run_ours(map, vertices, 0.0, 200 + rep);
    const GrowthRun dubins = run_ours(map, vertices, 0.2, 300 + rep);
    std::printf(
        "    {\"ompl_default\": %s,\n     \"ompl_matched\": %s,\n     \"ours_r2\": %s,\n     "
        "\"ours_dubins\": %s}%s\n",
        growth_json(def).c_str(), growth_json(matched).c_str(), growth_json(straight).c_str(),
        growth_json(dubins).c_str(), rep + 1 < repeats ? "," : "");
  }
  std::printf("  ],\n  \"cycles\": [\n");
  for (std::size_t b = 0; b < budgets.size(); ++b) {
    std::printf("    %s%s\n", run_budget(map, budgets[b], cycles, 7).c_str(),
                b + 1 < budgets.size() ? "," : "");
    std::fflush(stdout);
  }
  std::printf("  ]\n}\n");
  return 0;
}
