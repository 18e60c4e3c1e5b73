#include "quadpath/models/adaptation.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "common/validation.hpp"

namespace quadpath {
namespace {

[[noreturn]] void bad_field(const char* field, const char* requirement, double value) {
  detail::invalid_field("PidAdaptationParams", field, requirement, value);
}

void check_gains(const std::string& owner, const std::string& prefix, const PidGains& g) {
  detail::require_non_negative(owner, prefix + "kp", g.kp);
  detail::require_non_negative(owner, prefix + "ki", g.ki);
  detail::require_non_negative(owner, prefix + "kd", g.kd);
  detail::require_non_negative(owner, prefix + "integral_limit", g.integral_limit);
}

}  // namespace

void PidGains::validate() const { check_gains("PidGains", "", *this); }

void PidAdaptationParams::validate() const {
  check_gains("PidAdaptationParams", "x.", x);
  check_gains("PidAdaptationParams", "y.", y);
  if (!std::isfinite(max_tilt) || max_tilt <= 0.0 || max_tilt >= 1.5707963267948966) {
    bad_field("max_tilt", "in (0, pi/2)", max_tilt);
  }
  if (!std::isfinite(derivative_time_constant) || derivative_time_constant < 0.0) {
    bad_field("derivative_time_constant", "finite and >= 0", derivative_time_constant);
  }
  if (!std::isfinite(drag_feedforward) || drag_feedforward < 0.0) {
    bad_field("drag_feedforward", "finite and >= 0", drag_feedforward);
  }
  if (!std::isfinite(gravity) || gravity <= 0.0) bad_field("gravity", "finite and > 0", gravity);
}

PidVelocityAdaptation::PidVelocityAdaptation(const PidAdaptationParams& params) : params_(params) {
  params_.validate();
}

void PidVelocityAdaptation::reset() noexcept {
  ix_ = iy_ = 0.0;
  prev_vx_ = prev_vy_ = 0.0;
  dx_ = dy_ = 0.0;
  first_ = true;
}

double PidVelocityAdaptation::loop(const PidGains& g, double error, double measured, double& integral,
                                   double& prev_meas, double& d_filtered, double feedforward, double dt) noexcept {
  // Derivative on the measurement (no kick on command steps), first-order filtered.
  const double d_raw = first_ ? 0.0 : -(measured - prev_meas) / dt;
  const double tau = params_.derivative_time_constant;
  const double alpha = tau > 0.0 ? dt / (tau + dt) : 1.0;
  d_filtered += alpha * (d_raw - d_filtered);
  prev_meas = measured;

  const double unsaturated_without_i = g.kp * error + g.kd * d_filtered + feedforward;
  const double out_before = unsaturated_without_i + g.ki * integral;
  // Conditional integration: do not integrate further into a saturated output.
  const bool saturated_high = out_before >= params_.max_tilt && error > 0.0;
  const bool saturated_low = out_before <= -params_.max_tilt && error < 0.0;
  if (!saturated_high && !saturated_low && g.ki > 0.0) {
    integral += error * dt;
    const double ilim = g.integral_limit / g.ki;
    integral = std::clamp(integral, -ilim, ilim);
  }
  const double out = unsaturated_without_i + g.ki * integral;
  return std::clamp(out, -params_.max_tilt, params_.max_tilt);
}

AttitudeCommand PidVelocityAdaptation::update(const Vector4d& command_body, const Vector4d& measured_body,
                                              double dt) noexcept {
  AttitudeCommand c;
  if (!command_body.allFinite() || !measured_body.allFinite() || !std::isfinite(dt) || dt <= 0.0) {
    return c;  // level, zero vertical speed and yaw rate: hover
  }
  const double g = params_.gravity;
  const double ffx = std::atan(params_.drag_feedforward * command_body[0] / g);
  const double ffy = std::atan(params_.drag_feedforward * command_body[1] / g);
  c.pitch = loop(params_.x, command_body[0] - measured_body[0], measured_body[0], ix_, prev_vx_, dx_, ffx, dt);
  // +v_ay (toward +y_body, left) needs a negative roll in the FLU convention of vehicle.hpp.
  c.roll = -loop(params_.y, command_body[1] - measured_body[1], measured_body[1], iy_, prev_vy_, dy_, ffy, dt);
  c.vertical_speed = command_body[2];
  c.yaw_rate = command_body[3];
  first_ = false;
  return c;
}

}  // namespace quadpath
