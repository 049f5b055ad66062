#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/visible_wedge.hpp"

using igv::mapping::CameraPose;
using igv::mapping::DepthView;
using igv::mapping::ExploredMask;
using igv::mapping::Grid2D;
using igv::mapping::VisibleWedge;
using igv::mapping::WedgeOptions;

namespace {

constexpr int kW = 64;
constexpr int kH = 48;
const double kHfov = 79.0 * M_PI / 180.0;
const float kNaN = std::numeric_limits<float>::quiet_NaN();

// A 10 x 10 m grid centred on the origin; the camera looks along +x from (0, 0) at 0.88 m.
Grid2D test_grid() { return Grid2D(-5.0, -5.0, 0.05, 200, 200); }
CameraPose camera() { return CameraPose{0.0, 0.0, 0.88, 0.0, 0.0}; }
DepthView view(const std::vector<float>& depth) { return DepthView{depth.data(), kH, kW}; }

// A wall x = wall_x facing a level camera at the origin: every pixel's z-buffer depth is wall_x.
std::vector<float> wall_depth(float wall_x) { return std::vector<float>(kW * kH, wall_x); }

bool explored_at(const ExploredMask& m, double x, double y) { return m.contains_world(x, y); }

}  // namespace

TEST(VisibleWedge, OpenColumnsHaveInfiniteRangeAndWallColumnsItsDistance) {
  const std::vector<float> open(kW * kH, kNaN);
  const VisibleWedge wedge_open(view(open), camera(), kHfov);
  for (int u = 0; u < kW; ++u) EXPECT_TRUE(std::isinf(wedge_open.column_range(u)));

  const auto wall = wall_depth(2.0F);
  const VisibleWedge wedge_wall(view(wall), camera(), kHfov);
  // Column u's horizontal distance to the plane x = 2 is 2 / cos(angle of the column).
  const double focal = 0.5 * kW / std::tan(0.5 * kHfov);
  for (int u : {0, 20, 31, 32, 63}) {
    const double angle = std::atan2(0.5 * kW - (u + 0.5), focal);
    EXPECT_NEAR(wedge_wall.column_range(u), 2.0 / std::cos(angle), 1e-9) << "column " << u;
  }
}

TEST(ExploredMask, OpenViewExploresUpToExploreRange) {
  ExploredMask mask(test_grid());
  const std::vector<float> open(kW * kH, kNaN);
  const std::size_t added = mask.update(view(open), camera(), kHfov);
  EXPECT_GT(added, 0u);
  EXPECT_EQ(added, mask.explored_count());
  EXPECT_TRUE(explored_at(mask, 1.0, 0.0));
  EXPECT_TRUE(explored_at(mask, 2.9, 0.0));
  EXPECT_FALSE(explored_at(mask, 3.2, 0.0));   // beyond explore_range = 3 m
  EXPECT_FALSE(explored_at(mask, -1.0, 0.0));  // behind the camera
  EXPECT_FALSE(explored_at(mask, 1.0, 1.5));   // 56 deg off axis, outside the 79 deg FOV
  EXPECT_TRUE(explored_at(mask, 1.0, 0.7));    // 35 deg off axis, inside
  // Same frame again: nothing new.
  EXPECT_EQ(mask.update(view(open), camera(), kHfov), 0u);
}

TEST(ExploredMask, WallOccludesCellsBehindIt) {
  ExploredMask mask(test_grid());
  mask.update(view(wall_depth(2.0F)), camera(), kHfov);
  EXPECT_TRUE(explored_at(mask, 1.9, 0.0));
  EXPECT_FALSE(explored_at(mask, 2.1, 0.0));
  EXPECT_FALSE(explored_at(mask, 2.6, 0.3));
}

// Bottom half of the image sees the floor z = 0 (depth = height / ray's downward slope); top half no return.
std::vector<float> floor_depth() {
  const igv::mapping::PinholeCamera cam(kW, kH, kHfov);
  std::vector<float> depth(kW * kH, kNaN);
  for (int v = kH / 2; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) depth[v * kW + u] = static_cast<float>(0.88 / cam.camera_ray(v, u).y());
  }
  return depth;
}

TEST(ExploredMask, FloorReturnsDoNotOcclude) {
  ExploredMask mask(test_grid());
  mask.update(view(floor_depth()), camera(), kHfov);
  EXPECT_TRUE(explored_at(mask, 2.5, 0.0));  // beyond the nearest floor return (about 1.4 m)
  // With a band that includes the floor, floor returns do occlude: the configurable band is honoured.
  ExploredMask floor_occludes(test_grid(), 3.0, WedgeOptions{-0.5, 2.0});
  floor_occludes.update(view(floor_depth()), camera(), kHfov);
  EXPECT_TRUE(explored_at(floor_occludes, 1.0, 0.0));
  EXPECT_FALSE(explored_at(floor_occludes, 2.5, 0.0));
}

TEST(ExploredMask, AllNaNColumnsUseEmptyColumnRange) {
  // Facing a wall inside the 0.5 m blind zone the simulator reports NaN everywhere, like an open view.
  const std::vector<float> blind(kW * kH, kNaN);
  WedgeOptions options;
  options.empty_column_range = 0.5;
  ExploredMask mask(test_grid(), 3.0, options);
  mask.update(view(blind), camera(), kHfov);
  EXPECT_TRUE(explored_at(mask, 0.3, 0.0));
  EXPECT_FALSE(explored_at(mask, 0.7, 0.0));
  // A column with a floor return is not "empty": the floor frame still explores to 3 m.
  mask.update(view(floor_depth()), camera(), kHfov);
  EXPECT_TRUE(explored_at(mask, 2.5, 0.0));
  options.empty_column_range = -1.0;
  EXPECT_THROW(ExploredMask(test_grid(), 3.0, options), std::invalid_argument);
}

TEST(ExploredMask, ContainsIsFalseOutsideTheGridAndForNaN) {
  ExploredMask mask(test_grid());
  const std::vector<float> open(kW * kH, kNaN);
  mask.update(view(open), CameraPose{4.0, 0.0, 0.88, 0.0, 0.0}, kHfov);  // looks out of the grid's +x edge
  EXPECT_TRUE(explored_at(mask, 4.9, 0.0));
  EXPECT_FALSE(explored_at(mask, 5.1, 0.0));
  EXPECT_FALSE(explored_at(mask, std::nan(""), 0.0));
  EXPECT_FALSE(explored_at(mask, 1e300, -1e300));
}

TEST(ExploredMask, CameraFarOutsideTheGridChangesNothing) {
  ExploredMask mask(test_grid());
  const std::vector<float> open(kW * kH, kNaN);
  EXPECT_EQ(mask.update(view(open), CameraPose{1e12, -1e12, 0.88, 2.0, 0.0}, kHfov), 0u);
  EXPECT_EQ(mask.explored_count(), 0u);
}

TEST(ExploredMask, BoundingBoxCoversOnlyTheWedge) {
  const std::vector<float> open(kW * kH, kNaN);
  const VisibleWedge wedge(view(open), camera(), kHfov);
  const auto box = wedge.bounding_box(test_grid(), 3.0);
  // Camera at the grid centre (row/col 100) looking +x: columns 100..160, rows about 100 +- 3 sin(39.5
  // deg)/0.05.
  EXPECT_GE(box.col_min, 98);
  EXPECT_LE(box.col_max, 162);
  EXPECT_NEAR(box.row_max - box.row_min, 2 * 3.0 * std::sin(0.5 * kHfov) / 0.05, 4.0);
}

TEST(ExploredMask, RejectsBadInput) {
  EXPECT_THROW(ExploredMask(test_grid(), 0.0), std::invalid_argument);
  EXPECT_THROW(ExploredMask(test_grid(), std::nan("")), std::invalid_argument);
  EXPECT_THROW(ExploredMask(test_grid(), 3.0, WedgeOptions{1.0, 0.5}), std::invalid_argument);
  EXPECT_THROW(ExploredMask(test_grid(), 3.0, WedgeOptions{0.1, INFINITY}), std::invalid_argument);
  ExploredMask mask(test_grid());
  const std::vector<float> open(kW * kH, kNaN);
  EXPECT_THROW(mask.update(view(open), camera(), 0.0), std::invalid_argument);
  EXPECT_THROW(mask.update(view(open), camera(), M_PI), std::invalid_argument);
  EXPECT_THROW(mask.update(view(open), CameraPose{0, 0, std::nan(""), 0, 0}, kHfov), std::invalid_argument);
  EXPECT_THROW(mask.update(DepthView{nullptr, kH, kW}, camera(), kHfov), std::invalid_argument);
  EXPECT_THROW(mask.update(DepthView{open.data(), 0, kW}, camera(), kHfov), std::invalid_argument);
}
