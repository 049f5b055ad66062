#pragma once
// Parameters of the IGV-RRT planner. Lengths in metres, angles in radians.
//
// IGV_PLANNER_CONFIG_FIELDS is the one list of the parameters: X(type, name, default, description) per
// field, in declaration order. The struct's members, the Python binding (attributes and
// PlannerConfig.fields()) and the pydantic model igv.planning.planner_config.PlannerConfig are all
// generated from it, so a parameter is added here and nowhere else. The value constraints live in
// validate(). Comments inside the list are /* */: a // comment would swallow the line continuation.
#include <cstdint>

// clang-format off
#define IGV_PLANNER_CONFIG_FIELDS(X)                                                                          \
  /* --- tree (RRT* / RT-RRT*) --- */                                                                         \
  X(int, max_nodes, 2000, "node budget, root included")                                                       \
  /* A count rather than a time budget, so runs are reproducible. */                                          \
  X(int, samples_per_cycle, 100, "expansion attempts per plan() call")                                        \
  X(double, step_size, 0.5, "longest new edge")                                                               \
  X(double, rewire_radius, 1.0, "RRT* neighbourhood; also the spatial-hash bucket size")                      \
  X(int, max_neighbors, 20, "at most this many nearest nodes of the neighbourhood are considered")            \
  /* 0 since the robot turns in place: with 0.2 the Dubins edges drew loops of about a metre                  \
     (48 train episodes: SPL 35.0 -> 40.3). */                                                                \
  X(double, turning_radius, 0.0, "Dubins minimum turning radius; 0 = straight edges, turn in place")          \
  X(double, local_radius, 5.0, "half-size of the square sampling window around the robot; 0 = whole map")     \
  X(int, repair_budget, 400, "reconnection attempts per cycle for cut branches")                              \
  X(int, root_rewire_budget, 150, "RT-RRT* root-queue rewiring checks per cycle")                             \
  X(double, prune_fraction, 0.1, "share of the node budget freed when the tree is full")                      \
  /* --- expansion sampling mixture (normalised over the components that have mass) --- */                   \
  X(double, w_igm, 0.3, "sampling weight of the information gain map")                                        \
  X(double, w_vlm, 0.25, "sampling weight of the VLM score map")                                              \
  X(double, w_frontier, 0.25, "sampling weight of the frontier cells")                                        \
  X(double, w_uniform, 0.2, "sampling weight of the uniform component")                                       \
  X(std::uint64_t, seed, 0, "sampler seed")                                                                   \
  /* --- utility, eq. (10) --- */                                                                             \
  X(double, lambda_d, 0.2, "directional bias toward the IGM mode (weak)")                                     \
  X(double, lambda_e, 0.3, "weight of the prior information gain E(v)")                                       \
  /* Trusted more than the prior, which may be stale. */                                                      \
  X(double, lambda_s, 0.5, "weight of the online VLM evidence S(v)")                                          \
  X(bool, use_distance, true, "use the distance term of eq. (10)")                                            \
  X(bool, use_entropy, true, "use the entropy gain term of eq. (10)")                                         \
  X(bool, use_semantic, true, "use the semantic support term of eq. (10)")                                    \
  X(bool, use_gating, true, "use the 1[v not in M_exp] gating factor")                                        \
  X(double, gain_radius, 0.5, "radius of the disc Omega(v)")                                                  \
  /* Travel cost, not in the paper: U(v) -= lambda_c c(v) / max c over the candidates, c(v) = the tree's      \
     path length from the robot. 0 keeps eq. (10) as written (the benchmark's setting; docs/results.md). */   \
  X(double, lambda_c, 0.0, "travel-cost weight (not in the paper; 0 = eq. (10) as written)")                  \
  /* --- sub-goal --- */                                                                                      \
  X(double, hysteresis_margin, 0.05, "a new sub-goal must beat the kept one by this much utility")            \
  X(double, min_subgoal_distance, 0.3, "nodes closer to the robot are not sub-goals (reached)")               \
  X(double, prefix_length, 0.5, "executed part of the path")                                                  \
  X(double, waypoint_spacing, 0.1, "path sampling step")                                                      \
  /* --- global graph and region fallback --- */                                                             \
  X(int, min_valid_subgoals, 3, "fewer valid local sub-goals -> region-level fallback")                       \
  X(double, min_subgoal_gain, 1e-3, "E + S above this makes an unexplored node a valid sub-goal")             \
  X(double, graph_spacing, 0.4, "historical vertices closer than this are merged")                            \
  X(double, region_size, 2.0, "side of a fallback region")                                                    \
  /* --- stuck detection and escape, eq. (13) --- */                                                          \
  X(int, stuck_window, 15, "plan() calls over which the displacement is measured")                            \
  X(double, stuck_displacement, 0.2, "displacement over the window below this = stuck")                       \
  X(double, escape_radius, 1.0, "sector counting radius")                                                     \
  X(double, escape_distance, 0.6, "length of the escape motion")                                              \
  X(int, escape_cycles, 4, "plan() calls spent escaping before normal planning resumes")
// clang-format on

namespace igv::planning {

struct PlannerConfig {
  // Members come only from the list (planner_config.cpp checks that no other member was added).
#define IGV_PLANNER_CONFIG_MEMBER(type, name, value, description) type name = value;
  IGV_PLANNER_CONFIG_FIELDS(IGV_PLANNER_CONFIG_MEMBER)
#undef IGV_PLANNER_CONFIG_MEMBER

  // Throws std::invalid_argument naming the first bad field and its value.
  void validate() const;
};

}  // namespace igv::planning
