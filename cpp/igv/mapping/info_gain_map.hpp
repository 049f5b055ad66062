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
//    per point using running sums of both summands along each row, restarted
//    every kPrefixBlock cells, plus the running sum of the block totals (one
//    entry per block), so that a change rewrites only its own blocks.
//  * M_exp and V_t enter through refresh(explored, vlm[, window]), which copies
//    them and updates the sums and the mode; until the first refresh nothing is
//    explored and V = 0. With a window (the cells a frame can have changed, e.g.
//    the VisibleWedge's bounding box) the cost is O(window), whatever the map's
//    size, and the result is the same as a whole-map refresh, bit for bit, as
//    long as the layers changed only inside the windows given since.
//  * best_unexplored_mode(): the target point of the planner's distance term
//    D(v) (eq. 10): the centre of the unexplored cell that maximises the
//    unexplored mass summed over its (2s+1)x(2s+1) neighbourhood (s =
//    mode_smoothing_cells, default 1; the window is clipped at the border), so
//    a lone unexplored sliver beside explored cells does not win over an
//    unexplored peak. First cell in row-major order on ties. Empty when no
//    unexplored cell has positive windowed unexplored mass (all explored, or
//    no anchors set). The window sums are kept per cell (a row pass, then a
//    column pass, in a fixed order) with the best cell of each 16 x 16 tile.
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/visible_wedge.hpp"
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
  // The same, reading only the cells in `window` (clipped to the grid): correct when the layers changed
  // nowhere else since the previous refresh. Costs O(window area).
  void refresh(const ExploredMask& explored, const VlmScoreMap& vlm, const CellBox& window);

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
  CellBox whole_grid() const { return CellBox{0, grid_.height() - 1, 0, grid_.width() - 1}; }
  void rebuild_query_sums(const CellBox& box);
  void rebuild_best_mode(const CellBox& box);
  void rebuild_tile(int tile_row, int tile_col);
  DiscGain disc_gain(double x, double y, double radius) const;  // query() without the argument checks

  // Running sums along a row of (1 - M) * entropy and (1 - M) * V, restarted at every block of
  // kPrefixBlock columns, interleaved so one disc row reads two cache lines, not four.
  struct PrefixPair {
    double entropy = 0.0;
    double semantic = 0.0;
  };
  static constexpr int kPrefixBlock = 64;
  static constexpr int kModeTile = 16;
  // Sum over columns [0, col] of one row (col >= -1), from its block sums and the blocks before it.
  PrefixPair prefix_at(int row, int col) const;

  Grid2D grid_;
  double truncation_sigmas_;
  int mode_smoothing_cells_;
  bool has_anchors_ = false;
  std::vector<double> mass_;
  std::vector<double> entropy_;
  std::vector<std::uint8_t> unexplored_;  // 1 - M_exp, copied at refresh
  std::vector<float> value_;              // V_t, copied at refresh
  std::vector<PrefixPair> prefix_;        // (height, width): block-restarted running sums
  int blocks_ = 0;                        // blocks per row
  std::vector<PrefixPair> block_prefix_;  // (height, blocks_ + 1): sums of the whole blocks before each
  std::vector<double> density_;           // set_anchors work buffer, kept to avoid page faults per call
  std::vector<double> row_window_;        // unexplored mass summed over cols [c - s, c + s] (clipped)
  std::vector<double> window_;            // row_window_ summed over rows [r - s, r + s]: the mode's score
  std::vector<double> tile_value_;        // per tile: its best unexplored cell's window_ (0 = none)
  std::vector<std::size_t> tile_index_;   // and that cell (first in row-major order on ties)
  int tiles_x_ = 0, tiles_y_ = 0;
  std::optional<Eigen::Vector2d> best_mode_;
};

}  // namespace igv::mapping
