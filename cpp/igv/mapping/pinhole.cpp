#include "igv/mapping/pinhole.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::mapping {

void CameraPose::validate() const {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z) || !std::isfinite(yaw) ||
      !std::isfinite(pitch)) {
    throw std::invalid_argument("camera pose must be finite, got (x=" + std::to_string(x) +
                                ", y=" + std::to_string(y) + ", z=" + std::to_string(z) +
                                ", yaw=" + std::to_string(yaw) + ", pitch=" + std::to_string(pitch) + ")");
  }
}

PinholeCamera::PinholeCamera(int width, int height, double hfov)
    : width_(width), height_(height), hfov_(hfov) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("camera size must be > 0, got " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
  if (!(hfov > 0.0) || !(hfov < M_PI)) {
    throw std::invalid_argument("hfov must be in (0, pi) radians, got " + std::to_string(hfov));
  }
  focal_ = 0.5 * width_ / std::tan(0.5 * hfov_);
}

Eigen::Vector3d PinholeCamera::camera_ray(int v, int u) const {
  return {(u + 0.5 - 0.5 * width_) / focal_, (v + 0.5 - 0.5 * height_) / focal_, 1.0};
}

Eigen::Vector3d PinholeCamera::world_ray(const CameraPose& pose, int v, int u) const {
  return world_ray(camera_axes(pose), v, u);
}

Eigen::Vector3d PinholeCamera::world_ray(const CameraAxes& a, int v, int u) const {
  const Eigen::Vector3d r = camera_ray(v, u);
  return r.x() * a.right + r.y() * a.down + r.z() * a.forward;
}

double PinholeCamera::column_angle(int u) const { return std::atan2(0.5 * width_ - (u + 0.5), focal_); }

CameraAxes camera_axes(const CameraPose& pose) {
  const double cy = std::cos(pose.yaw), sy = std::sin(pose.yaw);
  const double cp = std::cos(pose.pitch), sp = std::sin(pose.pitch);
  CameraAxes a;
  a.forward = {cp * cy, cp * sy, sp};
  a.right = {sy, -cy, 0.0};
  a.down = a.forward.cross(a.right);
  return a;
}

}  // namespace igv::mapping
