#pragma once
// The Information Gain Map (IGM, eqs. 3-5, 11-12) on the shared grid.
//
//  * mass(x): the GMM density sum_k phi_k N(x | mu_k, Sigma_k) (eq. 3) at each
//    cell centre times the cell area, renormalised to sum 1 over the grid, so
//    that the entropy summand -P log2 P of eq. (11) is well defined. phi is
//    normalised implicitly (eq. 4). Each Gaussian is truncated at
//    truncation_sigmas Mahalanobis radii (default 4: the dropped tail holds
//    exp(-8) = 0.03% of a component's mass); only the ellipse's bounding
//    rows/columns are visited, so building is O(sum of ellipse areas).
//  * entropy(x) = -mass log2 mass, 0 where mass = 0.
//  * E(v) = sum_{x in disc(v, r)} 1[x not in M_exp] entropy(x)   (eq. 11)
//    S(v) = sum_{x in disc(v, r)} 1[x not in M_exp] V_t(x)       (eq. 12)
//    disc(v, r) = grid cells whose centre lies within r of v (the disc is
//    clipped at the grid border; a centre outside the grid sums whatever
//    part of its disc overlaps the grid, 0 when none). Queries cost O(r/res)
//    per point using per-row prefix sums of both summands.
//  * M_exp and V_t enter through refresh(explored, vlm), which copies them and
//    rebuilds the prefix sums (O(map)); until the first refresh nothing is
//    explored and V = 0.
//  * best_unexplored_mode(): the target point of the planner's distance term
//    D(v) (eq. 10): the centre of the unexplored cell that maximises the
//    unexplored mass summed over its (2s+1)x(2s+1) neighbourhood (s =
//    mode_smoothing_cells, default 1; the window is clipped at the border), so
//    a lone unexplored sliver beside explored cells does not win over an
//    unexplored peak. First cell in row-major order on ties. Empty when no
//    unexplored cell has positive windowed unexplored mass (all explored, or
//    no anchors set).
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/vlm_score_map.hpp"

namespace igv::mapping {

struct GaussianAnchor {
  Eigen::Vector2d mean;        // mu_k, world metres
  Eigen::Matrix2d covariance;  // Sigma_k, symmetric positive definite (m^2)
  double weight;               // phi_k >= 0 (need not sum to 1)
};

// Information gain E (eq. 11) and semantic support S (eq. 12) of one query disc.
struct DiscGain {
  double entropy = 0.0;
  double semantic = 0.0;
};

class InfoGainMap {
 public:
  // Throws std::invalid_argument for truncation_sigmas not finite and > 0 or mode_smoothing_cells < 0.
  explicit InfoGainMap(const Grid2D& grid, double truncation_sigmas = 4.0, int mode_smoothing_cells = 1);

  const Grid2D& grid() const { return grid_; }
  double truncation_sigmas() const { return truncation_sigmas_; }
  bool has_anchors() const { return has_anchors_; }

  // Rebuilds mass and entropy (eqs. 3, 11). Throws std::invalid_argument (naming the anchor index) for an
  // empty list, non-finite values, non-SPD or asymmetric covariance, negative weights, all-zero weights, or
  // anchors that put no mass on any cell centre of the grid. On error the previous field is kept.
  void set_anchors(const std::vector<GaussianAnchor>& anchors);
  // The uninformative prior: mass 1/N on each of the N grid cells and entropy -(1/N) log2(1/N) (eq. 11).
  // Used when a scene graph carries no usable anchor (none, or all association scores of eq. 2 are zero):
  // E(v) then only counts unexplored cells. has_anchors() becomes false and best_unexplored_mode() stays
  // empty, since a uniform field has no mode for the distance term of eq. (10).
  void set_uniform();
  // Takes the current M_exp and V_t (same grid, else std::invalid_argument) and rebuilds the query sums.
  void refresh(const ExploredMask& explored, const VlmScoreMap& vlm);

  // eqs. (11)-(12) over disc(v, radius). Throws std::invalid_argument for non-finite v or radius not in (0,
  // inf).
  DiscGain query(double x, double y, double radius) const;
  // Batched: xy is (n, 2) row-major; writes n values to each of entropy_gain and semantic_gain.
  void query(const double* xy, std::size_t n, double radius, double* entropy_gain,
             double* semantic_gain) const;

  std::optional<Eigen::Vector2d> best_unexplored_mode() const { return best_mode_; }
  // Total mass on unexplored cells (1 before any refresh, 0 when everything is explored).
  double unexplored_mass() const;

  // Row-major (height, width) float64 arrays with stable addresses for the object's lifetime.
  const double* mass_data() const { return mass_.data(); }
  const double* entropy_data() const { return entropy_.data(); }

 private:
  void validate_anchor(const GaussianAnchor& a, std::size_t k) const;
  void add_component(const GaussianAnchor& a, std::vector<double>& density) const;
  void rebuild_query_sums();
  void rebuild_best_mode();
  DiscGain disc_gain(double x, double y, double radius) const;  // query() without the argument checks

  // Running sums along a row of (1 - M) * entropy and (1 - M) * V, interleaved so one disc row reads two
  // cache lines, not four.
  struct PrefixPair {
    double entropy = 0.0;
    double semantic = 0.0;
  };

  Grid2D grid_;
  double truncation_sigmas_;
  int mode_smoothing_cells_;
  bool has_anchors_ = false;
  std::vector<double> mass_;
  std::vector<double> entropy_;
  std::vector<std::uint8_t> unexplored_;  // 1 - M_exp, copied at refresh
  std::vector<float> value_;              // V_t, copied at refresh
  std::vector<PrefixPair> prefix_;        // per row, width + 1 entries
  std::vector<double> density_;           // set_anchors work buffer, kept to avoid page faults per call
  std::vector<double> sat_;               // (height + 1) x (width + 1) summed-area table for the mode
  std::optional<Eigen::Vector2d> best_mode_;
};

}  // namespace igv::mapping
