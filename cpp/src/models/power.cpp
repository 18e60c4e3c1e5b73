#include "quadpath/models/power.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The shared checks (validation.hpp), bound to this struct's name.
constexpr const char* kOwner = "PowerParams";
[[noreturn]] void bad_field(const char* field, const char* requirement, double value) {
  detail::invalid_field(kOwner, field, requirement, value);
}
void require_positive(const char* field, double v) { detail::require_positive(kOwner, field, v); }
void require_non_negative(const char* field, double v) { detail::require_non_negative(kOwner, field, v); }
void require_efficiency(const char* field, double v) {
  detail::require(std::isfinite(v) && v > 0.0 && v <= 1.0, kOwner, field, "in (0, 1]", v);
}

/// Relative length of a Newton step below which the iterate is accepted without another evaluation: Newton
/// converges quadratically, so the error left after a step of length h is about h^2 f'' / (2 f') ~ h^2 / (2 v)
/// (exact in hover), i.e. below 1e-12 v here.
constexpr double kAcceptedStep = 1e-6;
/// The same for the one Halley step from a warm start (cubic convergence, error ~1.25 h^3 / v^2 in hover on the
/// quartic below): below 1.3e-12 v.
constexpr double kAcceptedHalleyStep = 1e-4;

/// Root of f(v) = v sqrt(ve2 + (va + v)^2) - vh2 on [0, hi] (ve2 = V_e^2): Newton safeguarded by bisection.
/// From a guess close to the root (the previous step's v_i, 1 ms ago in the simulator) one Halley step on the
/// equivalent quartic g(v) = v^2 (ve2 + (va + v)^2) - vh2^2 (no square root, one division) is accepted when
/// shorter than kAcceptedHalleyStep v.
double solve_induced_velocity(double vh2, double va, double ve2, double guess) noexcept {
  if (vh2 <= 0.0) return 0.0;
  if (guess > 0.0) {
    const double v = guess;
    const double w = va + v;
    const double q = ve2 + w * w;
    const double g = v * v * q - vh2 * vh2;
    const double dg = 2.0 * v * (q + v * w);
    const double ddg = 2.0 * (q + v * (4.0 * w + v));
    const double den = 2.0 * dg * dg - g * ddg;
    if (dg > 0.0 && den > 0.0) {
      const double next = v - 2.0 * g * dg / den;
      if (next > 0.0 && std::abs(next - v) <= kAcceptedHalleyStep * v) return next;
    }
  }
  const double vh = std::sqrt(vh2);
  double lo = 0.0;
  double hi = vh + std::max(0.0, -va);  // f(hi) >= 0, f(0) = -vh2 < 0
  // Start from the forward-flight approximation v = vh2 / sqrt(ve^2 + (va + vh)^2) (exact in hover).
  double v;
  if (guess > 0.0) {
    v = guess;
  } else {
    const double w0 = std::max(va, 0.0) + vh;
    v = vh2 / std::max(std::sqrt(ve2 + w0 * w0), 1e-12);
  }
  v = std::clamp(v, lo, hi);
  for (int it = 0; it < 60; ++it) {
    const double w = va + v;
    const double r = std::sqrt(ve2 + w * w);
    const double f = v * r - vh2;
    if (std::abs(f) <= 1e-10 * vh2) break;  // v_i to ~1e-10 relative: far below any modelling error
    if (f < 0.0) lo = v; else hi = v;
    const double df = r + (r > 0.0 ? v * w / r : 0.0);
    double next = df > 0.0 ? v - f / df : lo;
    const bool newton = next > lo && next < hi;
    if (!newton) next = 0.5 * (lo + hi);
    const double step = std::abs(next - v);
    v = next;
    if ((newton && step <= kAcceptedStep * v) || step <= 1e-14 * vh) break;
  }
  return v;
}

}  // namespace

void PowerParams::validate() const {
  if (rotor_count < 1) bad_field("rotor_count", ">= 1", rotor_count);
  require_positive("rotor_radius", rotor_radius);
  require_positive("air_density", air_density);
  if (!std::isfinite(induced_power_factor) || induced_power_factor < 1.0) {
    bad_field("induced_power_factor", "finite and >= 1", induced_power_factor);
  }
  require_non_negative("profile_power_hover", profile_power_hover);
  require_positive("tip_speed", tip_speed);
  require_non_negative("profile_advance_factor", profile_advance_factor);
  require_efficiency("motor_efficiency", motor_efficiency);
  require_efficiency("esc_efficiency", esc_efficiency);
  require_non_negative("avionics_power", avionics_power);
}

PowerParams power_preset(const std::string& name) {
  // The power model follows the airframe, whichever response model flies it.
  if (name == "ardrone2" || name == "ardrone2_identified" || name == "ardrone2_tum") return PowerParams{};
  if (name == "crazyflie2" || name == "crazyflie2_decks") return crazyflie2_power_params();
  throw std::invalid_argument("power preset: unknown name '" + name +
                              "' (known: ardrone2, ardrone2_identified, ardrone2_tum, crazyflie2, crazyflie2_decks)");
}

PowerParams crazyflie2_power_params() {
  // Every figure's source is in the header's doc comment.
  PowerParams p;
  p.rotor_radius = 0.0225;
  p.tip_speed = 18179.0 * 2.0 * kPi / 60.0 * 0.0225;
  p.avionics_power = 0.24 * 4.01;
  p.induced_power_factor = 1.15;
  p.profile_advance_factor = 4.65;
  p.motor_efficiency = 0.300;
  p.esc_efficiency = 1.0;
  p.profile_power_hover = 0.742;
  return p;
}

LevelFlightTrim level_flight_trim(const VehicleParams& vehicle, double speed) noexcept {
  const double drag = horizontal_drag(vehicle, speed);
  const double weight = vehicle.mass * vehicle.gravity;
  return LevelFlightTrim{std::atan2(drag, weight), std::hypot(weight, drag)};
}

PathFlightTrim path_flight_trim(const VehicleParams& vehicle, double speed, double tangential_acceleration,
                                double normal_acceleration, double climb_angle) noexcept {
  // Local frame: x the horizontal tangent, y the horizontal normal, z up; tangent t = (cos c, 0, sin c).
  const double m = vehicle.mass;
  const double c = std::cos(climb_angle), sn = std::sin(climb_angle);
  const double v = std::abs(speed);
  const double fx = m * tangential_acceleration * c + horizontal_drag(vehicle, v * c);
  const double fy = m * normal_acceleration;
  const double fz = m * (tangential_acceleration * sn + vehicle.gravity);
  PathFlightTrim trim;
  trim.thrust = std::sqrt(fx * fx + fy * fy + fz * fz);
  trim.tilt = std::atan2(std::hypot(fx, fy), fz);
  if (trim.thrust > 0.0) {
    trim.axial_airspeed = v * (fx * c + fz * sn) / trim.thrust;
    trim.edgewise_airspeed = std::sqrt(std::max(0.0, v * v - trim.axial_airspeed * trim.axial_airspeed));
  }
  return trim;
}

PowerModel::PowerModel(const PowerParams& params) : params_(params) {
  params_.validate();
  disk_area_ = params_.rotor_count * kPi * params_.rotor_radius * params_.rotor_radius;
  inv_2_rho_a_ = 1.0 / (2.0 * params_.air_density * disk_area_);
  inv_efficiency_ = 1.0 / (params_.motor_efficiency * params_.esc_efficiency);
  inv_tip_speed_sq_ = 1.0 / (params_.tip_speed * params_.tip_speed);
}

// Forced inline into both evaluate()s: the simulator's 1 kHz step calls it.
[[gnu::always_inline]] inline PowerBreakdown PowerModel::evaluate_squared(double thrust, double axial_airspeed,
                                                                           double edgewise_airspeed_sq,
                                                                           double induced_velocity_guess) const noexcept {
  PowerBreakdown b;
  const double vh2 = thrust * inv_2_rho_a_;
  b.induced_velocity = solve_induced_velocity(vh2, axial_airspeed, edgewise_airspeed_sq, induced_velocity_guess);
  b.induced = params_.induced_power_factor * thrust * b.induced_velocity;
  b.parasitic = thrust * axial_airspeed;
  const double mu2 = edgewise_airspeed_sq * inv_tip_speed_sq_;
  b.profile = params_.profile_power_hover * (1.0 + params_.profile_advance_factor * mu2);
  b.shaft = std::max(0.0, b.induced + b.parasitic + b.profile);
  b.electrical = b.shaft * inv_efficiency_ + params_.avionics_power;
  return b;
}

PowerBreakdown PowerModel::evaluate(double thrust, double axial_airspeed, double edgewise_airspeed,
                                   double induced_velocity_guess) const noexcept {
  PowerBreakdown b;
  if (!std::isfinite(thrust) || thrust < 0.0 || !std::isfinite(axial_airspeed) || !std::isfinite(edgewise_airspeed)) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    b.induced_velocity = b.induced = b.parasitic = b.profile = b.shaft = b.electrical = nan;
    return b;
  }
  return evaluate_squared(thrust, axial_airspeed, edgewise_airspeed * edgewise_airspeed, induced_velocity_guess);
}

PowerBreakdown PowerModel::evaluate(double thrust, const Vector3d& thrust_direction_world,
                                   const Vector3d& airspeed_world, double induced_velocity_guess) const noexcept {
  const double va = airspeed_world.dot(thrust_direction_world);
  if (!std::isfinite(thrust) || thrust < 0.0 || !std::isfinite(va)) return evaluate(thrust, va, 0.0);  // NaN fields
  // Only V_e^2 enters the model: no square root for V_e.
  const double ve2 = (airspeed_world - va * thrust_direction_world).squaredNorm();
  if (!std::isfinite(ve2)) return evaluate(thrust, va, ve2);
  return evaluate_squared(thrust, va, ve2, induced_velocity_guess);
}

double PowerModel::electrical_power(double thrust, const Vector3d& thrust_direction_world,
                                    const Vector3d& airspeed_world) const noexcept {
  return evaluate(thrust, thrust_direction_world, airspeed_world).electrical;
}

double PowerModel::level_flight_power_at_tilt(const VehicleParams& vehicle, double speed, double tilt) const noexcept {
  const double v = std::abs(speed);
  const double c = std::cos(tilt);
  if (!(c > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  const double thrust = vehicle.mass * vehicle.gravity / c;
  return evaluate(thrust, v * std::sin(std::abs(tilt)), v * c).electrical;
}

double PowerModel::level_flight_power(const VehicleParams& vehicle, double speed) const noexcept {
  const LevelFlightTrim trim = level_flight_trim(vehicle, speed);
  return level_flight_power_at_tilt(vehicle, speed, trim.tilt);
}

double PowerModel::path_flight_power(const VehicleParams& vehicle, double speed, double tangential_acceleration,
                                     double normal_acceleration, double climb_angle) const noexcept {
  const PathFlightTrim t = path_flight_trim(vehicle, speed, tangential_acceleration, normal_acceleration, climb_angle);
  return evaluate(t.thrust, t.axial_airspeed, t.edgewise_airspeed).electrical;
}

double PowerModel::hover_power(const VehicleParams& vehicle) const noexcept {
  return evaluate(vehicle.mass * vehicle.gravity, 0.0, 0.0).electrical;
}

}  // namespace quadpath
