#pragma once
// The simulator's geometry: every visible thing (floor, walls, furniture, small
// objects) is an oriented box standing upright in the z-up world, rotated by a
// yaw about +z. BoxWorld answers the two geometric queries the benchmark needs
// at speed: the nearest box along a ray (the camera) and whether a segment is
// blocked (the success test's line of sight).
//
// Acceleration: a 2D uniform grid over XY that lists, per cell, the boxes whose
// footprint bounding rectangle overlaps the cell. A ray is walked through the
// cells of its horizontal projection (2D DDA, Amanatides & Woo 1987) and stops
// as soon as the best hit lies before the exit of the current cell: a box hit at
// ray parameter t contains the point at t, whose XY lies in the cell the ray
// occupies at t, so no later cell can hold a nearer hit. Boxes covering a large
// part of the grid (the floor) are kept in a separate list tested once per ray.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

namespace igv::sim {

// One box as given by the caller: centre (cx, cy, cz), full extents (sx, sy, sz), yaw (rad, about +z).
using BoxSpec = std::array<double, 7>;

// A box prepared for ray tests (64 bytes, one cache line).
struct OrientedBox {
  double cx, cy, cz;
  double hx, hy, hz;  // half extents in the box frame
  double cos_yaw, sin_yaw;
};

// Ray parameter interval [t_enter, t_exit] where the ray o + t d is inside the closed box;
// empty (returns false) when the line misses it. Works in the box frame (slab test).
bool ray_box_interval(const OrientedBox& box, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                      double& t_enter, double& t_exit);

struct RayHit {
  double t = std::numeric_limits<double>::infinity();  // ray parameter of the first surface point
  int box = -1;                                        // index into the world's boxes, -1 = none
};

// A box whose footprint a horizontal ray crosses, with the ray parameter interval of that crossing.
struct FootprintSpan {
  double t_enter, t_exit;
  std::int32_t box;
};

// The boxes a viewpoint's rays can meet, sorted into bins of horizontal direction (the pitched-camera
// path, see BoxWorld::bin_directions). Caller-owned, so rendering stays const and thread-safe.
struct DirectionBins {
  Eigen::Vector2d origin{0.0, 0.0};   // the viewpoint's xy
  Eigen::Vector2d forward{1.0, 0.0};  // unit horizontal heading; a direction's slope is s = right / forward
  Eigen::Vector2d right{0.0, -1.0};
  double s_lo = 0.0, s_hi = 0.0;  // slopes covered by the bins (clamped: outside maps to the end bins)
  int count = 0;
  std::vector<std::int32_t> start;  // CSR offsets per bin, count + 1 entries
  std::vector<std::int32_t> boxes;  // per bin: box indices in increasing horizontal distance
  std::vector<double> distance;     // per entry: the box footprint's horizontal distance from the origin
  int bin_of(double slope) const;
};

// Largest accepted |centre coordinate| and full extent of a box (m): 100 km, far beyond any scene. The
// acceleration grid spans all boxes with at most 2048 cells per axis, so one absurd box (x = -1e300)
// made the cells so large, and the ray/grid arithmetic so imprecise, that the accelerated renderer
// missed boxes the brute-force one saw.
inline constexpr double kMaxBoxCoordinate = 1e5;

class BoxWorld {
 public:
  // boxes[i] = (cx, cy, cz, sx, sy, sz, yaw). Throws std::invalid_argument naming the box index and field
  // for non-finite values, |centre| or size beyond kMaxBoxCoordinate, |yaw| > 1e3 rad, sizes <= 0 or id
  // vectors whose length differs from boxes. cell_size <= 0 picks a grid cell size from the boxes (see
  // build_grid()).
  BoxWorld(const std::vector<BoxSpec>& boxes, std::vector<int> instance_ids, std::vector<int> category_ids,
           double cell_size = 0.0);

  std::size_t size() const { return boxes_.size(); }
  const std::vector<BoxSpec>& specs() const { return specs_; }
  const std::vector<int>& instance_ids() const { return instance_ids_; }
  const std::vector<int>& category_ids() const { return category_ids_; }
  double cell_size() const { return cell_size_; }
  int grid_width() const { return grid_w_; }
  int grid_height() const { return grid_h_; }

  // The first box surface point along o + t d with t in [0, t_max]. A ray starting inside a box hits
  // it at t = 0. accelerated = false tests every box (the reference for benchmarks and tests).
  RayHit raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
                 bool accelerated = true) const;

  // Level-camera fast path. Every ray of one image column of a level camera (pitch 0) has the same
  // horizontal component, so the boxes whose footprints it crosses, and where, are shared by the whole
  // column: footprint_spans() collects them once (sorted by entry, within [0, t_max]) and
  // raycast_spans() then needs only the vertical slab per pixel. Equal to raycast() for such rays.
  void footprint_spans(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
                       std::vector<FootprintSpan>& spans, std::vector<char>& seen) const;
  RayHit raycast_spans(const std::vector<FootprintSpan>& spans, double origin_z, double dir_z,
                       double t_max) const;

  // Pitched-camera fast path. A ray o + t d whose horizontal part has a positive forward component has the
  // slope s = (d . right) / (d . forward); it can only meet boxes whose footprint's slope interval (as
  // seen from o, clipped to the half-plane ahead) contains s, and only beyond the footprint's horizontal
  // distance. bin_directions() sorts the boxes within `reach` (horizontal metres) into `count` slope bins
  // over [s_lo, s_hi], each bin in increasing distance; raycast_bin() then tests one bin's boxes until
  // their distance bound passes the best hit. Equal to raycast(..., accelerated = false) for any ray with
  // d . forward > 0 and horizontal length <= reach / t_max, including ties (the lowest box index wins).
  void bin_directions(const Eigen::Vector2d& origin, const Eigen::Vector2d& forward, double s_lo, double s_hi,
                      int count, double reach, DirectionBins& bins) const;
  RayHit raycast_bin(const DirectionBins& bins, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                     double t_max) const;

  // True when no box (other than those with instance id ignore_instance, if >= 0) has interior
  // points on the segment a-b. Merely touching a box surface does not block, so endpoints lying on
  // a surface (a point on the floor, a target's face) are fine.
  bool line_of_sight(const Eigen::Vector3d& a, const Eigen::Vector3d& b, int ignore_instance = -1) const;

 private:
  struct GridRange {
    int c0, c1, r0, r1;  // inclusive cell ranges
  };
  void validate_and_prepare(const std::vector<BoxSpec>& boxes);
  void build_grid(double cell_size);
  GridRange footprint_cells(std::size_t i) const;
  void test_boxes(const std::int32_t* first, const std::int32_t* last, const Eigen::Vector3d& origin,
                  const Eigen::Vector3d& dir, RayHit& best) const;
  // Visits the grid cells crossed by the ray's horizontal projection in order, calling
  // visit(cell_index, t_enter, t_exit) until it returns false or the ray leaves [0, t_max].
  template <typename Visit>
  void walk_cells(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
                  Visit&& visit) const;

  std::vector<BoxSpec> specs_;
  std::vector<OrientedBox> boxes_;
  std::vector<int> instance_ids_;
  std::vector<int> category_ids_;
  // Footprint bounding rectangles (x_min, y_min, x_max, y_max) per box.
  std::vector<std::array<double, 4>> footprints_;

  double cell_size_ = 1.0;
  double grid_x0_ = 0.0, grid_y0_ = 0.0;
  int grid_w_ = 0, grid_h_ = 0;
  std::vector<std::int32_t> cell_start_;    // CSR offsets, grid_w_ * grid_h_ + 1 entries
  std::vector<std::int32_t> cell_boxes_;    // box indices per cell
  std::vector<std::int32_t> global_boxes_;  // boxes tested by every ray (floors, ceilings)
};

}  // namespace igv::sim
