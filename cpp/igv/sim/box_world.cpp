#include "igv/sim/box_world.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace igv::sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// The grid never exceeds this many cells per axis (the cell size grows instead), bounding memory.
constexpr int kMaxGridCells = 2048;

// Clips [t0, t1] to the slab |p + t d| <= h of one box axis; false when the interval becomes empty.
inline bool clip_slab(double p, double d, double h, double& t0, double& t1) {
  if (d == 0.0) return std::abs(p) <= h;  // parallel: inside the slab for all t or never
  const double inv = 1.0 / d;
  double a = (-h - p) * inv;
  double b = (h - p) * inv;
  if (a > b) std::swap(a, b);
  t0 = std::max(t0, a);
  t1 = std::min(t1, b);
  return t0 <= t1;
}

// |yaw| beyond this (rad) is not an angle anyone means; cos/sin of huge arguments also lose accuracy.
constexpr double kMaxBoxYaw = 1e3;

std::string short_num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string box_field(std::size_t i, int k) {
  static const char* names[7] = {"cx", "cy", "cz", "sx", "sy", "sz", "yaw"};
  return "boxes[" + std::to_string(i) + "]." + names[k];
}

}  // namespace

bool ray_box_interval(const OrientedBox& box, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                      double& t_enter, double& t_exit) {
  // Rotate the ray into the box frame (by -yaw about z) so the box is axis aligned there.
  const double px = origin.x() - box.cx, py = origin.y() - box.cy;
  const double lx = box.cos_yaw * px + box.sin_yaw * py;
  const double ly = -box.sin_yaw * px + box.cos_yaw * py;
  const double dx = box.cos_yaw * dir.x() + box.sin_yaw * dir.y();
  const double dy = -box.sin_yaw * dir.x() + box.cos_yaw * dir.y();
  double t0 = -kInf, t1 = kInf;
  if (!clip_slab(origin.z() - box.cz, dir.z(), box.hz, t0, t1)) return false;
  if (!clip_slab(lx, dx, box.hx, t0, t1)) return false;
  if (!clip_slab(ly, dy, box.hy, t0, t1)) return false;
  t_enter = t0;
  t_exit = t1;
  return true;
}

BoxWorld::BoxWorld(const std::vector<BoxSpec>& boxes, std::vector<int> instance_ids,
                   std::vector<int> category_ids, double cell_size)
    : specs_(boxes), instance_ids_(std::move(instance_ids)), category_ids_(std::move(category_ids)) {
  if (instance_ids_.size() != boxes.size()) {
    throw std::invalid_argument("instance_ids must have one entry per box (" + std::to_string(boxes.size()) +
                                "), got " + std::to_string(instance_ids_.size()));
  }
  if (category_ids_.size() != boxes.size()) {
    throw std::invalid_argument("category_ids must have one entry per box (" + std::to_string(boxes.size()) +
                                "), got " + std::to_string(category_ids_.size()));
  }
  if (!std::isfinite(cell_size)) {
    throw std::invalid_argument("cell_size must be finite (<= 0 = automatic), got " +
                                std::to_string(cell_size));
  }
  validate_and_prepare(boxes);
  build_grid(cell_size);
}

void BoxWorld::validate_and_prepare(const std::vector<BoxSpec>& boxes) {
  boxes_.reserve(boxes.size());
  footprints_.reserve(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const BoxSpec& b = boxes[i];
    for (int k = 0; k < 7; ++k) {
      if (!std::isfinite(b[k])) {
        throw std::invalid_argument("boxes must be finite, got " + box_field(i, k) + " = " +
                                    std::to_string(b[k]));
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (std::abs(b[k]) > kMaxBoxCoordinate) {
        throw std::invalid_argument("box centres must lie within +-" + short_num(kMaxBoxCoordinate) +
                                    " m (kMaxBoxCoordinate), got " + box_field(i, k) + " = " +
                                    short_num(b[k]));
      }
    }
    for (int k = 3; k < 6; ++k) {
      if (!(b[k] > 0.0)) {
        throw std::invalid_argument("box sizes must be > 0, got " + box_field(i, k) + " = " +
                                    std::to_string(b[k]));
      }
      if (b[k] > kMaxBoxCoordinate) {
        throw std::invalid_argument("box sizes must be <= " + short_num(kMaxBoxCoordinate) +
                                    " m (kMaxBoxCoordinate), got " + box_field(i, k) + " = " +
                                    short_num(b[k]));
      }
    }
    if (std::abs(b[6]) > kMaxBoxYaw) {
      throw std::invalid_argument("box yaw must lie within +-" + short_num(kMaxBoxYaw) + " rad, got " +
                                  box_field(i, 6) + " = " + short_num(b[6]));
    }
    const double c = std::cos(b[6]), s = std::sin(b[6]);
    boxes_.push_back({b[0], b[1], b[2], 0.5 * b[3], 0.5 * b[4], 0.5 * b[5], c, s});
    // World-axis half extents of the rotated footprint rectangle.
    const double ex = std::abs(c) * 0.5 * b[3] + std::abs(s) * 0.5 * b[4];
    const double ey = std::abs(s) * 0.5 * b[3] + std::abs(c) * 0.5 * b[4];
    footprints_.push_back({b[0] - ex, b[1] - ey, b[0] + ex, b[1] + ey});
  }
}

BoxWorld::GridRange BoxWorld::footprint_cells(std::size_t i) const {
  const auto& f = footprints_[i];
  auto col = [&](double x) {
    return std::clamp(static_cast<int>(std::floor((x - grid_x0_) / cell_size_)), 0, grid_w_ - 1);
  };
  auto row = [&](double y) {
    return std::clamp(static_cast<int>(std::floor((y - grid_y0_) / cell_size_)), 0, grid_h_ - 1);
  };
  return {col(f[0]), col(f[2]), row(f[1]), row(f[3])};
}

void BoxWorld::build_grid(double cell_size) {
  double x0 = 0.0, y0 = 0.0, x1 = 1.0, y1 = 1.0;
  if (!footprints_.empty()) {
    x0 = y0 = kInf;
    x1 = y1 = -kInf;
    for (const auto& f : footprints_) {
      x0 = std::min(x0, f[0]);
      y0 = std::min(y0, f[1]);
      x1 = std::max(x1, f[2]);
      y1 = std::max(y1, f[3]);
    }
  }
  const double extent = std::max({x1 - x0, y1 - y0, 1e-6});
  if (cell_size <= 0.0) {
    // About one furniture-sized cell: small enough that a ray meets few boxes per cell, large enough
    // that a 5 m ray crosses few cells (tuned with benchmarks/bench_sim.py).
    const double area = std::max((x1 - x0) * (y1 - y0), 1e-6);
    cell_size = std::clamp(0.5 * std::sqrt(area / std::max<std::size_t>(boxes_.size(), 1)), 0.1, 2.0);
  }
  cell_size_ = std::max(cell_size, extent / kMaxGridCells);
  grid_x0_ = x0;
  grid_y0_ = y0;
  grid_w_ = std::max(1, static_cast<int>(std::ceil((x1 - x0) / cell_size_)));
  grid_h_ = std::max(1, static_cast<int>(std::ceil((y1 - y0) / cell_size_)));
  const std::size_t n_cells = static_cast<std::size_t>(grid_w_) * grid_h_;

  // Boxes spanning a large share of the grid (floors) would sit in most cells; test them once per ray.
  std::vector<char> is_global(boxes_.size(), 0);
  std::vector<std::int32_t> counts(n_cells + 1, 0);
  for (std::size_t i = 0; i < boxes_.size(); ++i) {
    const GridRange g = footprint_cells(i);
    const std::size_t covered = static_cast<std::size_t>(g.c1 - g.c0 + 1) * (g.r1 - g.r0 + 1);
    if (covered > 16 && covered * 8 > n_cells) {
      is_global[i] = 1;
      global_boxes_.push_back(static_cast<std::int32_t>(i));
      continue;
    }
    for (int r = g.r0; r <= g.r1; ++r)
      for (int c = g.c0; c <= g.c1; ++c) ++counts[static_cast<std::size_t>(r) * grid_w_ + c + 1];
  }
  for (std::size_t k = 1; k <= n_cells; ++k) counts[k] += counts[k - 1];
  cell_start_ = counts;
  cell_boxes_.assign(static_cast<std::size_t>(cell_start_.back()), 0);
  std::vector<std::int32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < boxes_.size(); ++i) {
    if (is_global[i]) continue;
    const GridRange g = footprint_cells(i);
    for (int r = g.r0; r <= g.r1; ++r)
      for (int c = g.c0; c <= g.c1; ++c)
        cell_boxes_[fill[static_cast<std::size_t>(r) * grid_w_ + c]++] = static_cast<std::int32_t>(i);
  }
}

template <typename Visit>
void BoxWorld::walk_cells(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                          Visit&& visit) const {
  // Clip the ray to the grid rectangle; outside it there are no (non-global) boxes.
  double t0 = 0.0, t1 = t_max;
  const double gx1 = grid_x0_ + grid_w_ * cell_size_, gy1 = grid_y0_ + grid_h_ * cell_size_;
  auto clip = [&](double p, double dp, double lo, double hi) {
    if (dp == 0.0) return p >= lo && p <= hi;
    double a = (lo - p) / dp, b = (hi - p) / dp;
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    return t0 <= t1;
  };
  if (!clip(o.x(), d.x(), grid_x0_, gx1) || !clip(o.y(), d.y(), grid_y0_, gy1)) return;

  const double sx = o.x() + t0 * d.x(), sy = o.y() + t0 * d.y();
  int col = std::clamp(static_cast<int>(std::floor((sx - grid_x0_) / cell_size_)), 0, grid_w_ - 1);
  int row = std::clamp(static_cast<int>(std::floor((sy - grid_y0_) / cell_size_)), 0, grid_h_ - 1);
  const int step_c = d.x() > 0.0 ? 1 : -1;
  const int step_r = d.y() > 0.0 ? 1 : -1;
  // Ray parameter at which the next column / row boundary is crossed, and the spacing between them.
  auto next_boundary = [&](double p, double dp, double g0, int idx) {
    if (dp == 0.0) return kInf;
    const double edge = g0 + (dp > 0.0 ? idx + 1 : idx) * cell_size_;
    return (edge - p) / dp;
  };
  double t_next_c = next_boundary(o.x(), d.x(), grid_x0_, col);
  double t_next_r = next_boundary(o.y(), d.y(), grid_y0_, row);
  const double dt_c = d.x() == 0.0 ? kInf : cell_size_ / std::abs(d.x());
  const double dt_r = d.y() == 0.0 ? kInf : cell_size_ / std::abs(d.y());
  double t_enter = t0;
  while (true) {
    const double t_exit = std::min(t_next_c, t_next_r);
    if (!visit(static_cast<std::size_t>(row) * grid_w_ + col, t_enter, t_exit)) return;
    t_enter = t_exit;
    if (t_exit >= t1) return;
    if (t_next_c < t_next_r) {
      col += step_c;
      if (col < 0 || col >= grid_w_) return;
      t_next_c += dt_c;
    } else {
      row += step_r;
      if (row < 0 || row >= grid_h_) return;
      t_next_r += dt_r;
    }
  }
}

void BoxWorld::test_boxes(const std::int32_t* first, const std::int32_t* last, const Eigen::Vector3d& origin,
                          const Eigen::Vector3d& dir, RayHit& best) const {
  for (const std::int32_t* it = first; it != last; ++it) {
    double t_enter, t_exit;
    if (!ray_box_interval(boxes_[*it], origin, dir, t_enter, t_exit) || t_exit < 0.0) continue;
    const double t = std::max(t_enter, 0.0);  // inside the box: the surface is at the origin
    // The brute-force order: the smallest t, and among equal ones the lowest box index.
    if (t < best.t || (t == best.t && best.box >= 0 && *it < best.box)) best = {t, *it};
  }
}

RayHit BoxWorld::raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
                         bool accelerated) const {
  RayHit best{t_max, -1};
  if (!accelerated) {
    for (std::size_t i = 0; i < boxes_.size(); ++i) {
      const auto idx = static_cast<std::int32_t>(i);
      test_boxes(&idx, &idx + 1, origin, dir, best);
    }
  } else {
    test_boxes(global_boxes_.data(), global_boxes_.data() + global_boxes_.size(), origin, dir, best);
    walk_cells(origin, dir, best.t, [&](std::size_t cell, double, double t_exit) {
      test_boxes(cell_boxes_.data() + cell_start_[cell], cell_boxes_.data() + cell_start_[cell + 1], origin,
                 dir, best);
      // A hit before the cell exit cannot be beaten by later cells (one at the exit may be tied there).
      return best.t >= t_exit;
    });
  }
  if (best.box < 0) best.t = kInf;
  return best;
}

void BoxWorld::footprint_spans(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
                               std::vector<FootprintSpan>& spans, std::vector<char>& seen) const {
  spans.clear();
  seen.assign(boxes_.size(), 0);
  auto add = [&](std::int32_t i) {
    if (seen[i]) return;  // a box listed in several cells is collected once
    seen[i] = 1;
    const OrientedBox& b = boxes_[i];
    const double px = origin.x() - b.cx, py = origin.y() - b.cy;
    double t0 = -kInf, t1 = kInf;
    if (!clip_slab(b.cos_yaw * px + b.sin_yaw * py, b.cos_yaw * dir.x() + b.sin_yaw * dir.y(), b.hx, t0, t1))
      return;
    if (!clip_slab(-b.sin_yaw * px + b.cos_yaw * py, -b.sin_yaw * dir.x() + b.cos_yaw * dir.y(), b.hy, t0,
                   t1))
      return;
    if (t1 >= 0.0 && t0 < t_max) spans.push_back({t0, t1, i});
  };
  for (std::int32_t i : global_boxes_) add(i);
  walk_cells(origin, dir, t_max, [&](std::size_t cell, double, double) {
    for (std::int32_t k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) add(cell_boxes_[k]);
    return true;  // the rows of a column end at different boxes: collect the whole range
  });
  std::sort(spans.begin(), spans.end(),
            [](const FootprintSpan& a, const FootprintSpan& b) { return a.t_enter < b.t_enter; });
}

RayHit BoxWorld::raycast_spans(const std::vector<FootprintSpan>& spans, double origin_z, double dir_z,
                               double t_max) const {
  RayHit best{t_max, -1};
  for (const FootprintSpan& s : spans) {
    if (s.t_enter > best.t) break;  // sorted by footprint entry, which no hit can precede
    const OrientedBox& b = boxes_[s.box];
    double t0 = s.t_enter, t1 = s.t_exit;
    if (!clip_slab(origin_z - b.cz, dir_z, b.hz, t0, t1) || t1 < 0.0) continue;
    const double t = std::max(t0, 0.0);
    if (t < best.t || (t == best.t && best.box >= 0 && s.box < best.box)) best = {t, s.box};  // as above
  }
  if (best.box < 0) best.t = kInf;
  return best;
}

int DirectionBins::bin_of(double slope) const {
  const double x = (slope - s_lo) / (s_hi - s_lo) * count;
  if (!(x >= 0.0)) return 0;  // NaN too
  return x >= count ? count - 1 : static_cast<int>(x);
}

void BoxWorld::bin_directions(const Eigen::Vector2d& origin, const Eigen::Vector2d& forward, double s_lo,
                              double s_hi, int count, double reach, DirectionBins& bins) const {
  if (!(s_lo < s_hi) || count <= 0 || !(reach >= 0.0)) {
    throw std::invalid_argument("bin_directions needs s_lo < s_hi, count > 0 and reach >= 0");
  }
  bins.origin = origin;
  bins.forward = forward.normalized();
  bins.right = {bins.forward.y(), -bins.forward.x()};
  bins.s_lo = s_lo;
  bins.s_hi = s_hi;
  bins.count = count;
  // Candidates: the global boxes and those listed in the grid cells within reach (a superset).
  std::vector<char> seen(boxes_.size(), 0);
  std::vector<std::int32_t> near(global_boxes_.begin(), global_boxes_.end());
  for (std::int32_t i : global_boxes_) seen[i] = 1;
  if (grid_w_ > 0) {
    auto cell = [&](double v, double v0, int n) {
      return std::clamp(static_cast<int>(std::floor((v - v0) / cell_size_)), 0, n - 1);
    };
    const int c0 = cell(origin.x() - reach, grid_x0_, grid_w_),
              c1 = cell(origin.x() + reach, grid_x0_, grid_w_);
    const int r0 = cell(origin.y() - reach, grid_y0_, grid_h_),
              r1 = cell(origin.y() + reach, grid_y0_, grid_h_);
    for (int r = r0; r <= r1; ++r) {
      for (int c = c0; c <= c1; ++c) {
        const std::size_t k = static_cast<std::size_t>(r) * grid_w_ + c;
        for (std::int32_t j = cell_start_[k]; j < cell_start_[k + 1]; ++j) {
          const std::int32_t i = cell_boxes_[j];
          if (!seen[i]) {
            seen[i] = 1;
            near.push_back(i);
          }
        }
      }
    }
  }
  // Per candidate: the footprint's horizontal distance and the bins of its slope interval.
  struct Item {
    double distance;
    std::int32_t box, bin0, bin1;
  };
  std::vector<Item> items;
  items.reserve(near.size());
  constexpr double kAhead = 1e-9;  // m: the half-plane of directions a forward-going ray can take
  for (std::int32_t i : near) {
    const OrientedBox& b = boxes_[i];
    // Distance from the origin to the footprint rectangle, in the box frame.
    const double px = origin.x() - b.cx, py = origin.y() - b.cy;
    const double lx = b.cos_yaw * px + b.sin_yaw * py, ly = -b.sin_yaw * px + b.cos_yaw * py;
    const double distance =
        std::hypot(std::max(std::abs(lx) - b.hx, 0.0), std::max(std::abs(ly) - b.hy, 0.0));
    if (distance > reach) continue;
    if (distance < 1e-6) {  // at or inside the footprint: every direction may meet it at once
      items.push_back({distance, i, 0, count - 1});
      continue;
    }
    // The footprint's corners in (forward, right) coordinates, clipped to forward >= kAhead
    // (Sutherland-Hodgman against one half-plane); the slopes of the clipped polygon's vertices bound the
    // slopes of every ray that crosses it.
    std::array<Eigen::Vector2d, 4> corner;
    const double ex[4] = {b.hx, -b.hx, -b.hx, b.hx}, ey[4] = {b.hy, b.hy, -b.hy, -b.hy};
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d p(b.cx + b.cos_yaw * ex[k] - b.sin_yaw * ey[k] - origin.x(),
                              b.cy + b.sin_yaw * ex[k] + b.cos_yaw * ey[k] - origin.y());
      corner[k] = {p.dot(bins.forward), p.dot(bins.right)};
    }
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    auto take = [&](const Eigen::Vector2d& q) {
      const double slope = q.y() / q.x();
      lo = std::min(lo, slope);
      hi = std::max(hi, slope);
    };
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d &a = corner[k], &c = corner[(k + 1) % 4];
      if (a.x() >= kAhead) take(a);
      if ((a.x() >= kAhead) != (c.x() >= kAhead)) take(a + (kAhead - a.x()) / (c.x() - a.x()) * (c - a));
    }
    if (!(lo <= hi)) continue;  // entirely behind the origin: no forward ray meets it
    // One bin of padding each way absorbs rounding in the slopes.
    const int bin0 = std::max(0, bins.bin_of(lo) - 1), bin1 = std::min(count - 1, bins.bin_of(hi) + 1);
    items.push_back({distance, i, bin0, bin1});
  }
  // Filled in increasing distance (then box index), each bin's list comes out sorted.
  std::sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.box < b.box);
  });
  bins.start.assign(static_cast<std::size_t>(count) + 1, 0);
  for (const Item& it : items)
    for (int k = it.bin0; k <= it.bin1; ++k) ++bins.start[k + 1];
  for (int k = 0; k < count; ++k) bins.start[k + 1] += bins.start[k];
  bins.boxes.resize(bins.start.back());
  bins.distance.resize(bins.start.back());
  std::vector<std::int32_t> fill(bins.start.begin(), bins.start.end() - 1);
  for (const Item& it : items) {
    for (int k = it.bin0; k <= it.bin1; ++k) {
      bins.boxes[fill[k]] = it.box;
      bins.distance[fill[k]++] = it.distance;
    }
  }
}

RayHit BoxWorld::raycast_bin(const DirectionBins& bins, const Eigen::Vector3d& origin,
                             const Eigen::Vector3d& dir, double t_max) const {
  const Eigen::Vector2d h(dir.x(), dir.y());
  const int bin = bins.bin_of(h.dot(bins.right) / h.dot(bins.forward));
  // A hit at ray parameter t lies t |h| from the origin horizontally, so a box at footprint distance D
  // needs t >= D / |h|; the bound is loosened by a relative 1e-12 for rounding.
  const double inv_h = 1.0 / h.norm();
  RayHit best{t_max, -1};
  for (std::int32_t k = bins.start[bin]; k < bins.start[bin + 1]; ++k) {
    if (bins.distance[k] * inv_h * (1.0 - 1e-12) > best.t) break;
    const std::int32_t i = bins.boxes[k];
    double t_enter, t_exit;
    if (!ray_box_interval(boxes_[i], origin, dir, t_enter, t_exit) || t_exit < 0.0) continue;
    const double t = std::max(t_enter, 0.0);
    // The brute-force order: the smallest t, and among equal ones the lowest box index.
    if (t < best.t || (t == best.t && best.box >= 0 && i < best.box)) best = {t, i};
  }
  if (best.box < 0) best.t = kInf;
  return best;
}

bool BoxWorld::line_of_sight(const Eigen::Vector3d& a, const Eigen::Vector3d& b, int ignore_instance) const {
  for (const Eigen::Vector3d& p : {a, b}) {
    if (!p.allFinite()) throw std::invalid_argument("line_of_sight endpoints must be finite");
  }
  const Eigen::Vector3d d = b - a;
  const double length = d.norm();
  // Overlaps shorter than this (in metres) are surface contacts, not blocking.
  const double min_overlap = 1e-9 / std::max(length, 1e-12);
  auto blocks = [&](std::int32_t i) {
    if (ignore_instance >= 0 && instance_ids_[i] == ignore_instance) return false;
    double t_enter, t_exit;
    if (!ray_box_interval(boxes_[i], a, d, t_enter, t_exit)) return false;
    return std::min(t_exit, 1.0) - std::max(t_enter, 0.0) > min_overlap;
  };
  if (std::any_of(global_boxes_.begin(), global_boxes_.end(), blocks)) return false;
  bool clear = true;
  walk_cells(a, d, 1.0, [&](std::size_t cell, double, double) {
    clear = std::none_of(cell_boxes_.data() + cell_start_[cell], cell_boxes_.data() + cell_start_[cell + 1],
                         blocks);
    return clear;
  });
  return clear;
}

}  // namespace igv::sim
