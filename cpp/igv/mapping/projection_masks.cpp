// The 2D products of a projected grid (declared in occupancy_map.hpp): the exact distance transform,
// the navigable mask built on it, and the frontier mask. Free functions, so that NavigableMap and the
// tests use the same rules as OccupancyMap.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "igv/mapping/occupancy_map.hpp"
#include "igv/mapping/occupancy_map_internal.hpp"

namespace igv::mapping {

namespace {

using occupancy_detail::frontier_at;
using occupancy_detail::num;

constexpr double kInf = std::numeric_limits<double>::infinity();

// Lower envelope of parabolas (Felzenszwalb & Huttenlocher 2012, "Distance Transforms of
// Sampled Functions", alg. DT(f)) restricted to the finite samples of f, so that lines
// without sites need no "large number" stand-in for infinity.
void distance_transform_1d(const std::vector<double>& f, std::vector<double>& d, std::vector<int>& v,
                           std::vector<double>& z) {
  const int n = static_cast<int>(f.size());
  int k = -1;
  auto intersection = [&f](int q, int p) {
    return ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * q - 2.0 * p);
  };
  for (int q = 0; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    double s = -kInf;
    while (k >= 0 && (s = intersection(q, v[k])) <= z[k]) --k;
    ++k;
    v[k] = q;
    z[k] = k == 0 ? -kInf : s;
    z[k + 1] = kInf;
  }
  if (k < 0) {
    std::fill(d.begin(), d.end(), kInf);
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const double dq = q - v[j];
    d[q] = dq * dq + f[v[j]];
  }
}

}  // namespace

std::vector<double> squared_distance_to_sites(const std::vector<std::uint8_t>& is_site, int height,
                                              int width) {
  if (height <= 0 || width <= 0 || is_site.size() != static_cast<std::size_t>(height) * width) {
    throw std::invalid_argument("is_site must hold height*width = " + std::to_string(height) + "*" +
                                std::to_string(width) + " cells, got " + std::to_string(is_site.size()));
  }
  std::vector<double> dist(is_site.size());
  for (std::size_t i = 0; i < is_site.size(); ++i) dist[i] = is_site[i] ? 0.0 : kInf;
  const int n = std::max(height, width);
  std::vector<double> f, d;
  std::vector<int> v(n);
  std::vector<double> z(n + 1);
  // Separable: 1D transforms along columns, then along rows of the result.
  f.resize(height);
  d.resize(height);
  for (int c = 0; c < width; ++c) {
    for (int r = 0; r < height; ++r) f[r] = dist[static_cast<std::size_t>(r) * width + c];
    distance_transform_1d(f, d, v, z);
    for (int r = 0; r < height; ++r) dist[static_cast<std::size_t>(r) * width + c] = d[r];
  }
  f.resize(width);
  d.resize(width);
  for (int r = 0; r < height; ++r) {
    std::copy_n(dist.begin() + static_cast<std::ptrdiff_t>(r) * width, width, f.begin());
    distance_transform_1d(f, d, v, z);
    std::copy(d.begin(), d.end(), dist.begin() + static_cast<std::ptrdiff_t>(r) * width);
  }
  return dist;
}

std::vector<std::uint8_t> navigable_mask(const std::vector<std::int8_t>& projection, const Grid2D& grid,
                                         double robot_radius) {
  if (!std::isfinite(robot_radius) || robot_radius < 0.0) {
    throw std::invalid_argument("robot_radius must be finite and >= 0, got " + num(robot_radius));
  }
  if (projection.size() != grid.size()) {
    throw std::invalid_argument("projection must hold " + std::to_string(grid.size()) + " cells, got " +
                                std::to_string(projection.size()));
  }
  std::vector<std::uint8_t> occupied(projection.size());
  for (std::size_t i = 0; i < projection.size(); ++i) {
    occupied[i] = projection[i] == static_cast<std::int8_t>(CellState::Occupied);
  }
  const std::vector<double> d2 = squared_distance_to_sites(occupied, grid.height(), grid.width());
  const double radius_cells = robot_radius / grid.resolution();
  std::vector<std::uint8_t> mask(projection.size());
  for (std::size_t i = 0; i < projection.size(); ++i) {
    mask[i] =
        projection[i] == static_cast<std::int8_t>(CellState::Free) && d2[i] > radius_cells * radius_cells;
  }
  return mask;
}

std::vector<std::uint8_t> frontier_mask(const std::vector<std::int8_t>& projection, int height, int width) {
  if (height <= 0 || width <= 0 || projection.size() != static_cast<std::size_t>(height) * width) {
    throw std::invalid_argument("projection must hold height*width = " + std::to_string(height) + "*" +
                                std::to_string(width) + " cells, got " + std::to_string(projection.size()));
  }
  std::vector<std::uint8_t> mask(projection.size(), 0);
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      mask[static_cast<std::size_t>(r) * width + c] = frontier_at(projection, height, width, r, c) ? 1 : 0;
    }
  }
  return mask;
}

}  // namespace igv::mapping
