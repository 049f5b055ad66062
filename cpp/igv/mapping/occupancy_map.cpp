#include "igv/mapping/occupancy_map.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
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
// Heights (m) whose voxels the clamp mirror covers (OccupancyMap::clamp_flags_): floor to above a
// room's ceiling, where a ground robot's depth rays go; its size limit (one byte per voxel).
constexpr double kClampMirrorZMin = -0.5;
constexpr double kClampMirrorZMax = 3.0;
constexpr std::size_t kMaxClampMirrorVoxels = std::size_t{1} << 25;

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

// Whether cell (r, c) of a projection is a frontier: free with an unknown 4-neighbour inside the grid.
bool frontier_at(const std::vector<std::int8_t>& projection, int height, int width, int r, int c) {
  const auto unknown = static_cast<std::int8_t>(CellState::Unknown);
  auto at = [&](int rr, int cc) { return projection[static_cast<std::size_t>(rr) * width + cc]; };
  if (at(r, c) != static_cast<std::int8_t>(CellState::Free)) return false;
  return (r > 0 && at(r - 1, c) == unknown) || (r + 1 < height && at(r + 1, c) == unknown) ||
         (c > 0 && at(r, c - 1) == unknown) || (c + 1 < width && at(r, c + 1) == unknown);
}

}  // namespace

// One band's projection kept up to date from the changed voxels: per octree column the number of band
// voxels that are occupied and that are known give the column's state (the projection rule's maximum),
// and a column whose state changes re-evaluates the grid cells it overlaps.
struct OccupancyMap::BandCache {
  BandKeys band{0, 0};
  bool pinned = false;
  bool stale = true;                      // recompute from the octree at the next refresh
  std::vector<std::uint32_t> occupied;    // per column: band voxels occupied
  std::vector<std::uint32_t> known;       // per column: band voxels known (free or occupied)
  std::vector<std::int8_t> column_state;  // per column: CellState from the two counts
  std::vector<int> dirty;                 // columns whose counts changed since the last refresh
  std::vector<std::uint8_t> is_dirty;     // per column
  std::vector<std::int8_t> projection;    // grid; allocated once (stable address)
  std::vector<std::uint8_t> frontier;     // grid: free with an unknown 4-neighbour
  std::vector<int> frontier_row_count;    // per grid row
  bool all_changed = true;                // for take_changes()
  std::vector<int> changed_cells;
  std::vector<std::uint8_t> cell_listed;  // per cell: already in changed_cells
};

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
  clamp_z0_ = static_cast<int>(std::floor(kClampMirrorZMin * inv_res));
  clamp_levels_ = static_cast<int>(std::floor(kClampMirrorZMax * inv_res)) - clamp_z0_ + 1;
  const std::size_t mirror = static_cast<std::size_t>(columns_x_) * columns_y_ * clamp_levels_;
  if (mirror > kMaxClampMirrorVoxels) {
    clamp_levels_ = 0;  // too fine a voxel for the grid: no mirror, every update walks the octree
    clamp_flags_.clear();
  } else {
    clamp_flags_.assign(mirror, 0);
  }
  rebuild_clamp_flags();
}

std::uint8_t* OccupancyMap::clamp_flag(const octomap::OcTreeKey& key) {
  const int key_offset = tree_->coordToKey(0.0);
  const int ix = static_cast<int>(key[0]) - key_offset - column_x0_;
  const int iy = static_cast<int>(key[1]) - key_offset - column_y0_;
  const int iz = static_cast<int>(key[2]) - key_offset - clamp_z0_;
  if (static_cast<unsigned>(ix) >= static_cast<unsigned>(columns_x_) ||
      static_cast<unsigned>(iy) >= static_cast<unsigned>(columns_y_) ||
      static_cast<unsigned>(iz) >= static_cast<unsigned>(clamp_levels_)) {
    return nullptr;
  }
  return &clamp_flags_[(static_cast<std::size_t>(iy) * columns_x_ + ix) * clamp_levels_ + iz];
}

void OccupancyMap::rebuild_clamp_flags() {
  std::fill(clamp_flags_.begin(), clamp_flags_.end(), std::uint8_t{0});
  if (clamp_levels_ == 0 || tree_->getRoot() == nullptr) return;
  const int key_offset = tree_->coordToKey(0.0);
  auto key = [&](int x, int y, int z) {
    return octomap::OcTreeKey(static_cast<octomap::key_type>(x + key_offset),
                              static_cast<octomap::key_type>(y + key_offset),
                              static_cast<octomap::key_type>(z + key_offset));
  };
  const float clamp_min = tree_->getClampingThresMinLog(), clamp_max = tree_->getClampingThresMaxLog();
  const int depth = static_cast<int>(tree_->getTreeDepth());
  const octomap::OcTreeKey bbx_min = key(column_x0_, column_y0_, clamp_z0_);
  const octomap::OcTreeKey bbx_max =
      key(column_x0_ + columns_x_ - 1, column_y0_ + columns_y_ - 1, clamp_z0_ + clamp_levels_ - 1);
  for (auto it = tree_->begin_leafs_bbx(bbx_min, bbx_max), end = tree_->end_leafs_bbx(); it != end; ++it) {
    const float value = it->getLogOdds();
    const std::uint8_t flag = value <= clamp_min ? 1 : (value >= clamp_max ? 2 : 0);
    if (flag == 0) continue;
    const octomap::OcTreeKey corner = it.getIndexKey();  // a pruned leaf covers span keys per axis
    const int span = 1 << (depth - static_cast<int>(it.getDepth()));
    for (int dx = 0; dx < span; ++dx) {
      for (int dy = 0; dy < span; ++dy) {
        for (int dz = 0; dz < span; ++dz) {
          const octomap::OcTreeKey k(static_cast<octomap::key_type>(corner[0] + dx),
                                     static_cast<octomap::key_type>(corner[1] + dy),
                                     static_cast<octomap::key_type>(corner[2] + dz));
          if (std::uint8_t* f = clamp_flag(k)) *f = flag;
        }
      }
    }
  }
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
  for (int v = 0; v < depth.height; ++v) {
    const float* row = depth.data + static_cast<std::size_t>(v) * depth.width;
    for (int u = 0; u < depth.width; ++u) {
      const double d = row[u];
      Eigen::Vector3d point;
      if (std::isnan(d)) {
        ++stats.no_return;
        if (!options.clear_no_return) continue;
        point = origin + past_range * camera.world_ray(axes, v, u).normalized();
      } else if (!std::isfinite(d) || d <= 0.0 || d < options.min_range) {
        ++stats.invalid;
        continue;
      } else {
        const Eigen::Vector3d ray = camera.world_ray(axes, v, u);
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
  // lazy_eval (both methods): no per-update inner-node refresh or pruning along each key's path; the
  // projection reads leaves only, so the O(tree) updateInnerOccupancy() pass is deferred to octree(),
  // the one accessor that exposes inner nodes.
  if (options.method == InsertMethod::OctomapReference) {
    insert_reference(cloud, sensor, options.max_range);
  } else {
    insert_batched(cloud, sensor, options.max_range);
  }
  inner_nodes_stale_ = true;
  return stats;
}

// ---- Insertion -------------------------------------------------------------------------------------

namespace {

// CellState of an existing octree node.
std::int8_t node_state(const octomap::OcTree& tree, const octomap::OcTreeNode* node) {
  return static_cast<std::int8_t>(tree.isNodeOccupied(node) ? CellState::Occupied : CellState::Free);
}

// OcTreeBaseImpl::computeRayKeys (octomap 1.9, "A Faster Voxel Traversal Algorithm for Ray Tracing",
// Amanatides & Woo) replicated operation for operation, in the same float/double types, so that it visits
// exactly the library's keys: the origin's voxel (unless the ray ends in it), then every voxel up to but
// excluding the end's. Calls visit(x, y, z) with each key's components; returns false (visiting nothing)
// when either end is outside the key range. The library's version costs ~23 ns per key through its KeyRay
// buffer and an unpredictable branch per step; here the axis of each step is selected without branches.
template <typename Visit>
bool for_each_ray_key(const octomap::OcTree& tree, const octomap::point3d& origin,
                      const octomap::point3d& end, Visit&& visit) {
  octomap::OcTreeKey key_origin, key_end;
  if (!tree.coordToKeyChecked(origin, key_origin) || !tree.coordToKeyChecked(end, key_end)) return false;
  if (key_origin == key_end) return true;
  visit(int{key_origin[0]}, int{key_origin[1]}, int{key_origin[2]});
  octomap::point3d direction = (end - origin);
  const float length = static_cast<float>(direction.norm());
  direction /= length;
  const double resolution = tree.getResolution();
  int step[3];
  double t_max[3];
  double t_delta[3];
  for (unsigned int i = 0; i < 3; ++i) {
    if (direction(i) > 0.0) {
      step[i] = 1;
    } else if (direction(i) < 0.0) {
      step[i] = -1;
    } else {
      step[i] = 0;
    }
    if (step[i] != 0) {
      double voxel_border = tree.keyToCoord(key_origin[i]);
      voxel_border += static_cast<float>(step[i] * resolution * 0.5);
      t_max[i] = (voxel_border - origin(i)) / direction(i);
      t_delta[i] = resolution / std::fabs(direction(i));
    } else {
      t_max[i] = std::numeric_limits<double>::max();
      t_delta[i] = std::numeric_limits<double>::max();
    }
  }
  // The loop state in scalars, each step's axis selected without branches. Adding 0.0 to the t of the two
  // axes not taken leaves their values unchanged (at most a zero's sign, which no comparison sees).
  double t0 = t_max[0], t1 = t_max[1], t2 = t_max[2];
  const double d0 = t_delta[0], d1 = t_delta[1], d2 = t_delta[2];
  int k0 = key_origin[0], k1 = key_origin[1], k2 = key_origin[2];
  const int e0 = key_end[0], e1 = key_end[1], e2 = key_end[2];
  const int s0 = step[0], s1 = step[1], s2 = step[2];
  const double ray_length = length;
  while (true) {
    // The library's choice: x if its t is below both others, else y if below z's, else z (strict <).
    const bool x_first = (t0 < t1) & (t0 < t2);
    const bool y_first = !(t0 < t1) & (t1 < t2);
    const bool z_first = !x_first & !y_first;
    k0 = (k0 + (x_first ? s0 : 0)) & 0xFFFF;  // key_type is 16 bits: wraps like the library's
    k1 = (k1 + (y_first ? s1 : 0)) & 0xFFFF;
    k2 = (k2 + (z_first ? s2 : 0)) & 0xFFFF;
    t0 += x_first ? d0 : 0.0;
    t1 += y_first ? d1 : 0.0;
    t2 += z_first ? d2 : 0.0;
    if (k0 == e0 && k1 == e1 && k2 == e2) break;
    // Past the ray's length without meeting the end's voxel (rounding): the library stops here too.
    const double t01 = t1 < t0 ? t1 : t0;  // std::min's choice, on values (keeps t in registers)
    if ((t2 < t01 ? t2 : t01) > ray_length) break;
    visit(k0, k1, k2);
  }
  return true;
}

constexpr int kTreeDepth = 16;             // octomap::OcTree's fixed depth (16-bit keys)
constexpr std::uint8_t kFreeMark = 1;      // a ray crossed the voxel
constexpr std::uint8_t kOccupiedMark = 2;  // a discretised endpoint (wins over free)
constexpr std::uint8_t kEndpointSeen = 4;  // the endpoint's ray has been queued (deduplication)

}  // namespace

// Applies one log-odds update per voxel the way OccupancyOcTreeBase::updateNode(key, occupied, lazy_eval
// = true) does, but keeps the root-to-leaf path of the previous voxel: a voxel sharing its top levels with
// the previous one descends only from the deepest shared node. Same node creation, expansion of pruned
// leaves and early stop at a clamped leaf as the library, hence the same values.
class OccupancyMap::TreeWriter {
 public:
  explicit TreeWriter(OccupancyMap& map)
      : map_(map),
        tree_(*map.tree_),
        depth_(static_cast<int>(tree_.getTreeDepth())),
        hit_(tree_.getProbHitLog()),
        miss_(tree_.getProbMissLog()),
        clamp_min_(tree_.getClampingThresMinLog()),
        clamp_max_(tree_.getClampingThresMaxLog()) {}

  void update(const octomap::OcTreeKey& key, bool occupied) {
    std::uint8_t* flag = map_.clamp_flag(key);
    if (flag != nullptr && *flag == (occupied ? 2 : 1))
      return;                          // clamped this way: no change (see clamp_flags_)
    if (tree_.getRoot() == nullptr) {  // the first voxel of an empty tree: the library creates the root
      const octomap::OcTreeNode* leaf = tree_.updateNode(key, occupied, /*lazy_eval=*/true);
      map_.note_voxel_change(key, static_cast<std::int8_t>(CellState::Unknown), node_state(tree_, leaf));
      set_flag(flag, leaf);
      path_[0] = tree_.getRoot();
      valid_ = 0;
      last_ = key;
      return;
    }
    int d = 0;
    if (valid_ < 0) {
      path_[0] = tree_.getRoot();
    } else {
      // Keys equal above bit b share the nodes down to depth (depth_ - 1 - b).
      const unsigned diff =
          static_cast<unsigned>((key[0] ^ last_[0]) | (key[1] ^ last_[1]) | (key[2] ^ last_[2]));
      const int shared = diff == 0 ? depth_ : depth_ - 1 - (31 - __builtin_clz(diff));
      d = std::min(shared, valid_);
    }
    last_ = key;
    bool just_created = false;  // path_[d] was created for this key
    for (; d < depth_; ++d) {
      octomap::OcTreeNode* node = path_[d];
      const unsigned pos = octomap::computeChildIdx(key, depth_ - 1 - d);
      bool child_created = false;
      if (!tree_.nodeChildExists(node, pos)) {
        if (!tree_.nodeHasChildren(node) && !just_created) {
          // A pruned leaf covers the key: updateNode() finds it by search() and stops when its value is
          // already clamped in this update's direction; otherwise the node is expanded.
          if (clamped(node, occupied)) {
            valid_ = d;
            set_flag(flag, node);
            return;
          }
          tree_.expandNode(node);
        } else {
          tree_.createNodeChild(node, pos);
          child_created = true;
        }
      }
      path_[d + 1] = tree_.getNodeChild(node, pos);
      just_created = child_created;
    }
    valid_ = depth_;
    octomap::OcTreeNode* leaf = path_[depth_];
    if (!just_created && clamped(leaf, occupied)) {  // updateNode()'s early stop: no change
      set_flag(flag, leaf);
      return;
    }
    const std::int8_t before =
        just_created ? static_cast<std::int8_t>(CellState::Unknown) : node_state(tree_, leaf);
    tree_.updateNodeLogOdds(leaf, occupied ? hit_ : miss_);
    const std::int8_t after = node_state(tree_, leaf);
    if (after != before) map_.note_voxel_change(key, before, after);
    set_flag(flag, leaf);
  }

 private:
  void set_flag(std::uint8_t* flag, const octomap::OcTreeNode* leaf) const {
    if (flag == nullptr) return;
    const float value = leaf->getLogOdds();
    *flag = value <= clamp_min_ ? 1 : (value >= clamp_max_ ? 2 : 0);
  }
  bool clamped(const octomap::OcTreeNode* node, bool occupied) const {
    return occupied ? node->getLogOdds() >= clamp_max_ : node->getLogOdds() <= clamp_min_;
  }

  OccupancyMap& map_;
  octomap::OcTree& tree_;
  int depth_;
  float hit_, miss_, clamp_min_, clamp_max_;
  octomap::OcTreeNode* path_[kTreeDepth + 1];
  int valid_ = -1;  // path_[0..valid_] belong to last_'s path
  octomap::OcTreeKey last_;
};

void OccupancyMap::insert_batched(const octomap::Pointcloud& cloud, const octomap::point3d& sensor,
                                  double max_range) {
  const std::size_t n = cloud.size();
  if (n == 0) return;
  // computeDiscreteUpdate: every point becomes the centre of its voxel (unchecked key: insert_depth has
  // put every point inside the key range).
  keys_.resize(n);
  octomap::OcTreeKey origin_key;
  tree_->coordToKeyChecked(sensor, origin_key);  // inside: insert_depth checked the sensor's reach
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = origin_key[a];
  for (std::size_t i = 0; i < n; ++i) {
    keys_[i] = tree_->coordToKey(cloud[i]);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], static_cast<int>(keys_[i][a]));
      hi[a] = std::max(hi[a], static_cast<int>(keys_[i][a]));
    }
  }
  // Rays stay inside the box of their two ends; two voxels of margin cover the traversal's rounding.
  std::size_t dims[3];
  std::size_t volume = 1;
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max(lo[a] - 2, 0);
    hi[a] = std::min(hi[a] + 2, 65535);
    dims[a] = static_cast<std::size_t>(hi[a] - lo[a] + 1);
    volume *= dims[a];
  }
  if (volume > kMaxScratchVoxels) {
    insert_reference(cloud, sensor, max_range);
    return;
  }
  if (scratch_.size() < volume) scratch_.resize(volume, 0);
  if (free_scratch_.size() < volume) free_scratch_.resize(volume, 0);
  const std::size_t stride_x = dims[1] * dims[2], stride_y = dims[2];
  auto index = [&](const octomap::OcTreeKey& k, std::size_t& out) {
    const int x = k[0] - lo[0], y = k[1] - lo[1], z = k[2] - lo[2];
    if (x < 0 || y < 0 || z < 0 || x > hi[0] - lo[0] || y > hi[1] - lo[1] || z > hi[2] - lo[2]) return false;
    out = x * stride_x + y * stride_y + static_cast<std::size_t>(z);
    return true;
  };
  // Distinct endpoint voxels, each once.
  endpoints_.clear();
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t at = 0;
    index(keys_[i], at);  // inside: the box holds every endpoint
    if (scratch_[at] & kEndpointSeen) continue;
    scratch_[at] |= kEndpointSeen;
    endpoints_.push_back(keys_[i]);
  }
  // computeUpdate: free voxels along each ray, the end voxel occupied; beyond max_range a free ray
  // truncated at max_range and no hit. Marks outside the box (never seen; kept for exactness) are applied
  // after the box.
  std::vector<std::pair<octomap::OcTreeKey, bool>> outside;
  const int box_x = hi[0] - lo[0], box_y = hi[1] - lo[1], box_z = hi[2] - lo[2];
  const int lo_x = lo[0], lo_y = lo[1], lo_z = lo[2];
  // Free marks go to their own box with plain stores (no read-modify-write waiting on the cache line).
  std::uint8_t* const scratch = scratch_.data();
  std::uint8_t* const free_scratch = free_scratch_.data();
  auto mark = [&outside, box_x, box_y, box_z, lo_x, lo_y, lo_z, scratch, free_scratch, stride_x, stride_y](
                  int kx, int ky, int kz, std::uint8_t bit) {
    const int x = kx - lo_x, y = ky - lo_y, z = kz - lo_z;
    if (static_cast<unsigned>(x) <= static_cast<unsigned>(box_x) &&
        static_cast<unsigned>(y) <= static_cast<unsigned>(box_y) &&
        static_cast<unsigned>(z) <= static_cast<unsigned>(box_z)) {
      const std::size_t at = x * stride_x + y * stride_y + static_cast<std::size_t>(z);
      if (bit == kFreeMark) {
        free_scratch[at] = kFreeMark;
      } else {
        scratch[at] |= bit;
      }
    } else {
      outside.emplace_back(
          octomap::OcTreeKey(static_cast<octomap::key_type>(kx), static_cast<octomap::key_type>(ky),
                             static_cast<octomap::key_type>(kz)),
          bit == kOccupiedMark);
    }
  };
  auto mark_free = [mark](int kx, int ky, int kz) { mark(kx, ky, kz, kFreeMark); };
  for (const octomap::OcTreeKey& k : endpoints_) {
    const octomap::point3d end = tree_->keyToCoord(k);
    if ((end - sensor).norm() <= max_range) {
      for_each_ray_key(*tree_, sensor, end, mark_free);
      octomap::OcTreeKey end_key;
      if (tree_->coordToKeyChecked(end, end_key)) mark(end_key[0], end_key[1], end_key[2], kOccupiedMark);
    } else {
      const octomap::point3d direction = (end - sensor).normalized();
      const octomap::point3d new_end = sensor + direction * static_cast<float>(max_range);
      for_each_ray_key(*tree_, sensor, new_end, mark_free);
    }
  }
  // Apply in raster order (z fastest), clearing the scratch box as we go. Word-wise skip of empty space.
  TreeWriter writer(*this);
  auto apply = [&](std::size_t at) {
    const std::uint8_t mark_bits = scratch[at] | free_scratch[at];
    scratch[at] = 0;
    free_scratch[at] = 0;
    if ((mark_bits & (kFreeMark | kOccupiedMark)) == 0) return;
    const std::size_t x = at / stride_x, y = (at % stride_x) / stride_y, z = at % stride_y;
    const octomap::OcTreeKey key(static_cast<octomap::key_type>(lo[0] + x),
                                 static_cast<octomap::key_type>(lo[1] + y),
                                 static_cast<octomap::key_type>(lo[2] + z));
    writer.update(key, (mark_bits & kOccupiedMark) != 0);
  };
  std::size_t at = 0;
  for (; at + 8 <= volume; at += 8) {
    std::uint64_t word, free_word;
    std::memcpy(&word, scratch + at, sizeof(word));
    std::memcpy(&free_word, free_scratch + at, sizeof(free_word));
    if ((word | free_word) == 0) continue;
    for (std::size_t j = 0; j < 8; ++j) {
      if ((scratch[at + j] | free_scratch[at + j]) != 0) apply(at + j);
    }
  }
  for (; at < volume; ++at) {
    if ((scratch[at] | free_scratch[at]) != 0) apply(at);
  }
  if (!outside.empty()) {
    // Occupied wins over free for the same key, as in the library's set difference.
    std::sort(outside.begin(), outside.end(), [](const auto& a, const auto& b) {
      if (a.first[0] != b.first[0]) return a.first[0] < b.first[0];
      if (a.first[1] != b.first[1]) return a.first[1] < b.first[1];
      if (a.first[2] != b.first[2]) return a.first[2] < b.first[2];
      return a.second > b.second;
    });
    for (std::size_t i = 0; i < outside.size(); ++i) {
      if (i > 0 && outside[i].first == outside[i - 1].first) continue;
      writer.update(outside[i].first, outside[i].second);
    }
  }
}

void OccupancyMap::insert_reference(const octomap::Pointcloud& cloud, const octomap::point3d& sensor,
                                    double max_range) {
  tree_->enableChangeDetection(true);
  tree_->insertPointCloud(cloud, sensor, max_range, /*lazy_eval=*/true, /*discretize=*/true);
  // A changed key is either new (second = true: it was unknown) or flipped between free and occupied.
  for (auto it = tree_->changedKeysBegin(); it != tree_->changedKeysEnd(); ++it) {
    const octomap::OcTreeNode* node = tree_->search(it->first);
    if (node == nullptr) continue;
    const std::int8_t after = node_state(*tree_, node);
    const auto before = static_cast<std::int8_t>(
        it->second ? CellState::Unknown : (after == 1 ? CellState::Free : CellState::Occupied));
    note_voxel_change(it->first, before, after);
  }
  tree_->resetChangeDetection();
  tree_->enableChangeDetection(false);
  forget_clamp_flags(cloud, sensor);
}

void OccupancyMap::forget_clamp_flags(const octomap::Pointcloud& cloud, const octomap::point3d& sensor) {
  // The library changed voxel values without passing through the flags: reset them (to "walk the octree")
  // over the box its rays can reach, the box of the sensor and the endpoints plus two voxels.
  if (clamp_levels_ == 0) return;
  octomap::OcTreeKey origin;
  tree_->coordToKeyChecked(sensor, origin);
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = origin[a];
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const octomap::OcTreeKey k = tree_->coordToKey(cloud[i]);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], static_cast<int>(k[a]));
      hi[a] = std::max(hi[a], static_cast<int>(k[a]));
    }
  }
  const int key_offset = tree_->coordToKey(0.0);
  const int x0 = std::max(lo[0] - 2 - key_offset - column_x0_, 0),
            x1 = std::min(hi[0] + 2 - key_offset - column_x0_, columns_x_ - 1);
  const int y0 = std::max(lo[1] - 2 - key_offset - column_y0_, 0),
            y1 = std::min(hi[1] + 2 - key_offset - column_y0_, columns_y_ - 1);
  const int z0 = std::max(lo[2] - 2 - key_offset - clamp_z0_, 0),
            z1 = std::min(hi[2] + 2 - key_offset - clamp_z0_, clamp_levels_ - 1);
  if (z0 > z1) return;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      std::uint8_t* column = &clamp_flags_[(static_cast<std::size_t>(y) * columns_x_ + x) * clamp_levels_];
      std::fill(column + z0, column + z1 + 1, std::uint8_t{0});
    }
  }
}

std::vector<octomap::OcTreeKey> ray_keys(const octomap::OcTree& tree, const octomap::point3d& origin,
                                         const octomap::point3d& end) {
  std::vector<octomap::OcTreeKey> keys;
  for_each_ray_key(tree, origin, end, [&keys](int x, int y, int z) {
    keys.emplace_back(static_cast<octomap::key_type>(x), static_cast<octomap::key_type>(y),
                      static_cast<octomap::key_type>(z));
  });
  return keys;
}

// ---- Band projections ------------------------------------------------------------------------------

void OccupancyMap::note_voxel_change(const octomap::OcTreeKey& key, std::int8_t before, std::int8_t after) {
  const int key_offset = tree_->coordToKey(0.0);  // voxel index 0 covers [0, resolution)
  const int ix = static_cast<int>(key[0]) - key_offset - column_x0_;
  const int iy = static_cast<int>(key[1]) - key_offset - column_y0_;
  if (ix < 0 || iy < 0 || ix >= columns_x_ || iy >= columns_y_) return;  // outside the grid
  const int iz = static_cast<int>(key[2]) - key_offset;
  const int column = iy * columns_x_ + ix;
  const auto occupied = static_cast<std::int8_t>(CellState::Occupied);
  const auto unknown = static_cast<std::int8_t>(CellState::Unknown);
  for (auto& cache_ptr : bands_) {
    BandCache& cache = *cache_ptr;
    if (cache.stale || iz < cache.band.z_lo || iz > cache.band.z_hi) continue;
    cache.occupied[column] += (after == occupied) - (before == occupied);
    cache.known[column] += (after != unknown) - (before != unknown);
    if (!cache.is_dirty[column]) {
      cache.is_dirty[column] = 1;
      cache.dirty.push_back(column);
    }
  }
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

OccupancyMap::BandCache& OccupancyMap::band_cache(const BandKeys& band, bool pin) {
  for (auto& cache : bands_) {
    if (cache->band == band) {
      if (pin && !cache->pinned) {
        const auto pinned =
            std::count_if(bands_.begin(), bands_.end(), [](const auto& c) { return c->pinned; });
        if (pinned >= kMaxPinnedBands) {
          throw std::invalid_argument("at most " + std::to_string(kMaxPinnedBands) +
                                      " height bands can be tracked per OccupancyMap");
        }
        cache->pinned = true;
      }
      return *cache;
    }
  }
  BandCache* target = nullptr;
  if (!pin) {
    for (auto& cache : bands_) {
      if (!cache->pinned) target = cache.get();  // the one recent band: replaced
    }
  } else if (std::count_if(bands_.begin(), bands_.end(), [](const auto& c) { return c->pinned; }) >=
             kMaxPinnedBands) {
    throw std::invalid_argument("at most " + std::to_string(kMaxPinnedBands) +
                                " height bands can be tracked per OccupancyMap");
  }
  if (target == nullptr) {
    bands_.push_back(std::make_unique<BandCache>());
    target = bands_.back().get();
    target->projection.assign(grid_.size(), static_cast<std::int8_t>(CellState::Unknown));
  }
  target->band = band;
  target->pinned = pin;
  target->stale = true;
  return *target;
}

void OccupancyMap::full_column_counts(BandCache& cache) const {
  const std::size_t columns = static_cast<std::size_t>(columns_x_) * columns_y_;
  cache.occupied.assign(columns, 0);
  cache.known.assign(columns, 0);
  const BandKeys band = cache.band;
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
    const int in_band = std::min(z0 + span - 1, band.z_hi) - std::max(z0, band.z_lo) + 1;
    if (in_band <= 0) continue;
    const bool occupied = tree_->isNodeOccupied(*it);
    const int x0 = static_cast<int>(corner[0]) - key_offset - column_x0_;
    const int y0 = static_cast<int>(corner[1]) - key_offset - column_y0_;
    for (int y = std::max(0, y0); y < std::min(columns_y_, y0 + span); ++y) {
      for (int x = std::max(0, x0); x < std::min(columns_x_, x0 + span); ++x) {
        const std::size_t c = static_cast<std::size_t>(y) * columns_x_ + x;
        cache.known[c] += static_cast<std::uint32_t>(in_band);
        if (occupied) cache.occupied[c] += static_cast<std::uint32_t>(in_band);
      }
    }
  }
}

namespace {
std::int8_t state_from_counts(std::uint32_t occupied, std::uint32_t known) {
  return static_cast<std::int8_t>(occupied > 0 ? CellState::Occupied
                                               : (known > 0 ? CellState::Free : CellState::Unknown));
}
}  // namespace

std::int8_t OccupancyMap::cell_state(const BandCache& cache, int row, int col) const {
  const IndexRange ys = columns_of_grid_row_[row], xs = columns_of_grid_col_[col];
  auto s = static_cast<std::int8_t>(CellState::Unknown);
  for (int y = ys.lo; y <= ys.hi; ++y) {
    for (int x = xs.lo; x <= xs.hi; ++x)
      s = std::max(s, cache.column_state[static_cast<std::size_t>(y) * columns_x_ + x]);
  }
  return s;
}

void OccupancyMap::set_frontier(BandCache& cache, int row, int col) const {
  const std::uint8_t is_frontier =
      frontier_at(cache.projection, grid_.height(), grid_.width(), row, col) ? 1 : 0;
  std::uint8_t& f = cache.frontier[grid_.index(row, col)];
  if (f == is_frontier) return;
  cache.frontier_row_count[row] += is_frontier ? 1 : -1;
  f = is_frontier;
}

void OccupancyMap::update_cell(BandCache& cache, int row, int col) const {
  const std::size_t i = grid_.index(row, col);
  const std::int8_t s = cell_state(cache, row, col);
  if (cache.projection[i] == s) return;
  cache.projection[i] = s;
  if (cache.pinned && !cache.all_changed && !cache.cell_listed[i]) {
    cache.cell_listed[i] = 1;
    cache.changed_cells.push_back(static_cast<int>(i));
  }
  // A frontier depends on the cell and its 4-neighbours.
  set_frontier(cache, row, col);
  if (row > 0) set_frontier(cache, row - 1, col);
  if (row + 1 < grid_.height()) set_frontier(cache, row + 1, col);
  if (col > 0) set_frontier(cache, row, col - 1);
  if (col + 1 < grid_.width()) set_frontier(cache, row, col + 1);
}

void OccupancyMap::rebuild(BandCache& cache) const {
  full_column_counts(cache);
  const std::size_t columns = cache.occupied.size();
  cache.column_state.resize(columns);
  for (std::size_t c = 0; c < columns; ++c)
    cache.column_state[c] = state_from_counts(cache.occupied[c], cache.known[c]);
  cache.dirty.clear();
  cache.is_dirty.assign(columns, 0);
  for (int r = 0; r < grid_.height(); ++r) {
    for (int c = 0; c < grid_.width(); ++c) cache.projection[grid_.index(r, c)] = cell_state(cache, r, c);
  }
  const std::vector<std::uint8_t> frontier =
      igv::mapping::frontier_mask(cache.projection, grid_.height(), grid_.width());
  cache.frontier = frontier;
  cache.frontier_row_count.assign(grid_.height(), 0);
  for (int r = 0; r < grid_.height(); ++r) {
    cache.frontier_row_count[r] = static_cast<int>(
        std::count(frontier.begin() + static_cast<std::ptrdiff_t>(grid_.index(r, 0)),
                   frontier.begin() + static_cast<std::ptrdiff_t>(grid_.index(r, 0) + grid_.width()), 1));
  }
  cache.all_changed = true;
  cache.changed_cells.clear();
  cache.cell_listed.assign(grid_.size(), 0);
  cache.stale = false;
}

void OccupancyMap::refresh(BandCache& cache) {
  if (cache.stale) {
    rebuild(cache);
    return;
  }
  for (const int column : cache.dirty) {
    cache.is_dirty[column] = 0;
    const std::int8_t s = state_from_counts(cache.occupied[column], cache.known[column]);
    if (s == cache.column_state[column]) continue;
    cache.column_state[column] = s;
    const int x = column % columns_x_, y = column / columns_x_;
    const IndexRange rows = grid_rows_of_column_[y], cols = grid_cols_of_column_[x];
    for (int r = rows.lo; r <= rows.hi; ++r) {
      for (int c = cols.lo; c <= cols.hi; ++c) update_cell(cache, r, c);
    }
  }
  cache.dirty.clear();
}

const std::vector<std::int8_t>& OccupancyMap::project(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/false);
  refresh(cache);
  return cache.projection;
}

const std::vector<std::int8_t>& OccupancyMap::pin_band(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/true);
  refresh(cache);
  return cache.projection;
}

ProjectionChanges OccupancyMap::take_changes(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/true);
  refresh(cache);
  ProjectionChanges out;
  out.projection = &cache.projection;
  out.all = cache.all_changed;
  out.cells.swap(cache.changed_cells);
  for (const int i : out.cells) cache.cell_listed[i] = 0;
  cache.all_changed = false;
  return out;
}

std::vector<std::int8_t> OccupancyMap::project_full(double z_min, double z_max) const {
  // Independent of the band caches: the maximum voxel state per column straight from the octree's leaves.
  const BandKeys band = band_keys(z_min, z_max);
  std::vector<std::int8_t> states(static_cast<std::size_t>(columns_x_) * columns_y_,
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
    const octomap::OcTreeKey corner = it.getIndexKey();
    const int span = 1 << (depth - static_cast<int>(it.getDepth()));
    const int z0 = static_cast<int>(corner[2]) - key_offset;
    if (z0 + span - 1 < band.z_lo || z0 > band.z_hi) continue;
    const std::int8_t state = node_state(*tree_, &*it);
    const int x0 = static_cast<int>(corner[0]) - key_offset - column_x0_;
    const int y0 = static_cast<int>(corner[1]) - key_offset - column_y0_;
    for (int y = std::max(0, y0); y < std::min(columns_y_, y0 + span); ++y) {
      for (int x = std::max(0, x0); x < std::min(columns_x_, x0 + span); ++x) {
        std::int8_t& s = states[static_cast<std::size_t>(y) * columns_x_ + x];
        s = std::max(s, state);
      }
    }
  }
  std::vector<std::int8_t> out(grid_.size());
  for (int r = 0; r < grid_.height(); ++r) {
    const IndexRange ys = columns_of_grid_row_[r];
    for (int c = 0; c < grid_.width(); ++c) {
      const IndexRange xs = columns_of_grid_col_[c];
      auto s = static_cast<std::int8_t>(CellState::Unknown);
      for (int y = ys.lo; y <= ys.hi; ++y) {
        for (int x = xs.lo; x <= xs.hi; ++x)
          s = std::max(s, states[static_cast<std::size_t>(y) * columns_x_ + x]);
      }
      out[grid_.index(r, c)] = s;
    }
  }
  return out;
}

std::vector<std::uint8_t> OccupancyMap::navigable(double robot_radius, double z_min, double z_max) {
  return navigable_mask(project(z_min, z_max), grid_, robot_radius);
}

std::vector<std::uint8_t> OccupancyMap::frontier_mask(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/false);
  refresh(cache);
  return cache.frontier;
}

std::vector<Cell> OccupancyMap::frontiers(double z_min, double z_max) {
  BandCache& cache = band_cache(band_keys(z_min, z_max), /*pin=*/false);
  refresh(cache);
  std::vector<Cell> cells;
  for (int r = 0; r < grid_.height(); ++r) {
    if (cache.frontier_row_count[r] == 0) continue;  // most rows of a large map have none
    const std::uint8_t* row = cache.frontier.data() + grid_.index(r, 0);
    for (int c = 0; c < grid_.width(); ++c) {
      if (row[c]) cells.push_back(Cell{r, c});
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
  std::vector<std::uint8_t> mask(projection.size(), 0);
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      mask[static_cast<std::size_t>(r) * width + c] = frontier_at(projection, height, width, r, c) ? 1 : 0;
    }
  }
  return mask;
}

}  // namespace igv::mapping
