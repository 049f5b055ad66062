#pragma once
// The pinhole camera model shared by the simulator's renderer and every map
// layer that consumes depth, so that rendering and back-projection agree.
//
// World frame: x, y on the floor, z up (metres). Image: row v from the top,
// column u from the left; pixel centres at (u + 0.5, v + 0.5).
// fx = fy = (W / 2) / tan(hfov / 2), cx = W / 2, cy = H / 2.
// Depth is the z-buffer value: distance along the optical axis (as RGB-D
// sensors report), so a pixel's 3D point is origin + depth * ray(u, v) where
// ray() has a unit component along the optical axis.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace igv::mapping {

struct CameraPose {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
  double yaw = 0.0;    // rotation about +z, 0 looks along +x, counter-clockwise positive
  double pitch = 0.0;  // positive looks up
  // Throws std::invalid_argument when any component is not finite.
  void validate() const;
  Eigen::Vector3d origin() const { return {x, y, z}; }
};

struct CameraAxes;

class PinholeCamera {
 public:
  // Throws std::invalid_argument for width/height <= 0 or hfov outside (0, pi).
  PinholeCamera(int width, int height, double hfov);

  int width() const { return width_; }
  int height() const { return height_; }
  double hfov() const { return hfov_; }
  double focal() const { return focal_; }

  // Camera-frame ray (x right, y down, z forward) through the centre of pixel (v, u), z == 1.
  Eigen::Vector3d camera_ray(int v, int u) const;
  // The same ray in the world frame for a pose; its component along the optical axis is 1.
  Eigen::Vector3d world_ray(const CameraPose& pose, int v, int u) const;
  // The same for precomputed camera_axes(pose) (per-pixel loops compute the axes once; same values).
  Eigen::Vector3d world_ray(const CameraAxes& axes, int v, int u) const;
  // Horizontal angle of column u relative to the optical axis (left positive), in radians.
  double column_angle(int u) const;

 private:
  int width_;
  int height_;
  double hfov_;
  double focal_;
};

// Camera axes in the world frame for a pose: forward, right, down (orthonormal).
struct CameraAxes {
  Eigen::Vector3d forward;
  Eigen::Vector3d right;
  Eigen::Vector3d down;
};
CameraAxes camera_axes(const CameraPose& pose);

}  // namespace igv::mapping
