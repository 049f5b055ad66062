#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "floor_frames.hpp"
#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/visible_wedge.hpp"

using igv::mapping::CameraPose;
using igv::mapping::DepthView;
using igv::mapping::ExploredMask;
using igv::mapping::Grid2D;
using igv::mapping::VisibleWedge;
using igv::mapping::WedgeOptions;
using igv::test::Box3;
using igv::test::FrameSpec;
using igv::test::render;

namespace {

constexpr int kW = 160;
constexpr int kH = 120;
const double kHfov = 79.0 * M_PI / 180.0;
const double kFocal = 0.5 * kW / std::tan(0.5 * kHfov);  // pinhole.hpp
constexpr double kCameraZ = 0.88;
// Off the cell borders (multiples of 5 cm), so that returns from faces at kCameraX + 1.8 m or + 2.0 m
// fall inside a cell rather than on its edge.
constexpr double kCameraX = 0.012;
const float kNaN = std::numeric_limits<float>::quiet_NaN();

// A 12 x 12 m grid centred on the origin; the camera looks along +x from (0, 0.025), a row of cell centres.
Grid2D test_grid() { return Grid2D(-6.0, -6.0, 0.05, 240, 240); }
CameraPose camera(double pitch = 0.0) { return CameraPose{kCameraX, 0.025, kCameraZ, 0.0, pitch}; }
DepthView view(const std::vector<float>& depth) { return DepthView{depth.data(), kH, kW}; }

// Centres x of the cells on the optical axis (row of y = 0.025) between x_lo and x_hi.
std::vector<double> axis_cells(double x_lo, double x_hi) {
  std::vector<double> xs;
  for (double x = -6.0 + 0.025; x < 6.0; x += 0.05) {
    if (x >= x_lo && x <= x_hi) xs.push_back(x);
  }
  return xs;
}

bool seen_at(const VisibleWedge& w, double x, double y) {
  const auto c = w.grid().world_to_cell(x, y);
  return w.seen(c.row, c.col);
}

}  // namespace

// Whether the 5 cm cell centred at x (on the axis) contains world x0.
bool cell_holds(double x, double x0) { return x - 0.025 <= x0 && x0 < x + 0.025; }

TEST(VisibleWedge, LevelCameraSeesTheFloorFromItsLowestImageRowToTheRange) {
  // The floor at distance d on the axis projects to image row 60 + f * 0.88 / d (pinhole.hpp), inside the
  // 120-row image when d > 0.88 f / 60 = 1.42 m: nearer floor is below the field of view. The lowest row's
  // centre ray meets the floor at 0.88 f / 59.5, so the cell holding that return is seen too.
  const double nearest = kCameraX + kCameraZ * kFocal / (0.5 * kH);
  const double first_return = kCameraX + kCameraZ * kFocal / (0.5 * kH - 0.5);
  const auto depth = render(camera(), {});
  const VisibleWedge wedge(test_grid(), view(depth), camera(), kHfov, 3.0);
  for (double x : axis_cells(0.0, kCameraX + 3.0)) {
    EXPECT_EQ(seen_at(wedge, x, 0.025), x > nearest || cell_holds(x, first_return)) << "x = " << x;
  }
  EXPECT_FALSE(seen_at(wedge, 3.125, 0.025));  // beyond the range limit
  EXPECT_FALSE(seen_at(wedge, -1.0, 0.025));   // behind the camera
  EXPECT_FALSE(seen_at(wedge, 2.0, 2.0));      // 45 deg off axis, outside the 79 deg FOV
  EXPECT_TRUE(seen_at(wedge, 2.0, 1.4));       // 35 deg off axis, inside
}

TEST(VisibleWedge, PitchedDownCameraSeesTheFloorCloser) {
  // Pitched down 0.3 rad, the lowest image row looks down by 0.3 + atan(60 / f): the floor is in view
  // beyond 0.88 / tan(0.3 + atan(60 / f)) = 0.77 m.
  const double pitch = -0.3;
  const double nearest = kCameraX + kCameraZ / std::tan(-pitch + std::atan(0.5 * kH / kFocal));
  const double first_return = kCameraX + kCameraZ / std::tan(-pitch + std::atan((0.5 * kH - 0.5) / kFocal));
  const auto depth = render(camera(pitch), {});
  const VisibleWedge wedge(test_grid(), view(depth), camera(pitch), kHfov, 3.0);
  for (double x : axis_cells(0.0, kCameraX + 3.0)) {
    EXPECT_EQ(seen_at(wedge, x, 0.025), x > nearest || cell_holds(x, first_return)) << "x = " << x;
  }
}

TEST(VisibleWedge, LowBoxHidesTheFloorOnlyUpToWhereTheRayOverItsTopMeetsTheFloor) {
  // A 0.5 m box 1.8 m ahead, 2 cm deep. The ray from the camera (0.88 m) over the box's far top edge
  // (1.82 m, 0.5 m) meets the floor at 1.82 * 0.88 / (0.88 - 0.5) = 4.21 m: the floor behind the box is
  // hidden up to there and seen again beyond. The boundary is resolved to a pixel: the floor's distance
  // per pixel row there is (d^2 + h^2) / h / f = 0.22 m.
  const Box3 box{kCameraX + 1.8, -1.0, 0.0, kCameraX + 1.82, 1.0, 0.5};
  const double shadow_end = kCameraX + 1.82 * kCameraZ / (kCameraZ - box.z1);
  const double pixel = (shadow_end * shadow_end + kCameraZ * kCameraZ) / kCameraZ / kFocal;
  const auto depth = render(camera(), {box});
  const VisibleWedge wedge(test_grid(), view(depth), camera(), kHfov, 5.0);
  EXPECT_NEAR(shadow_end - kCameraX, 4.21, 0.01);
  EXPECT_TRUE(seen_at(wedge, 1.7, 0.025));   // in front of the box
  EXPECT_TRUE(seen_at(wedge, 1.81, 0.025));  // the box's own cell: its face and top are returns there
  for (double x : axis_cells(1.9, shadow_end - 1.2 * pixel)) EXPECT_FALSE(seen_at(wedge, x, 0.025)) << x;
  for (double x : axis_cells(shadow_end + 1.2 * pixel, 4.95)) EXPECT_TRUE(seen_at(wedge, x, 0.025)) << x;
  // Past the box's side (|y| > 1 m) the floor is seen all the way.
  EXPECT_TRUE(seen_at(wedge, 3.0, 2.2));
  // M_exp's 3 m: everything behind the box is hidden.
  ExploredMask mask(test_grid(), 3.0);
  mask.update(view(depth), camera(), kHfov);
  for (double x : axis_cells(1.9, 3.0)) EXPECT_FALSE(mask.contains_world(x, 0.025)) << x;
  EXPECT_TRUE(mask.contains_world(1.6, 0.025));
}

TEST(VisibleWedge, WallHidesTheFloorBehindItAndIsSeenItself) {
  // A wall 2 m ahead: the floor up to it, then the wall's own cell, nothing more than a cell behind it.
  // (The rays towards the floor behind the wall meet its lowest centimetres, a floor-height return, but
  // nearer than the floor point by more than a pixel's floor span, 5 cm here, plus a cell.)
  const Box3 wall{kCameraX + 2.0, -3.0, 0.0, kCameraX + 2.1, 3.0, 2.5};  // its face in the cell [2.0, 2.05)
  const double nearest = kCameraX + kCameraZ * kFocal / (0.5 * kH);
  const double first_return = kCameraX + kCameraZ * kFocal / (0.5 * kH - 0.5);
  const auto depth = render(camera(), {wall});
  const VisibleWedge wedge(test_grid(), view(depth), camera(), kHfov, 5.0);
  for (double x : axis_cells(0.0, 2.0)) {
    EXPECT_EQ(seen_at(wedge, x, 0.025), x > nearest || cell_holds(x, first_return)) << "x = " << x;
  }
  EXPECT_TRUE(seen_at(wedge, 2.025, 0.025));  // the wall's face
  for (double x : axis_cells(wall.x0 + 0.1, kCameraX + 5.0)) EXPECT_FALSE(seen_at(wedge, x, 0.025)) << x;
}

TEST(VisibleWedge, PixelsWithoutReturnReachNothingAndTheCeilingRevealsNothing) {
  const std::vector<float> no_return(kW * kH, kNaN);
  ExploredMask mask(test_grid());
  EXPECT_EQ(mask.update(view(no_return), camera(), kHfov), 0u);
  // Looking up at a 2.5 m ceiling with no floor in view: the returns are above obstacle_z_max.
  FrameSpec ceiling_only;
  ceiling_only.floor = false;
  ceiling_only.ceiling = 2.5;
  const auto up = render(camera(0.7), {}, ceiling_only);
  EXPECT_EQ(mask.update(view(up), camera(0.7), kHfov), 0u);
  // With a band that reaches the ceiling, its returns do mark their cells: the band is honoured.
  ExploredMask tall_band(test_grid(), 3.0, WedgeOptions{0.1, 3.0});
  EXPECT_GT(tall_band.update(view(up), camera(0.7), kHfov), 0u);
}

TEST(VisibleWedge, FloorReturnsAreThoseBelowTheBand) {
  const auto depth = render(camera(), {});
  ExploredMask floor_band(test_grid(), 3.0);
  const std::size_t with_floor = floor_band.update(view(depth), camera(), kHfov);
  // With z_min below the floor no return counts as floor: only the cells returns land in are seen.
  ExploredMask no_floor(test_grid(), 3.0, WedgeOptions{-0.5, 2.0});
  const std::size_t landed = no_floor.update(view(depth), camera(), kHfov);
  EXPECT_GT(landed, 0u);
  EXPECT_LT(landed, with_floor);
}

TEST(VisibleWedge, OneSharedWedgeGivesEachLayerItsOwnCells) {
  const std::vector<Box3> boxes{
      {1.0, -0.4, 0.0, 1.6, 0.3, 0.8}, {-2.0, 1.5, 0.0, -1.2, 2.2, 1.9}, {2.5, 0.8, 0.0, 2.9, 1.6, 0.4}};
  for (const CameraPose pose :
       {CameraPose{0.1, -0.2, 0.88, 0.3, -0.1}, CameraPose{-1.0, 0.5, 0.6, -0.8, 0.15},
        CameraPose{0.5, 0.5, 1.1, 2.5, -0.3}}) {
    const auto depth = render(pose, boxes);
    ExploredMask own(test_grid(), 3.0), shared(test_grid(), 3.0);
    own.update(view(depth), pose, kHfov);
    const VisibleWedge wedge(test_grid(), view(depth), pose, kHfov, 5.0);
    shared.update(wedge);
    ASSERT_GT(own.explored_count(), 100u);
    for (int r = 0; r < 240; ++r) {
      for (int c = 0; c < 240; ++c) ASSERT_EQ(own.explored(r, c), shared.explored(r, c)) << r << ", " << c;
    }
  }
}

TEST(ExploredMask, ContainsIsFalseOutsideTheGridAndForNaN) {
  ExploredMask mask(test_grid(), 3.0);
  const CameraPose near_edge{4.0, 0.025, kCameraZ, 0.0, 0.0};  // looks out of the grid's +x edge
  mask.update(view(render(near_edge, {})), near_edge, kHfov);
  EXPECT_TRUE(mask.contains_world(5.9, 0.0));
  EXPECT_FALSE(mask.contains_world(6.1, 0.0));
  EXPECT_FALSE(mask.contains_world(std::nan(""), 0.0));
  EXPECT_FALSE(mask.contains_world(1e300, -1e300));
}

TEST(ExploredMask, CameraFarOutsideTheGridChangesNothing) {
  ExploredMask mask(test_grid());
  const CameraPose far{1e12, -1e12, kCameraZ, 2.0, 0.0};
  EXPECT_EQ(mask.update(view(render(far, {})), far, kHfov), 0u);
  EXPECT_EQ(mask.explored_count(), 0u);
}

TEST(ExploredMask, BoundingBoxCoversOnlyTheWedge) {
  const auto depth = render(camera(), {});
  const VisibleWedge wedge(test_grid(), view(depth), camera(), kHfov, 3.0);
  const auto box = wedge.bounding_box();
  // Camera at the grid centre (col 120) looking +x: columns 120..180, rows about 120 +- 3 sin(39.5°)/0.05.
  EXPECT_GE(box.col_min, 118);
  EXPECT_LE(box.col_max, 182);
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
  // A shared wedge must be on this grid and reach at least explore_range.
  EXPECT_THROW(mask.update(VisibleWedge(test_grid(), view(open), camera(), kHfov, 2.0)),
               std::invalid_argument);
  EXPECT_THROW(mask.update(VisibleWedge(Grid2D(-6.0, -6.0, 0.1, 120, 120), view(open), camera(), kHfov, 5.0)),
               std::invalid_argument);
  EXPECT_THROW(VisibleWedge(test_grid(), view(open), camera(), kHfov, 0.0), std::invalid_argument);
}

TEST(VisibleWedge, SectorModelStopsAtEachColumnsNearestReturnAndOpensEmptyColumns) {
  // The previous model: the FOV sector from the camera's foot up to the nearest in-band return per image
  // column; a column without any return is open up to empty_column_range.
  WedgeOptions options;
  options.visibility = igv::mapping::Visibility::Sector;
  options.empty_column_range = 0.5;
  ExploredMask blind(test_grid(), 3.0, options);
  const std::vector<float> no_return(kW * kH, kNaN);
  blind.update(view(no_return), camera(), kHfov);
  EXPECT_TRUE(blind.contains_world(kCameraX + 0.3, 0.025));
  EXPECT_FALSE(blind.contains_world(kCameraX + 0.7, 0.025));
  const Box3 box{kCameraX + 1.8, -1.0, 0.0, kCameraX + 1.82, 1.0, 0.5};
  ExploredMask sector(test_grid(), 3.0, WedgeOptions{0.1, 2.0, igv::mapping::Visibility::Sector});
  sector.update(view(render(camera(), {box})), camera(), kHfov);
  EXPECT_TRUE(sector.contains_world(0.5, 0.025));  // from the camera's foot
  EXPECT_TRUE(sector.contains_world(1.7, 0.025));
  EXPECT_FALSE(sector.contains_world(2.5, 0.025));  // behind the box to the range: the example
  EXPECT_THROW(ExploredMask(test_grid(), 3.0, WedgeOptions{0.1, 2.0, igv::mapping::Visibility::Rays, 0.5}),
               std::invalid_argument);  // empty_column_range has no meaning for rays
}
