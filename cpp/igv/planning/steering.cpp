#include "igv/planning/steering.hpp"

#include <ompl/base/spaces/DubinsStateSpace.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace igv::planning {

namespace ob = ompl::base;

struct Steering::Dubins {
  explicit Dubins(double radius) : space(std::make_shared<ob::DubinsStateSpace>(radius)) {
    a = space->allocState();
    b = space->allocState();
  }
  ~Dubins() {
    space->freeState(a);
    space->freeState(b);
  }
  std::shared_ptr<ob::DubinsStateSpace> space;
  ob::State* a;  // scratch states: connect() is const but not thread-safe (one planner per thread)
  ob::State* b;
};

Steering::Steering(double turning_radius) : radius_(turning_radius) {
  if (!std::isfinite(turning_radius) || turning_radius < 0) {
    throw std::invalid_argument("turning_radius must be finite and >= 0, got " +
                                std::to_string(turning_radius));
  }
  if (radius_ > 0) dubins_ = std::make_unique<Dubins>(radius_);
}

Steering::~Steering() = default;

EdgeShape Steering::connect(const Pose& from, const Pose& to) const {
  EdgeShape e;
  if (!is_dubins()) {
    const double dx = to.x - from.x, dy = to.y - from.y;
    e.length[0] = std::hypot(dx, dy);
    e.heading = e.length[0] > 0 ? std::atan2(dy, dx) : from.yaw;
    return e;
  }
  auto* sa = dubins_->a->as<ob::SE2StateSpace::StateType>();
  auto* sb = dubins_->b->as<ob::SE2StateSpace::StateType>();
  sa->setXY(from.x, from.y);
  sa->setYaw(from.yaw);
  sb->setXY(to.x, to.y);
  sb->setYaw(to.yaw);
  const auto path = dubins_->space->dubins(dubins_->a, dubins_->b);
  e.heading = from.yaw;
  for (int i = 0; i < 3; ++i) {
    e.segment[i] = static_cast<std::uint8_t>(path.type_[i]);
    e.length[i] = path.length_[i] * radius_;  // OMPL returns lengths in units of the turning radius
  }
  return e;
}

EdgeShape Steering::toward(const Pose& from, const Eigen::Vector2d& target, double max_length) const {
  const Pose goal{target.x(), target.y(), std::atan2(target.y() - from.y, target.x() - from.x)};
  return truncate(connect(from, goal), max_length);
}

Pose Steering::pose_at(const Pose& from, const EdgeShape& edge, double s) const {
  double x = from.x, y = from.y, th = edge.heading;
  s = std::max(0.0, s);
  for (int i = 0; i < 3 && s > 0; ++i) {
    const double d = std::min(s, edge.length[i]);
    s -= d;
    if (d <= 0) continue;
    if (edge.segment[i] == kStraight) {
      x += d * std::cos(th);
      y += d * std::sin(th);
    } else {
      // Closed-form arc of radius r: k = +1 turns left (CCW), -1 right.
      const double k = edge.segment[i] == kLeft ? 1.0 : -1.0;
      const double th1 = th + k * d / radius_;
      x += k * radius_ * (std::sin(th1) - std::sin(th));
      y -= k * radius_ * (std::cos(th1) - std::cos(th));
      th = th1;
    }
  }
  return {x, y, std::remainder(th, 2.0 * M_PI)};
}

EdgeShape truncate(const EdgeShape& edge, double max_length) {
  EdgeShape out = edge;
  double left = std::max(0.0, max_length);
  for (int i = 0; i < 3; ++i) {
    out.length[i] = std::min(edge.length[i], left);
    left -= out.length[i];
  }
  return out;
}

}  // namespace igv::planning
