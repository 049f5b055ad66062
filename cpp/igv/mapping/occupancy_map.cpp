// OccupancyMap (occupancy_map.hpp): construction and the octree/grid column geometry, option checks,
// insert_depth() (a depth frame to the point cloud both insert methods take), and .bt save/load. The
// octree update is in octree_insertion.cpp, the band projections in band_projection.cpp, the free
// functions on a projected grid in projection_masks.cpp.
#include "igv/mapping/occupancy_map.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>

#include "igv/mapping/occupancy_map_internal.hpp"

namespace igv::mapping {

using occupancy_detail::coord_in_key_range;
using occupancy_detail::num;
using occupancy_detail::short_num;

namespace {

// Tolerance (in voxels) for cell/voxel boundaries that coincide up to rounding, so that
// a 0.05 m grid over a 0.1 m octree maps each cell to exactly one voxel column.
constexpr double kBoundaryEps = 1e-6;
// Dense column bookkeeping is O(columns); refuse absurd grid/voxel ratios up front.
constexpr long long kMaxColumns = 64LL * 1024 * 1024;

void require_finite_positive(double value, const char* name) {
  if (!std::isfinite(value) || !(value > 0.0)) {
    throw std::invalid_argument(std::string(name) + " must be finite and > 0, got " + num(value));
  }
}

void check_octree_resolution(double resolution) {
  if (!std::isfinite(resolution) || !(resolution >= kMinOctreeResolution) ||
      !(resolution <= kMaxOctreeResolution)) {
    throw std::invalid_argument("octree_resolution must be in [" + short_num(kMinOctreeResolution) + ", " +
                                short_num(kMaxOctreeResolution) + "] m, got " + short_num(resolution));
  }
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

}  // namespace

OccupancyMap::OccupancyMap(const Grid2D& grid, double octree_resolution) : grid_(grid) {
  check_octree_resolution(octree_resolution);
  tree_ = std::make_unique<octomap::OcTree>(octree_resolution);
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

  for (auto& cache : bands_) cache->stale = true;  // the column layout may have changed
  reset_clamp_flags();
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
  const CameraAxes axes = camera_axes(pose);
  octomap::Pointcloud& cloud = cloud_;  // kept between frames: a fresh 230 kB buffer costs page faults
  cloud.clear();
  cloud.reserve(static_cast<std::size_t>(depth.height) * depth.width);
  // A pixel's world ray is rx(u) right + ry(v) down + forward (pinhole.hpp), evaluated per coordinate in
  // that order with the products hoisted out of the loops: the values of world_ray(), without its two
  // divisions per pixel.
  column_terms_.resize(static_cast<std::size_t>(depth.width));
  for (int u = 0; u < depth.width; ++u) column_terms_[u] = camera.camera_ray(0, u).x() * axes.right;
  for (int v = 0; v < depth.height; ++v) {
    const float* row = depth.data + static_cast<std::size_t>(v) * depth.width;
    const Eigen::Vector3d row_term = camera.camera_ray(v, 0).y() * axes.down;
    auto ray_of = [&](int u) -> Eigen::Vector3d { return (column_terms_[u] + row_term) + axes.forward; };
    for (int u = 0; u < depth.width; ++u) {
      const double d = row[u];
      Eigen::Vector3d point;
      if (std::isnan(d)) {
        ++stats.no_return;
        if (!options.clear_no_return) continue;
        point = origin + past_range * ray_of(u).normalized();
      } else if (!std::isfinite(d) || d <= 0.0 || d < options.min_range) {
        ++stats.invalid;
        continue;
      } else {
        const Eigen::Vector3d ray = ray_of(u);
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
  const octomap::point3d sensor(static_cast<float>(origin.x()), static_cast<float>(origin.y()),
                                static_cast<float>(origin.z()));
  // Both methods (octree_insertion.cpp) discretize: rays are cast once per distinct endpoint voxel (many
  // pixels share one at range). Both use lazy_eval: no per-update inner-node refresh or pruning along each
  // key's path; the projection reads leaves only, so the O(tree) updateInnerOccupancy() pass is deferred
  // to octree(), the one accessor that exposes inner nodes.
  if (options.method == InsertMethod::OctomapReference) {
    insert_reference(cloud, sensor, options.max_range);
  } else {
    insert_batched(cloud, sensor, options.max_range, stats);
  }
  inner_nodes_stale_ = true;
  return stats;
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

}  // namespace igv::mapping
