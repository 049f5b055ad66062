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
#include <cstdint>
#include <vector>

#include "igv/planning/planner_config.hpp"
#include "igv/planning/planner_types.hpp"

namespace igv::planning {

// A tree node as the gain cache knows it: its slot and the slot's generation (a reused slot is a new node).
struct NodeKey {
  int id = -1;
  std::uint32_t generation = 0;
};

// E(v), S(v) (eqs. 11-12) of tree nodes kept across planning cycles, so that a cycle queries the IGM only
// for nodes whose disc sums may have changed. Exact: a kept value is bit for bit what a fresh query would
// return, so the utilities, the sub-goal and the tree are those of a full rescoring.
//
// Why that holds: InfoGainMap::query builds each row's part of a disc from running sums of the summands
// (1 - M_exp) H and (1 - M_exp) V_t along the row, which start at the row's column 0 (info_gain_map.hpp).
// A disc's value therefore depends only on the summands of its rows up to its last column, and is
// unchanged, bit for bit, while none of those changed (the tests check it against fresh queries). update()
// compares the summands (from this cycle's explored and vlm_value layers and the IGM's entropy field) with a
// copy of the previous call's, over the rows and columns the kept values depend on, and drops every value
// whose rows have a change at or left of its disc's last column (with a margin of one cell each way). A
// change to the right of a disc, or in other rows, keeps it. Values that the last scoring did not use are
// dropped too, which keeps the compared region to the local window. This needs the IGM refreshed with the
// same M_exp and V_t as the layers given to plan() (PlannerInputs' contract); without an explored or
// vlm_value layer the cache is off and every candidate is queried.
class GainCache {
 public:
  // Once per cycle, before score_candidates: finds the changed summands and drops the values they affect.
  // A new IGM object, grid or gain radius drops everything.
  void update(const PlannerConfig& config, const PlannerInputs& in);
  void clear();
  bool enabled() const { return enabled_; }
  // The kept E, S of a node; false when there is none (new node, or dropped by update()).
  bool find(const NodeKey& key, double& entropy, double& semantic);
  void store(const NodeKey& key, const Eigen::Vector2d& point, double entropy, double semantic);

 private:
  struct Entry {
    std::uint32_t generation = 0;
    std::uint32_t stamp = 0;  // the update() round that last used it
    bool valid = false;
    int row = 0, col = 0;  // the cell of the node's position (may lie outside the grid)
    double entropy = 0.0, semantic = 0.0;
  };
  bool enabled_ = false;
  const mapping::InfoGainMap* igm_ = nullptr;
  Grid2D grid_{0, 0, 1, 1, 1};
  double radius_ = 0.0;
  int reach_ = 0;  // cells: a disc spans at most rows row +- reach_ and columns up to col + reach_
  std::uint32_t stamp_ = 1;
  // The copy of the summand inputs at the last update(), up to date over rows [row0_, row1_] and
  // columns [0, col1_] only.
  int row0_ = 0, row1_ = -1, col1_ = -1;
  std::vector<std::uint8_t> explored_;
  std::vector<float> value_;
  std::vector<double> entropy_;
  std::vector<int> first_change_;  // per row: first column whose summand changed this cycle (width = none)
  std::vector<int> band_change_;   // per row: min of first_change_ over rows row +- reach_
  std::vector<Entry> entries_;     // by node id
};

// Scores every candidate position; `out` gets one UtilityTerms per point. Returns how many points were
// queried on the IGM (the ungated ones, when the IGM and a gain term are on).
std::size_t score_candidates(const PlannerConfig& config, const PlannerInputs& in,
                             const std::vector<Eigen::Vector2d>& points, std::vector<UtilityTerms>& out);
// The same scores, with E and S of the nodes `keys` (one per point) taken from `cache` where it keeps
// them (update() it first); the others are queried and stored. Returns how many points were queried.
std::size_t score_candidates(const PlannerConfig& config, const PlannerInputs& in,
                             const std::vector<Eigen::Vector2d>& points, const std::vector<NodeKey>& keys,
                             GainCache& cache, std::vector<UtilityTerms>& out);

// Subtracts λ_c c(v) / max(c) from each candidate's utility, c = path cost from the robot (no-op for
// λ_c = 0 or when every cost is 0). Costs must be finite and >= 0, one per scored candidate.
void discount_travel_cost(const PlannerConfig& config, const std::vector<double>& costs,
                          std::vector<UtilityTerms>& terms);

// Whether a scored candidate counts as a valid local sub-goal: unexplored and, when a gain term
// is active, with E + S above min_subgoal_gain (drives the global fallback).
bool is_valid_subgoal(const PlannerConfig& config, const UtilityTerms& terms);

}  // namespace igv::planning
