#pragma once
// IGV-RRT (paper Sec. II-C): one plan() call per decision step.
//
// A cycle: check the inputs; cut/repair tree edges that the map update blocked; stuck check
// (eq. 13); move the root to the robot (RT-RRT*) and rewire from it; prune to the node budget;
// expand with mixture samples (RRT* insertion + rewiring); add the new vertices to the global graph;
// score the tree nodes (eq. 10) and pick the sub-goal with hysteresis; fall back to the global graph
// when fewer than min_valid_subgoals valid local sub-goals exist. With no tree node to go to and no
// region either (the map has closed around the robot), the eq. (13) escape starts at once. An escape's
// escape_cycles count only the calls facing rho* (plus at most 6 calls turning toward it); one that ends
// where it started marks its sector as tried, and later escapes from within escape_distance of that spot
// choose among the other sectors.
//
// Documented behaviour on awkward inputs:
//  - non-finite robot pose, robot outside the grid, missing/mis-shaped layers -> std::invalid_argument;
//  - the robot's cell is not navigable (inside an obstacle or its inflation) -> mode kEscape along the
//    least occupied sector, the tree is kept as it is (no edge can leave a blocked cell);
//  - an all-blocked map (nothing navigable) is the same case; a grid without any obstacle is fine;
//  - the grid geometry changes between calls -> the tree and graph restart on the new grid.
#include <Eigen/Core>
#include <vector>

#include "igv/planning/escape.hpp"
#include "igv/planning/global_graph.hpp"
#include "igv/planning/planner_config.hpp"
#include "igv/planning/planner_types.hpp"
#include "igv/planning/rrt_tree.hpp"
#include "igv/planning/sampler.hpp"
#include "igv/planning/utility.hpp"

namespace igv::planning {

class IgvPlanner {
 public:
  explicit IgvPlanner(const PlannerConfig& config);

  PlanResult plan(const PlannerInputs& in);
  // Forget the tree, the graph, the sub-goal and the stuck history.
  void reset();
  // Whether E(v), S(v) are kept across cycles (GainCache, default) or every candidate is re-queried each
  // cycle. The results are the same either way; the switch exists for the tests and benchmarks that
  // check and time the incremental scoring against the full one.
  void set_incremental_gains(bool on);
  bool incremental_gains() const { return incremental_gains_; }

  const PlannerConfig& config() const { return config_; }
  const RrtTree& tree() const { return tree_; }
  const GlobalGraph& graph() const { return graph_; }
  int cycles() const { return cycles_; }

 private:
  struct Remembered {
    int id = -1;
    std::uint32_t generation = 0;
  };
  struct RegionChoice {
    bool found = false;
    int gateway = -1;
    Eigen::Vector2d centroid{0, 0};
  };

  void check_inputs(const PlannerInputs& in) const;
  void maintain_tree(const PlannerInputs& in, const EdgeChecker& checker, PlanResult& out);
  int revalidate_changed(const PlannerInputs& in, const EdgeChecker& checker);
  void update_graph(const PlannerInputs& in, const std::vector<int>& new_nodes, const EdgeChecker& checker);
  std::vector<char> protected_nodes() const;
  bool choose_local(const PlannerInputs& in, PlanResult& out);
  bool choose_global(const PlannerInputs& in, const EdgeChecker& checker, PlanResult& out);
  RegionChoice best_region(const PlannerInputs& in, const std::vector<double>& dist) const;
  void start_escape(const Pose& robot);
  void escape_step(const PlannerInputs& in, PlanResult& out);
  void escape(const PlannerInputs& in, PlanResult& out);
  void forget_failed_sectors(const Eigen::Vector2d& robot);
  void tree_path(int id, PlanResult& out) const;
  void finish_path(PlanResult& out) const;

  PlannerConfig config_;
  RrtTree tree_;
  GlobalGraph graph_;
  MixtureSampler sampler_;
  StuckDetector stuck_;
  std::vector<std::uint8_t> previous_navigable_;
  Remembered subgoal_;
  int robot_vertex_ = -1;
  int fallback_gateway_ = -1;
  std::vector<char> spent_gateways_;  // reached without finding local sub-goals: not chosen again
  int escape_left_ = 0;
  int escape_sector_ = -1;
  int escape_age_ = 0;                  // plan() calls since the escape started
  Eigen::Vector2d escape_start_{0, 0};  // where it started: an escape that ends near it failed
  unsigned failed_sectors_ = 0;         // bit i: an escape along sector i from here did not move the robot
  Eigen::Vector2d trapped_at_{0, 0};    // where the first of those failed escapes started
  int cycles_ = 0;
  // Scratch reused across cycles.
  GainCache gains_;  // E(v), S(v) of the tree nodes, kept while the map leaves them unchanged
  bool incremental_gains_ = true;
  std::vector<int> candidate_ids_;
  std::vector<NodeKey> candidate_keys_;
  std::vector<Eigen::Vector2d> candidate_points_;
  std::vector<UtilityTerms> candidate_terms_;
  std::vector<double> candidate_costs_;  // tree path length robot -> candidate (travel cost)
};

const char* to_string(PlanMode mode);

}  // namespace igv::planning
