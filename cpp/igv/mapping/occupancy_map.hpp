#pragma once
// OccupancyMap: a 3D OctoMap occupancy tree fed with depth frames, projected
// over a height band onto the shared Grid2D as a 2D free/occupied/unknown grid,
// plus the derived navigable mask and frontier cells (DESIGN.md, "Maps").
//
// Depth conventions (pinhole.hpp): depth is the z-buffer value along the optical
// axis; a pixel's point is origin + depth * world_ray(pose, v, u).
//  * finite depth in [min_range, inf) whose Euclidean range |point - origin| is
//    <= max_range: a hit (endpoint voxel occupied, the ray before it free);
//  * finite depth whose Euclidean range exceeds max_range: truncated, the ray is
//    free up to max_range and no hit is inserted (OctoMap's max-range rule);
//  * NaN: "no return". The simulator reports NaN both beyond max_depth AND inside
//    its near blind zone (CameraConfig.min_depth = 0.5 m), so a NaN may hide an
//    obstacle closer than 0.5 m. Clearing NaN rays to max_range would then erase
//    that obstacle and everything behind it, so by default NaN inserts nothing;
//    `clear_no_return = true` opts into clearing free space up to max_range (for
//    sensors whose NaN only ever means "beyond range");
//  * +-inf, 0, negative, or finite depth < min_range: an invalid pixel, ignored.
//
// Projection rule for a 2D cell, over the voxels whose z-extent overlaps
// [z_min, z_max] and whose xy-footprint overlaps the cell: occupied if any such
// voxel is occupied, free if none is occupied and at least one is known free,
// unknown otherwise. With the ordering unknown < free < occupied this is the
// maximum of the voxel states, which makes the update separable per column.
//
// Insertion (insert_depth). The default, InsertMethod::Batched, gives exactly the occupancy of
// OctoMap's insertPointCloud(discretize = true): the same endpoint voxels (one per distinct voxel of
// the back-projected pixels), the same free voxels (the same Amanatides-Woo traversal, replicated
// operation for operation from OcTreeBaseImpl::computeRayKeys so the float rounding is identical; a
// test compares the keys ray by ray), occupied winning over free, one log-odds update per voxel and
// frame. It is only organised differently, which is where the library spends its time (3-12 ms per
// 160x120 frame at 0.1 m, 3-5x the batched update: benchmarks/bench_occupancy.py):
//  * the free and endpoint voxels are marked in a dense scratch box around the frame (one byte per
//    voxel) instead of hash sets (~100k inserts per frame);
//  * the voxels are then applied in raster order with a cached root-to-leaf path, so consecutive
//    voxels share all but the last levels of the descent, instead of two full 16-level descents
//    (search + update) per voxel in hash order;
//  * a byte per voxel of the grid's columns (between -0.5 and 3 m) records whether its leaf is clamped
//    free or clamped occupied: an update in that direction changes nothing (the library's updateNode()
//    stops there too), so it skips the octree; in a revisited room most free voxels are clamped;
//  * the projection's bookkeeping is fed by the changed voxels directly (per column, counts of band
//    voxels that are occupied and known), so no OctoMap change-detection map and no per-column
//    re-search of the octree.
// We chose this over the two approximations the issue allows (rays from a subsampled depth image, a
// direct 2D column update): both change the 3D map (fewer free voxels, or no octree at all), so every
// band projection, the .bt export and the scene-graph builder would see a different map, whereas the
// batched update is the same map, measured cell for cell against the library (test_occupancy.py
// replays a simulated episode through both). InsertMethod::OctomapReference calls the library itself
// (the reference; also the fallback when a frame's scratch box would exceed kMaxScratchVoxels, e.g.
// 1 cm voxels at 5 m range).
//
// Projection caches: each band that is projected is kept up to date incrementally from the changed
// voxels. Bands asked for through pin_band() / take_changes() stay tracked for the map's lifetime (at
// most kMaxPinnedBands; their projection arrays keep their address, for zero-copy views); any other
// band shares one "recent" cache, recomputed from scratch when a different band is asked for.
//
// Not thread-safe: one writer at a time (like any container).
#include <octomap/OcTree.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "igv/mapping/grid2d.hpp"
#include "igv/mapping/pinhole.hpp"
#include "igv/mapping/visible_wedge.hpp"  // DepthView, the depth frame type shared by all layers

namespace igv::mapping {

// Values of the projected grid (int8); the order matters (see the projection rule).
enum class CellState : std::int8_t { Unknown = -1, Free = 0, Occupied = 1 };

// How insert_depth() applies a frame (see the header comment); both give the same octree values.
enum class InsertMethod { Batched, OctomapReference };

struct DepthInsertOptions {
  double hfov;                   // horizontal field of view, radians in (0, pi)
  double max_range;              // Euclidean sensor range in metres, > 0
  double min_range = 0.0;        // depths below this are invalid pixels, in [0, max_range)
  bool clear_no_return = false;  // NaN clears free space up to max_range (see the header comment)
  InsertMethod method = InsertMethod::Batched;
};

// What one insert_depth() call did with the pixels (for diagnostics and tests).
struct InsertStats {
  std::size_t hits = 0;       // returns inserted as occupied endpoints
  std::size_t truncated = 0;  // returns beyond max_range: free ray, no hit
  std::size_t no_return = 0;  // NaN pixels (cleared to max_range only with clear_no_return)
  std::size_t invalid = 0;    // +-inf, <= 0 or < min_range: ignored
  // The ray casting's work, counted by the batched insert (0 from the library's, InsertMethod::
  // OctomapReference, and from a frame too large for the scratch box, which falls back to it):
  std::size_t rays = 0;        // rays cast: one per distinct endpoint voxel
  std::size_t ray_voxels = 0;  // voxels the rays stepped through (a voxel crossed by two rays counts twice)
};

// Default height band over the floor (z = 0): from 0.1 m, so that floor returns at z ~ 0
// do not mark the floor as an obstacle, to 1.5 m, above the robot's top.
inline constexpr double kDefaultBandMin = 0.1;
inline constexpr double kDefaultBandMax = 1.5;

// Accepted octree voxel sizes (m). Below 1 cm the octree's key range shrinks to +-328 m and depth noise
// dominates the voxels; above 1 m a voxel is larger than the robot, and at a few metres every endpoint's
// voxel centre falls beyond max_range, so frames report hits but insert nothing (10 m did).
inline constexpr double kMinOctreeResolution = 0.01;
inline constexpr double kMaxOctreeResolution = 1.0;

// OctoMap keys are 16 bits per axis: coordinates in [-32768, 32768) * resolution (+-3276.8 m at 0.1 m)
// have a voxel. insert_depth refuses a sensor whose reach (origin +- max_range, plus voxel rounding)
// leaves that range, rather than let OctoMap drop (and print a line for) every ray.
inline constexpr double kOctreeKeyHalfRange = 32768.0;  // in voxels

// Largest scratch box (voxels, one byte each) of a batched insert; a frame whose endpoints span more
// is inserted by the library instead (same result, slower).
inline constexpr std::size_t kMaxScratchVoxels = std::size_t{1} << 25;
// Bands tracked for the map's lifetime (pin_band, take_changes).
inline constexpr int kMaxPinnedBands = 4;

// The cells of a tracked band whose projection changed since the previous take_changes() (see there).
struct ProjectionChanges {
  const std::vector<std::int8_t>* projection = nullptr;  // the band's (height, width) projection
  bool all = false;                                      // every cell may have changed (first call, load())
  std::vector<int> cells;                                // row-major cell indices, each once, unordered
};

class OccupancyMap {
 public:
  // `grid` is the geometry of all 2D products; the octree has its own voxel size.
  // Throws std::invalid_argument for octree_resolution outside [kMinOctreeResolution,
  // kMaxOctreeResolution] (or non-finite) or a grid that does not fit in the octree's key range.
  explicit OccupancyMap(const Grid2D& grid, double octree_resolution = 0.1);
  ~OccupancyMap();
  OccupancyMap(OccupancyMap&&) noexcept;
  OccupancyMap& operator=(OccupancyMap&&) noexcept;
  OccupancyMap(const OccupancyMap&) = delete;
  OccupancyMap& operator=(const OccupancyMap&) = delete;

  // Back-projects a depth frame and inserts it with the camera centre as the sensor
  // origin. Throws std::invalid_argument for an empty/null image, a non-finite pose,
  // hfov outside (0, pi), max_range <= 0, min_range outside [0, max_range), or a sensor whose
  // reach (origin +- max_range) leaves the octree key range (kOctreeKeyHalfRange); nothing is
  // inserted then. A finite return so far away that it lies outside the key range is a
  // truncated ray like any other beyond max_range (free up to max_range, no hit).
  InsertStats insert_depth(const DepthView& depth, const CameraPose& pose, const DepthInsertOptions& options);

  // The (height, width) row-major projection of [z_min, z_max] (values CellState).
  // Incremental for tracked bands and the most recent one: only columns whose band voxels changed
  // since the last call are re-evaluated; another band (or a load()) recomputes everything.
  // The reference stays valid until the next non-const call (for a pinned band: for the map's life).
  const std::vector<std::int8_t>& project(double z_min = kDefaultBandMin, double z_max = kDefaultBandMax);
  // Tracks the band for the map's lifetime and returns its projection, whose address stays the same
  // (updated in place by later project() calls). Throws std::invalid_argument beyond kMaxPinnedBands.
  const std::vector<std::int8_t>& pin_band(double z_min = kDefaultBandMin, double z_max = kDefaultBandMax);
  // Brings the (pinned) band up to date and hands over the cells whose value changed since the previous
  // call, for a consumer that keeps layers derived from the projection (NavigableMap). One consumer per
  // band: a second one would miss the changes the first took.
  ProjectionChanges take_changes(double z_min = kDefaultBandMin, double z_max = kDefaultBandMax);
  // The same projection computed from scratch by walking the octree's leaves in the
  // band (the reference that project() is tested against; costs O(leaves in band)).
  std::vector<std::int8_t> project_full(double z_min = kDefaultBandMin, double z_max = kDefaultBandMax) const;

  // Free cells farther than robot_radius (metres, between cell centres) from every
  // occupied cell of the band's projection; unknown cells are never navigable but do
  // not repel (only occupied cells do). 1 = navigable, 0 = not.
  std::vector<std::uint8_t> navigable(double robot_radius, double z_min = kDefaultBandMin,
                                      double z_max = kDefaultBandMax);
  // 1 for frontier cells of the band's projection (see the free function frontier_mask()).
  std::vector<std::uint8_t> frontier_mask(double z_min = kDefaultBandMin, double z_max = kDefaultBandMax);
  // The same frontier cells as a list, in row-major order.
  std::vector<Cell> frontiers(double z_min = kDefaultBandMin, double z_max = kDefaultBandMax);

  // Writes the octree as an OctoMap binary (.bt, maximum-likelihood states). Throws
  // std::runtime_error naming the path when the file cannot be written.
  void save(const std::string& path) const;
  // Replaces the octree by a .bt file's (adopting its resolution); the map is unchanged
  // when it throws: std::runtime_error (naming the path) for an unreadable file, std::invalid_argument
  // for a file that is not a valid .bt, has a resolution outside the accepted range or does not fit
  // the grid.
  void load(const std::string& path);

  const Grid2D& grid() const { return grid_; }
  double octree_resolution() const;
  // The octree with its inner nodes up to date (refreshed here, once per batch of inserts).
  const octomap::OcTree& octree() const;

 private:
  struct BandKeys {
    int z_lo;
    int z_hi;
    bool operator==(const BandKeys& o) const { return z_lo == o.z_lo && z_hi == o.z_hi; }
  };
  struct IndexRange {
    int lo;
    int hi;  // inclusive
  };
  struct BandCache;  // one band's incremental projection (occupancy_map_internal.hpp)
  class TreeWriter;  // the batched octree update (octree_insertion.cpp)

  void reset_column_geometry();
  BandKeys band_keys(double z_min, double z_max) const;
  BandCache& band_cache(const BandKeys& band, bool pin);
  void refresh(BandCache& cache);
  void rebuild(BandCache& cache) const;
  void full_column_counts(BandCache& cache) const;
  // A grid cell's state: the maximum over the octree columns it overlaps (per-column CellState values).
  std::int8_t cell_state(const std::vector<std::int8_t>& column_state, int row, int col) const;
  void update_cell(BandCache& cache, int row, int col) const;
  void set_frontier(BandCache& cache, int row, int col) const;
  // A voxel's state went from `before` to `after` (CellState values): feeds every band's counts.
  void note_voxel_change(const octomap::OcTreeKey& key, std::int8_t before, std::int8_t after);
  void insert_batched(const octomap::Pointcloud& cloud, const octomap::point3d& sensor, double max_range,
                      InsertStats& stats);
  void insert_reference(const octomap::Pointcloud& cloud, const octomap::point3d& sensor, double max_range);
  void reset_clamp_flags();  // sizes clamp_flags_ for the column geometry and fills it from the octree
  void forget_clamp_flags(const octomap::Pointcloud& cloud, const octomap::point3d& sensor);
  std::uint8_t* clamp_flag(const octomap::OcTreeKey& key);  // nullptr outside the mirrored voxels

  Grid2D grid_;
  std::unique_ptr<octomap::OcTree> tree_;
  mutable bool inner_nodes_stale_ = false;  // inserts use lazy_eval (see insert_depth)

  // Octree columns (x, y voxel indices relative to column_x0_/column_y0_) overlapping the
  // grid, and for each grid col/row the inclusive column range it overlaps (and back).
  int column_x0_ = 0, column_y0_ = 0, columns_x_ = 0, columns_y_ = 0;
  std::vector<IndexRange> columns_of_grid_col_, columns_of_grid_row_;
  std::vector<IndexRange> grid_cols_of_column_, grid_rows_of_column_;

  std::vector<std::unique_ptr<BandCache>> bands_;  // pinned bands, plus at most one recent band

  // For the voxels of the grid's columns between kClampMirrorZMin and kClampMirrorZMax
  // (octree_insertion.cpp): 1 when the leaf is clamped free, 2 when clamped occupied, else 0. An update in
  // the clamped direction changes nothing (updateNode() stops there too), so the batched insert skips the
  // octree for it; in a revisited room most free voxels are clamped.
  std::vector<std::uint8_t> clamp_flags_;  // [column][z]
  int clamp_z0_ = 0, clamp_levels_ = 0;

  // Batched-insert work buffers, kept between frames (the scratch box is all zero between calls).
  octomap::Pointcloud cloud_;
  std::vector<Eigen::Vector3d> column_terms_;  // insert_depth(): rx(u) * right of each image column
  std::vector<std::uint8_t> scratch_, free_scratch_;
  std::vector<octomap::OcTreeKey> keys_, endpoints_;
};

// The voxels insert_depth() clears along a ray from origin towards end (end's own voxel excluded): the
// keys of OcTreeBaseImpl::computeRayKeys, computed by the batched insert's traversal. Empty when either
// end is outside the key range. Exposed so that a test can compare the two ray by ray.
std::vector<octomap::OcTreeKey> ray_keys(const octomap::OcTree& tree, const octomap::point3d& origin,
                                         const octomap::point3d& end);

// Exact squared Euclidean distance transform (Felzenszwalb & Huttenlocher, 2012) of a
// (height, width) grid: for every cell, the squared distance in cells to the nearest
// cell where `is_site` is true; +infinity when there is no site.
std::vector<double> squared_distance_to_sites(const std::vector<std::uint8_t>& is_site, int height,
                                              int width);

// The navigable mask of a projected grid (see OccupancyMap::navigable).
std::vector<std::uint8_t> navigable_mask(const std::vector<std::int8_t>& projection, const Grid2D& grid,
                                         double robot_radius);

// 1 for free cells with an unknown 4-neighbour inside the grid (cells beyond the grid
// edge are not treated as unknown).
std::vector<std::uint8_t> frontier_mask(const std::vector<std::int8_t>& projection, int height, int width);

}  // namespace igv::mapping
