#include "igv/planning/utility.hpp"

#include <algorithm>
#include <cmath>

#include "igv/mapping/info_gain_map.hpp"

namespace igv::planning {

void score_candidates(const PlannerConfig& cfg, const PlannerInputs& in, const std::vector<Eigen::Vector2d>& points,
                      std::vector<UtilityTerms>& out) {
  const std::size_t n = points.size();
  out.assign(n, UtilityTerms{});
  if (n == 0) return;
  const Grid2D& g = *in.grid;
  for (std::size_t i = 0; i < n; ++i) {
    const Cell c = g.world_to_cell(points[i].x(), points[i].y());
    out[i].explored = !in.explored.empty() && g.contains(c.row, c.col) && in.explored.at(c.row, c.col) != 0;
    out[i].gated = cfg.use_gating && out[i].explored;
  }

  // eqs. (11)-(12): one batched IGM query for all candidates.
  std::vector<double> entropy(n, 0.0), semantic(n, 0.0);
  if (in.igm != nullptr && (cfg.use_entropy || cfg.use_semantic)) {
    in.igm->query(points.front().data(), n, cfg.gain_radius, entropy.data(), semantic.data());
  }
  double max_e = 0, max_s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    out[i].raw_entropy = entropy[i];
    out[i].raw_semantic = semantic[i];
    if (out[i].gated) continue;
    max_e = std::max(max_e, entropy[i]);
    max_s = std::max(max_s, semantic[i]);
  }

  // D(v): distance to the best unexplored mode, normalised by the farthest candidate.
  const auto mode = in.igm != nullptr ? in.igm->best_unexplored_mode() : std::nullopt;
  double max_d = 0;
  if (mode) {
    for (const auto& p : points) max_d = std::max(max_d, (p - *mode).norm());
  }

  for (std::size_t i = 0; i < n; ++i) {
    UtilityTerms& t = out[i];
    t.entropy = max_e > 0 ? entropy[i] / max_e : 0.0;
    t.semantic = max_s > 0 ? semantic[i] / max_s : 0.0;
    t.distance = mode && max_d > 0 ? (points[i] - *mode).norm() / max_d : (mode ? 0.0 : 1.0);
    double u = cfg.use_distance ? cfg.lambda_d * (1.0 - t.distance) : 0.0;
    if (!t.gated) {  // eq. (10): the indicator 1[v ∉ M_exp]
      u += (cfg.use_entropy ? cfg.lambda_e * t.entropy : 0.0) + (cfg.use_semantic ? cfg.lambda_s * t.semantic : 0.0);
    }
    t.utility = u;
  }
}

bool is_valid_subgoal(const PlannerConfig& cfg, const UtilityTerms& t) {
  if (t.explored) return false;
  if (!cfg.use_entropy && !cfg.use_semantic) return true;
  const double gain = (cfg.use_entropy ? t.raw_entropy : 0.0) + (cfg.use_semantic ? t.raw_semantic : 0.0);
  return gain > cfg.min_subgoal_gain;
}

}  // namespace igv::planning
