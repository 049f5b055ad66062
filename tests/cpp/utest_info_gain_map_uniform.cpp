// InfoGainMap::set_uniform(): the "no prior knowledge" IGM used when a scene graph has no anchor with a
// positive association score (python/igv/scene_graph/igm.py).
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "igv/mapping/info_gain_map.hpp"

using igv::mapping::GaussianAnchor;
using igv::mapping::Grid2D;
using igv::mapping::InfoGainMap;

namespace {

double field_sum(const InfoGainMap& igm, const double* field) {
  return std::accumulate(field, field + igm.grid().size(), 0.0);
}

}  // namespace

TEST(InfoGainMapUniform, EveryCellHoldsOneOverNAndItsEntropy) {
  const Grid2D grid(-1.0, -2.0, 0.1, 30, 40);  // 1200 cells
  InfoGainMap igm(grid);
  igm.set_anchors({GaussianAnchor{{0.5, 0.5}, Eigen::Matrix2d::Identity() * 0.04, 1.0}});
  ASSERT_TRUE(igm.has_anchors());
  igm.set_uniform();
  const double p = 1.0 / 1200.0;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    EXPECT_DOUBLE_EQ(igm.mass_data()[i], p);
    EXPECT_DOUBLE_EQ(igm.entropy_data()[i], -p * std::log2(p));
  }
  EXPECT_NEAR(field_sum(igm, igm.mass_data()), 1.0, 1e-12);
  // The entropy of a uniform distribution over N outcomes is log2(N) bits.
  EXPECT_NEAR(field_sum(igm, igm.entropy_data()), std::log2(1200.0), 1e-9);
  EXPECT_FALSE(igm.has_anchors());
}

TEST(InfoGainMapUniform, QueriesCountUnexploredCellsAndNoModeExists) {
  const Grid2D grid(0.0, 0.0, 0.1, 50, 50);
  InfoGainMap igm(grid);
  igm.set_uniform();
  const double p = 1.0 / 2500.0;
  // Disc of radius 0.25 m around a cell centre: cells whose centre lies within 2.5 cells, counted directly.
  int cells = 0;
  for (int dr = -3; dr <= 3; ++dr) {
    for (int dc = -3; dc <= 3; ++dc) cells += (dr * dr + dc * dc) * 0.01 <= 0.0625 + 1e-12 ? 1 : 0;
  }
  const auto gain = igm.query(2.55, 2.55, 0.25);
  EXPECT_NEAR(gain.entropy, cells * -p * std::log2(p), 1e-12);
  EXPECT_DOUBLE_EQ(gain.semantic, 0.0);
  EXPECT_NEAR(igm.unexplored_mass(), 1.0, 1e-12);        // nothing explored before a refresh
  EXPECT_FALSE(igm.best_unexplored_mode().has_value());  // a uniform field has no mode to steer to
}

TEST(InfoGainMapUniform, AnchorsAfterUniformReplaceIt) {
  const Grid2D grid(-2.0, -2.0, 0.05, 80, 80);
  InfoGainMap igm(grid);
  igm.set_uniform();
  igm.set_anchors({GaussianAnchor{{0.0, 0.0}, Eigen::Matrix2d::Identity() * 0.09, 2.0}});
  EXPECT_TRUE(igm.has_anchors());
  EXPECT_NEAR(field_sum(igm, igm.mass_data()), 1.0, 1e-12);
  ASSERT_TRUE(igm.best_unexplored_mode().has_value());
  EXPECT_NEAR(igm.best_unexplored_mode()->norm(), 0.0, 0.05);
}
