#pragma once
// The node utility of eq. (10):
//   U(v) = λ_d (1 - D(v)) + 1[v ∉ M_exp] (λ_e Ê(v) + λ_s Ŝ(v))
// E(v), S(v) are the IGM disc sums of eqs. (11)-(12) over Ω(v) = disc of gain_radius. Ê, Ŝ divide by
// the largest value among the candidates the gain terms apply to (the unexplored ones when gating is
// on), so they lie in [0, 1] and a candidate without gain stays at 0. D(v) is the distance to the
// IGM's best unexplored mode divided by the largest such distance among the candidates (D = 1 when
// there is no mode, which switches the term off). Switches: use_distance, use_entropy, use_semantic,
// use_gating (false = the indicator is always 1, the "w/o M_exp" ablation). Gated candidates are not
// queried (their gains cannot change U): their raw_entropy / raw_semantic are reported as 0.
#include <Eigen/Core>
#include <vector>

#include "igv/planning/planner_config.hpp"
#include "igv/planning/planner_types.hpp"

namespace igv::planning {

// Scores every candidate position; `out` gets one UtilityTerms per point.
void score_candidates(const PlannerConfig& config, const PlannerInputs& in,
                      const std::vector<Eigen::Vector2d>& points, std::vector<UtilityTerms>& out);

// Subtracts λ_c c(v) / max(c) from each candidate's utility, c = path cost from the robot (no-op for
// λ_c = 0 or when every cost is 0). Costs must be finite and >= 0, one per scored candidate.
void discount_travel_cost(const PlannerConfig& config, const std::vector<double>& costs,
                          std::vector<UtilityTerms>& terms);

// Whether a scored candidate counts as a valid local sub-goal: unexplored and, when a gain term
// is active, with E + S above min_subgoal_gain (drives the global fallback).
bool is_valid_subgoal(const PlannerConfig& config, const UtilityTerms& terms);

}  // namespace igv::planning
