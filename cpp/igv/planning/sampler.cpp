#include "igv/planning/sampler.hpp"

#include <algorithm>
#include <cmath>

#include "igv/mapping/info_gain_map.hpp"

namespace igv::planning {
namespace {
constexpr int kBlock = 8;  // cells per block side
}

MixtureSampler::MixtureSampler(const PlannerConfig& config)
    : weights_{config.w_igm, config.w_vlm, config.w_frontier, config.w_uniform},
      local_radius_(config.local_radius),
      rng_(config.seed) {}

template <typename Weight>
void MixtureSampler::build(WeightedCells& table, Weight&& weight) {
  table.block_cdf.clear();
  table.block_index.clear();
  double total = 0;
  for (int br = row0_ / kBlock; br <= row1_ / kBlock; ++br) {
    for (int bc = col0_ / kBlock; bc <= col1_ / kBlock; ++bc) {
      double sum = 0;
      const int r_lo = std::max(row0_, br * kBlock), r_hi = std::min(row1_, br * kBlock + kBlock - 1);
      const int c_lo = std::max(col0_, bc * kBlock), c_hi = std::min(col1_, bc * kBlock + kBlock - 1);
      for (int r = r_lo; r <= r_hi; ++r) {
        for (int c = c_lo; c <= c_hi; ++c) sum += weight(r, c);
      }
      if (sum > 0) {
        total += sum;
        table.block_cdf.push_back(total);
        table.block_index.push_back(br * block_cols_ + bc);
      }
    }
  }
}

template <typename Weight>
Cell MixtureSampler::draw_in_block(int block, double target, Weight&& weight) const {
  const int br = block / block_cols_, bc = block % block_cols_;
  const int r_lo = std::max(row0_, br * kBlock), r_hi = std::min(row1_, br * kBlock + kBlock - 1);
  const int c_lo = std::max(col0_, bc * kBlock), c_hi = std::min(col1_, bc * kBlock + kBlock - 1);
  Cell last{r_lo, c_lo};
  double acc = 0;
  for (int r = r_lo; r <= r_hi; ++r) {
    for (int c = c_lo; c <= c_hi; ++c) {
      const double w = weight(r, c);
      if (w <= 0) continue;
      acc += w;
      last = {r, c};
      if (acc >= target) return last;
    }
  }
  return last;  // rounding: the last cell with mass
}

void MixtureSampler::prepare(const PlannerInputs& in) {
  in_ = &in;
  grid_ = in.grid;
  const Grid2D& g = *grid_;
  if (local_radius_ > 0) {
    const Cell lo = g.world_to_cell(in.robot.x - local_radius_, in.robot.y - local_radius_);
    const Cell hi = g.world_to_cell(in.robot.x + local_radius_, in.robot.y + local_radius_);
    row0_ = std::clamp(lo.row, 0, g.height() - 1);
    col0_ = std::clamp(lo.col, 0, g.width() - 1);
    row1_ = std::clamp(hi.row, 0, g.height() - 1);
    col1_ = std::clamp(hi.col, 0, g.width() - 1);
  } else {
    row0_ = col0_ = 0;
    row1_ = g.height() - 1;
    col1_ = g.width() - 1;
  }
  block_cols_ = (g.width() + kBlock - 1) / kBlock;
  const auto unexplored = [&](int r, int c) { return in.explored.empty() || in.explored.at(r, c) == 0; };

  const bool has_igm = in.igm != nullptr && in.igm->has_anchors() && weights_[kIgm] > 0;
  igm_.block_cdf.clear();
  if (has_igm) {
    const double* mass = in.igm->mass_data();
    build(igm_, [&](int r, int c) { return unexplored(r, c) ? mass[g.index(r, c)] : 0.0; });
  }
  vlm_.block_cdf.clear();
  if (!in.vlm_value.empty() && weights_[kVlm] > 0) {
    build(vlm_, [&](int r, int c) { return unexplored(r, c) ? std::max(0.0f, in.vlm_value.at(r, c)) : 0.0; });
  }
  frontiers_.clear();
  for (const Cell& f : in.frontiers) {
    if (f.row >= row0_ && f.row <= row1_ && f.col >= col0_ && f.col <= col1_) frontiers_.push_back(f);
  }
  const std::array<bool, 4> available{!igm_.empty(), !vlm_.empty(), !frontiers_.empty(), true};
  double acc = 0;
  for (int k = 0; k < 4; ++k) {
    acc += available[k] ? weights_[k] : 0.0;
    active_cdf_[k] = acc;
  }
  if (acc <= 0) active_cdf_ = {0, 0, 0, 1};  // only uniform is left (its weight may be 0 in the config)
}

Cell MixtureSampler::draw(const WeightedCells& table) {
  const double u = uniform01() * table.block_cdf.back();
  const auto it = std::upper_bound(table.block_cdf.begin(), table.block_cdf.end(), u);
  const std::size_t k = std::min<std::size_t>(it - table.block_cdf.begin(), table.block_cdf.size() - 1);
  const double before = k == 0 ? 0.0 : table.block_cdf[k - 1];
  const Grid2D& g = *grid_;
  const auto unexplored = [&](int r, int c) { return in_->explored.empty() || in_->explored.at(r, c) == 0; };
  if (&table == &igm_) {
    const double* mass = in_->igm->mass_data();
    return draw_in_block(table.block_index[k], u - before,
                         [&](int r, int c) { return unexplored(r, c) ? mass[g.index(r, c)] : 0.0; });
  }
  return draw_in_block(table.block_index[k], u - before, [&](int r, int c) {
    return unexplored(r, c) ? std::max(0.0f, in_->vlm_value.at(r, c)) : 0.0;
  });
}

Eigen::Vector2d MixtureSampler::jitter(const Cell& c) {
  const double res = grid_->resolution();
  return {grid_->origin_x() + (c.col + uniform01()) * res, grid_->origin_y() + (c.row + uniform01()) * res};
}

Eigen::Vector2d MixtureSampler::sample() {
  const double u = uniform01() * active_cdf_[3];
  if (u < active_cdf_[kIgm]) {
    last_ = kIgm;
    return jitter(draw(igm_));
  }
  if (u < active_cdf_[kVlm]) {
    last_ = kVlm;
    return jitter(draw(vlm_));
  }
  if (u < active_cdf_[kFrontier]) {
    last_ = kFrontier;
    const std::size_t i =
        std::min(frontiers_.size() - 1, static_cast<std::size_t>(uniform01() * frontiers_.size()));
    return jitter(frontiers_[i]);
  }
  last_ = kUniform;
  const Cell c{row0_ + static_cast<int>(uniform01() * (row1_ - row0_ + 1)),
               col0_ + static_cast<int>(uniform01() * (col1_ - col0_ + 1))};
  return jitter({std::min(c.row, row1_), std::min(c.col, col1_)});
}

}  // namespace igv::planning
