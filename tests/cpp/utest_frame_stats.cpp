// Per-instance frame statistics (cpp/igv/sim/frame_stats): a hand-computed 3 x 4 frame.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "igv/sim/frame_stats.hpp"

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

TEST(FrameStats, CountsFirstCategoryAndMedianDepthPerInstance) {
  // instance 7: depths 1, 3, NaN, 2 -> median of {1, 2, 3} = 2; instance 2: 4, 1 -> (4 + 1) / 2 = 2.5;
  // instance 5: only NaN -> NaN; -1 pixels are ignored.
  const std::vector<std::int32_t> instance = {7, 7, -1, 2, 7, 2, -1, 5, 7, -1, -1, -1};
  const std::vector<std::int32_t> category = {3, 9, 0, 4, 9, 8, 0, 6, 9, 0, 0, 0};
  const std::vector<float> depth = {1.0f, 3.0f, 9.0f, 4.0f, kNaN, 1.0f, 9.0f, kNaN, 2.0f, 9.0f, 9.0f, 9.0f};
  const auto s = igv::sim::instance_stats(instance.data(), category.data(), depth.data(), instance.size());
  EXPECT_EQ(s.ids, (std::vector<std::int32_t>{2, 5, 7}));
  EXPECT_EQ(s.categories, (std::vector<std::int32_t>{4, 6, 3}));  // at each id's first pixel
  EXPECT_EQ(s.pixels, (std::vector<std::int64_t>{2, 1, 4}));
  EXPECT_FLOAT_EQ(s.median_depth[0], 2.5f);
  EXPECT_TRUE(std::isnan(s.median_depth[1]));
  EXPECT_FLOAT_EQ(s.median_depth[2], 2.0f);
}

TEST(FrameStats, SparseIdsGoThroughTheSortedPath) {
  const std::vector<std::int32_t> instance = {2000000000, 3, 2000000000};
  const std::vector<std::int32_t> category = {1, 2, 1};
  const std::vector<float> depth = {2.0f, 1.0f, 4.0f};
  const auto s = igv::sim::instance_stats(instance.data(), category.data(), depth.data(), instance.size());
  EXPECT_EQ(s.ids, (std::vector<std::int32_t>{3, 2000000000}));
  EXPECT_EQ(s.pixels, (std::vector<std::int64_t>{1, 2}));
  EXPECT_FLOAT_EQ(s.median_depth[1], 3.0f);
}

TEST(FrameStats, EmptyFrameHasNoInstances) {
  const std::vector<std::int32_t> instance = {-1, -1};
  const std::vector<std::int32_t> category = {0, 0};
  const std::vector<float> depth = {1.0f, 1.0f};
  EXPECT_TRUE(igv::sim::instance_stats(instance.data(), category.data(), depth.data(), 2).ids.empty());
}

}  // namespace
