#include "igv/planning/utility.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "igv/mapping/info_gain_map.hpp"

namespace igv::planning {

void score_candidates(const PlannerConfig& cfg, const PlannerInputs& in,
                      const std::vector<Eigen::Vector2d>& points, std::vector<UtilityTerms>& out) {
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
    // Query in row-major cell order: consecutive discs then read neighbouring rows of the IGM's prefix
    // sums (a few MB for a 20 m map), which keeps the batch cache-friendly.
    // Gated nodes are skipped: their gain terms are suppressed, so E and S would not change U.
    std::vector<std::pair<std::size_t, std::size_t>> order;
    order.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      if (out[i].gated) continue;
      const Cell c = g.world_to_cell(points[i].x(), points[i].y());
      order.push_back({static_cast<std::size_t>(std::max(0, c.row)) * g.width() + std::max(0, c.col), i});
    }
    std::sort(order.begin(), order.end());
    const std::size_t m = order.size();
    std::vector<double> xy(2 * m), e_sorted(m), s_sorted(m);
    for (std::size_t k = 0; k < m; ++k) {
      xy[2 * k] = points[order[k].second].x();
      xy[2 * k + 1] = points[order[k].second].y();
    }
    if (m > 0) in.igm->query(xy.data(), m, cfg.gain_radius, e_sorted.data(), s_sorted.data());
    for (std::size_t k = 0; k < m; ++k) {
      entropy[order[k].second] = e_sorted[k];
      semantic[order[k].second] = s_sorted[k];
    }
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
      u += (cfg.use_entropy ? cfg.lambda_e * t.entropy : 0.0) +
           (cfg.use_semantic ? cfg.lambda_s * t.semantic : 0.0);
    }
    t.utility = u;
  }
}

void discount_travel_cost(const PlannerConfig& cfg, const std::vector<double>& costs,
                          std::vector<UtilityTerms>& terms) {
  if (costs.size() != terms.size()) {
    throw std::invalid_argument("discount_travel_cost: " + std::to_string(costs.size()) + " costs for " +
                                std::to_string(terms.size()) + " candidates");
  }
  if (cfg.lambda_c <= 0.0) return;
  double max_cost = 0.0;
  for (double c : costs) max_cost = std::max(max_cost, c);
  if (max_cost <= 0.0) return;
  for (std::size_t i = 0; i < terms.size(); ++i) terms[i].utility -= cfg.lambda_c * costs[i] / max_cost;
}

bool is_valid_subgoal(const PlannerConfig& cfg, const UtilityTerms& t) {
  if (t.explored) return false;
  if (!cfg.use_entropy && !cfg.use_semantic) return true;
  const double gain = (cfg.use_entropy ? t.raw_entropy : 0.0) + (cfg.use_semantic ? t.raw_semantic : 0.0);
  return gain > cfg.min_subgoal_gain;
}

}  // namespace igv::planning
