#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "igv/mapping/grid2d.hpp"

using igv::mapping::Grid2D;

TEST(Grid2D, WorldCellRoundTrip) {
  const Grid2D g(-1.0, 2.0, 0.05, 40, 20);
  const auto c = g.world_to_cell(-1.0 + 0.05 * 7 + 0.01, 2.0 + 0.05 * 3 + 0.04);
  EXPECT_EQ(c.row, 3);
  EXPECT_EQ(c.col, 7);
  const auto p = g.cell_center(3, 7);
  EXPECT_NEAR(p.x(), -1.0 + 0.05 * 7.5, 1e-12);
  EXPECT_NEAR(p.y(), 2.0 + 0.05 * 3.5, 1e-12);
  EXPECT_EQ(g.index(3, 7), 3u * 40u + 7u);
}

TEST(Grid2D, NegativeCoordinatesFloorNotTruncate) {
  const Grid2D g(0.0, 0.0, 0.1, 10, 10);
  const auto c = g.world_to_cell(-0.01, -0.01);
  EXPECT_EQ(c.row, -1);
  EXPECT_EQ(c.col, -1);
  EXPECT_FALSE(g.contains(c.row, c.col));
  EXPECT_FALSE(g.contains_world(-0.01, 0.5));
  EXPECT_TRUE(g.contains_world(0.0, 0.0));
  EXPECT_FALSE(g.contains_world(1.0, 0.5));  // the upper edge is exclusive
}

TEST(Grid2D, HugeAndNanCoordinatesAreOutsideNotUndefined) {
  const Grid2D g(0.0, 0.0, 0.05, 10, 10);
  EXPECT_FALSE(g.contains_world(1e300, 0.1));
  const auto far = g.world_to_cell(-1e300, 1e300);
  EXPECT_FALSE(g.contains(far.row, far.col));
  EXPECT_LT(far.col, 0);
  EXPECT_GT(far.row, 10);
  const auto nan = g.world_to_cell(std::nan(""), 0.1);
  EXPECT_FALSE(g.contains(nan.row, nan.col));
}

TEST(Grid2D, CoveringRoundsToWholeCells) {
  const auto g = Grid2D::covering(0.0, 0.0, 20.0, 20.0, 0.05);
  EXPECT_EQ(g.width(), 400);
  EXPECT_EQ(g.height(), 400);
  const auto h = Grid2D::covering(0.0, 0.0, 1.01, 0.5, 0.1);
  EXPECT_EQ(h.width(), 11);
  EXPECT_EQ(h.height(), 5);
}

TEST(Grid2D, RejectsBadGeometry) {
  EXPECT_THROW(Grid2D(0, 0, 0.0, 10, 10), std::invalid_argument);
  EXPECT_THROW(Grid2D(0, 0, -0.1, 10, 10), std::invalid_argument);
  EXPECT_THROW(Grid2D(0, 0, 0.1, 0, 10), std::invalid_argument);
  EXPECT_THROW(Grid2D(std::numeric_limits<double>::quiet_NaN(), 0, 0.1, 10, 10), std::invalid_argument);
}
