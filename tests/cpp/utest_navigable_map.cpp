#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "igv/mapping/navigable_map.hpp"
#include "igv/mapping/occupancy_map.hpp"

using igv::mapping::CameraPose;
using igv::mapping::DepthView;
using igv::mapping::Grid2D;
using igv::mapping::NavigableMap;
using igv::mapping::OccupancyMap;

namespace {

const Grid2D kGrid(-4.0, -4.0, 0.05, 160, 160);

std::vector<std::uint8_t> mask_of(NavigableMap& nav) {
  return std::vector<std::uint8_t>(nav.navigable_data(), nav.navigable_data() + kGrid.size());
}

// Inserts a random frame (depths 0.3..4 m, 10% NaN) seen from a random pose; returns the pose.
CameraPose insert_random_frame(OccupancyMap& map, std::mt19937& rng) {
  std::uniform_real_distribution<double> xy(-3.0, 3.0), yaw(-M_PI, M_PI), unit(0.0, 1.0);
  std::vector<float> depth(48 * 36);
  for (auto& d : depth) {
    d = unit(rng) < 0.1 ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(0.3 + 3.7 * unit(rng));
  }
  const CameraPose pose{xy(rng), xy(rng), 0.3 + 1.2 * unit(rng), yaw(rng), -0.3 * unit(rng)};
  map.insert_depth(DepthView{depth.data(), 36, 48}, pose, {1.4, 4.0});
  return pose;
}

}  // namespace

TEST(NavigableMap, IncrementalMaskEqualsTheWholeMapRuleAfterEveryFrameAndBump) {
  for (double radius : {0.0, 0.18, 0.4}) {
    std::mt19937 rng(17);
    OccupancyMap map(kGrid);
    NavigableMap nav(kGrid, radius, 0.1, 1.5);
    for (int frame = 0; frame < 15; ++frame) {
      const CameraPose pose = insert_random_frame(map, rng);
      nav.update(map, pose.x, pose.y);
      const std::vector<std::int8_t> projection(nav.projection_data(), nav.projection_data() + kGrid.size());
      ASSERT_EQ(projection, map.project_full(0.1, 1.5)) << "radius " << radius << " frame " << frame;
      ASSERT_EQ(mask_of(nav), nav.recompute()) << "radius " << radius << " frame " << frame;
      // The rule itself: free, clear of occupied cells by the radius (the EDT) and not bumped, or under the
      // robot.
      const std::vector<std::uint8_t> edt = igv::mapping::navigable_mask(projection, kGrid, radius);
      const auto robot = kGrid.world_to_cell(pose.x, pose.y);
      for (int r = 0; r < kGrid.height(); ++r) {
        for (int c = 0; c < kGrid.width(); ++c) {
          const double d = std::hypot(r - robot.row, c - robot.col) * kGrid.resolution();
          const std::size_t i = kGrid.index(r, c);
          if (d > radius + 1e-9) ASSERT_EQ(mask_of(nav)[i], edt[i] && !nav.bumped_data()[i]);
          if (d <= radius) ASSERT_EQ(mask_of(nav)[kGrid.index(r, c)], 1);
        }
      }
      if (frame % 4 == 2) {
        nav.add_bump(pose.x + 0.3, pose.y, radius + 0.12, pose.x, pose.y);
        const auto ahead = kGrid.world_to_cell(pose.x + 0.3, pose.y);
        if (kGrid.contains(ahead.row, ahead.col) && 0.3 > radius) {
          EXPECT_EQ(nav.bumped_data()[kGrid.index(ahead.row, ahead.col)], 1);
          EXPECT_EQ(nav.navigable_data()[kGrid.index(ahead.row, ahead.col)], 0);
        }
        if (kGrid.contains(robot.row, robot.col))
          EXPECT_EQ(nav.bumped_data()[kGrid.index(robot.row, robot.col)], 0);
        for (std::size_t i = 0; i < kGrid.size(); ++i) {
          if (nav.bumped_data()[i]) ASSERT_EQ(nav.navigable_data()[i], 0) << "bumped cell " << i;
        }
      }
    }
  }
}

TEST(NavigableMap, RejectsBadInput) {
  EXPECT_THROW(NavigableMap(kGrid, -0.1), std::invalid_argument);
  EXPECT_THROW(NavigableMap(kGrid, std::nan("")), std::invalid_argument);
  EXPECT_THROW(NavigableMap(kGrid, 0.2, 1.0, 0.5), std::invalid_argument);
  NavigableMap nav(kGrid, 0.2);
  OccupancyMap other(Grid2D(-4.0, -4.0, 0.1, 80, 80));
  EXPECT_THROW(nav.update(other, 0.0, 0.0), std::invalid_argument);
  OccupancyMap map(kGrid);
  EXPECT_THROW(nav.update(map, std::nan(""), 0.0), std::invalid_argument);
  EXPECT_THROW(nav.add_bump(0.0, 0.0, -1.0, 0.0, 0.0), std::invalid_argument);
  nav.update(map, 50.0, 50.0);  // a robot outside the grid: no footprint cell, no error
  for (std::size_t i = 0; i < kGrid.size(); ++i) ASSERT_EQ(nav.navigable_data()[i], 0);  // nothing known yet
}
