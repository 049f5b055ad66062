#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "igv/mapping/pinhole.hpp"

using igv::mapping::CameraPose;
using igv::mapping::PinholeCamera;

TEST(Pinhole, EdgeColumnsSpanTheFieldOfView) {
  const double hfov = 79.0 * M_PI / 180.0;
  const PinholeCamera cam(160, 120, hfov);
  // Pixel centres sit half a pixel inside the image edge.
  const double edge = std::atan(std::tan(0.5 * hfov) * (159.0 / 160.0));
  EXPECT_NEAR(cam.column_angle(0), edge, 1e-12);
  EXPECT_NEAR(cam.column_angle(159), -edge, 1e-12);
}

TEST(Pinhole, WorldRayHasUnitForwardComponent) {
  const PinholeCamera cam(64, 48, 1.2);
  const CameraPose pose{1.0, 2.0, 0.88, 0.7, -0.2};
  const auto axes = igv::mapping::camera_axes(pose);
  for (int v : {0, 20, 47}) {
    for (int u : {0, 31, 63}) {
      EXPECT_NEAR(cam.world_ray(pose, v, u).dot(axes.forward), 1.0, 1e-12);
    }
  }
  EXPECT_NEAR(axes.down.z(), -std::cos(pose.pitch), 1e-12);
  EXPECT_NEAR(axes.right.dot(axes.forward), 0.0, 1e-12);
}

TEST(Pinhole, LeftColumnPointsLeftOfHeading) {
  const PinholeCamera cam(10, 10, 1.0);
  const CameraPose pose{0, 0, 1, 0.0, 0.0};  // looking along +x; left is +y
  EXPECT_GT(cam.world_ray(pose, 5, 0).y(), 0.0);
  EXPECT_GT(cam.world_ray(pose, 0, 5).z(), 0.0);  // the top row looks up
}

TEST(Pinhole, RejectsBadInput) {
  EXPECT_THROW(PinholeCamera(0, 10, 1.0), std::invalid_argument);
  EXPECT_THROW(PinholeCamera(10, 10, 0.0), std::invalid_argument);
  EXPECT_THROW(PinholeCamera(10, 10, M_PI), std::invalid_argument);
  CameraPose bad{0, std::nan(""), 0, 0, 0};
  EXPECT_THROW(bad.validate(), std::invalid_argument);
}
