// ExploredMask::close_enclosed against hand-built projections: the inside of an obstacle whose face the
// camera saw becomes explored; an unseen room or a corridor never does.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "floor_frames.hpp"
#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/visible_wedge.hpp"

using igv::mapping::CameraPose;
using igv::mapping::CellBox;
using igv::mapping::DepthView;
using igv::mapping::ExploredMask;
using igv::mapping::Grid2D;
using igv::test::Box3;
using igv::test::render;

namespace {

constexpr int kSize = 120;   // 6 x 6 m at 5 cm
constexpr int kMaxGap = 15;  // 0.75 m, the setting's gap (python/igv/mapping/state.py)
constexpr std::int8_t kUnknown = -1;
constexpr std::int8_t kFree = 0;
constexpr std::int8_t kOccupied = 1;
const double kHfov = 79.0 * M_PI / 180.0;

Grid2D grid() { return Grid2D(0.0, 0.0, 0.05, kSize, kSize); }
CellBox whole() { return CellBox{0, kSize - 1, 0, kSize - 1}; }
// Looking along +x from (1.012, 2.525) at 0.88 m: faces at x = 2.012 return inside column 40.
CameraPose front_camera() { return CameraPose{1.012, 2.525, 0.88, 0.0, 0.0}; }

struct Projection {
  std::vector<std::int8_t> cells = std::vector<std::int8_t>(kSize * kSize, kUnknown);
  void fill(int r0, int r1, int c0, int c1, std::int8_t v) {
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) cells[static_cast<std::size_t>(r) * kSize + c] = v;
  }
  // The one-cell outline of rows r0..r1 x cols c0..c1 occupied; its inside left as it is.
  void outline(int r0, int r1, int c0, int c1) {
    fill(r0, r0, c0, c1, kOccupied);
    fill(r1, r1, c0, c1, kOccupied);
    fill(r0, r1, c0, c0, kOccupied);
    fill(r0, r1, c1, c1, kOccupied);
  }
};

// A mask fed one frame of `boxes` (floor included) from the front camera.
ExploredMask seen_mask(const std::vector<Box3>& boxes) {
  ExploredMask mask(grid(), 3.0);
  const std::vector<float> depth = render(front_camera(), boxes);
  mask.update(DepthView{depth.data(), 120, 160}, front_camera(), kHfov);
  return mask;
}

std::vector<std::uint8_t> snapshot(const ExploredMask& m) {
  return std::vector<std::uint8_t>(m.data(), m.data() + kSize * kSize);
}

}  // namespace

TEST(ExploredEnclosed, InsideOfADeepBoxSeenFromItsFrontBecomesExplored) {
  // A 2 m tall box 0.6 m deep (x 2.012..2.612: columns 40..52), y 2.0..3.0 (rows 40..59): the camera
  // sees its front face (column 40) only; the map knows its outline (its sides and back seen on other
  // visits, not within explore_range), its inside is unknown.
  const ExploredMask before = seen_mask({Box3{2.012, 2.0, 0.0, 2.612, 3.0, 2.0}});
  for (int r = 41; r <= 58; ++r) ASSERT_TRUE(before.explored(r, 40)) << "front face row " << r;
  ASSERT_FALSE(before.explored(50, 52));  // the back face is not in view
  Projection p;
  p.outline(40, 59, 40, 52);
  ExploredMask mask = before;
  const std::size_t closed = mask.close_enclosed(p.cells.data(), whole(), kMaxGap);
  // Every inside cell lies in an 11-cell run along x between the seen front and the back.
  for (int r = 41; r <= 58; ++r)
    for (int c = 41; c <= 51; ++c) EXPECT_TRUE(mask.explored(r, c)) << r << "," << c;
  EXPECT_EQ(closed, 18u * 11u);
  // Nothing else changed: the outline's unexplored cells stay as they were.
  for (int r = 0; r < kSize; ++r)
    for (int c = 0; c < kSize; ++c)
      if (r < 41 || r > 58 || c < 41 || c > 51) EXPECT_EQ(mask.explored(r, c), before.explored(r, c));
}

TEST(ExploredEnclosed, AnUnseenRoomIsNeverClosed) {
  // A 2 x 2 m room (rows/cols 40..80 walls) whose walls the camera sees from outside: the west wall
  // (column 40) is in view; the room's inside is unknown, free floor around it.
  const ExploredMask before = seen_mask({Box3{2.012, 2.0, 0.0, 2.062, 4.0, 2.5}});
  ASSERT_TRUE(before.explored(50, 40));
  Projection p;
  p.fill(0, kSize - 1, 0, kSize - 1, kFree);
  p.fill(41, 79, 41, 79, kUnknown);
  p.outline(40, 80, 40, 80);
  ExploredMask mask = before;
  EXPECT_EQ(mask.close_enclosed(p.cells.data(), whole(), kMaxGap), 0u);
  EXPECT_EQ(snapshot(mask), snapshot(before));
}

TEST(ExploredEnclosed, ARunUpTo075MetresIsClosedACorridorFrom08MetresIsNot) {
  // The camera sees the face of a wall (y = 2.012: row 40) and nothing else (no floor returns); the map
  // knows a second occupied face `gap` unknown rows further north (a corridor or a piece of furniture
  // seen from afar, outside explore_range): its floor is unknown.
  igv::test::FrameSpec no_floor;
  no_floor.floor = false;
  ExploredMask seen(grid(), 3.0);
  const std::vector<float> depth = render(front_camera(), {Box3{1.5, 1.8, 0.0, 4.5, 2.012, 2.5}}, no_floor);
  seen.update(DepthView{depth.data(), 120, 160}, front_camera(), kHfov);
  std::vector<int> seen_cols;
  for (int c = 30; c <= 80; ++c)
    if (seen.explored(40, c)) seen_cols.push_back(c);
  ASSERT_GE(seen_cols.size(), 20u);
  for (int gap : {14, 15, 16, 20}) {  // 0.70, 0.75, 0.80, 1.00 m
    Projection p;
    p.fill(40, 40, 30, 80, kOccupied);
    p.fill(41 + gap, 41 + gap, 30, 80, kOccupied);
    ExploredMask mask = seen;
    const std::size_t closed = mask.close_enclosed(p.cells.data(), whole(), kMaxGap);
    const bool closes = gap <= kMaxGap;
    EXPECT_EQ(closed, closes ? seen_cols.size() * static_cast<std::size_t>(gap) : 0u) << "gap " << gap;
    for (int c : seen_cols)
      for (int r = 41; r <= 40 + gap; ++r)
        EXPECT_EQ(mask.explored(r, c), closes) << gap << ": " << r << "," << c;
  }
}

TEST(ExploredEnclosed, ClosesOnlyInsideTheWindowAndRejectsABadGap) {
  const ExploredMask before = seen_mask({Box3{2.012, 2.0, 0.0, 2.612, 3.0, 2.0}});
  Projection p;
  p.outline(40, 59, 40, 52);
  ExploredMask mask = before;
  EXPECT_EQ(mask.close_enclosed(p.cells.data(), CellBox{45, 46, 0, kSize - 1}, kMaxGap), 2u * 11u);
  EXPECT_TRUE(mask.explored(45, 45));
  EXPECT_FALSE(mask.explored(44, 45));
  EXPECT_THROW(mask.close_enclosed(p.cells.data(), whole(), 0), std::invalid_argument);
}
