#include "igv/planning/utility.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "igv/mapping/info_gain_map.hpp"

namespace igv::planning {

namespace {

constexpr double kWindowMargin = 0.5;  // m: more than a decision step's move (0.25 m in the simulator)

template <typename T>
bool same_bits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

// The eq. (10) terms from the raw E, S of every candidate (0 for gated ones).
void finish_terms(const PlannerConfig& cfg, const PlannerInputs& in,
                  const std::vector<Eigen::Vector2d>& points, const std::vector<double>& entropy,
                  const std::vector<double>& semantic, std::vector<UtilityTerms>& out) {
  const std::size_t n = points.size();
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

// Scores with E, S from `cache` where it has them; `keys` is null for a full rescoring.
std::size_t score(const PlannerConfig& cfg, const PlannerInputs& in,
                  const std::vector<Eigen::Vector2d>& points, const std::vector<NodeKey>* keys,
                  GainCache* cache, std::vector<UtilityTerms>& out) {
  const std::size_t n = points.size();
  out.assign(n, UtilityTerms{});
  if (n == 0) return 0;
  const Grid2D& g = *in.grid;
  for (std::size_t i = 0; i < n; ++i) {
    const Cell c = g.world_to_cell(points[i].x(), points[i].y());
    out[i].explored = !in.explored.empty() && g.contains(c.row, c.col) && in.explored.at(c.row, c.col) != 0;
    out[i].gated = cfg.use_gating && out[i].explored;
  }

  // eqs. (11)-(12): one batched IGM query for the candidates without a kept value. Gated nodes are
  // skipped: their gain terms are suppressed, so E and S would not change U. (The IGM visits the batch
  // grouped by row, which keeps it cache-friendly.)
  std::vector<double> entropy(n, 0.0), semantic(n, 0.0);
  std::size_t queried = 0;
  if (in.igm != nullptr && (cfg.use_entropy || cfg.use_semantic)) {
    const bool cached = cache != nullptr && cache->enabled();
    std::vector<std::size_t> asked;
    asked.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      if (out[i].gated) continue;
      if (cached && cache->find((*keys)[i], entropy[i], semantic[i])) continue;
      asked.push_back(i);
    }
    queried = asked.size();
    std::vector<double> xy(2 * queried), e(queried), s(queried);
    for (std::size_t k = 0; k < queried; ++k) {
      xy[2 * k] = points[asked[k]].x();
      xy[2 * k + 1] = points[asked[k]].y();
    }
    if (queried > 0) in.igm->query(xy.data(), queried, cfg.gain_radius, e.data(), s.data());
    for (std::size_t k = 0; k < queried; ++k) {
      entropy[asked[k]] = e[k];
      semantic[asked[k]] = s[k];
      if (cached) cache->store((*keys)[asked[k]], points[asked[k]], e[k], s[k]);
    }
  }
  finish_terms(cfg, in, points, entropy, semantic, out);
  return queried;
}

}  // namespace

void GainCache::clear() {
  enabled_ = false;
  igm_ = nullptr;
  grid_ = Grid2D{0, 0, 1, 1, 1};
  radius_ = 0.0;
  row0_ = 0;
  row1_ = col1_ = -1;
  explored_.clear();
  value_.clear();
  entropy_.clear();
  entries_.clear();
}

void GainCache::update(const PlannerConfig& cfg, const PlannerInputs& in) {
  const Grid2D& g = *in.grid;
  const bool usable = in.igm != nullptr && (cfg.use_entropy || cfg.use_semantic) && !in.explored.empty() &&
                      !in.vlm_value.empty();
  if (!usable || in.igm != igm_ || !(g == grid_) || cfg.gain_radius != radius_) {
    clear();
    if (!usable) return;
    igm_ = in.igm;
    grid_ = g;
    radius_ = cfg.gain_radius;
    // A disc's rows lie within ceil(r / res) of its centre's row, its last column within ceil(r / res) of
    // its centre's column; one more cell of margin each way.
    reach_ = static_cast<int>(std::ceil(radius_ / g.resolution())) + 1;
  }
  enabled_ = true;
  const int h = g.height(), w = g.width();
  if (explored_.size() != g.size()) {
    explored_.resize(g.size());
    value_.resize(g.size());
    entropy_.resize(g.size());
  }
  // Values the last scoring did not use are dropped (the nodes died, left the local window or were
  // gated), so that the summands are compared only where a kept value depends on them: rows
  // [row0, row1], columns [0, col1] (a row's prefix sums start at column 0).
  const std::uint32_t used = stamp_++;
  int row0 = h, row1 = -1, col1 = -1;
  for (Entry& e : entries_) {
    if (!e.valid) continue;
    if (e.stamp != used) {
      e.valid = false;
      continue;
    }
    row0 = std::min(row0, std::max(0, e.row - reach_));
    row1 = std::max(row1, std::min(h - 1, e.row + reach_));
    col1 = std::max(col1, std::min(w - 1, e.col + reach_));
  }
  // Also the local window and a margin for the robot's next move: the next candidates lie there, and their
  // values must be comparable next cycle, not dropped for want of a copy.
  if (cfg.local_radius > 0) {
    const double reach_m = cfg.local_radius + kWindowMargin;
    const Cell lo = g.world_to_cell(in.robot.x - reach_m, in.robot.y - reach_m);
    const Cell hi = g.world_to_cell(in.robot.x + reach_m, in.robot.y + reach_m);
    row0 = std::min(row0, std::max(0, lo.row - reach_));
    row1 = std::max(row1, std::min(h - 1, hi.row + reach_));
    col1 = std::max(col1, std::min(w - 1, hi.col + reach_));
  } else {
    row0 = 0, row1 = h - 1, col1 = w - 1;
  }
  if (row1 < row0 || col1 < 0) row0 = 0, row1 = -1, col1 = -1;  // nothing on the grid
  // Per row, the first column whose summands (1 - M) H or (1 - M) V changed since the last call (the IGM's
  // prefix sums change from there to the row's end). Cells that were outside the last call's region have
  // no up-to-date copy and count as changed.
  first_change_.assign(h, w);
  const std::uint8_t* explored = in.explored.data;
  const float* value = in.vlm_value.data;
  const double* entropy = in.igm->entropy_data();
  bool any = false;
  for (int r = row0; r <= row1; ++r) {
    const std::size_t i0 = g.index(r, 0);
    const int known = r >= row0_ && r <= row1_ ? std::min(col1_, col1) + 1 : 0;  // columns with a copy
    int first = w, copy_from = known;
    if (std::memcmp(explored + i0, explored_.data() + i0, known) != 0 ||
        std::memcmp(value + i0, value_.data() + i0, known * sizeof(float)) != 0 ||
        std::memcmp(entropy + i0, entropy_.data() + i0, known * sizeof(double)) != 0) {
      copy_from = 0;  // inputs differ (a summand may not: a new V_t on an explored cell)
      for (int c = 0; c < known; ++c) {
        const std::size_t i = i0 + c;
        const bool open = explored[i] == 0, was_open = explored_[i] == 0;
        if (open != was_open ||
            (open && (!same_bits(value[i], value_[i]) || !same_bits(entropy[i], entropy_[i])))) {
          first = c;
          break;
        }
      }
    }
    if (first == w && known <= col1) first = known;  // the columns without a copy
    if (copy_from <= col1) {
      std::copy(explored + i0 + copy_from, explored + i0 + col1 + 1, explored_.begin() + i0 + copy_from);
      std::copy(value + i0 + copy_from, value + i0 + col1 + 1, value_.begin() + i0 + copy_from);
      std::copy(entropy + i0 + copy_from, entropy + i0 + col1 + 1, entropy_.begin() + i0 + copy_from);
    }
    if (first == w) continue;
    first_change_[r] = first;
    any = true;
  }
  row0_ = row0;
  row1_ = row1;
  col1_ = col1;
  if (!any) return;
  band_change_.assign(h, w);
  for (int r = row0; r <= row1; ++r) {
    for (int k = std::max(row0, r - reach_); k <= std::min(row1, r + reach_); ++k) {
      band_change_[r] = std::min(band_change_[r], first_change_[k]);
    }
  }
  for (Entry& e : entries_) {
    if (!e.valid) continue;
    int first = w;
    if (e.row >= 0 && e.row < h) {
      first = band_change_[e.row];
    } else {  // a centre outside the grid: its disc may still reach the border rows
      for (int k = std::max(0, e.row - reach_); k <= std::min(h - 1, e.row + reach_); ++k) {
        first = std::min(first, first_change_[k]);
      }
    }
    if (first < w && first <= e.col + reach_) e.valid = false;  // (w = no change in those rows)
  }
}

bool GainCache::find(const NodeKey& key, double& entropy, double& semantic) {
  if (key.id < 0 || key.id >= static_cast<int>(entries_.size())) return false;
  Entry& e = entries_[key.id];
  if (!e.valid || e.generation != key.generation) return false;
  e.stamp = stamp_;
  entropy = e.entropy;
  semantic = e.semantic;
  return true;
}

void GainCache::store(const NodeKey& key, const Eigen::Vector2d& point, double entropy, double semantic) {
  if (key.id < 0) return;
  if (key.id >= static_cast<int>(entries_.size())) entries_.resize(key.id + 1);
  const Cell c = grid_.world_to_cell(point.x(), point.y());
  entries_[key.id] = {key.generation, stamp_, true, c.row, c.col, entropy, semantic};
}

std::size_t score_candidates(const PlannerConfig& cfg, const PlannerInputs& in,
                             const std::vector<Eigen::Vector2d>& points, std::vector<UtilityTerms>& out) {
  return score(cfg, in, points, nullptr, nullptr, out);
}

std::size_t score_candidates(const PlannerConfig& cfg, const PlannerInputs& in,
                             const std::vector<Eigen::Vector2d>& points, const std::vector<NodeKey>& keys,
                             GainCache& cache, std::vector<UtilityTerms>& out) {
  if (keys.size() != points.size()) {
    throw std::invalid_argument("score_candidates: " + std::to_string(keys.size()) + " node keys for " +
                                std::to_string(points.size()) + " points");
  }
  return score(cfg, in, points, &keys, &cache, out);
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
