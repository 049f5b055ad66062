#pragma once
// The VLM score map (VLM-SM, eqs. 7-9): per cell the accumulated confidence
// C_t(x) and the fused target-relevance V_t(x). Each frame's semantic score
// v_obs is fused into the cells the frame has seen (the shared VisibleWedge:
// reached by the camera's rays, in the FOV, within max_range) with the
// field-of-view confidence c_inst of eq. (7) at the cell centre's angle.
#include <vector>

#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/visible_wedge.hpp"

namespace igv::mapping {

// Largest |v_obs| accepted (std::invalid_argument beyond it). v_obs is eq. (6)'s weighted mean of prompt
// similarities: ITC cosines in [-1, 1], ITM / oracle probabilities in [0, 1]; even a raw logit scorer
// (CLIP's logit scale is 100) stays far inside. The bound keeps V_t (a convex combination of the v_obs
// fused into a cell, stored as float32) and the IGM's S sums over discs finite and meaningful: a v_obs of
// 1e39 is finite as a double but became +inf in the float32 map, and S then NaN.
inline constexpr double kMaxAbsVlmScore = 1e6;

// eq. (7): c_inst = cos^2((theta_rel / (theta_fov / 2)) * pi / 2) for |theta_rel| <= theta_fov / 2, else 0.
double instantaneous_confidence(double theta_rel, double hfov);

class VlmScoreMap {
 public:
  // Throws std::invalid_argument for bad wedge options.
  explicit VlmScoreMap(const Grid2D& grid, const WedgeOptions& options = {});

  const Grid2D& grid() const { return grid_; }
  const WedgeOptions& wedge_options() const { return options_; }

  // Fuses v_obs into every visible cell within max_range (eqs. 8-9); returns the number of cells changed.
  // Throws std::invalid_argument for v_obs not finite or |v_obs| > kMaxAbsVlmScore, max_range not finite
  // and > 0, or bad depth/pose/hfov.
  std::size_t update(const CameraPose& pose, const DepthView& depth, double v_obs, double hfov,
                     double max_range);
  // The same with a wedge shared with other layers (same grid, range_limit >= max_range; else
  // std::invalid_argument): the same cells and values as the call above.
  std::size_t update(const VisibleWedge& wedge, double v_obs, double max_range);
  void clear();

  float confidence(int row, int col) const { return confidence_[grid_.index(row, col)]; }
  float value(int row, int col) const { return value_[grid_.index(row, col)]; }
  // Row-major (height, width) float32 arrays with stable addresses for the object's lifetime.
  const float* confidence_data() const { return confidence_.data(); }
  const float* value_data() const { return value_.data(); }

 private:
  Grid2D grid_;
  WedgeOptions options_;
  std::vector<float> confidence_;  // C_t
  std::vector<float> value_;       // V_t
};

}  // namespace igv::mapping
