#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "floor_frames.hpp"
#include "igv/mapping/explored_mask.hpp"
#include "igv/mapping/info_gain_map.hpp"
#include "igv/mapping/vlm_score_map.hpp"

using igv::mapping::CameraPose;
using igv::mapping::DepthView;
using igv::mapping::ExploredMask;
using igv::mapping::GaussianAnchor;
using igv::mapping::Grid2D;
using igv::mapping::InfoGainMap;
using igv::mapping::VlmScoreMap;

namespace {

Grid2D test_grid() { return Grid2D(-5.0, -5.0, 0.05, 200, 200); }

GaussianAnchor isotropic(double x, double y, double sigma, double weight = 1.0) {
  return GaussianAnchor{{x, y}, Eigen::Matrix2d::Identity() * sigma * sigma, weight};
}

double total(const InfoGainMap& igm, const double* field) {
  return std::accumulate(field, field + igm.grid().size(), 0.0);
}

// Direct sum of field over cells whose centre lies within radius of (x, y): the definition of eqs. (11)-(12).
double disc_sum(const Grid2D& g, const double* field, double x, double y, double radius) {
  double sum = 0.0;
  for (int r = 0; r < g.height(); ++r) {
    for (int c = 0; c < g.width(); ++c) {
      if ((g.cell_center(r, c) - Eigen::Vector2d(x, y)).squaredNorm() <= radius * radius)
        sum += field[g.index(r, c)];
    }
  }
  return sum;
}

}  // namespace

TEST(InfoGainMap, MassSumsToOneAndEntropyIsMinusPLog2P) {
  InfoGainMap igm(test_grid());
  igm.set_anchors({isotropic(0.3, -1.0, 0.5, 2.0),
                   GaussianAnchor{{-2.0, 2.0}, (Eigen::Matrix2d() << 0.5, 0.2, 0.2, 0.3).finished(), 1.0}});
  EXPECT_NEAR(total(igm, igm.mass_data()), 1.0, 1e-12);
  for (std::size_t i = 0; i < igm.grid().size(); i += 997) {
    const double p = igm.mass_data()[i];
    EXPECT_NEAR(igm.entropy_data()[i], p > 0 ? -p * std::log2(p) : 0.0, 1e-15);
  }
}

TEST(InfoGainMap, IsotropicComponentHolds39PercentWithinOneSigma) {
  InfoGainMap igm(test_grid());
  igm.set_anchors({isotropic(0.0, 0.0, 0.5)});
  // P(|x - mu| <= sigma) = 1 - exp(-1/2) = 0.3935 for a 2D isotropic Gaussian.
  EXPECT_NEAR(disc_sum(igm.grid(), igm.mass_data(), 0.0, 0.0, 0.5), 1.0 - std::exp(-0.5), 0.01);
}

TEST(InfoGainMap, QueriesMatchDirectDiscSumsAndClipAtTheBorder) {
  const Grid2D g = test_grid();
  InfoGainMap igm(g);
  igm.set_anchors({isotropic(4.5, 4.5, 0.6), isotropic(-1.0, 0.0, 1.0, 0.5)});
  for (auto [x, y, r] : std::vector<std::tuple<double, double, double>>{
           {4.51, 4.53, 0.5}, {-1.02, 0.01, 0.77}, {4.97, 0.0, 1.3}, {0.0, 0.0, 0.12}}) {
    EXPECT_NEAR(igm.query(x, y, r).entropy, disc_sum(g, igm.entropy_data(), x, y, r), 1e-12);
    EXPECT_EQ(igm.query(x, y, r).semantic, 0.0);  // V = 0 before any refresh
  }
  // A centre outside the grid sums the part of its disc that overlaps the grid; none -> 0.
  EXPECT_NEAR(igm.query(5.2, 4.5, 0.5).entropy, disc_sum(g, igm.entropy_data(), 5.2, 4.5, 0.5), 1e-12);
  EXPECT_GT(igm.query(5.2, 4.5, 0.5).entropy, 0.0);
  EXPECT_EQ(igm.query(7.0, 4.5, 0.5).entropy, 0.0);
  EXPECT_EQ(igm.query(1e300, -1e300, 0.5).entropy, 0.0);
}

TEST(InfoGainMap, ExploredCellsContributeNothingAndMoveTheMode) {
  const Grid2D g = test_grid();
  InfoGainMap igm(g);
  igm.set_anchors({isotropic(1.0, 0.0, 0.4)});
  ASSERT_TRUE(igm.best_unexplored_mode().has_value());
  EXPECT_NEAR((*igm.best_unexplored_mode() - Eigen::Vector2d(1.0, 0.0)).norm(), 0.0, 0.05);

  // Look at the component from 2 m away over an empty floor: the explored cone covers it (the floor is in
  // view from 1.4 m to the 3 m explore range).
  ExploredMask explored(g);
  VlmScoreMap vlm(g);
  igv::test::FrameSpec spec;
  spec.width = 64;
  spec.height = 48;
  spec.hfov = 1.4;
  auto floor = [&](const CameraPose& p) { return igv::test::render(p, {}, spec); };
  const CameraPose pose{-1.0, 0.0, 0.88, 0.0, 0.0};
  const std::vector<float> frame = floor(pose);
  const DepthView depth{frame.data(), 48, 64};
  explored.update(depth, pose, 1.4);
  vlm.update(pose, depth, 0.9, 1.4, 3.0);
  igm.refresh(explored, vlm);
  EXPECT_EQ(igm.query(1.0, 0.0, 0.5).entropy, 0.0);  // every cell of this disc is explored
  EXPECT_EQ(igm.query(1.0, 0.0, 0.5).semantic, 0.0);
  EXPECT_LT(igm.unexplored_mass(), 0.5);
  ASSERT_TRUE(igm.best_unexplored_mode().has_value());
  EXPECT_FALSE(explored.contains_world(igm.best_unexplored_mode()->x(), igm.best_unexplored_mode()->y()));

  // Everything explored: no mode, no gain.
  for (double yaw = 0.0; yaw < 2 * M_PI; yaw += 0.3) {
    for (double x = -5.0; x <= 5.0; x += 1.0) {
      for (double y = -5.0; y <= 5.0; y += 1.0) {
        const CameraPose p{x, y, 0.88, yaw, 0.0};
        const std::vector<float> f = floor(p);
        explored.update(DepthView{f.data(), 48, 64}, p, 1.4);
      }
    }
  }
  igm.refresh(explored, vlm);
  EXPECT_EQ(explored.explored_count(), g.size());
  EXPECT_FALSE(igm.best_unexplored_mode().has_value());
  EXPECT_EQ(igm.unexplored_mass(), 0.0);
}

TEST(InfoGainMap, SemanticSupportSumsUnexploredScores) {
  const Grid2D g = test_grid();
  InfoGainMap igm(g);
  igm.set_anchors({isotropic(0.0, 0.0, 1.0)});
  VlmScoreMap vlm(g);
  igv::test::FrameSpec spec;
  spec.width = 64;
  spec.height = 48;
  spec.hfov = 1.4;
  const CameraPose pose{0.0, 0.0, 0.88, 0.0, 0.0};
  const std::vector<float> floor = igv::test::render(pose, {}, spec);
  vlm.update(pose, DepthView{floor.data(), 48, 64}, 0.5, 1.4, 4.0);
  ExploredMask nothing(g);
  igm.refresh(nothing, vlm);
  std::vector<double> value(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) value[i] = vlm.value_data()[i];
  EXPECT_NEAR(igm.query(2.0, 0.1, 0.6).semantic, disc_sum(g, value.data(), 2.0, 0.1, 0.6), 1e-9);
  EXPECT_GT(igm.query(2.0, 0.1, 0.6).semantic, 0.0);
}

TEST(InfoGainMap, RejectsBadAnchorsAndQueries) {
  InfoGainMap igm(test_grid());
  const auto good = isotropic(0, 0, 0.5);
  auto with = [&](auto edit) {
    GaussianAnchor a = good;
    edit(a);
    return std::vector<GaussianAnchor>{good, a};
  };
  EXPECT_THROW(igm.set_anchors({}), std::invalid_argument);
  EXPECT_THROW(igm.set_anchors(with([](auto& a) { a.mean.x() = std::nan(""); })), std::invalid_argument);
  EXPECT_THROW(igm.set_anchors(with([](auto& a) { a.covariance(1, 1) = -0.1; })), std::invalid_argument);
  EXPECT_THROW(igm.set_anchors(with([](auto& a) { a.covariance << 1, 2, 2, 1; })), std::invalid_argument);
  EXPECT_THROW(igm.set_anchors(with([](auto& a) { a.covariance(0, 1) = 0.1; })), std::invalid_argument);
  EXPECT_THROW(igm.set_anchors(with([](auto& a) { a.weight = -1.0; })), std::invalid_argument);
  EXPECT_THROW(igm.set_anchors({isotropic(0, 0, 0.5, 0.0), isotropic(1, 0, 0.5, 0.0)}),
               std::invalid_argument);
  EXPECT_THROW(igm.set_anchors({isotropic(50, 50, 0.5)}), std::invalid_argument);  // no mass on the grid
  EXPECT_FALSE(igm.has_anchors());  // failed calls keep the previous (empty) field
  EXPECT_THROW(igm.query(0.0, 0.0, 0.0), std::invalid_argument);
  EXPECT_THROW(igm.query(std::nan(""), 0.0, 0.5), std::invalid_argument);
  EXPECT_THROW(InfoGainMap(test_grid(), 0.0), std::invalid_argument);
  EXPECT_THROW(InfoGainMap(test_grid(), 4.0, -1), std::invalid_argument);
  ExploredMask other(Grid2D(0, 0, 0.05, 10, 10));
  VlmScoreMap vlm(test_grid());
  EXPECT_THROW(igm.refresh(other, vlm), std::invalid_argument);
}
