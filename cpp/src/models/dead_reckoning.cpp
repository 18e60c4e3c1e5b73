#include "quadpath/models/dead_reckoning.hpp"

#include <cmath>

namespace quadpath {

void DeadReckoning::reset(const Vector4d& pose) noexcept {
  pose_ = pose;
  last_velocity_world_.setZero();
  last_time_ = 0.0;
  last_sequence_ = -1;
  samples_ = 0;
  have_previous_ = false;
}

bool DeadReckoning::update(const NavdataSample& s) noexcept {
  if (s.sequence <= last_sequence_) return false;
  if (!s.velocity_body.allFinite() || !std::isfinite(s.yaw) || !std::isfinite(s.altitude) || !std::isfinite(s.time)) {
    return false;
  }
  // x_dot = cos(psi) v_ax - sin(psi) v_ay, y_dot = sin(psi) v_ax + cos(psi) v_ay: J of eq. (1).
  const double c = std::cos(s.yaw), sn = std::sin(s.yaw);
  const Eigen::Vector2d v(c * s.velocity_body.x() - sn * s.velocity_body.y(),
                          sn * s.velocity_body.x() + c * s.velocity_body.y());
  if (have_previous_) {
    const double dt = s.time - last_time_;
    if (dt > 0.0) pose_.head<2>() += 0.5 * (last_velocity_world_ + v) * dt;
  }
  pose_[2] = s.altitude;
  pose_[3] = s.yaw;
  last_velocity_world_ = v;
  last_time_ = s.time;
  last_sequence_ = s.sequence;
  have_previous_ = true;
  ++samples_;
  return true;
}

}  // namespace quadpath
