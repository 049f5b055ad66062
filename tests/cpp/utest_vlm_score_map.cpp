#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "floor_frames.hpp"
#include "igv/mapping/vlm_score_map.hpp"

using igv::mapping::CameraPose;
using igv::mapping::DepthView;
using igv::mapping::Grid2D;
using igv::mapping::instantaneous_confidence;
using igv::mapping::VlmScoreMap;

namespace {

constexpr int kW = 64;
constexpr int kH = 48;
const double kHfov = 79.0 * M_PI / 180.0;
const float kNaN = std::numeric_limits<float>::quiet_NaN();
const std::vector<float> kOpen(kW* kH, kNaN);

Grid2D test_grid() { return Grid2D(-5.0, -5.0, 0.05, 200, 200); }
DepthView open_view() { return DepthView{kOpen.data(), kH, kW}; }

// The empty floor seen from `pose` (the floor is in view beyond 1.42 m of a level camera at 0.88 m).
struct FloorFrame {
  std::vector<float> depth;
  explicit FloorFrame(const CameraPose& pose) {
    igv::test::FrameSpec spec;
    spec.width = kW;
    spec.height = kH;
    spec.hfov = kHfov;
    depth = igv::test::render(pose, {}, spec);
  }
  DepthView view() const { return DepthView{depth.data(), kH, kW}; }
};

// The cell whose centre is nearest (x, y).
std::pair<int, int> cell(const Grid2D& g, double x, double y) {
  const auto c = g.world_to_cell(x, y);
  return {c.row, c.col};
}

}  // namespace

TEST(VlmScoreMap, InstantaneousConfidenceMatchesEq7) {
  EXPECT_DOUBLE_EQ(instantaneous_confidence(0.0, kHfov), 1.0);
  EXPECT_NEAR(instantaneous_confidence(0.25 * kHfov, kHfov), 0.5, 1e-12);  // cos^2(pi/4)
  EXPECT_NEAR(instantaneous_confidence(-0.5 * kHfov, kHfov), 0.0, 1e-12);
  EXPECT_EQ(instantaneous_confidence(0.51 * kHfov, kHfov), 0.0);
}

TEST(VlmScoreMap, OneObservationOnTheAxisGivesCEqualsCinstAndVEqualsVobs) {
  const Grid2D g = test_grid();
  VlmScoreMap map(g);
  // Camera at a cell centre looking +x: the cells ahead on its row lie exactly on the optical axis.
  const auto centre = g.cell_center(100, 100);
  const CameraPose pose{centre.x(), centre.y(), 0.88, 0.0, 0.0};
  const FloorFrame floor(pose);
  EXPECT_GT(map.update(pose, floor.view(), 0.7, kHfov, 4.0), 0u);
  EXPECT_FLOAT_EQ(map.confidence(100, 140), 1.0F);  // 2 m ahead
  EXPECT_FLOAT_EQ(map.value(100, 140), 0.7F);
  // A second identical observation: V unchanged, C = (1 + 1) / (1 + 1) = 1 (eq. 8).
  map.update(pose, floor.view(), 0.7, kHfov, 4.0);
  EXPECT_FLOAT_EQ(map.confidence(100, 140), 1.0F);
  EXPECT_FLOAT_EQ(map.value(100, 140), 0.7F);
  EXPECT_EQ(map.confidence(100, 120), 0.0F);  // 1 m ahead: below the image, not seen
}

TEST(VlmScoreMap, OffAxisFusionFollowsEqs8And9) {
  const Grid2D g = test_grid();
  VlmScoreMap map(g);
  const auto [row, col] = cell(g, 2.0, 0.6);
  const auto c_xy = g.cell_center(row, col);
  const CameraPose first{0.0, 0.0, 0.88, 0.0, 0.0};
  const CameraPose second{0.0, 0.0, 0.88, 0.4, 0.0};
  const double theta1 = std::atan2(c_xy.y(), c_xy.x());
  const double theta2 = theta1 - 0.4;
  const double c1 = instantaneous_confidence(theta1, kHfov), c2 = instantaneous_confidence(theta2, kHfov);
  map.update(first, FloorFrame(first).view(), 0.2, kHfov, 4.0);
  EXPECT_NEAR(map.confidence(row, col), c1, 1e-6);
  EXPECT_NEAR(map.value(row, col), 0.2, 1e-6);
  map.update(second, FloorFrame(second).view(), 0.9, kHfov, 4.0);
  EXPECT_NEAR(map.confidence(row, col), (c1 * c1 + c2 * c2) / (c1 + c2), 1e-6);
  EXPECT_NEAR(map.value(row, col), (c1 * 0.2 + c2 * 0.9) / (c1 + c2), 1e-6);
}

TEST(VlmScoreMap, CellsOutsideTheFovBehindAReturnOrBeyondRangeAreUnchanged) {
  const Grid2D g = test_grid();
  VlmScoreMap map(g);
  const std::vector<float> wall(kW * kH, 2.0F);  // a wall at x = 2 m in front of the camera
  map.update(CameraPose{0, 0, 0.88, 0.0, 0.0}, DepthView{wall.data(), kH, kW}, 0.8, kHfov, 4.0);
  auto at = [&](double x, double y) {
    const auto [r, c] = cell(g, x, y);
    return std::make_pair(map.confidence(r, c), map.value(r, c));
  };
  EXPECT_GT(at(1.5, 0.0).first, 0.0F);
  EXPECT_EQ(at(2.5, 0.0), std::make_pair(0.0F, 0.0F));   // behind the wall
  EXPECT_EQ(at(1.0, 1.5), std::make_pair(0.0F, 0.0F));   // outside the FOV
  EXPECT_EQ(at(-1.0, 0.0), std::make_pair(0.0F, 0.0F));  // behind the camera
  VlmScoreMap short_map(g);
  const CameraPose level{0, 0, 0.88, 0.0, 0.0};
  short_map.update(level, FloorFrame(level).view(), 0.8, kHfov, 2.0);
  const auto [r, c] = cell(g, 2.5, 0.0);
  EXPECT_EQ(short_map.confidence(r, c), 0.0F);  // beyond max_range
  const auto [r1, c1] = cell(g, 1.8, 0.0);
  EXPECT_GT(short_map.confidence(r1, c1), 0.0F);
  VlmScoreMap no_return(g);
  EXPECT_EQ(no_return.update(level, open_view(), 0.8, kHfov, 4.0), 0u);  // NaN pixels reach nothing
}

TEST(VlmScoreMap, RejectsBadInput) {
  VlmScoreMap map(test_grid());
  const CameraPose pose{0, 0, 0.88, 0, 0};
  EXPECT_THROW(map.update(pose, open_view(), std::nan(""), kHfov, 4.0), std::invalid_argument);
  EXPECT_THROW(map.update(pose, open_view(), 0.5, kHfov, 0.0), std::invalid_argument);
  EXPECT_THROW(map.update(pose, open_view(), 0.5, kHfov, INFINITY), std::invalid_argument);
  EXPECT_THROW(map.update(pose, open_view(), 0.5, -0.1, 4.0), std::invalid_argument);
  EXPECT_THROW(map.update(CameraPose{0, 0, 0.88, INFINITY, 0}, open_view(), 0.5, kHfov, 4.0),
               std::invalid_argument);
}

TEST(VlmScoreMap, VObsBeyondTheDocumentedBoundIsRejectedAndTheMapUnchanged) {
  VlmScoreMap map(test_grid());
  const CameraPose pose{0, 0, 0.88, 0, 0};
  // 1e39 is finite as a double but not as a float32 cell value.
  for (double v : {1e39, -1e39, igv::mapping::kMaxAbsVlmScore * 1.000001, -2e6}) {
    try {
      map.update(pose, open_view(), v, kHfov, 4.0);
      ADD_FAILURE() << "accepted v_obs = " << v;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("|v_obs| <= 1e+06"), std::string::npos) << e.what();
    }
  }
  const Grid2D g = test_grid();
  for (std::size_t i = 0; i < g.size(); ++i) {
    ASSERT_EQ(map.value_data()[i], 0.0F);
    ASSERT_EQ(map.confidence_data()[i], 0.0F);
  }
  // The bound itself is accepted and stays finite in float32.
  EXPECT_GT(map.update(pose, FloorFrame(pose).view(), -igv::mapping::kMaxAbsVlmScore, kHfov, 4.0), 0u);
  const auto [r, c] = cell(g, 2.0, 0.0);
  EXPECT_FLOAT_EQ(map.value(r, c), static_cast<float>(-igv::mapping::kMaxAbsVlmScore));
}
