#pragma once
// Per-cycle inputs and outputs of the IGV-RRT planner (paper Sec. II-C).
//
// The planner never copies a whole map: every layer arrives as a non-owning
// GridView on the shared Grid2D, valid for the duration of one plan() call.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "igv/mapping/grid2d.hpp"

namespace igv::mapping {
class InfoGainMap;
}

namespace igv::planning {

using mapping::Cell;
using mapping::Grid2D;

// A planar pose: z-up world, yaw CCW from +x (the convention of mapping/pinhole.hpp).
struct Pose {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
  Eigen::Vector2d xy() const { return {x, y}; }
};

// A read-only, row-major (height, width) view of one layer on the shared grid.
// An empty view (data == nullptr) means "layer not provided".
template <typename T>
struct GridView {
  const T* data = nullptr;
  int height = 0;
  int width = 0;

  bool empty() const { return data == nullptr; }
  T at(int row, int col) const { return data[static_cast<std::size_t>(row) * width + col]; }
  T at(std::size_t index) const { return data[index]; }
};

// Everything one planning cycle reads. Layers are views on `grid` (shapes must equal its shape)
// and are only read during plan().
struct PlannerInputs {
  const Grid2D* grid = nullptr;
  // 1 = the robot centre may be here (free and clear of the robot radius). Unknown cells are 0:
  // edges never enter unknown space; samples may lie there (they only set the steering direction).
  GridView<std::uint8_t> navigable;
  GridView<std::uint8_t> explored;  // M_exp; empty = nothing explored yet
  GridView<std::int8_t> occupancy;  // -1 unknown, 0 free, 1 occupied; empty = use !navigable
  GridView<float> vlm_value;        // VLM-SM V_t; empty = no VLM sampling or region evidence
  // The IGM: E(v), S(v) (eqs. 11-12), its mass (sampling, regions) and best unexplored mode (D in
  // eq. 10). Refresh it with the same M_exp and V_t before plan(). nullptr or no anchors: E = 0, S = 0,
  // no IGM sampling, D = 1.
  const mapping::InfoGainMap* igm = nullptr;
  std::vector<Cell> frontiers;  // frontier cells (free next to unknown)
  Pose robot;
};

enum class PlanMode : std::uint8_t {
  kIdle = 0,            // no sub-goal; plan() escapes instead (kept for policies that report it)
  kLocal = 1,           // argmax of eq. 10 over the tree
  kGlobalFallback = 2,  // region-level guidance along the global graph
  kEscape = 3,          // eq. 13 escape motion
};

// The eq. (10) terms of one node, as used for the sub-goal decision.
struct UtilityTerms {
  double utility = 0.0;       // U_final
  double distance = 1.0;      // D(v) in [0, 1]
  double entropy = 0.0;       // Ê(v) in [0, 1]
  double semantic = 0.0;      // Ŝ(v) in [0, 1]
  double raw_entropy = 0.0;   // E(v), eq. 11
  double raw_semantic = 0.0;  // S(v), eq. 12
  bool explored = false;      // v ∈ M_exp
  bool gated = false;         // the gain terms were suppressed (explored and gating on)
};

struct PlanResult {
  PlanMode mode = PlanMode::kIdle;
  Pose sub_goal;
  std::vector<Eigen::Vector2d> path;    // robot -> sub-goal, sampled along the edges
  std::vector<Eigen::Vector2d> prefix;  // the first `prefix_length` metres of path: what to execute
  UtilityTerms terms;                   // of the chosen node (local mode)
  int tree_size = 0;
  int graph_vertices = 0;
  int valid_subgoals = 0;
  int gain_queries = 0;  // IGM disc queries (eqs. 11-12) this cycle; the other candidates reused kept values
  int escape_sector = -1;              // eq. 13 ρ* index (0 = +x, CCW by 45°), -1 unless escaping
  std::array<int, 8> sector_counts{};  // N_obs(ρ_i) when escaping
  double cycle_ms = 0.0;
  // Where the cycle's time went: tree upkeep (cut/repair, root move, root rewiring, pruning),
  // expansion (sampling tables + RRT* insertions), global graph update, selection (eq. 10 scoring,
  // sub-goal, fallback, escape, path extraction).
  double upkeep_ms = 0.0;
  double expand_ms = 0.0;
  double graph_ms = 0.0;
  double select_ms = 0.0;
};

}  // namespace igv::planning
