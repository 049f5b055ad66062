// OccupancyMap's octree update (see occupancy_map.hpp, "Insertion"): the batched, discretised insert that
// gives exactly the occupancy of OctoMap's insertPointCloud(discretize = true), the library reference it
// is measured against, the clamp-flag mirror that lets the batched insert skip clamped voxels, and the
// ray traversal shared with ray_keys(). insert_depth(), which turns a depth frame into the point cloud,
// is in occupancy_map.cpp.
#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "igv/mapping/occupancy_map.hpp"
#include "igv/mapping/occupancy_map_internal.hpp"

namespace igv::mapping {

using occupancy_detail::node_state;

namespace {

// Heights (m) whose voxels the clamp mirror covers (OccupancyMap::clamp_flags_): floor to above a
// room's ceiling, where a ground robot's depth rays go; its size limit (one byte per voxel).
constexpr double kClampMirrorZMin = -0.5;
constexpr double kClampMirrorZMax = 3.0;
constexpr std::size_t kMaxClampMirrorVoxels = std::size_t{1} << 25;

}  // namespace

// ---- Clamp flags -----------------------------------------------------------------------------------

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

void OccupancyMap::reset_clamp_flags() {
  const double inv_res = 1.0 / tree_->getResolution();
  clamp_z0_ = static_cast<int>(std::floor(kClampMirrorZMin * inv_res));
  clamp_levels_ = static_cast<int>(std::floor(kClampMirrorZMax * inv_res)) - clamp_z0_ + 1;
  const std::size_t mirror = static_cast<std::size_t>(columns_x_) * columns_y_ * clamp_levels_;
  if (mirror > kMaxClampMirrorVoxels) {
    clamp_levels_ = 0;  // too fine a voxel for the grid: no mirror, every update walks the octree
    clamp_flags_.clear();
  } else {
    clamp_flags_.assign(mirror, 0);
  }
  if (clamp_levels_ == 0 || tree_->getRoot() == nullptr) return;
  const int key_offset = tree_->coordToKey(0.0);
  const float clamp_min = tree_->getClampingThresMinLog(), clamp_max = tree_->getClampingThresMaxLog();
  const int lo[3] = {column_x0_, column_y0_, clamp_z0_};
  const int hi[3] = {column_x0_ + columns_x_ - 1, column_y0_ + columns_y_ - 1, clamp_z0_ + clamp_levels_ - 1};
  occupancy_detail::for_each_leaf_in_box(
      *tree_, lo, hi, [&](int x0, int y0, int z0, int span, const octomap::OcTreeNode& leaf) {
        const float value = leaf.getLogOdds();
        const std::uint8_t flag = value <= clamp_min ? 1 : (value >= clamp_max ? 2 : 0);
        if (flag == 0) return;
        for (int dx = 0; dx < span; ++dx) {  // a pruned leaf covers span keys per axis
          for (int dy = 0; dy < span; ++dy) {
            for (int dz = 0; dz < span; ++dz) {
              const octomap::OcTreeKey k(static_cast<octomap::key_type>(x0 + dx + key_offset),
                                         static_cast<octomap::key_type>(y0 + dy + key_offset),
                                         static_cast<octomap::key_type>(z0 + dz + key_offset));
              if (std::uint8_t* f = clamp_flag(k)) *f = flag;
            }
          }
        }
      });
}

// ---- Insertion -------------------------------------------------------------------------------------

namespace {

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
                                  double max_range, InsertStats& stats) {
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
  std::size_t ray_voxels = 0;
  auto mark_free = [mark, &ray_voxels](int kx, int ky, int kz) {
    ++ray_voxels;
    mark(kx, ky, kz, kFreeMark);
  };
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
  stats.rays = endpoints_.size();
  stats.ray_voxels = ray_voxels;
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

}  // namespace igv::mapping
