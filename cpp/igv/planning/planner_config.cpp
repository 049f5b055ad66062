#include "igv/planning/planner_config.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::planning {
namespace {

void require(bool ok, const char* field, const char* expected, double value) {
  if (!ok) {
    throw std::invalid_argument(std::string("PlannerConfig.") + field + " must be " + expected + ", got " +
                                std::to_string(value));
  }
}

bool finite(double v) { return std::isfinite(v); }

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
