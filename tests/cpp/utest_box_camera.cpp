#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "igv/sim/box_camera.hpp"
#include "igv/sim/box_world.hpp"

using igv::mapping::CameraPose;
using igv::sim::BoxCamera;
using igv::sim::BoxSpec;
using igv::sim::BoxWorld;

namespace {

struct Frame {
  std::vector<float> depth;
  std::vector<std::int32_t> instance, category;
};

Frame render(const BoxWorld& world, const BoxCamera& cam, const CameraPose& pose, bool accelerated = true) {
  const std::size_t n = static_cast<std::size_t>(cam.pinhole().width()) * cam.pinhole().height();
  Frame f{std::vector<float>(n), std::vector<std::int32_t>(n), std::vector<std::int32_t>(n)};
  cam.render(world, pose, {f.depth.data(), f.instance.data(), f.category.data()}, accelerated);
  return f;
}

BoxWorld one_box(const BoxSpec& b, int instance = 7, int category = 3) {
  return BoxWorld({b}, {instance}, {category});
}

// 5x5 image: the centre pixel (2, 2) looks exactly along the optical axis.
const BoxCamera kCentreCam(5, 5, 1.0, {0.1, 10.0});
constexpr std::size_t kCentre = 2 * 5 + 2;

}  // namespace

TEST(BoxCamera, RayStraightAtAFaceGivesTheExactDistance) {
  const BoxWorld world = one_box({5.0, 0.0, 1.0, 2.0, 2.0, 2.0, 0.0});
  const Frame f = render(world, kCentreCam, {0.0, 0.0, 1.0, 0.0, 0.0});
  EXPECT_DOUBLE_EQ(f.depth[kCentre], 4.0);  // face at x = 5 - 1
  EXPECT_EQ(f.instance[kCentre], 7);
  EXPECT_EQ(f.category[kCentre], 3);
}

TEST(BoxCamera, YawRotatedBoxShowsItsVerticalEdge) {
  // Rotated by 45 deg, the box's vertical edge points at the camera: x = 5 - sqrt(2).
  const BoxWorld world = one_box({5.0, 0.0, 1.0, 2.0, 2.0, 2.0, M_PI / 4});
  const Frame f = render(world, kCentreCam, {0.0, 0.0, 1.0, 0.0, 0.0});
  EXPECT_NEAR(f.depth[kCentre], 5.0 - std::sqrt(2.0), 1e-6);
  // Looking along -y from (5, 4): a 90 deg yaw swaps the extents, the face is at y = 0 + 1.5.
  const BoxWorld slab = one_box({5.0, 0.0, 1.0, 3.0, 1.0, 2.0, M_PI / 2});
  const Frame g = render(slab, kCentreCam, {5.0, 4.0, 1.0, -M_PI / 2, 0.0});
  EXPECT_NEAR(g.depth[kCentre], 2.5, 1e-6);
}

TEST(BoxCamera, NearestOfTwoBoxesWinsInEitherOrder) {
  const BoxSpec near_box{3.0, 0.0, 1.0, 1.0, 1.0, 2.0, 0.0}, far_box{6.0, 0.0, 1.0, 1.0, 4.0, 4.0, 0.3};
  for (bool near_first : {true, false}) {
    const BoxWorld world = near_first ? BoxWorld({near_box, far_box}, {1, 2}, {10, 20})
                                      : BoxWorld({far_box, near_box}, {2, 1}, {20, 10});
    const Frame f = render(world, kCentreCam, {0.0, 0.0, 1.0, 0.0, 0.0});
    EXPECT_DOUBLE_EQ(f.depth[kCentre], 2.5);
    EXPECT_EQ(f.instance[kCentre], 1);
    EXPECT_EQ(f.category[kCentre], 10);
  }
}

TEST(BoxCamera, DepthIsTheZBufferNotTheRayLength) {
  // A fronto-parallel wall at x = 4 has the same z-buffer depth in every pixel, while the ray length
  // grows towards the corners by the norm of the unit-forward ray.
  const BoxWorld world = one_box({4.5, 0.0, 0.0, 1.0, 40.0, 40.0, 0.0});
  const BoxCamera cam(16, 12, 79.0 * M_PI / 180.0, {0.5, 5.0});
  const CameraPose pose{0.0, 0.0, 0.88, 0.0, 0.0};
  const Frame f = render(world, cam, pose);
  for (int v : {0, 11}) {
    for (int u : {0, 15}) {
      const float d = f.depth[static_cast<std::size_t>(v) * 16 + u];
      EXPECT_NEAR(d, 4.0, 1e-6);
      const Eigen::Vector3d ray = cam.pinhole().world_ray(pose, v, u);
      EXPECT_GT(ray.norm(), 1.3);                             // a corner ray of a 79 deg camera
      EXPECT_NEAR((pose.origin() + d * ray).x(), 4.0, 1e-6);  // back-projection lands on the wall
    }
  }
}

TEST(BoxCamera, OutOfRangeReturnsAreNaNWithNoIds) {
  const BoxCamera cam(8, 6, 1.2, {0.5, 5.0});
  const CameraPose pose{0.0, 0.0, 1.0, 0.0, 0.0};
  for (double face : {5.5, 0.3}) {  // beyond max_depth, inside the blind zone
    const BoxWorld world = one_box({face + 0.5, 0.0, 1.0, 1.0, 40.0, 40.0, 0.0});
    const Frame f = render(world, cam, pose);
    for (std::size_t k = 0; k < f.depth.size(); ++k) {
      EXPECT_TRUE(std::isnan(f.depth[k])) << "face " << face << " pixel " << k;
      EXPECT_EQ(f.instance[k], -1);
      EXPECT_EQ(f.category[k], -1);
    }
  }
  // A camera inside a box sees its surface at distance 0: no return, not a view through it.
  const Frame inside = render(one_box({0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0}), cam, pose);
  EXPECT_TRUE(std::isnan(inside.depth[0]));
}

TEST(BoxCamera, PitchDownSeesTheFloorAtTheExpectedDepth) {
  // Floor top at z = 0, camera at 1 m pitched down 30 deg: centre ray travels 2 m (depth 2).
  const BoxWorld world = one_box({0.0, 0.0, -0.05, 20.0, 20.0, 0.1, 0.0});
  const Frame f = render(world, kCentreCam, {0.0, 0.0, 1.0, 0.3, -M_PI / 6});
  EXPECT_NEAR(f.depth[kCentre], 2.0, 1e-6);
}

TEST(BoxCamera, AcceleratedMatchesBruteForceOnARandomWorld) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> pos(0.0, 10.0), size(0.05, 2.0), yaw(-M_PI, M_PI), z(0.0, 2.0);
  std::vector<BoxSpec> boxes{{5.0, 5.0, -0.05, 10.0, 10.0, 0.1, 0.0}};  // floor
  std::vector<int> inst{0}, cat{0};
  for (int i = 1; i < 120; ++i) {
    boxes.push_back({pos(rng), pos(rng), z(rng), size(rng), size(rng), size(rng), yaw(rng)});
    inst.push_back(i);
    cat.push_back(i % 7);
  }
  const BoxWorld world(boxes, inst, cat);
  const BoxCamera cam(40, 30, 1.4, {0.2, 6.0});
  std::uniform_real_distribution<double> pitch(-0.6, 0.6);
  for (int trial = 0; trial < 10; ++trial) {
    // Even trials are level (the column fast path), odd ones pitched (the general path).
    const CameraPose pose{pos(rng), pos(rng), 0.88, yaw(rng), trial % 2 ? pitch(rng) : 0.0};
    const Frame a = render(world, cam, pose, true), b = render(world, cam, pose, false);
    for (std::size_t k = 0; k < a.depth.size(); ++k) {
      if (std::isnan(b.depth[k])) {
        EXPECT_TRUE(std::isnan(a.depth[k]));
      } else {
        EXPECT_FLOAT_EQ(a.depth[k], b.depth[k]);
      }
      EXPECT_EQ(a.instance[k], b.instance[k]);
    }
  }
}

TEST(BoxWorld, LineOfSightIsBlockedByBoxesBetweenButNotByTouching) {
  const BoxWorld world({{2.0, 0.0, 1.0, 0.2, 2.0, 2.0, 0.0}, {5.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0}}, {1, 2},
                       {0, 0});
  const Eigen::Vector3d eye(0.0, 0.0, 0.88), target(5.0, 0.0, 0.5);
  EXPECT_FALSE(world.line_of_sight(eye, target, 2));  // the wall at x = 2 is in the way
  EXPECT_TRUE(world.line_of_sight({3.0, 0.0, 0.88}, target, 2));
  EXPECT_FALSE(world.line_of_sight({3.0, 0.0, 0.88}, target));  // the target box itself blocks its centre
  EXPECT_TRUE(world.line_of_sight({3.0, 0.0, 0.88}, {4.5, 0.0, 0.5}));  // ends on the target's face
  EXPECT_TRUE(world.line_of_sight({0.0, 2.0, 2.5}, {5.0, 2.0, 2.5}));   // passes beside and above
}

TEST(BoxWorld, RejectsBadBoxesNamingTheField) {
  EXPECT_THROW(BoxWorld({{0, 0, 0, 1, 0, 1, 0}}, {0}, {0}), std::invalid_argument);
  EXPECT_THROW(BoxWorld({{0, 0, NAN, 1, 1, 1, 0}}, {0}, {0}), std::invalid_argument);
  EXPECT_THROW(BoxWorld({{0, 0, 0, 1, 1, 1, 0}}, {0, 1}, {0}), std::invalid_argument);
  try {
    BoxWorld({{0, 0, 0, 1, 1, 1, 0}, {0, 0, 0, 1, 1, -2, 0}}, {0, 1}, {0, 1});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("boxes[1].sz"), std::string::npos) << e.what();
  }
  EXPECT_THROW(BoxCamera(0, 5, 1.0, {0.1, 1.0}), std::invalid_argument);
  EXPECT_THROW(BoxCamera(5, 5, M_PI, {0.1, 1.0}), std::invalid_argument);
  EXPECT_THROW(BoxCamera(5, 5, 1.0, {2.0, 1.0}), std::invalid_argument);
}

TEST(BoxWorld, AbsurdCoordinatesAreRejectedNamingTheBoxAndField) {
  auto message = [](const std::vector<BoxSpec>& boxes) {
    try {
      BoxWorld(boxes, std::vector<int>(boxes.size(), 0), std::vector<int>(boxes.size(), 0));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const BoxSpec ok{0, 0, 0.5, 1, 1, 1, 0};
  EXPECT_NE(message({ok, {-1e300, 0, 0.5, 1, 1, 1, 0}}).find("boxes[1].cx = -1e+300"), std::string::npos);
  EXPECT_NE(message({ok, ok, {0, 3e5, 0.5, 1, 1, 1, 0}}).find("boxes[2].cy"), std::string::npos);
  EXPECT_NE(message({{0, 0, 0.5, 1e300, 1, 1, 0}}).find("boxes[0].sx"), std::string::npos);
  EXPECT_NE(message({{0, 0, 0.5, 1, 1, 1, 1e30}}).find("boxes[0].yaw"), std::string::npos);
}

TEST(BoxCamera, AcceleratedMatchesBruteForceWithABoxAtTheCoordinateLimit) {
  // One box 1e5 m away (kMaxBoxCoordinate) stretches the acceleration grid to its coarsest; the
  // nearby boxes must still all be seen as by the brute-force renderer.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> pos(0.0, 8.0), size(0.1, 1.5), yaw(-M_PI, M_PI);
  std::vector<BoxSpec> boxes{{-igv::sim::kMaxBoxCoordinate, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0}};
  std::vector<int> inst{0}, cat{0};
  for (int i = 1; i < 60; ++i) {
    boxes.push_back({pos(rng), pos(rng), 0.5, size(rng), size(rng), 1.0, yaw(rng)});
    inst.push_back(i);
    cat.push_back(i % 5);
  }
  const BoxWorld world(boxes, inst, cat);
  const BoxCamera cam(32, 24, 1.4, {0.1, 10.0});
  int seen = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const CameraPose pose{pos(rng), pos(rng), 0.88, yaw(rng), trial % 2 ? 0.3 : 0.0};
    const Frame a = render(world, cam, pose, true), b = render(world, cam, pose, false);
    for (std::size_t k = 0; k < a.depth.size(); ++k) {
      EXPECT_EQ(a.instance[k], b.instance[k]);
      seen += b.instance[k] > 0;
    }
  }
  EXPECT_GT(seen, 100);  // the comparison is not vacuous
}

TEST(BoxCamera, PitchedCameraMatchesBruteForceIncludingTiesAndNearbyBoxes) {
  // The pitched path bins boxes by horizontal direction. Worlds with exact ties (each box listed twice,
  // the copy with another id: the lower index must win, as in the brute-force loop), cameras under tables
  // (inside a footprint, outside the box), right beside walls, far boxes, and pitches up to the fall-back.
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> pos(0.0, 8.0), size(0.05, 2.5), yaw(-M_PI, M_PI), z(0.0, 1.5);
  std::vector<BoxSpec> boxes{{4.0, 4.0, -0.05, 8.0, 8.0, 0.1, 0.0},   // floor
                             {4.0, 8.05, 1.3, 8.2, 0.1, 2.6, 0.0},    // a wall along y = 8
                             {3.0, 3.0, 0.72, 1.2, 0.8, 0.04, 0.3}};  // a table top at 0.7-0.74 m
  for (int i = 0; i < 80; ++i)
    boxes.push_back({pos(rng), pos(rng), z(rng), size(rng), size(rng), size(rng), yaw(rng)});
  boxes.push_back({-igv::sim::kMaxBoxCoordinate, 3.0, 0.5, 1.0, 1.0, 1.0, 0.0});
  const std::size_t n = boxes.size();
  for (std::size_t i = 0; i < n; ++i) boxes.push_back(boxes[i]);  // exact duplicates, higher indices
  std::vector<int> inst(boxes.size()), cat(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    inst[i] = static_cast<int>(i);
    cat[i] = static_cast<int>(i % 9);
  }
  const BoxWorld world(boxes, inst, cat);
  const BoxCamera cam(48, 36, 1.38, {0.05, 6.0});
  std::uniform_real_distribution<double> pitch(-1.3, 1.3);
  std::vector<CameraPose> poses{{3.0, 3.0, 0.4, 0.2, -0.3},   // under the table top
                                {3.0, 3.0, 0.4, 2.0, 0.5},    // under it, looking up past its edge
                                {4.0, 7.99, 0.9, 0.0, -0.3},  // touching the wall's footprint
                                {4.0, 7.9, 0.9, 1.5, -0.2}};  // facing the wall from 10 cm
  for (int k = 0; k < 30; ++k) poses.push_back({pos(rng), pos(rng), 0.3 + z(rng), yaw(rng), pitch(rng)});
  // Level (the column path) and nearly vertical (rays going backwards: the grid walk) for the tie rule.
  for (double p : {0.0, 0.0, 0.0, 1.5, -1.5})
    poses.push_back({pos(rng), pos(rng), 0.3 + z(rng), yaw(rng), p});
  int compared = 0, duplicates_seen = 0;
  for (const CameraPose& pose : poses) {
    const Frame a = render(world, cam, pose, true), b = render(world, cam, pose, false);
    for (std::size_t k = 0; k < a.depth.size(); ++k) {
      ASSERT_EQ(std::isnan(a.depth[k]), std::isnan(b.depth[k])) << "pixel " << k;
      if (!std::isnan(b.depth[k])) {
        EXPECT_EQ(a.depth[k], b.depth[k]) << "pixel " << k;
      }
      EXPECT_EQ(a.instance[k], b.instance[k]) << "pixel " << k;
      compared += b.instance[k] >= 0;
      duplicates_seen += b.instance[k] >= static_cast<int>(n);
    }
  }
  EXPECT_GT(compared, 10000);
  EXPECT_EQ(duplicates_seen, 0);  // a tie goes to the lower index, in both renderers
}
