#include "igv/mapping/info_gain_map.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace igv::mapping {

namespace {

std::string matrix_string(const Eigen::Matrix2d& m) {
  std::ostringstream s;
  s << "[[" << m(0, 0) << ", " << m(0, 1) << "], [" << m(1, 0) << ", " << m(1, 1) << "]]";
  return s.str();
}

// Index range of cells whose centres may lie in [lo, hi] along one axis, clamped in floating point
// (so a huge or far-away extent cannot overflow an int) and padded by one cell; exact tests follow.
std::pair<int, int> cell_span(double lo, double hi, double origin, double res, int size) {
  const double first = std::clamp(std::floor((lo - origin) / res - 0.5), -1.0, static_cast<double>(size));
  const double last = std::clamp(std::ceil((hi - origin) / res - 0.5), -1.0, static_cast<double>(size));
  return {std::max(static_cast<int>(first), 0), std::min(static_cast<int>(last), size - 1)};
}

}  // namespace

InfoGainMap::InfoGainMap(const Grid2D& grid, double truncation_sigmas, int mode_smoothing_cells)
    : grid_(grid),
      truncation_sigmas_(truncation_sigmas),
      mode_smoothing_cells_(mode_smoothing_cells),
      mass_(grid.size(), 0.0),
      entropy_(grid.size(), 0.0),
      unexplored_(grid.size(), 1),
      value_(grid.size(), 0.0F),
      prefix_(grid.size()),
      blocks_((grid.width() + kPrefixBlock - 1) / kPrefixBlock),
      block_prefix_(static_cast<std::size_t>(grid.height()) * (blocks_ + 1)),
      density_(grid.size(), 0.0),
      row_window_(grid.size(), 0.0),
      window_(grid.size(), 0.0),
      tiles_x_((grid.width() + kModeTile - 1) / kModeTile),
      tiles_y_((grid.height() + kModeTile - 1) / kModeTile) {
  tile_value_.assign(static_cast<std::size_t>(tiles_x_) * tiles_y_, 0.0);
  tile_index_.assign(tile_value_.size(), 0);
  if (!(truncation_sigmas > 0.0) || !std::isfinite(truncation_sigmas)) {
    throw std::invalid_argument("truncation_sigmas must be finite and > 0, got " +
                                std::to_string(truncation_sigmas));
  }
  if (mode_smoothing_cells < 0) {
    throw std::invalid_argument("mode_smoothing_cells must be >= 0, got " +
                                std::to_string(mode_smoothing_cells));
  }
}

void InfoGainMap::validate_anchor(const GaussianAnchor& a, std::size_t k) const {
  const std::string idx = "[" + std::to_string(k) + "]";
  if (!a.mean.allFinite()) {
    throw std::invalid_argument("mu" + idx + " must be finite, got (" + std::to_string(a.mean.x()) + ", " +
                                std::to_string(a.mean.y()) + ")");
  }
  const Eigen::Matrix2d& s = a.covariance;
  if (!s.allFinite()) throw std::invalid_argument("sigma" + idx + " must be finite, got " + matrix_string(s));
  const double scale = std::max(std::abs(s(0, 0)), std::abs(s(1, 1)));
  if (std::abs(s(0, 1) - s(1, 0)) > 1e-9 * scale) {
    throw std::invalid_argument("sigma" + idx + " must be symmetric, got " + matrix_string(s));
  }
  // Sylvester's criterion for a symmetric 2x2 matrix.
  if (!(s(0, 0) > 0.0) || !(s.determinant() > 0.0)) {
    throw std::invalid_argument("sigma" + idx + " must be positive definite, got " + matrix_string(s));
  }
  if (!(a.weight >= 0.0) || !std::isfinite(a.weight)) {
    throw std::invalid_argument("phi" + idx + " must be finite and >= 0, got " + std::to_string(a.weight));
  }
}

void InfoGainMap::add_component(const GaussianAnchor& a, std::vector<double>& density) const {
  if (a.weight == 0.0) return;
  const Eigen::Matrix2d& s = a.covariance;
  const double det = s.determinant();
  // Inverse covariance [[ia, ib], [ib, ic]] of the symmetrised matrix.
  const double off = 0.5 * (s(0, 1) + s(1, 0));
  const double ia = s(1, 1) / det, ib = -off / det, ic = s(0, 0) / det;
  const double res = grid_.resolution();
  const double scale = a.weight / (2.0 * M_PI * std::sqrt(det)) * res * res;  // eq. (5) x cell area
  const double k2 = truncation_sigmas_ * truncation_sigmas_;
  const double half_y = truncation_sigmas_ * std::sqrt(s(1, 1));
  const auto [row_lo, row_hi] =
      cell_span(a.mean.y() - half_y, a.mean.y() + half_y, grid_.origin_y(), res, grid_.height());
  for (int row = row_lo; row <= row_hi; ++row) {
    const double dy = cell_centre_y(grid_, row) - a.mean.y();
    // The ellipse's chord on this row: ia dx^2 + 2 ib dy dx + ic dy^2 <= k^2.
    const double disc = ib * ib * dy * dy - ia * (ic * dy * dy - k2);
    if (disc < 0.0) continue;
    const double root = std::sqrt(disc);
    const auto [col_lo, col_hi] =
        cell_span(a.mean.x() + (-ib * dy - root) / ia, a.mean.x() + (-ib * dy + root) / ia, grid_.origin_x(),
                  res, grid_.width());
    // The chord is an interval of the row: trim the padded span to the exact test q <= k^2 at both ends.
    auto q_at = [&](int col) {
      const double dx = cell_centre_x(grid_, col) - a.mean.x();
      return ia * dx * dx + 2.0 * ib * dx * dy + ic * dy * dy;  // squared Mahalanobis distance
    };
    int lo = col_lo, hi = col_hi;
    while (lo <= hi && !(q_at(lo) <= k2)) ++lo;
    while (hi >= lo && !(q_at(hi) <= k2)) --hi;
    if (lo > hi) continue;
    double* out = density.data() + grid_.index(row, 0);
    // The recurrence below is used when its factors stay tame: the component is wider than a cell and the
    // truncation at most 8 sigma (then r <= e^8 and g >= e^-32 along the chord). Otherwise evaluate directly.
    if (ia * res * res > 1.0 || truncation_sigmas_ > 8.0) {
      for (int col = lo; col <= hi; ++col) out[col] += scale * std::exp(-0.5 * q_at(col));
      continue;
    }
    // Along a row q is quadratic in dx, so g = exp(-q/2) obeys g(dx + h) = g(dx) r(dx) with
    // r(dx + h) = r(dx) exp(-ia h^2): two multiplications per cell instead of an exp.
    const double dx0 = cell_centre_x(grid_, lo) - a.mean.x();
    double g = scale * std::exp(-0.5 * q_at(lo));
    double r = std::exp(-0.5 * (ia * (2.0 * dx0 * res + res * res) + 2.0 * ib * dy * res));
    const double rr = std::exp(-ia * res * res);
    for (int col = lo; col <= hi; ++col) {
      out[col] += g;
      g *= r;
      r *= rr;
    }
  }
}

void InfoGainMap::set_anchors(const std::vector<GaussianAnchor>& anchors) {
  if (anchors.empty()) throw std::invalid_argument("anchors must be non-empty, got K = 0");
  double weight_sum = 0.0;
  for (std::size_t k = 0; k < anchors.size(); ++k) {
    validate_anchor(anchors[k], k);
    weight_sum += anchors[k].weight;
  }
  if (!(weight_sum > 0.0)) {
    throw std::invalid_argument(
        "phi must have a positive entry, got all-zero weights (K = " + std::to_string(anchors.size()) + ")");
  }
  std::vector<double>& density = density_;  // reused: a fresh 1 MB+ buffer per call costs page faults
  std::fill(density.begin(), density.end(), 0.0);
  for (const auto& a : anchors) add_component(a, density);
  double total = 0.0;
  for (double d : density) total += d;
  if (!(total > 0.0) || !std::isfinite(total)) {
    throw std::invalid_argument("anchors put no probability mass on any cell centre of the grid (total " +
                                std::to_string(total) +
                                "): all components lie outside it or are narrower than a cell");
  }
  // eq. (3) renormalised over the grid, and the entropy summand of eq. (11).
  for (std::size_t i = 0; i < density.size(); ++i) {
    const double p = density[i] / total;
    mass_[i] = p;
    entropy_[i] = p > 0.0 ? -p * std::log2(p) : 0.0;
  }
  has_anchors_ = true;
  rebuild_query_sums(whole_grid());
  rebuild_best_mode(whole_grid());
}

void InfoGainMap::set_uniform() {
  const double p = 1.0 / static_cast<double>(grid_.size());
  std::fill(mass_.begin(), mass_.end(), p);
  std::fill(entropy_.begin(), entropy_.end(), -p * std::log2(p));
  has_anchors_ = false;
  rebuild_query_sums(whole_grid());
  rebuild_best_mode(whole_grid());  // clears the mode: rebuild_best_mode() keeps none without anchors
}

void InfoGainMap::refresh(const ExploredMask& explored, const VlmScoreMap& vlm) {
  refresh(explored, vlm, whole_grid());
}

void InfoGainMap::refresh(const ExploredMask& explored, const VlmScoreMap& vlm, const CellBox& window) {
  if (!(explored.grid() == grid_))
    throw std::invalid_argument("explored_mask grid differs from the IGM grid");
  if (!(vlm.grid() == grid_)) throw std::invalid_argument("vlm_map grid differs from the IGM grid");
  const CellBox box{std::max(window.row_min, 0), std::min(window.row_max, grid_.height() - 1),
                    std::max(window.col_min, 0), std::min(window.col_max, grid_.width() - 1)};
  if (box.empty()) return;
  const std::uint8_t* m = explored.data();
  const float* v = vlm.value_data();
  for (int row = box.row_min; row <= box.row_max; ++row) {
    for (std::size_t i = grid_.index(row, box.col_min); i <= grid_.index(row, box.col_max); ++i) {
      unexplored_[i] = m[i] ? 0 : 1;
      value_[i] = v[i];
    }
  }
  rebuild_query_sums(box);
  rebuild_best_mode(box);
}

void InfoGainMap::rebuild_query_sums(const CellBox& box) {
  const int w = grid_.width();
  const int first_block = box.col_min / kPrefixBlock, last_block = box.col_max / kPrefixBlock;
  for (int row = box.row_min; row <= box.row_max; ++row) {
    const std::size_t cell0 = grid_.index(row, 0);
    PrefixPair* prefix = prefix_.data() + cell0;
    for (int block = first_block; block <= last_block; ++block) {
      PrefixPair sum;
      for (int col = block * kPrefixBlock; col < std::min((block + 1) * kPrefixBlock, w); ++col) {
        if (unexplored_[cell0 + col]) {  // the indicator 1[x not in M_exp] of eqs. (11)-(12)
          sum.entropy += entropy_[cell0 + col];
          sum.semantic += value_[cell0 + col];
        }
        prefix[col] = sum;
      }
    }
    // The whole blocks before each block (blocks_ entries per row: the only part outside the window).
    PrefixPair* blocks = block_prefix_.data() + static_cast<std::size_t>(row) * (blocks_ + 1);
    blocks[0] = PrefixPair{};
    for (int block = 0; block < blocks_; ++block) {
      const PrefixPair& total = prefix[std::min((block + 1) * kPrefixBlock, w) - 1];
      blocks[block + 1] =
          PrefixPair{blocks[block].entropy + total.entropy, blocks[block].semantic + total.semantic};
    }
  }
}

InfoGainMap::PrefixPair InfoGainMap::prefix_at(int row, int col) const {
  if (col < 0) return PrefixPair{};
  const PrefixPair& blocks =
      block_prefix_[static_cast<std::size_t>(row) * (blocks_ + 1) + col / kPrefixBlock];
  const PrefixPair& within = prefix_[grid_.index(row, col)];
  return PrefixPair{blocks.entropy + within.entropy, blocks.semantic + within.semantic};
}

void InfoGainMap::rebuild_best_mode(const CellBox& box) {
  best_mode_.reset();
  if (!has_anchors_) return;
  const int h = grid_.height(), w = grid_.width(), s = mode_smoothing_cells_;
  // The (2s+1)^2 window sums change within s cells of a changed cell: a row pass over the changed rows,
  // then a column pass over the rows around them, each summing its terms in a fixed order.
  const int c0 = std::max(box.col_min - s, 0), c1 = std::min(box.col_max + s, w - 1);
  for (int row = box.row_min; row <= box.row_max; ++row) {
    for (int col = c0; col <= c1; ++col) {
      double sum = 0.0;
      for (int c = std::max(col - s, 0); c <= std::min(col + s, w - 1); ++c) {
        const std::size_t i = grid_.index(row, c);
        sum += unexplored_[i] ? mass_[i] : 0.0;
      }
      row_window_[grid_.index(row, col)] = sum;
    }
  }
  const int r0 = std::max(box.row_min - s, 0), r1 = std::min(box.row_max + s, h - 1);
  for (int row = r0; row <= r1; ++row) {
    for (int col = c0; col <= c1; ++col) {
      double sum = 0.0;
      for (int r = std::max(row - s, 0); r <= std::min(row + s, h - 1); ++r)
        sum += row_window_[grid_.index(r, col)];
      window_[grid_.index(row, col)] = sum;
    }
  }
  for (int ty = r0 / kModeTile; ty <= r1 / kModeTile; ++ty) {
    for (int tx = c0 / kModeTile; tx <= c1 / kModeTile; ++tx) rebuild_tile(ty, tx);
  }
  // The best tile: the largest value, the first cell in row-major order on ties (as a row-major scan).
  double best = 0.0;
  std::size_t best_index = 0;
  for (std::size_t t = 0; t < tile_value_.size(); ++t) {
    if (tile_value_[t] > best || (tile_value_[t] == best && best > 0.0 && tile_index_[t] < best_index)) {
      best = tile_value_[t];
      best_index = tile_index_[t];
    }
  }
  if (best > 0.0) {
    best_mode_ = grid_.cell_center(static_cast<int>(best_index / w), static_cast<int>(best_index % w));
  }
}

void InfoGainMap::rebuild_tile(int tile_row, int tile_col) {
  double best = 0.0;
  std::size_t best_index = 0;
  for (int row = tile_row * kModeTile; row < std::min((tile_row + 1) * kModeTile, grid_.height()); ++row) {
    for (int col = tile_col * kModeTile; col < std::min((tile_col + 1) * kModeTile, grid_.width()); ++col) {
      const std::size_t i = grid_.index(row, col);
      if (unexplored_[i] && window_[i] > best) {  // strict: the first cell wins ties
        best = window_[i];
        best_index = i;
      }
    }
  }
  const std::size_t t = static_cast<std::size_t>(tile_row) * tiles_x_ + tile_col;
  tile_value_[t] = best;
  tile_index_[t] = best_index;
}

double InfoGainMap::unexplored_mass() const {
  double total = 0.0;
  for (std::size_t i = 0; i < mass_.size(); ++i) total += unexplored_[i] ? mass_[i] : 0.0;
  return total;
}

DiscGain InfoGainMap::query(double x, double y, double radius) const {
  if (!std::isfinite(x) || !std::isfinite(y)) {
    throw std::invalid_argument("query point must be finite, got (" + std::to_string(x) + ", " +
                                std::to_string(y) + ")");
  }
  if (!(radius > 0.0) || !std::isfinite(radius)) {
    throw std::invalid_argument("radius must be finite and > 0 m, got " + std::to_string(radius));
  }
  return disc_gain(x, y, radius);
}

DiscGain InfoGainMap::disc_gain(double x, double y, double radius) const {
  DiscGain gain;
  const double res = grid_.resolution();
  const int w = grid_.width();
  const double r2 = radius * radius;
  // Cell centres are at origin + (col + 0.5) * res: cx is x in column units relative to the first centre.
  const double inv_res = 1.0 / res;
  const double cx = (x - grid_.origin_x()) * inv_res - 0.5;
  const auto [row_lo, row_hi] = cell_span(y - radius, y + radius, grid_.origin_y(), res, grid_.height());
  for (int row = row_lo; row <= row_hi; ++row) {
    const double dy = cell_centre_y(grid_, row) - y;
    const double rem = r2 - dy * dy;
    if (rem < 0.0) continue;
    const double half_chord = std::sqrt(rem) * inv_res;
    // First and last column whose centre lies inside the chord. Where a bound falls within rounding error of
    // a cell centre, settle it with the exact test, the reference's (x_c - x)^2 + dy^2 <= r^2.
    auto inside = [&](int col) {
      const double dx = cell_centre_x(grid_, col) - x;
      return dx * dx + dy * dy <= r2;
    };
    const double lo = std::clamp(cx - half_chord, -1.0, static_cast<double>(w));
    const double hi = std::clamp(cx + half_chord, -1.0, static_cast<double>(w));
    int col_lo = ceil_to_int(lo), col_hi = floor_to_int(hi);
    constexpr double kNearCentre = 1e-9;  // in cells; rounding in cx and half_chord is ~1e-13
    const double lo_gap = col_lo - lo, hi_gap = hi - col_hi;  // both in [0, 1)
    if (lo_gap < kNearCentre || lo_gap > 1.0 - kNearCentre) {
      while (col_lo <= col_hi && col_lo < w && !inside(col_lo)) ++col_lo;
      while (col_lo > 0 && inside(col_lo - 1)) --col_lo;
    }
    if (hi_gap < kNearCentre || hi_gap > 1.0 - kNearCentre) {
      while (col_hi >= col_lo && col_hi >= 0 && !inside(col_hi)) --col_hi;
      while (col_hi + 1 < w && inside(col_hi + 1)) ++col_hi;
    }
    col_lo = std::max(col_lo, 0);
    col_hi = std::min(col_hi, w - 1);
    if (col_lo > col_hi) continue;
    const PrefixPair upto_hi = prefix_at(row, col_hi), before_lo = prefix_at(row, col_lo - 1);
    gain.entropy += upto_hi.entropy - before_lo.entropy;
    gain.semantic += upto_hi.semantic - before_lo.semantic;
  }
  return gain;
}

void InfoGainMap::query(const double* xy, std::size_t n, double radius, double* entropy_gain,
                        double* semantic_gain) const {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(xy[2 * i]) || !std::isfinite(xy[2 * i + 1])) {
      throw std::invalid_argument("points[" + std::to_string(i) + "] must be finite, got (" +
                                  std::to_string(xy[2 * i]) + ", " + std::to_string(xy[2 * i + 1]) + ")");
    }
  }
  if (!(radius > 0.0) || !std::isfinite(radius)) {
    throw std::invalid_argument("radius must be finite and > 0 m, got " + std::to_string(radius));
  }
  // Visit the points grouped by grid row (a counting sort): consecutive discs then read the same prefix rows
  // from cache instead of random rows of a multi-megabyte table. Results are written back in input order.
  const int h = grid_.height();
  auto bucket = [&](std::size_t i) {
    const double row = std::floor((xy[2 * i + 1] - grid_.origin_y()) / grid_.resolution());
    return static_cast<std::size_t>(std::clamp(row, -1.0, static_cast<double>(h)) + 1.0);
  };
  std::vector<std::size_t> start(static_cast<std::size_t>(h) + 3, 0), order(n);
  for (std::size_t i = 0; i < n; ++i) ++start[bucket(i) + 1];
  for (std::size_t b = 1; b < start.size(); ++b) start[b] += start[b - 1];
  for (std::size_t i = 0; i < n; ++i) order[start[bucket(i)]++] = i;
  for (const std::size_t i : order) {
    const DiscGain g = disc_gain(xy[2 * i], xy[2 * i + 1], radius);
    entropy_gain[i] = g.entropy;
    semantic_gain[i] = g.semantic;
  }
}

}  // namespace igv::mapping
