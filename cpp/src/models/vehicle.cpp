#include "quadpath/models/vehicle.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;

constexpr const char* kOwner = "VehicleParams";

double wrap(double a) noexcept {
  if (a > -kPi && a <= kPi) return a;
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

double clamp_abs(double v, double limit) noexcept { return std::clamp(v, -limit, limit); }

/// First-order step of x toward target (factor = 1 - exp(-dt / tau)), the change limited to rate * dt.
double first_order(double x, double target, double factor, double dt, double rate) noexcept {
  double delta = (target - x) * factor;
  if (rate > 0.0) delta = clamp_abs(delta, rate * dt);
  return x + delta;
}

}  // namespace

void VehicleParams::validate() const {
  // The shared checks (validation.hpp), bound to this struct's name.
  const auto require_positive = [](const char* field, double v) { detail::require_positive(kOwner, field, v); };
  const auto require_non_negative = [](const char* field, double v) { detail::require_non_negative(kOwner, field, v); };
  const auto bad_field = [](const char* field, const char* requirement, double v) {
    detail::invalid_field(kOwner, field, requirement, v);
  };
  require_positive("mass", mass);
  require_positive("gravity", gravity);
  require_positive("air_density", air_density);
  require_non_negative("rotor_drag", rotor_drag);
  require_non_negative("body_drag_area", body_drag_area);
  require_positive("max_thrust", max_thrust);
  if (max_thrust <= mass * gravity) bad_field("max_thrust", "> mass * gravity (the vehicle must be able to hover)", max_thrust);
  require_positive("attitude_time_constant", attitude_time_constant);
  require_positive("max_tilt", max_tilt);
  if (max_tilt >= kPi / 2.0) bad_field("max_tilt", "< pi/2", max_tilt);
  require_positive("max_tilt_rate", max_tilt_rate);
  require_positive("vertical_time_constant", vertical_time_constant);
  require_positive("max_vertical_speed", max_vertical_speed);
  require_positive("yaw_time_constant", yaw_time_constant);
  require_positive("max_yaw_rate", max_yaw_rate);
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(wind_world[i])) bad_field("wind_world", "finite", wind_world[i]);
  }
  require_non_negative("velocity_noise_std", velocity_noise_std);
  identified.validate();
  tum_ardrone.validate();
}

VehicleParams vehicle_preset(const std::string& name) {
  VehicleParams p = ardrone2_params();
  if (name == "ardrone2") return p;
  if (name == "ardrone2_identified") {
    p.model = VehicleModel::Identified;
    return p;
  }
  if (name == "ardrone2_tum") {
    p.model = VehicleModel::TumArdrone;
    return p;
  }
  if (name == "crazyflie2") return crazyflie2_params();
  if (name == "crazyflie2_decks") {
    VehicleParams c = crazyflie2_params();
    c.mass = kCrazyflie2DeckMass;
    return c;
  }
  throw std::invalid_argument("vehicle preset: unknown name '" + name +
                              "' (known: ardrone2, ardrone2_identified, ardrone2_tum, crazyflie2, crazyflie2_decks)");
}

VehicleParams crazyflie2_params() {
  // Every figure's source is in the header's doc comment.
  VehicleParams p;
  p.mass = 0.027;
  p.max_thrust = 57.9e-3 * 9.81;
  p.rotor_drag = 0.3;
  p.body_drag_area = 0.002;
  p.attitude_time_constant = 0.05;
  p.max_tilt = 0.35;
  p.max_tilt_rate = 10.0;
  p.vertical_time_constant = 0.3;
  p.max_vertical_speed = 1.0;
  p.yaw_time_constant = 0.1;
  p.max_yaw_rate = 3.0;
  return p;
}

double horizontal_drag(const VehicleParams& p, double speed) noexcept {
  const double v = std::abs(speed);
  switch (p.model) {
    case VehicleModel::Identified: return p.mass * p.identified.kv[0] * v;
    case VehicleModel::TumArdrone: return p.mass * p.tum_ardrone.drag * v;
    case VehicleModel::RigidBody: break;
  }
  return p.mass * p.rotor_drag * v + 0.5 * p.air_density * p.body_drag_area * v * v;
}

Vehicle::Vehicle(const VehicleParams& params, const VehicleState& initial) : params_(params), rng_(params.seed) {
  params_.validate();
  inv_mass_ = 1.0 / params_.mass;
  inv_vertical_time_constant_ = 1.0 / params_.vertical_time_constant;
  body_drag_per_mass_ = 0.5 * params_.air_density * params_.body_drag_area / params_.mass;
  reset(initial);
}

void Vehicle::reset(const VehicleState& initial) noexcept {
  state_ = initial;
  attitude_stale_ = false;
  state_.yaw = wrap(state_.yaw);
  if (state_.thrust == 0.0 && state_.position_world.z() > 0.0) {
    state_.thrust = params_.mass * params_.gravity / (std::cos(state_.roll) * std::cos(state_.pitch));
  }
  roll_sc_.set(state_.roll);
  pitch_sc_.set(state_.pitch);
  yaw_sc_.set(state_.yaw);
  state_.thrust_direction_world = thrust_direction(roll_sc_, pitch_sc_, yaw_sc_);
  state_.airspeed_world = state_.velocity_world - params_.wind_world;
  state_.on_ground = state_.position_world.z() <= 0.0 && state_.thrust < params_.mass * params_.gravity;
  rng_.seed(params_.seed);
  noise_.reset();
  update_measurement();
}

void Vehicle::reset_hover(const Vector4d& pose) noexcept {
  VehicleState s;
  s.position_world = pose.head<3>();
  s.yaw = pose[3];
  s.thrust = params_.mass * params_.gravity;
  reset(s);
}

Vector4d Vehicle::pose() const noexcept {
  Vector4d x;
  x << state_.position_world, state_.yaw;
  return x;
}

Vector4d Vehicle::velocity_body() const noexcept {
  const double c = yaw_sc_.c, s = yaw_sc_.s;
  const Vector3d& v = state_.velocity_world;
  Vector4d u;
  u << c * v.x() + s * v.y(), -s * v.x() + c * v.y(), v.z(), state_.yaw_rate;
  return u;
}

double Vehicle::drag_force(double speed) const noexcept { return horizontal_drag(params_, speed); }

double Vehicle::steady_tilt(double speed) const noexcept {
  return std::atan2(drag_force(speed), params_.mass * params_.gravity);
}

void Vehicle::update_measurement() noexcept {
  // Without noise the measurement is the true body velocity, computed when asked for (the simulator reads it at
  // the controller rate, not every step); with noise it is drawn every step, so the noise sequence stays the same.
  if (params_.velocity_noise_std > 0.0) {
    measured_ = velocity_body();
    for (int i = 0; i < 3; ++i) measured_[i] += params_.velocity_noise_std * noise_(rng_);
    measured_stale_ = false;
  } else {
    measured_stale_ = true;
  }
}

const Vector4d& Vehicle::measured_velocity_body() const noexcept {
  if (measured_stale_) {
    measured_ = velocity_body();
    measured_stale_ = false;
  }
  return measured_;
}

VehicleStatus Vehicle::step(const AttitudeCommand& command, double dt) noexcept {
  if (!std::isfinite(dt) || dt <= 0.0 || !std::isfinite(command.roll) || !std::isfinite(command.pitch) ||
      !std::isfinite(command.vertical_speed) || !std::isfinite(command.yaw_rate)) {
    return VehicleStatus::InvalidCommand;
  }
  const VehicleParams& p = params_;
  const double roll_c = clamp_abs(command.roll, p.max_tilt);
  const double pitch_c = clamp_abs(command.pitch, p.max_tilt);
  const double vz_c = clamp_abs(command.vertical_speed, p.max_vertical_speed);
  const double r_c = clamp_abs(command.yaw_rate, p.max_yaw_rate);
  if (p.model != VehicleModel::RigidBody) return step_response_model(AttitudeCommand{roll_c, pitch_c, vz_c, r_c}, dt);

  if (dt != cached_dt_) {
    attitude_factor_ = 1.0 - std::exp(-dt / p.attitude_time_constant);
    yaw_factor_ = 1.0 - std::exp(-dt / p.yaw_time_constant);
    cached_dt_ = dt;
  }
  // Onboard loops: attitude and yaw rate as first-order responses.
  state_.roll = first_order(state_.roll, roll_c, attitude_factor_, dt, p.max_tilt_rate);
  state_.pitch = first_order(state_.pitch, pitch_c, attitude_factor_, dt, p.max_tilt_rate);
  const double r_prev = state_.yaw_rate;
  state_.yaw_rate = first_order(state_.yaw_rate, r_c, yaw_factor_, dt, 0.0);
  state_.yaw = wrap(state_.yaw + 0.5 * (r_prev + state_.yaw_rate) * dt);

  roll_sc_.update(state_.roll);
  pitch_sc_.update(state_.pitch);
  yaw_sc_.update(state_.yaw);
  const Vector3d n = thrust_direction(roll_sc_, pitch_sc_, yaw_sc_);
  const double cp_cr = pitch_sc_.c * roll_sc_.c;

  // Vertical-speed loop: the thrust follows the tilt so that its vertical component gives the commanded
  // vertical acceleration (Fig. 1: E' = E / cos(tilt) > E).
  const double az_c = (vz_c - state_.velocity_world.z()) * inv_vertical_time_constant_;
  const double thrust_wanted = p.mass * (p.gravity + az_c) / cp_cr;
  const double thrust = std::clamp(thrust_wanted, 0.0, p.max_thrust);
  state_.thrust_saturated = thrust != thrust_wanted;
  state_.thrust = thrust;
  state_.thrust_direction_world = n;

  const Vector3d v_air = state_.velocity_world - p.wind_world;
  Vector3d accel = (thrust * inv_mass_) * n;
  accel.z() -= p.gravity;
  accel.x() -= p.rotor_drag * v_air.x();
  accel.y() -= p.rotor_drag * v_air.y();
  accel -= (body_drag_per_mass_ * v_air.norm()) * v_air;

  // Semi-implicit Euler: velocity first, then position with the new velocity.
  state_.velocity_world += accel * dt;
  state_.position_world += state_.velocity_world * dt;
  return finish_step(dt);
}

VehicleStatus Vehicle::step_response_model(const AttitudeCommand& command, double dt) noexcept {
  const bool identified = params_.model == VehicleModel::Identified;
  // The identified model's roll and pitch are outputs only (no state): computed when read, not every step.
  state_.thrust_saturated = identified ? identified_model_step(params_, command, dt, state_, model_cache_, false)
                                       : tum_ardrone_model_step(params_, command, dt, state_, model_cache_);
  attitude_stale_ = identified;
  // roll_sc_ and pitch_sc_ serve the rigid-body step only; the body-frame measurement needs the yaw's, which the
  // model step keeps.
  yaw_sc_ = model_cache_.yaw;
  return finish_step(dt);
}

void Vehicle::resolve_attitude() const noexcept {
  identified_model_attitude(state_.thrust_direction_world, yaw_sc_.c, yaw_sc_.s, state_.roll, state_.pitch);
  attitude_stale_ = false;
}

VehicleStatus Vehicle::finish_step(double dt) noexcept {
  state_.on_ground = false;
  if (state_.position_world.z() <= 0.0 && state_.velocity_world.z() <= 0.0) {
    state_.position_world.z() = 0.0;
    state_.velocity_world.setZero();
    state_.on_ground = true;
  }
  state_.airspeed_world = state_.velocity_world - params_.wind_world;
  state_.time += dt;
  update_measurement();
  return state_.thrust_saturated ? VehicleStatus::ThrustSaturated : VehicleStatus::Ok;
}

}  // namespace quadpath
