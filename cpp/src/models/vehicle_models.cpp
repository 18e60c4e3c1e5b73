#include "quadpath/models/vehicle_models.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "quadpath/models/vehicle.hpp"
#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// Exact step of x_dot = a - k x over dt with a held (decay = exp(-k dt), k >= 0; inv_k = 1 / k and
/// gain = (1 - decay) / k precomputed): returns the new x and adds the integral of x over the step to `displacement`.
double first_order_exact(double x, double a, double k, double decay, double inv_k, double gain, double dt,
                         double& displacement) noexcept {
  if (k <= 0.0) {
    displacement += x * dt + 0.5 * a * dt * dt;
    return x + a * dt;
  }
  const double steady = a * inv_k;
  displacement += steady * dt + (x - steady) * gain;
  return steady + (x - steady) * decay;
}

/// The per-dt factors of four first-order responses of rates k into `cache`.
void cache_rates(ModelStepCache& cache, const Eigen::Vector4d& k, double dt) noexcept {
  for (int i = 0; i < 4; ++i) {
    cache.decay[i] = std::exp(-k[i] * dt);
    cache.inv_rate[i] = k[i] > 0.0 ? 1.0 / k[i] : 0.0;
    cache.gain[i] = k[i] > 0.0 ? (1.0 - cache.decay[i]) / k[i] : dt;
  }
  cache.dt = dt;
  cache.inv_dt = 1.0 / dt;
}

}  // namespace

void IdentifiedModelParams::validate() const {
  const char* axes[4] = {"[0] (x_b)", "[1] (y_b)", "[2] (z)", "[3] (psi)"};
  for (int i = 0; i < 4; ++i) {
    detail::require_positive("IdentifiedModelParams", std::string("ku") + axes[i], ku[i]);
    detail::require_non_negative("IdentifiedModelParams", std::string("kv") + axes[i], kv[i]);
    detail::require_positive("IdentifiedModelParams", std::string("command_per_unit") + axes[i], command_per_unit[i]);
  }
}

void TumArdroneModelParams::validate() const {
  auto positive = [](const char* f, double v) { detail::require_positive("TumArdroneModelParams", f, v); };
  positive("drag", drag);
  positive("force_gain", force_gain);
  positive("attitude_rate", attitude_rate);
  positive("tilt_per_unit", tilt_per_unit);
  positive("tilt_command_limit", tilt_command_limit);
  positive("yaw_rate_response", yaw_rate_response);
  positive("yaw_rate_per_unit", yaw_rate_per_unit);
  positive("vertical_rate", vertical_rate);
  positive("vertical_speed_per_unit", vertical_speed_per_unit);
  positive("descent_factor", descent_factor);
  detail::require(tilt_per_unit * tilt_command_limit < kPi / 2.0, "TumArdroneModelParams",
                  "tilt_per_unit * tilt_command_limit", "< pi/2", tilt_per_unit * tilt_command_limit);
}

void identified_model_attitude(const Vector3d& n, double cy, double sy, double& roll, double& pitch) noexcept {
  const double nbx = cy * n.x() + sy * n.y();
  const double nby = -sy * n.x() + cy * n.y();
  roll = std::asin(std::clamp(-nby, -1.0, 1.0));
  pitch = std::atan2(nbx, n.z());
}

Eigen::Vector4d identified_model_command(const IdentifiedModelParams& p, const AttitudeCommand& c) noexcept {
  Eigen::Vector4d u(c.pitch, c.roll, c.vertical_speed, c.yaw_rate);
  u = u.cwiseQuotient(p.command_per_unit);
  return u.cwiseMax(-1.0).cwiseMin(1.0);
}

bool identified_model_step(const VehicleParams& p, const AttitudeCommand& command, double dt, VehicleState& s,
                           ModelStepCache& cache) noexcept {
  return identified_model_step(p, command, dt, s, cache, true);
}

bool identified_model_step(const VehicleParams& p, const AttitudeCommand& command, double dt, VehicleState& s,
                           ModelStepCache& cache, bool with_attitude) noexcept {
  const IdentifiedModelParams& m = p.identified;
  if (dt != cache.dt) {
    cache_rates(cache, m.kv, dt);
    cache.inv_command_per_unit = m.command_per_unit.cwiseInverse();
  }
  Eigen::Vector4d u(command.pitch, command.roll, command.vertical_speed, command.yaw_rate);
  u = u.cwiseProduct(cache.inv_command_per_unit).cwiseMax(-1.0).cwiseMin(1.0);
  // +roll accelerates toward -y_body (vehicle.hpp), so the y_b acceleration is -Ku_y u_roll.
  const Eigen::Vector4d a(m.ku[0] * u[0], -m.ku[1] * u[1], m.ku[2] * u[2], m.ku[3] * u[3]);

  // The previous step's end yaw is this step's start: its sine and cosine are kept, advanced step by step.
  if (!cache.started || s.yaw != cache.yaw.angle) cache.yaw.set(s.yaw);
  cache.started = true;
  const double cy = cache.yaw.c, sy = cache.yaw.s;
  const Vector3d v_air = s.velocity_world - p.wind_world;
  double vbx = cy * v_air.x() + sy * v_air.y();
  double vby = -sy * v_air.x() + cy * v_air.y();
  double dx = 0.0, dy = 0.0, dz = 0.0, dpsi = 0.0;
  const Eigen::Vector4d& k = m.kv;
  vbx = first_order_exact(vbx, a[0], k[0], cache.decay[0], cache.inv_rate[0], cache.gain[0], dt, dx);
  vby = first_order_exact(vby, a[1], k[1], cache.decay[1], cache.inv_rate[1], cache.gain[1], dt, dy);
  const double vz_old = s.velocity_world.z();
  const double vz = first_order_exact(vz_old, a[2], k[2], cache.decay[2], cache.inv_rate[2], cache.gain[2], dt, dz);
  s.yaw_rate = first_order_exact(s.yaw_rate, a[3], k[3], cache.decay[3], cache.inv_rate[3], cache.gain[3], dt, dpsi);

  s.velocity_world.x() = cy * vbx - sy * vby + p.wind_world.x();
  s.velocity_world.y() = sy * vbx + cy * vby + p.wind_world.y();
  s.velocity_world.z() = vz;
  s.position_world.x() += cy * dx - sy * dy + p.wind_world.x() * dt;
  s.position_world.y() += sy * dx + cy * dy + p.wind_world.y() * dt;
  s.position_world.z() += dz;
  s.yaw = wrap_angle(s.yaw + dpsi);

  // Quasi-static thrust: its horizontal part gives the identified acceleration Ku u (Kv v is the aerodynamic
  // damping, not thrust); its vertical part holds the weight plus the vertical acceleration of the step.
  const double az = (vz - vz_old) * cache.inv_dt;
  const Vector3d thrust_world(p.mass * (cy * a[0] - sy * a[1]), p.mass * (sy * a[0] + cy * a[1]),
                              p.mass * (p.gravity + az));
  const double thrust = thrust_world.norm();
  s.thrust = thrust;
  s.thrust_direction_world = thrust > 0.0 ? Vector3d(thrust_world * (1.0 / thrust)) : Vector3d(Vector3d::UnitZ());
  cache.yaw.update(s.yaw);
  if (with_attitude) identified_model_attitude(s.thrust_direction_world, cache.yaw.c, cache.yaw.s, s.roll, s.pitch);
  return thrust > p.max_thrust || thrust_world.z() < 0.0;
}

bool tum_ardrone_model_step(const VehicleParams& p, const AttitudeCommand& command, double dt, VehicleState& s,
                            ModelStepCache& cache) noexcept {
  const TumArdroneModelParams& m = p.tum_ardrone;
  if (dt != cache.dt) cache_rates(cache, Eigen::Vector4d(m.attitude_rate, m.yaw_rate_response, m.drag, m.vertical_rate), dt);
  auto unit = [](double v, double per_unit, double limit) { return std::clamp(v / per_unit, -limit, limit); };
  const double roll_target = m.tilt_per_unit * unit(command.roll, m.tilt_per_unit, m.tilt_command_limit);
  const double pitch_target = m.tilt_per_unit * unit(command.pitch, m.tilt_per_unit, m.tilt_command_limit);
  const double yaw_rate_target = m.yaw_rate_per_unit * unit(command.yaw_rate, m.yaw_rate_per_unit, 1.0);
  // u_z is the command over c8 for a climb and over 2 c8 for a descent, so the target equals the command.
  const double uz_scale = command.vertical_speed < 0.0 ? m.descent_factor * m.vertical_speed_per_unit
                                                       : m.vertical_speed_per_unit;
  const double vz_target = uz_scale * unit(command.vertical_speed, uz_scale, 1.0);

  s.roll = roll_target + (s.roll - roll_target) * cache.decay[0];
  s.pitch = pitch_target + (s.pitch - pitch_target) * cache.decay[0];
  const double r_prev = s.yaw_rate;
  s.yaw_rate = yaw_rate_target + (s.yaw_rate - yaw_rate_target) * cache.decay[1];
  s.yaw = wrap_angle(s.yaw + 0.5 * (r_prev + s.yaw_rate) * dt);

  if (!cache.started) {
    cache.roll.set(s.roll);
    cache.pitch.set(s.pitch);
    cache.yaw.set(s.yaw);
    cache.started = true;
  }
  cache.roll.update(s.roll);
  cache.pitch.update(s.pitch);
  cache.yaw.update(s.yaw);
  const Vector3d n = thrust_direction(cache.roll, cache.pitch, cache.yaw);
  s.thrust_direction_world = n;

  // v_dot = c1 (c2 f - v) on the air-relative horizontal velocity, f = (n_x, n_y); exact with f held.
  const Vector3d v_air = s.velocity_world - p.wind_world;
  double dx = 0.0, dy = 0.0, dz = 0.0;
  const double vx = first_order_exact(v_air.x(), m.drag * m.force_gain * n.x(), m.drag, cache.decay[2], cache.inv_rate[2],
                                      cache.gain[2], dt, dx);
  const double vy = first_order_exact(v_air.y(), m.drag * m.force_gain * n.y(), m.drag, cache.decay[2], cache.inv_rate[2],
                                      cache.gain[2], dt, dy);
  const double vz_old = s.velocity_world.z();
  const double vz = first_order_exact(vz_old, m.vertical_rate * vz_target, m.vertical_rate, cache.decay[3],
                                      cache.inv_rate[3], cache.gain[3], dt, dz);
  s.velocity_world = Vector3d(vx + p.wind_world.x(), vy + p.wind_world.y(), vz);
  s.position_world += Vector3d(dx + p.wind_world.x() * dt, dy + p.wind_world.y() * dt, dz);

  const double az = (vz - vz_old) * cache.inv_dt;
  const double thrust_wanted = p.mass * (p.gravity + az) / (cache.pitch.c * cache.roll.c);
  s.thrust = std::max(0.0, thrust_wanted);
  return thrust_wanted > p.max_thrust || thrust_wanted < 0.0;
}

}  // namespace quadpath
