#include "igv/planning/planner_config.hpp"

#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace igv::planning {
namespace {

void require(bool ok, const char* field, const char* expected, double value) {
  if (!ok) {
    std::ostringstream message;  // shortest form: "got 1", "got 0.4", "got nan"
    message << "PlannerConfig." << field << " must be " << expected << ", got " << value;
    throw std::invalid_argument(message.str());
  }
}

bool finite(double v) { return std::isfinite(v); }

// Counts an aggregate's members: T{a1, ..., aN} compiles for every N up to the member count.
struct AnyValue {
  template <typename T>
  operator T() const;  // NOLINT(google-explicit-constructor): converts to each member's type
};

template <typename T, typename... A>
auto brace_initialisable(int) -> decltype(T{std::declval<A>()...}, std::true_type{});
template <typename T, typename... A>
std::false_type brace_initialisable(...);

template <typename T, typename... A>
constexpr std::size_t member_count() {
  if constexpr (decltype(brace_initialisable<T, A..., AnyValue>(0))::value) {
    return member_count<T, A..., AnyValue>();
  } else {
    return sizeof...(A);
  }
}

#define IGV_PLANNER_CONFIG_COUNT(type, name, value, description) +1
constexpr std::size_t kListedFields = 0 IGV_PLANNER_CONFIG_FIELDS(IGV_PLANNER_CONFIG_COUNT);
#undef IGV_PLANNER_CONFIG_COUNT

// The bindings and the Python model see only the listed fields; a member added beside the list would be
// invisible to them.
static_assert(std::is_aggregate_v<PlannerConfig> && member_count<PlannerConfig>() == kListedFields,
              "declare PlannerConfig members in IGV_PLANNER_CONFIG_FIELDS only");

}  // namespace

void PlannerConfig::validate() const {
  require(max_nodes >= 2, "max_nodes", ">= 2 (the root and one node)", max_nodes);
  require(samples_per_cycle >= 0, "samples_per_cycle", ">= 0", samples_per_cycle);
  require(finite(step_size) && step_size > 0, "step_size", "> 0", step_size);
  require(finite(rewire_radius) && rewire_radius >= step_size, "rewire_radius", ">= step_size",
          rewire_radius);
  require(max_neighbors >= 1, "max_neighbors", ">= 1", max_neighbors);
  require(finite(turning_radius) && turning_radius >= 0, "turning_radius", ">= 0", turning_radius);
  require(finite(local_radius) && local_radius >= 0, "local_radius", ">= 0", local_radius);
  require(repair_budget >= 0, "repair_budget", ">= 0", repair_budget);
  require(root_rewire_budget >= 0, "root_rewire_budget", ">= 0", root_rewire_budget);
  require(finite(prune_fraction) && prune_fraction > 0 && prune_fraction < 1, "prune_fraction", "in (0, 1)",
          prune_fraction);
  for (auto [name, w] :
       {std::pair{"w_igm", w_igm}, std::pair{"w_vlm", w_vlm}, std::pair{"w_frontier", w_frontier},
        std::pair{"w_uniform", w_uniform}, std::pair{"lambda_d", lambda_d}, std::pair{"lambda_e", lambda_e},
        std::pair{"lambda_s", lambda_s}, std::pair{"lambda_c", lambda_c}}) {
    require(finite(w) && w >= 0, name, "finite and >= 0", w);
  }
  require(w_igm + w_vlm + w_frontier + w_uniform > 0, "w_igm + w_vlm + w_frontier + w_uniform", "> 0",
          w_igm + w_vlm + w_frontier + w_uniform);
  require(finite(gain_radius) && gain_radius > 0, "gain_radius", "> 0", gain_radius);
  require(finite(hysteresis_margin) && hysteresis_margin >= 0, "hysteresis_margin", ">= 0",
          hysteresis_margin);
  require(finite(min_subgoal_distance) && min_subgoal_distance >= 0, "min_subgoal_distance", ">= 0",
          min_subgoal_distance);
  require(finite(prefix_length) && prefix_length > 0, "prefix_length", "> 0", prefix_length);
  require(finite(waypoint_spacing) && waypoint_spacing > 0, "waypoint_spacing", "> 0", waypoint_spacing);
  require(min_valid_subgoals >= 0, "min_valid_subgoals", ">= 0", min_valid_subgoals);
  require(finite(min_subgoal_gain) && min_subgoal_gain >= 0, "min_subgoal_gain", ">= 0", min_subgoal_gain);
  require(finite(graph_spacing) && graph_spacing > 0, "graph_spacing", "> 0", graph_spacing);
  require(finite(region_size) && region_size > 0, "region_size", "> 0", region_size);
  require(stuck_window >= 2, "stuck_window", ">= 2", stuck_window);
  require(finite(stuck_displacement) && stuck_displacement >= 0, "stuck_displacement", ">= 0",
          stuck_displacement);
  require(finite(escape_radius) && escape_radius > 0, "escape_radius", "> 0", escape_radius);
  require(finite(escape_distance) && escape_distance > 0, "escape_distance", "> 0", escape_distance);
  require(escape_cycles >= 1, "escape_cycles", ">= 1", escape_cycles);
}

}  // namespace igv::planning
