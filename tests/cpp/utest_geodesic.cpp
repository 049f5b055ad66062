#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "igv/mapping/geodesic.hpp"

using igv::mapping::Cell;
using igv::mapping::NavGrid;

TEST(Geodesic, OpenSpaceStaysWithinTheDocumentedBoundOfEuclidean) {
  const int n = 121;
  std::vector<std::uint8_t> free(n * n, 1);
  const NavGrid grid{free.data(), n, n, 0.05};
  const auto dist = igv::mapping::geodesic_distance(grid, {{60, 60}});
  double worst = 0.0;
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const double euclid = 0.05 * std::hypot(r - 60, c - 60);
      if (euclid == 0.0) continue;
      const double rel = dist[r * n + c] / euclid - 1.0;
      EXPECT_GE(rel, -1e-6);  // never shorter than a straight line
      worst = std::max(worst, rel);
    }
  }
  EXPECT_LT(worst, 1.0 / std::cos(0.5 * std::atan(1.0 / 3.0)) - 1.0 + 1e-6);
  EXPECT_GT(worst, 0.01);  // the bound is attained (between 0 and 18.4 deg), so it is tight
}

TEST(Geodesic, UCorridorGivesTheExactStepCount) {
  // Free cells: column 0, row 4 and column 4 of a 5x5 grid (a U); no diagonal can cut its corners.
  std::vector<std::uint8_t> free(25, 0);
  for (int i = 0; i < 5; ++i) free[i * 5 + 0] = free[4 * 5 + i] = free[i * 5 + 4] = 1;
  const NavGrid grid{free.data(), 5, 5, 0.1};
  const auto dist = igv::mapping::geodesic_distance(grid, {{0, 0}});
  EXPECT_NEAR(dist[0 * 5 + 4], 1.2, 1e-6);   // 4 + 4 + 4 cells
  EXPECT_TRUE(std::isinf(dist[2 * 5 + 2]));  // blocked cell
  const auto path = igv::mapping::geodesic_path(grid, {0, 0}, {0, 4});
  ASSERT_GE(path.size(), 2u);
  EXPECT_EQ(path.front().row, 0);
  EXPECT_EQ(path.back().col, 4);
}

TEST(Geodesic, SealedRegionIsUnreachable) {
  std::vector<std::uint8_t> free(9 * 9, 1);
  for (int i = 0; i < 9; ++i) free[i * 9 + 4] = 0;  // a full wall
  const NavGrid grid{free.data(), 9, 9, 0.05};
  const auto dist = igv::mapping::geodesic_distance(grid, {{4, 0}});
  EXPECT_TRUE(std::isinf(dist[4 * 9 + 8]));
  EXPECT_TRUE(igv::mapping::geodesic_path(grid, {4, 0}, {4, 8}).empty());
}

TEST(Geodesic, RejectsSourcesOffTheGridOrBlocked) {
  std::vector<std::uint8_t> free(4, 1);
  free[3] = 0;
  const NavGrid grid{free.data(), 2, 2, 0.05};
  EXPECT_THROW(igv::mapping::geodesic_distance(grid, {{0, 0}, {2, 0}}), std::invalid_argument);
  try {
    igv::mapping::geodesic_distance(grid, {{0, 0}, {1, 1}});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sources[1]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(igv::mapping::geodesic_distance({free.data(), 2, 2, 0.0}, {{0, 0}}), std::invalid_argument);
}

TEST(Geodesic, GridsAboveTheDocumentedCellLimitAreRejectedBeforeAnyWork) {
  // The check needs only the shape: no 20000 x 20000 mask (400 MB) is allocated here.
  std::uint8_t one = 1;
  for (auto [h, w] : {std::pair{20000, 20000}, std::pair{4097, 4096}, std::pair{1, (1 << 24) + 1}}) {
    try {
      igv::mapping::geodesic_distance({&one, h, w, 0.05}, {{0, 0}});
      ADD_FAILURE() << h << "x" << w << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("more than the geodesic limit of 16777216"), std::string::npos)
          << e.what();
    }
    EXPECT_THROW(igv::mapping::geodesic_path({&one, h, w, 0.05}, {0, 0}, {0, 0}), std::invalid_argument);
  }
  EXPECT_NO_THROW(igv::mapping::check_geodesic_grid_size(4096, 4096));  // exactly the limit
  EXPECT_THROW(igv::mapping::check_geodesic_grid_size(4096, 4097), std::invalid_argument);
}

namespace {

// A 90 x 120 grid with a fixed pattern of wall segments and posts (no randomness: the same on every run).
std::vector<std::uint8_t> cluttered_grid(int h, int w) {
  std::vector<std::uint8_t> free(static_cast<std::size_t>(h) * w, 1);
  for (int r = 10; r < 70; ++r) free[r * w + 40] = 0;   // a long wall with a gap at the bottom
  for (int c = 60; c < 110; ++c) free[50 * w + c] = 0;  // a cross wall
  for (int r = 0; r < h; r += 7)
    for (int c = 0; c < w; c += 11)
      if ((r * 13 + c * 7) % 5 == 0) free[r * w + c] = 0;  // posts
  return free;
}

}  // namespace

TEST(Geodesic, UntilSettlesExactlyTheCellsWithinTheMarginAndNoOthers) {
  const int h = 90, w = 120;
  const auto free = cluttered_grid(h, w);
  const NavGrid grid{free.data(), h, w, 0.05};
  const std::vector<Cell> sources{{80, 100}, {81, 100}};
  const auto full = igv::mapping::geodesic_distance(grid, sources);
  const Cell until{20, 10};
  ASSERT_TRUE(std::isfinite(full[until.row * w + until.col]));
  const double margin = 0.6;
  const auto bounded = igv::mapping::geodesic_distance_until(grid, sources, until, margin);
  const double limit = full[until.row * w + until.col] + margin;
  int kept = 0, dropped = 0;
  for (int k = 0; k < h * w; ++k) {
    if (std::isfinite(full[k]) && full[k] <= limit - 1e-4) {
      EXPECT_EQ(bounded[k], full[k]) << "cell " << k;  // bit for bit
      ++kept;
    } else if (full[k] > limit + 1e-4) {
      EXPECT_TRUE(std::isinf(bounded[k])) << "cell " << k;
      ++dropped;
    }
  }
  EXPECT_GT(kept, 100);
  EXPECT_GT(dropped, 100);  // the search did stop early
}

TEST(Geodesic, UntilAnUnreachableCellSettlesTheWholeReachableRegion) {
  const int h = 90, w = 120;
  auto free = cluttered_grid(h, w);
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 5; ++c) free[r * w + c] = (r == 2 && c == 2) ? 1 : 0;  // a walled-in cell
  const NavGrid grid{free.data(), h, w, 0.05};
  const auto full = igv::mapping::geodesic_distance(grid, {{80, 100}});
  const auto bounded = igv::mapping::geodesic_distance_until(grid, {{80, 100}}, {2, 2}, 0.0);
  EXPECT_EQ(bounded, full);
  // A blocked `until` cell is never settled either.
  EXPECT_EQ(igv::mapping::geodesic_distance_until(grid, {{80, 100}}, {0, 0}, 0.0), full);
}

TEST(Geodesic, UntilRejectsACellOffTheGridOrABadMargin) {
  std::vector<std::uint8_t> free(100, 1);
  const NavGrid grid{free.data(), 10, 10, 0.1};
  EXPECT_THROW(igv::mapping::geodesic_distance_until(grid, {{0, 0}}, {10, 0}, 0.0), std::invalid_argument);
  EXPECT_THROW(igv::mapping::geodesic_distance_until(grid, {{0, 0}}, {0, 0}, -0.1), std::invalid_argument);
  EXPECT_THROW(igv::mapping::geodesic_distance_until(grid, {{0, 0}}, {0, 0}, std::nan("")),
               std::invalid_argument);
}
