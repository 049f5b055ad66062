#pragma once
// Edge geometry with a turning-radius limit.
//
// turning_radius > 0: Dubins curves (forward-only car, at most three L/S/R segments). OMPL's
// DubinsStateSpace picks the shortest word (the part that is easy to get wrong); the segments
// are then integrated here in closed form, so sampling an edge allocates nothing.
// turning_radius == 0: straight segments in R^2; the robot turns in place, a node's yaw is
// the direction of its incoming edge.
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>

#include "igv/planning/planner_types.hpp"

namespace igv::planning {

enum Segment : std::uint8_t { kLeft = 0, kStraight = 1, kRight = 2 };  // OMPL's DubinsPathSegmentType order

// An edge from a start position: heading at the start, then up to three segments.
struct EdgeShape {
  double heading = 0.0;
  std::array<std::uint8_t, 3> segment{kStraight, kStraight, kStraight};
  std::array<double, 3> length{0.0, 0.0, 0.0};
  double total() const { return length[0] + length[1] + length[2]; }
};

class Steering {
 public:
  explicit Steering(double turning_radius);
  ~Steering();
  Steering(const Steering&) = delete;
  Steering& operator=(const Steering&) = delete;

  double turning_radius() const { return radius_; }
  bool is_dubins() const { return radius_ > 0.0; }

  // The exact connection from -> to (to's yaw is honoured for Dubins, ignored for straight edges).
  EdgeShape connect(const Pose& from, const Pose& to) const;
  // The connection toward a target point (arrival heading = the bearing from -> target), cut at max_length.
  EdgeShape toward(const Pose& from, const Eigen::Vector2d& target, double max_length) const;
  // The pose after travelling s metres along the edge (s clamped to [0, total]).
  Pose pose_at(const Pose& from, const EdgeShape& edge, double s) const;
  Pose end_pose(const Pose& from, const EdgeShape& edge) const { return pose_at(from, edge, edge.total()); }

  // Calls visit(pose) at both ends and at most `spacing` apart along the edge.
  template <typename Visit>
  void sample(const Pose& from, const EdgeShape& edge, double spacing, Visit&& visit) const {
    const double total = edge.total();
    const int n = std::max(1, static_cast<int>(std::ceil(total / spacing)));
    for (int i = 0; i <= n; ++i) visit(pose_at(from, edge, total * i / n));
  }

 private:
  struct Dubins;  // OMPL state space and two scratch states, kept out of this header
  double radius_;
  std::unique_ptr<Dubins> dubins_;
};

// The same edge cut at max_length.
EdgeShape truncate(const EdgeShape& edge, double max_length);

}  // namespace igv::planning
