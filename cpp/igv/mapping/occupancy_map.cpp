#include "igv/mapping/occupancy_map.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace igv::mapping {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Tolerance (in voxels) for cell/voxel boundaries that coincide up to rounding, so that
// a 0.05 m grid over a 0.1 m octree maps each cell to exactly one voxel column.
constexpr double kBoundaryEps = 1e-6;
// Dense column bookkeeping is O(columns); refuse absurd grid/voxel ratios up front.
constexpr long long kMaxColumns = 64LL * 1024 * 1024;

std::string num(double v) { return std::to_string(v); }

void require_finite_positive(double value, const char* name) {
  if (!std::isfinite(value) || !(value > 0.0)) {
    throw std::invalid_argument(std::string(name) + " must be finite and > 0, got " + num(value));
  }
}

std::string short_num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void check_octree_resolution(double resolution) {
  if (!std::isfinite(resolution) || !(resolution >= kMinOctreeResolution) ||
      !(resolution <= kMaxOctreeResolution)) {
    throw std::invalid_argument("octree_resolution must be in [" + short_num(kMinOctreeResolution) + ", " +
                                short_num(kMaxOctreeResolution) + "] m, got " + short_num(resolution));
  }
}

// Whether coordinate c has an OctoMap key at this resolution: floor(c / resolution) in
// [-kOctreeKeyHalfRange, kOctreeKeyHalfRange), as coordToKeyChecked() decides, but without its int
// conversion (undefined for huge or infinite c).
bool coord_in_key_range(double c, double resolution) {
  const double voxel = std::floor(c * (1.0 / resolution));
  return voxel >= -kOctreeKeyHalfRange && voxel < kOctreeKeyHalfRange;  // false for NaN
}

void validate_options(const DepthInsertOptions& o) {
  require_finite_positive(o.max_range, "max_range");
  if (!std::isfinite(o.min_range) || o.min_range < 0.0 || o.min_range >= o.max_range) {
    throw std::invalid_argument("min_range must be in [0, max_range=" + num(o.max_range) + "), got " +
                                num(o.min_range));
  }
}

// Voxel index range [lo, hi] (inclusive) whose extent overlaps the open interval (a, b).
std::pair<int, int> overlapping_voxels(double a, double b, double inv_resolution) {
  const int lo = static_cast<int>(std::floor(a * inv_resolution + kBoundaryEps));
  const int hi = static_cast<int>(std::ceil(b * inv_resolution - kBoundaryEps)) - 1;
  return {lo, std::max(lo, hi)};
}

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

OccupancyMap::OccupancyMap(const Grid2D& grid, double octree_resolution) : grid_(grid) {
  check_octree_resolution(octree_resolution);
  tree_ = std::make_unique<octomap::OcTree>(octree_resolution);
  tree_->enableChangeDetection(true);
  reset_column_geometry();
}

OccupancyMap::~OccupancyMap() = default;
OccupancyMap::OccupancyMap(OccupancyMap&&) noexcept = default;
OccupancyMap& OccupancyMap::operator=(OccupancyMap&&) noexcept = default;

double OccupancyMap::octree_resolution() const { return tree_->getResolution(); }

const octomap::OcTree& OccupancyMap::octree() const {
  if (inner_nodes_stale_) {
    tree_->updateInnerOccupancy();
    inner_nodes_stale_ = false;
  }
  return *tree_;
}

void OccupancyMap::reset_column_geometry() {
  const double res = tree_->getResolution();
  const double inv_res = 1.0 / res;
  const double x_min = grid_.origin_x(), y_min = grid_.origin_y();
  const double x_max = x_min + grid_.width() * grid_.resolution();
  const double y_max = y_min + grid_.height() * grid_.resolution();
  if (!coord_in_key_range(x_min, res) || !coord_in_key_range(y_min, res) || !coord_in_key_range(x_max, res) ||
      !coord_in_key_range(y_max, res)) {
    throw std::invalid_argument("grid [" + num(x_min) + ", " + num(x_max) + "] x [" + num(y_min) + ", " +
                                num(y_max) + "] m exceeds the octree key range at octree_resolution " +
                                num(res));
  }
  const auto [x_lo, x_hi] = overlapping_voxels(x_min, x_max, inv_res);
  const auto [y_lo, y_hi] = overlapping_voxels(y_min, y_max, inv_res);
  const long long columns = static_cast<long long>(x_hi - x_lo + 1) * (y_hi - y_lo + 1);
  if (columns > kMaxColumns) {
    throw std::invalid_argument("octree_resolution " + num(res) +
                                " is too fine for the grid: " + std::to_string(columns) +
                                " voxel columns (at most " + std::to_string(kMaxColumns) + ")");
  }
  column_x0_ = x_lo;
  column_y0_ = y_lo;
  columns_x_ = x_hi - x_lo + 1;
  columns_y_ = y_hi - y_lo + 1;

  // Grid col/row -> overlapping column range, and the inverse (both are monotone).
  auto build = [&](int cells, double origin, int column0, int columns, std::vector<IndexRange>& of_cell,
                   std::vector<IndexRange>& of_column) {
    of_cell.assign(cells, IndexRange{0, -1});
    of_column.assign(columns, IndexRange{std::numeric_limits<int>::max(), -1});
    for (int c = 0; c < cells; ++c) {
      const double a = origin + c * grid_.resolution();
      const auto [lo, hi] = overlapping_voxels(a, a + grid_.resolution(), inv_res);
      of_cell[c] = IndexRange{lo - column0, hi - column0};
      for (int i = lo - column0; i <= hi - column0; ++i) {
        of_column[i].lo = std::min(of_column[i].lo, c);
        of_column[i].hi = std::max(of_column[i].hi, c);
      }
    }
  };
  build(grid_.width(), x_min, column_x0_, columns_x_, columns_of_grid_col_, grid_cols_of_column_);
  build(grid_.height(), y_min, column_y0_, columns_y_, columns_of_grid_row_, grid_rows_of_column_);

  const std::size_t n = static_cast<std::size_t>(columns_x_) * columns_y_;
  column_states_.assign(n, static_cast<std::int8_t>(CellState::Unknown));
  projection_.assign(grid_.size(), static_cast<std::int8_t>(CellState::Unknown));
  dirty_columns_.clear();
  dirty_z_lo_.assign(n, 1);
  dirty_z_hi_.assign(n, 0);
  cache_valid_ = false;
}

InsertStats OccupancyMap::insert_depth(const DepthView& depth, const CameraPose& pose,
                                       const DepthInsertOptions& options) {
  depth.validate();
  pose.validate();
  validate_options(options);
  const PinholeCamera camera(depth.width, depth.height, options.hfov);  // validates hfov

  const Eigen::Vector3d origin = pose.origin();
  // A no-return ray is extended past max_range so that insertPointCloud truncates it:
  // free space up to max_range, no hit. One voxel beyond survives endpoint discretisation.
  const double past_range = options.max_range + tree_->getResolution();
  // Every key OctoMap derives (ray cells, discretised endpoints) lies within origin +- past_range,
  // plus a voxel of rounding: all of it must be inside the key range, checked once up front.
  const double res = tree_->getResolution();
  const double reach = past_range + res;
  const double key_limit = kOctreeKeyHalfRange * res;
  for (int axis = 0; axis < 3; ++axis) {
    if (!coord_in_key_range(origin[axis] - reach, res) || !coord_in_key_range(origin[axis] + reach, res)) {
      throw std::invalid_argument("sensor origin (" + short_num(origin.x()) + ", " + short_num(origin.y()) +
                                  ", " + short_num(origin.z()) + ") m with max_range " +
                                  short_num(options.max_range) + " m reaches outside the octree key range [" +
                                  short_num(-key_limit) + ", " + short_num(key_limit) +
                                  ") m per axis at octree_resolution " + short_num(res) + " m");
    }
  }
  // A finite return outside the key range would get a wrapped (garbage) key from OctoMap's unchecked
  // discretisation; it is beyond max_range (origin's reach is inside), so it becomes a no-hit ray.
  auto in_key_range = [&](const Eigen::Vector3d& p) {  // as OctoMap sees the point: in float
    for (int axis = 0; axis < 3; ++axis) {
      if (!coord_in_key_range(static_cast<float>(p[axis]), res)) return false;
    }
    return true;
  };
  InsertStats stats;
  octomap::Pointcloud cloud;
  cloud.reserve(static_cast<std::size_t>(depth.height) * depth.width);
  for (int v = 0; v < depth.height; ++v) {
    const float* row = depth.data + static_cast<std::size_t>(v) * depth.width;
    for (int u = 0; u < depth.width; ++u) {
      const double d = row[u];
      Eigen::Vector3d point;
      if (std::isnan(d)) {
        ++stats.no_return;
        if (!options.clear_no_return) continue;
        point = origin + past_range * camera.world_ray(pose, v, u).normalized();
      } else if (!std::isfinite(d) || d <= 0.0 || d < options.min_range) {
        ++stats.invalid;
        continue;
      } else {
        const Eigen::Vector3d ray = camera.world_ray(pose, v, u);
        point = origin + d * ray;  // z-buffer depth: unit forward component
        if ((point - origin).norm() > options.max_range) {
          ++stats.truncated;
          if (!in_key_range(point)) point = origin + past_range * ray.normalized();
        } else {
          ++stats.hits;
        }
      }
      cloud.push_back(static_cast<float>(point.x()), static_cast<float>(point.y()),
                      static_cast<float>(point.z()));
    }
  }
  // discretize: rays are cast once per distinct endpoint voxel (many pixels share one at
  // range). lazy_eval skips the per-update inner-node refresh and pruning along every key's
  // path; the projection reads leaves only, so the O(tree) updateInnerOccupancy() pass is
  // deferred to octree(), the one accessor that exposes inner nodes.
  const octomap::point3d sensor(static_cast<float>(origin.x()), static_cast<float>(origin.y()),
                                static_cast<float>(origin.z()));
  tree_->insertPointCloud(cloud, sensor, options.max_range, /*lazy_eval=*/true, /*discretize=*/true);
  inner_nodes_stale_ = true;
  record_changes();
  return stats;
}

void OccupancyMap::record_changes() {
  const int key_offset = tree_->coordToKey(0.0);  // voxel index 0 covers [0, resolution)
  for (auto it = tree_->changedKeysBegin(); it != tree_->changedKeysEnd(); ++it) {
    const octomap::OcTreeKey& key = it->first;
    const int ix = static_cast<int>(key[0]) - key_offset - column_x0_;
    const int iy = static_cast<int>(key[1]) - key_offset - column_y0_;
    if (ix < 0 || iy < 0 || ix >= columns_x_ || iy >= columns_y_) continue;  // outside the grid
    const int iz = static_cast<int>(key[2]) - key_offset;
    const int column = iy * columns_x_ + ix;
    if (dirty_z_lo_[column] > dirty_z_hi_[column]) {
      dirty_columns_.push_back(column);
      dirty_z_lo_[column] = dirty_z_hi_[column] = iz;
    } else {
      dirty_z_lo_[column] = std::min(dirty_z_lo_[column], iz);
      dirty_z_hi_[column] = std::max(dirty_z_hi_[column], iz);
    }
  }
  tree_->resetChangeDetection();
}

OccupancyMap::BandKeys OccupancyMap::band_keys(double z_min, double z_max) const {
  if (!std::isfinite(z_min) || !std::isfinite(z_max) || z_min > z_max) {
    throw std::invalid_argument("height band must satisfy finite z_min <= z_max, got z_min=" + num(z_min) +
                                ", z_max=" + num(z_max));
  }
  octomap::OcTreeKey lo, hi;
  const double res = tree_->getResolution();
  if (!coord_in_key_range(z_min, res) || !coord_in_key_range(z_max, res) ||
      !tree_->coordToKeyChecked(0.0, 0.0, z_min, lo) || !tree_->coordToKeyChecked(0.0, 0.0, z_max, hi)) {
    throw std::invalid_argument("height band [" + num(z_min) + ", " + num(z_max) +
                                "] exceeds the octree key range");
  }
  const int key_offset = tree_->coordToKey(0.0);
  return BandKeys{static_cast<int>(lo[2]) - key_offset, static_cast<int>(hi[2]) - key_offset};
}

std::int8_t OccupancyMap::column_state(int column_x, int column_y, const BandKeys& band) const {
  const int key_offset = tree_->coordToKey(0.0);
  const auto kx = static_cast<octomap::key_type>(column_x + column_x0_ + key_offset);
  const auto ky = static_cast<octomap::key_type>(column_y + column_y0_ + key_offset);
  auto state = CellState::Unknown;
  for (int iz = band.z_lo; iz <= band.z_hi; ++iz) {
    const octomap::OcTreeNode* node =
        tree_->search(octomap::OcTreeKey(kx, ky, static_cast<octomap::key_type>(iz + key_offset)));
    if (node == nullptr) continue;
    if (tree_->isNodeOccupied(node)) return static_cast<std::int8_t>(CellState::Occupied);
    state = CellState::Free;
  }
  return static_cast<std::int8_t>(state);
}

void OccupancyMap::full_column_states(const BandKeys& band, std::vector<std::int8_t>& states) const {
  states.assign(static_cast<std::size_t>(columns_x_) * columns_y_,
                static_cast<std::int8_t>(CellState::Unknown));
  const int key_offset = tree_->coordToKey(0.0);
  auto key = [&](int x, int y, int z) {
    return octomap::OcTreeKey(static_cast<octomap::key_type>(x + key_offset),
                              static_cast<octomap::key_type>(y + key_offset),
                              static_cast<octomap::key_type>(z + key_offset));
  };
  const octomap::OcTreeKey bbx_min = key(column_x0_, column_y0_, band.z_lo);
  const octomap::OcTreeKey bbx_max = key(column_x0_ + columns_x_ - 1, column_y0_ + columns_y_ - 1, band.z_hi);
  const int depth = static_cast<int>(tree_->getTreeDepth());
  for (auto it = tree_->begin_leafs_bbx(bbx_min, bbx_max), end = tree_->end_leafs_bbx(); it != end; ++it) {
    // A pruned leaf covers 2^(depth - its depth) keys per axis from its corner key.
    const octomap::OcTreeKey corner = it.getIndexKey();
    const int span = 1 << (depth - static_cast<int>(it.getDepth()));
    const int z0 = static_cast<int>(corner[2]) - key_offset;
    if (z0 + span - 1 < band.z_lo || z0 > band.z_hi) continue;
    const auto state =
        static_cast<std::int8_t>(tree_->isNodeOccupied(*it) ? CellState::Occupied : CellState::Free);
    const int x0 = static_cast<int>(corner[0]) - key_offset - column_x0_;
    const int y0 = static_cast<int>(corner[1]) - key_offset - column_y0_;
    for (int y = std::max(0, y0); y < std::min(columns_y_, y0 + span); ++y) {
      for (int x = std::max(0, x0); x < std::min(columns_x_, x0 + span); ++x) {
        std::int8_t& s = states[static_cast<std::size_t>(y) * columns_x_ + x];
        s = std::max(s, state);
      }
    }
  }
}

void OccupancyMap::cells_from_columns(const std::vector<std::int8_t>& states, IndexRange rows,
                                      IndexRange cols, std::vector<std::int8_t>& out) const {
  for (int r = rows.lo; r <= rows.hi; ++r) {
    const IndexRange ys = columns_of_grid_row_[r];
    for (int c = cols.lo; c <= cols.hi; ++c) {
      const IndexRange xs = columns_of_grid_col_[c];
      auto s = static_cast<std::int8_t>(CellState::Unknown);
      for (int y = ys.lo; y <= ys.hi; ++y) {
        for (int x = xs.lo; x <= xs.hi; ++x)
          s = std::max(s, states[static_cast<std::size_t>(y) * columns_x_ + x]);
      }
      out[grid_.index(r, c)] = s;
    }
  }
}

void OccupancyMap::update_dirty_columns(const BandKeys& band) {
  for (const int column : dirty_columns_) {
    const bool touches_band = dirty_z_lo_[column] <= band.z_hi && dirty_z_hi_[column] >= band.z_lo;
    dirty_z_lo_[column] = 1;
    dirty_z_hi_[column] = 0;
    if (!touches_band) continue;
    const int x = column % columns_x_, y = column / columns_x_;
    const std::int8_t state = column_state(x, y, band);
    if (state == column_states_[column]) continue;
    column_states_[column] = state;
    cells_from_columns(column_states_, grid_rows_of_column_[y], grid_cols_of_column_[x], projection_);
  }
  dirty_columns_.clear();
}

const std::vector<std::int8_t>& OccupancyMap::project(double z_min, double z_max) {
  const BandKeys band = band_keys(z_min, z_max);
  if (cache_valid_ && band == cached_band_) {
    update_dirty_columns(band);
    return projection_;
  }
  full_column_states(band, column_states_);
  cells_from_columns(column_states_, IndexRange{0, grid_.height() - 1}, IndexRange{0, grid_.width() - 1},
                     projection_);
  for (const int column : dirty_columns_) {
    dirty_z_lo_[column] = 1;
    dirty_z_hi_[column] = 0;
  }
  dirty_columns_.clear();
  cached_band_ = band;
  cache_valid_ = true;
  return projection_;
}

std::vector<std::int8_t> OccupancyMap::project_full(double z_min, double z_max) const {
  const BandKeys band = band_keys(z_min, z_max);
  std::vector<std::int8_t> states;
  full_column_states(band, states);
  std::vector<std::int8_t> out(grid_.size());
  cells_from_columns(states, IndexRange{0, grid_.height() - 1}, IndexRange{0, grid_.width() - 1}, out);
  return out;
}

std::vector<std::uint8_t> OccupancyMap::navigable(double robot_radius, double z_min, double z_max) {
  return navigable_mask(project(z_min, z_max), grid_, robot_radius);
}

std::vector<std::uint8_t> OccupancyMap::frontier_mask(double z_min, double z_max) {
  return igv::mapping::frontier_mask(project(z_min, z_max), grid_.height(), grid_.width());
}

std::vector<Cell> OccupancyMap::frontiers(double z_min, double z_max) {
  const std::vector<std::uint8_t> mask = frontier_mask(z_min, z_max);
  std::vector<Cell> cells;
  for (int r = 0; r < grid_.height(); ++r) {
    for (int c = 0; c < grid_.width(); ++c) {
      if (mask[grid_.index(r, c)]) cells.push_back(Cell{r, c});
    }
  }
  return cells;
}

void OccupancyMap::save(const std::string& path) const {
  std::ofstream file(path, std::ios_base::out | std::ios_base::binary);
  if (!file.is_open() || !tree_->writeBinaryConst(file) || !file.flush()) {
    throw std::runtime_error("cannot write OctoMap file '" + path + "'");
  }
}

void OccupancyMap::load(const std::string& path) {
  std::ifstream file(path, std::ios_base::in | std::ios_base::binary);
  if (!file.is_open()) throw std::runtime_error("cannot open OctoMap file '" + path + "' for reading");
  auto loaded = std::make_unique<octomap::OcTree>(tree_->getResolution());
  bool loaded_stale = false;  // readBinary() sets inner nodes itself
  if (!loaded->readBinary(file)) {
    throw std::invalid_argument("'" + path + "' is not a valid OctoMap binary (.bt) file");
  }
  try {
    check_octree_resolution(loaded->getResolution());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("'" + path + "' does not fit the map: " + e.what());
  }
  loaded->enableChangeDetection(true);
  std::swap(tree_, loaded);
  std::swap(inner_nodes_stale_, loaded_stale);
  try {
    reset_column_geometry();  // the file's resolution may differ; throws before changing any state
  } catch (const std::invalid_argument& e) {
    std::swap(tree_, loaded);
    std::swap(inner_nodes_stale_, loaded_stale);
    throw std::invalid_argument("'" + path + "' does not fit the map's grid: " + e.what());
  }
}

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
  const auto unknown = static_cast<std::int8_t>(CellState::Unknown);
  auto at = [&](int r, int c) { return projection[static_cast<std::size_t>(r) * width + c]; };
  std::vector<std::uint8_t> mask(projection.size(), 0);
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      if (at(r, c) != static_cast<std::int8_t>(CellState::Free)) continue;
      const bool touches_unknown =
          (r > 0 && at(r - 1, c) == unknown) || (r + 1 < height && at(r + 1, c) == unknown) ||
          (c > 0 && at(r, c - 1) == unknown) || (c + 1 < width && at(r, c + 1) == unknown);
      mask[static_cast<std::size_t>(r) * width + c] = touches_unknown;
    }
  }
  return mask;
}

}  // namespace igv::mapping
