#pragma once
// Parameters of the IGV-RRT planner. Lengths in metres, angles in radians.
#include <cstdint>

namespace igv::planning {

struct PlannerConfig {
  // --- tree (RRT* / RT-RRT*) ---
  int max_nodes = 2000;          // node budget (root included); >= 2
  int samples_per_cycle = 100;   // expansion attempts per plan() call (a count, so runs are reproducible)
  double step_size = 0.5;        // longest new edge
  double rewire_radius = 1.0;    // RRT* neighbourhood; also the spatial-hash bucket size
  int max_neighbors = 20;        // at most this many nearest nodes in the neighbourhood are considered
  // Dubins minimum turning radius; 0 = straight edges, turn in place. 0 since the robot turns in place:
  // with 0.2 the Dubins edges drew loops of about a metre (48 train episodes: SPL 35.0 -> 40.3).
  double turning_radius = 0.0;
  double local_radius = 5.0;     // half-size of the square sampling window around the robot; 0 = whole map
  int repair_budget = 400;       // reconnection attempts per cycle for cut branches
  int root_rewire_budget = 150;  // RT-RRT* root-queue rewiring checks per cycle
  double prune_fraction = 0.1;   // share of the budget freed when the tree is full

  // --- expansion sampling mixture (normalised over the components that have mass) ---
  double w_igm = 0.3;
  double w_vlm = 0.25;
  double w_frontier = 0.25;
  double w_uniform = 0.2;
  std::uint64_t seed = 0;

  // --- utility, eq. (10) ---
  double lambda_d = 0.2;  // directional bias toward the IGM mode (weak)
  double lambda_e = 0.3;  // prior information gain
  double lambda_s = 0.5;  // online VLM evidence (trusted more than the possibly stale prior)
  bool use_distance = true;
  bool use_entropy = true;
  bool use_semantic = true;
  bool use_gating = true;    // the 1[v ∉ M_exp] factor
  double gain_radius = 0.5;  // radius of Ω(v)
  // Travel cost, not in the paper: U(v) -= λ_c c(v) / max c over the candidates, c(v) = the tree's path
  // length from the robot. 0 keeps eq. (10) as written (the benchmark's setting; docs/results.md).
  double lambda_c = 0.0;

  // --- sub-goal ---
  double hysteresis_margin = 0.05;    // a new sub-goal must beat the kept one by this much utility
  double min_subgoal_distance = 0.3;  // nodes closer to the robot are not sub-goals (reached)
  double prefix_length = 0.5;         // executed part of the path
  double waypoint_spacing = 0.1;      // path sampling

  // --- global graph and region fallback ---
  int min_valid_subgoals = 3;      // fewer valid local sub-goals -> region-level fallback
  double min_subgoal_gain = 1e-3;  // E + S above this makes an unexplored node a valid sub-goal
  double graph_spacing = 0.4;      // historical vertices closer than this are merged
  double region_size = 2.0;        // side of a fallback region

  // --- stuck detection and escape, eq. (13) ---
  int stuck_window = 15;            // plan() calls
  double stuck_displacement = 0.2;  // displacement over the window below this = stuck
  double escape_radius = 1.0;       // sector counting radius
  double escape_distance = 0.6;     // length of the escape motion
  int escape_cycles = 4;            // plan() calls spent escaping before normal planning resumes

  // Throws std::invalid_argument naming the first bad field and its value.
  void validate() const;
};

}  // namespace igv::planning
