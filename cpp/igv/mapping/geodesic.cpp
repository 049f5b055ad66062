#include "igv/mapping/geodesic.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <stdexcept>
#include <string>
#include <utility>

namespace igv::mapping {

namespace {

struct Move {
  int dr, dc;
  double length;                           // in cells
  std::vector<std::pair<int, int>> swept;  // cells (offsets) the segment touches, excluding the origin
};

// Does the segment (0,0)-(r1,c1) touch the closed square of side 1 centred on (r, c)? (Liang-Barsky.)
bool segment_touches_cell(double r1, double c1, int r, int c) {
  double t0 = 0.0, t1 = 1.0;
  constexpr double eps = 1e-12;
  for (auto [p, d] : {std::pair<double, double>{-static_cast<double>(r), r1},
                      std::pair<double, double>{-static_cast<double>(c), c1}}) {
    // Need |p + t d| <= 0.5 (p = start - centre).
    if (d == 0.0) {
      if (std::abs(p) > 0.5 + eps) return false;
      continue;
    }
    double a = (-0.5 - eps - p) / d, b = (0.5 + eps - p) / d;
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

std::vector<Move> make_moves() {
  std::vector<Move> moves;
  for (int dr = -3; dr <= 3; ++dr) {
    for (int dc = -3; dc <= 3; ++dc) {
      if (std::gcd(std::abs(dr), std::abs(dc)) != 1) continue;  // also drops (0, 0)
      Move m{dr, dc, std::hypot(dr, dc), {}};
      for (int r = std::min(0, dr); r <= std::max(0, dr); ++r)
        for (int c = std::min(0, dc); c <= std::max(0, dc); ++c)
          if ((r != 0 || c != 0) && segment_touches_cell(dr, dc, r, c)) m.swept.emplace_back(r, c);
      moves.push_back(std::move(m));
    }
  }
  return moves;  // 32 moves
}

const std::vector<Move>& moves() {
  static const std::vector<Move> table = make_moves();
  return table;
}

void check_in_grid(const NavGrid& grid, const Cell& s, const std::string& name) {
  if (s.row < 0 || s.col < 0 || s.row >= grid.height || s.col >= grid.width) {
    throw std::invalid_argument(name + " (row=" + std::to_string(s.row) + ", col=" + std::to_string(s.col) +
                                ") lies outside the " + std::to_string(grid.height) + "x" +
                                std::to_string(grid.width) + " grid");
  }
}

void check_source(const NavGrid& grid, const Cell& s, const std::string& name) {
  check_in_grid(grid, s, name);
  if (!grid.is_free(s.row, s.col)) {
    throw std::invalid_argument(name + " (row=" + std::to_string(s.row) + ", col=" + std::to_string(s.col) +
                                ") lies on a blocked cell");
  }
}

void check_sources(const NavGrid& grid, const std::vector<Cell>& sources) {
  for (std::size_t i = 0; i < sources.size(); ++i)
    check_source(grid, sources[i], "sources[" + std::to_string(i) + "]");
}

// The grid with kPad blocked cells around it, so that a move (at most 3 cells) never needs a bounds
// check: a cell off the grid reads as blocked, as NavGrid::is_free says. Indices are row-major in the padded
// grid, which orders cells as the unpadded row-major index does (the heap's tie-break stays the same).
constexpr int kPad = 3;

struct PaddedGrid {
  int width;  // padded
  std::vector<std::uint8_t> free;

  explicit PaddedGrid(const NavGrid& grid)
      : width(grid.width + 2 * kPad),
        free(static_cast<std::size_t>(grid.height + 2 * kPad) * (grid.width + 2 * kPad), 0) {
    for (int r = 0; r < grid.height; ++r) {
      const std::uint8_t* row = grid.free + static_cast<std::size_t>(r) * grid.width;
      std::uint8_t* out = &free[index(r, 0)];
      for (int c = 0; c < grid.width; ++c) out[c] = row[c] != 0;
    }
  }
  long index(int row, int col) const { return static_cast<long>(row + kPad) * width + col + kPad; }
};

// A move as index offsets in the padded grid.
struct MoveOffsets {
  long target;
  double length;
  std::vector<long> swept;
};

std::vector<MoveOffsets> move_offsets(int padded_width) {
  std::vector<MoveOffsets> out;
  for (const Move& m : moves()) {
    MoveOffsets o{static_cast<long>(m.dr) * padded_width + m.dc, m.length, {}};
    for (const auto& [r, c] : m.swept) o.swept.push_back(static_cast<long>(r) * padded_width + c);
    out.push_back(std::move(o));
  }
  return out;
}

// Multi-source Dijkstra in cell units. Once `stop` (if >= 0) is settled at d: with a negative
// stop_margin it ends there; otherwise it goes on until the next cell to settle lies beyond d + stop_margin
// (cells), and every cell not settled by then (tentative values included) is set to +inf. The cells it
// settles, and the order it settles them in, are those of the search without a stop.
// parent (optional) receives the predecessor cell index of each reached cell.
std::vector<double> dijkstra(const NavGrid& grid, const std::vector<Cell>& sources, long stop,
                             std::vector<long>* parent, double stop_margin = -1.0) {
  const PaddedGrid padded(grid);
  const std::vector<MoveOffsets> offsets = move_offsets(padded.width);
  const std::uint8_t* free = padded.free.data();
  std::vector<double> dist(padded.free.size(), std::numeric_limits<double>::infinity());
  std::vector<long> from;
  if (parent) from.assign(padded.free.size(), -1);
  using Entry = std::pair<double, long>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  for (const auto& s : sources) {
    const long k = padded.index(s.row, s.col);
    dist[k] = 0.0;
    open.emplace(0.0, k);
  }
  const long stop_k =
      stop >= 0 ? padded.index(static_cast<int>(stop / grid.width), static_cast<int>(stop % grid.width)) : -1;
  double limit = std::numeric_limits<double>::infinity();
  while (!open.empty()) {
    const auto [d, k] = open.top();
    if (d > limit) break;  // the first cell beyond the margin: no later one can lie within it
    open.pop();
    if (d > dist[k]) continue;  // stale entry
    if (k == stop_k) {
      if (stop_margin < 0.0) break;
      limit = d + stop_margin;
    }
    for (const MoveOffsets& m : offsets) {
      const long k2 = k + m.target;
      if (!free[k2]) continue;
      const double nd = d + m.length;
      if (nd >= dist[k2]) continue;
      const bool clear =
          std::all_of(m.swept.begin(), m.swept.end(), [&](long o) { return free[k + o] != 0; });
      if (!clear) continue;
      dist[k2] = nd;
      if (parent) from[k2] = k;
      open.emplace(nd, k2);
    }
  }
  // Back to the unpadded layout (and parents to unpadded indices).
  std::vector<double> out(static_cast<std::size_t>(grid.height) * grid.width);
  if (parent) parent->assign(out.size(), -1);
  for (int r = 0; r < grid.height; ++r) {
    for (int c = 0; c < grid.width; ++c) {
      const long k = padded.index(r, c);
      double v = dist[k];
      if (v > limit) v = std::numeric_limits<double>::infinity();  // tentative only, or never reached
      out[static_cast<std::size_t>(r) * grid.width + c] = v;
      if (parent && from[k] >= 0) {
        const long pr = from[k] / padded.width - kPad, pc = from[k] % padded.width - kPad;
        (*parent)[static_cast<std::size_t>(r) * grid.width + c] = pr * grid.width + pc;
      }
    }
  }
  return out;
}

std::vector<float> to_metres(const std::vector<double>& cells, double resolution) {
  std::vector<float> metres(cells.size());
  std::transform(cells.begin(), cells.end(), metres.begin(),
                 [&](double d) { return static_cast<float>(d * resolution); });
  return metres;
}

}  // namespace

void check_geodesic_grid_size(long long height, long long width) {
  if (height > 0 && width > 0 && height > kMaxGeodesicCells / width) {
    throw std::invalid_argument("free has " + std::to_string(height) + "x" + std::to_string(width) +
                                " cells, more than the geodesic limit of " +
                                std::to_string(kMaxGeodesicCells) +
                                " (2^24, e.g. 4096x4096); use a coarser grid or crop it");
  }
}

void NavGrid::validate() const {
  if (height <= 0 || width <= 0) {
    throw std::invalid_argument("free must be a non-empty (H, W) grid, got " + std::to_string(height) + "x" +
                                std::to_string(width));
  }
  check_geodesic_grid_size(height, width);
  if (!std::isfinite(resolution) || !(resolution > 0.0)) {
    throw std::invalid_argument("resolution must be finite and > 0, got " + std::to_string(resolution));
  }
}

std::vector<float> geodesic_distance(const NavGrid& grid, const std::vector<Cell>& sources) {
  grid.validate();
  check_sources(grid, sources);
  return to_metres(dijkstra(grid, sources, -1, nullptr), grid.resolution);
}

std::vector<float> geodesic_distance_until(const NavGrid& grid, const std::vector<Cell>& sources, Cell until,
                                           double margin) {
  grid.validate();
  check_sources(grid, sources);
  check_in_grid(grid, until, "until");
  if (!std::isfinite(margin) || margin < 0.0) {
    throw std::invalid_argument("margin must be finite and >= 0 (metres), got " + std::to_string(margin));
  }
  const long stop = static_cast<long>(until.row) * grid.width + until.col;
  return to_metres(dijkstra(grid, sources, stop, nullptr, margin / grid.resolution), grid.resolution);
}

std::vector<Cell> geodesic_path(const NavGrid& grid, Cell start, Cell goal) {
  grid.validate();
  check_source(grid, start, "start");
  check_source(grid, goal, "goal");
  const long goal_k = static_cast<long>(goal.row) * grid.width + goal.col;
  std::vector<long> parent;
  const std::vector<double> dist = dijkstra(grid, {start}, goal_k, &parent);
  if (!std::isfinite(dist[goal_k])) return {};
  std::vector<Cell> path;
  for (long k = goal_k; k >= 0; k = parent[k]) {
    path.push_back({static_cast<int>(k / grid.width), static_cast<int>(k % grid.width)});
  }
  std::reverse(path.begin(), path.end());
  return path;
}

}  // namespace igv::mapping
