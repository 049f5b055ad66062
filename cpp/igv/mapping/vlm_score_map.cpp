#include "igv/mapping/vlm_score_map.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace igv::mapping {

namespace {

void check_v_obs(double v_obs) {
  if (!std::isfinite(v_obs) || std::abs(v_obs) > kMaxAbsVlmScore) {
    std::ostringstream msg;
    msg << "v_obs must be finite with |v_obs| <= " << kMaxAbsVlmScore << " (kMaxAbsVlmScore), got " << v_obs;
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

double instantaneous_confidence(double theta_rel, double hfov) {
  const double half_fov = 0.5 * hfov;
  if (std::abs(theta_rel) > half_fov) return 0.0;
  const double c = std::cos(theta_rel / half_fov * 0.5 * M_PI);  // eq. (7)
  return c * c;
}

VlmScoreMap::VlmScoreMap(const Grid2D& grid, const WedgeOptions& options)
    : grid_(grid), options_(options), confidence_(grid.size(), 0.0F), value_(grid.size(), 0.0F) {
  options_.validate();
}

std::size_t VlmScoreMap::update(const CameraPose& pose, const DepthView& depth, double v_obs, double hfov,
                                double max_range) {
  check_v_obs(v_obs);
  if (!(max_range > 0.0) || !std::isfinite(max_range)) {
    throw std::invalid_argument("max_range must be finite and > 0 m, got " + std::to_string(max_range));
  }
  return update(VisibleWedge(grid_, depth, pose, hfov, max_range, options_), v_obs, max_range);
}

std::size_t VlmScoreMap::update(const VisibleWedge& wedge, double v_obs, double max_range) {
  check_v_obs(v_obs);
  if (!(max_range > 0.0) || !std::isfinite(max_range)) {
    throw std::invalid_argument("max_range must be finite and > 0 m, got " + std::to_string(max_range));
  }
  if (!(wedge.grid() == grid_))
    throw std::invalid_argument("wedge grid differs from the VLM score map's grid");
  const double hfov = wedge.hfov();
  std::size_t changed = 0;
  wedge.for_each_visible_cell(max_range, [&](int row, int col, double forward, double left) {
    const double c = instantaneous_confidence(VisibleWedge::theta_rel(forward, left), hfov);
    const std::size_t i = grid_.index(row, col);
    const double C = confidence_[i], V = value_[i];
    const double weight = C + c;
    if (weight == 0.0) return;  // never observed and zero confidence now: nothing to fuse
    confidence_[i] = static_cast<float>((C * C + c * c) / weight);  // eq. (8)
    value_[i] = static_cast<float>((C * V + c * v_obs) / weight);   // eq. (9)
    ++changed;
  });
  return changed;
}

void VlmScoreMap::clear() {
  std::fill(confidence_.begin(), confidence_.end(), 0.0F);
  std::fill(value_.begin(), value_.end(), 0.0F);
}

}  // namespace igv::mapping
