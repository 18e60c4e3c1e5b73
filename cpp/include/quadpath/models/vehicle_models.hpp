#pragma once
/// Identified response models of the AR.Drone, offered beside the rigid-body model of vehicle.hpp and selected
/// by VehicleParams::model. Both take the AR.Drone SDK's commands, normalised to u in [-1, 1]
/// (pitch, roll, vertical speed, yaw rate); a Vehicle converts its physical AttitudeCommand to u with the
/// model's `*_per_unit` scales, as the SDK scales u by its own settings (euler_angle_max, control_vz_max,
/// control_yaw).
///
/// - VehicleModel::Identified: Santana, Brandão, Sarcinelli-Filho and Carelli, "A trajectory tracking and 3D
///   positioning controller for the AR.Drone quadrotor", ICUAS 2014 -- the group of the paper (Gandolfo et al.
///   2017) identifying the same vehicle: a first-order velocity response per axis in the body (yaw) frame,
///   v_dot_b = Ku u - Kv v_b (models.md section 2). No attitude state: the tilt and thrust are the quasi-static
///   ones that give the identified acceleration (for the power model).
/// - VehicleModel::TumArdrone: the prediction model of tum_ardrone's EKF (Engel, Sturm and Cremers,
///   DroneKalmanFilter.cpp, constants c1..c8): first-order roll/pitch toward 35 deg x clamp(u, +-0.5), yaw rate
///   toward 25 deg/s x u, horizontal velocity v_dot = c1 (c2 f - v) with f the horizontal projection of the body
///   z axis, vertical velocity v_z_dot = c7 (c8 u_z (2 if u_z < 0) - v_z) (models.md section 2).
///
/// Frames as in vehicle.hpp: world ENU z up, body = yaw frame FLU; positive pitch accelerates toward +x_body,
/// positive roll toward -y_body.

#include <cmath>

#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"

namespace quadpath {

struct VehicleParams;
struct VehicleState;
struct AttitudeCommand;

/// Which response a Vehicle integrates.
enum class VehicleModel {
  RigidBody,   ///< Thrust, linear + quadratic drag and first-order onboard loops (vehicle.hpp); the default.
  Identified,  ///< Santana et al., ICUAS 2014 (the paper's group): v_dot_b = Ku u - Kv v_b.
  TumArdrone,  ///< tum_ardrone's EKF prediction model (Engel et al.).
};

/// Coefficients of the identified model of Santana, Brandão, Sarcinelli-Filho and Carelli (ICUAS 2014),
/// models.md section 2: per axis (x_b, y_b, z, psi), d/dt v = ku u - kv v with u the normalised command.
struct IdentifiedModelParams {
  /// Ku = diag(4.72, 6.23, 2.65, 2.38) [m/s^2, m/s^2, m/s^2, rad/s^2 per unit command]; models.md section 2 [S].
  Eigen::Vector4d ku{4.72, 6.23, 2.65, 2.38};
  /// Kv = diag(0.28, 0.53, 2.58, 1.52) [1/s]; models.md section 2 [S].
  Eigen::Vector4d kv{0.28, 0.53, 2.58, 1.52};
  /// Physical command that u = 1 stands for: pitch [rad], roll [rad], vertical speed [m/s], yaw rate [rad/s].
  /// Derived [E], not published with the model: pitch/roll = Ku / g (0.481 / 0.635 rad: a small tilt theta then
  /// accelerates at g theta from rest, as a thrust tilted by theta does); vertical speed / yaw rate = Ku / Kv
  /// (1.027 m/s, 1.566 rad/s: the steady state of a held command equals the command, as the SDK's onboard
  /// vertical-speed and yaw-rate loops do). g = 9.81 m/s^2.
  Eigen::Vector4d command_per_unit{4.72 / 9.81, 6.23 / 9.81, 2.65 / 2.58, 2.38 / 1.52};

  /// Throws std::invalid_argument naming the first bad field (non-finite, ku or command_per_unit <= 0, kv < 0).
  void validate() const;
};

/// Constants of tum_ardrone's prediction model (DroneKalmanFilter.cpp: c1 = 0.58, c2 = 17.8, c3 = 10, c4 = 35,
/// c5 = 10, c6 = 25, c7 = 1.4, c8 = 1.0; models.md section 2 [S]), in SI units.
struct TumArdroneModelParams {
  double drag{0.58};                       ///< c1: horizontal velocity response (linear drag) [1/s].
  double force_gain{17.8};                 ///< c2: steady speed per unit horizontal thrust projection [m/s] (c1 c2 ~ g).
  double attitude_rate{10.0};              ///< c3: roll/pitch response [1/s].
  double tilt_per_unit{35.0 * 3.14159265358979323846 / 180.0};  ///< c4: roll/pitch target per unit command [rad] (35 deg).
  double tilt_command_limit{0.5};          ///< |u| clamp on roll/pitch before c4 (tum clamps to +-0.5: 17.5 deg) [-].
  double yaw_rate_response{10.0};          ///< c5: yaw-rate response [1/s].
  double yaw_rate_per_unit{25.0 * 3.14159265358979323846 / 180.0};  ///< c6: yaw-rate target per unit command [rad/s] (25 deg/s).
  double vertical_rate{1.4};               ///< c7: vertical velocity response [1/s].
  double vertical_speed_per_unit{1.0};     ///< c8: climb-speed target per unit command [m/s].
  double descent_factor{2.0};              ///< Descent target = descent_factor x c8 x u for u < 0 (tum_ardrone) [-].

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// sin and cos of an angle that moves by small steps, advanced by the angle-addition formulas with the Taylor
/// series of the step (exactly recomputed every 256 updates or on any jump > 5 mrad): the 1 kHz step's attitude
/// and yaw without a libm call per step. Agrees with std::sin / std::cos to a few ulp.
struct IncrementalSinCos {
  double angle{0.0};  ///< The angle [rad].
  double s{0.0};      ///< sin(angle) [-].
  double c{1.0};      ///< cos(angle) [-].
  int updates{0};     ///< Incremental updates since the last exact evaluation.

  /// Exact: std::sin / std::cos of a.
  void set(double a) noexcept {
    angle = a;
    s = std::sin(a);
    c = std::cos(a);
    updates = 0;
  }
  /// Moves to angle a: incrementally when the change is small, else exactly. (Forced inline: three calls per
  /// 1 kHz step, which GCC would otherwise keep out of line.)
  [[gnu::always_inline]] void update(double a) noexcept {
    const double d = a - angle;
    if (d == 0.0) return;
    if (std::abs(d) > 5e-3 || ++updates >= 256) {
      set(a);
      return;
    }
    // Taylor series of sin d and cos d to d^5 / d^4 (Horner, constant multipliers): for |d| <= 5 mrad the
    // truncation, d^7 / 5040 < 2e-20 and d^6 / 720 < 3e-17, is below half an ulp of each.
    const double d2 = d * d;
    const double sd = d * (1.0 + d2 * (-1.0 / 6.0 + d2 * (1.0 / 120.0)));
    const double cd = 1.0 + d2 * (-0.5 + d2 * (1.0 / 24.0));
    const double s_new = s * cd + c * sd;
    c = c * cd - s * sd;
    s = s_new;
    angle = a;
  }
};

/// World direction of the body z axis (the thrust's) of roll, pitch and yaw given by their sines and cosines
/// (ZYX Euler angles, vehicle.hpp's convention) [-].
inline Vector3d thrust_direction(const IncrementalSinCos& roll, const IncrementalSinCos& pitch,
                                 const IncrementalSinCos& yaw) noexcept {
  const double sr = roll.s, cr = roll.c;
  const double sp = pitch.s, cp = pitch.c;
  const double sy = yaw.s, cy = yaw.c;
  return Vector3d(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr);
}

/// Per-dt factors of a model's first-order responses (recomputed only when dt changes) and the running sines and
/// cosines of its angles.
struct ModelStepCache {
  double dt{-1.0};                                       ///< dt of the cached factors [s] (< 0: none yet).
  double inv_dt{0.0};                                    ///< 1 / dt [1/s].
  Eigen::Vector4d decay{Eigen::Vector4d::Zero()};        ///< exp(-k_i dt) of the model's four responses [-].
  Eigen::Vector4d inv_rate{Eigen::Vector4d::Zero()};     ///< 1 / k_i (0 where k_i = 0) [s].
  Eigen::Vector4d gain{Eigen::Vector4d::Zero()};         ///< (1 - exp(-k_i dt)) / k_i (dt where k_i = 0) [s].
  Eigen::Vector4d inv_command_per_unit{Eigen::Vector4d::Zero()};  ///< 1 / command_per_unit (Identified) [-].
  IncrementalSinCos yaw{};    ///< Of the yaw the last step ended at.
  IncrementalSinCos roll{};   ///< Of the roll the last step ended at (TumArdrone).
  IncrementalSinCos pitch{};  ///< Of the pitch the last step ended at (TumArdrone).
  bool started{false};        ///< The angles above hold the state's (false until the first step).
};

/// Roll and pitch [rad] of the identified model's quasi-static thrust direction n (unit, world) seen in the yaw
/// frame of yaw psi (cos, sin given): n_b = (sin(pitch) cos(roll), -sin(roll), cos(pitch) cos(roll)).
void identified_model_attitude(const Vector3d& n, double cos_yaw, double sin_yaw, double& roll, double& pitch) noexcept;

/// One step of the identified model (Santana et al. 2014) over dt [s] with the command held: exact exponential
/// step of each axis in the body (yaw) frame at the step's starting yaw, then rotated into the world frame.
/// Kv acts on the air-relative velocity in x_b, y_b (aerodynamic damping) and on the ground velocity in z and psi.
/// Sets velocity, position, yaw, yaw rate and the quasi-static roll, pitch, thrust and thrust direction; returns
/// true when that thrust exceeds params.max_thrust (reported, not clamped: the identified model is linear).
/// Inputs are finite and dt > 0 (checked by Vehicle::step). Allocates nothing.
[[nodiscard]] bool identified_model_step(const VehicleParams& params, const AttitudeCommand& command, double dt,
                                         VehicleState& state, ModelStepCache& cache) noexcept;
/// The same; with_attitude = false leaves state.roll and state.pitch unset, for a caller that computes them with
/// identified_model_attitude() only when they are read (a Vehicle does: two inverse trigonometric calls per step).
[[nodiscard]] bool identified_model_step(const VehicleParams& params, const AttitudeCommand& command, double dt,
                                         VehicleState& state, ModelStepCache& cache, bool with_attitude) noexcept;

/// One step of the tum_ardrone model over dt [s] with the command held: exact first-order steps of roll, pitch
/// and yaw rate, then of the horizontal and vertical velocities with the new attitude (semi-implicit, as the
/// rigid-body model). The thrust is the quasi-static one holding the vertical acceleration along the tilted body
/// z axis. Returns true when it exceeds params.max_thrust (reported, not clamped). Allocates nothing.
[[nodiscard]] bool tum_ardrone_model_step(const VehicleParams& params, const AttitudeCommand& command, double dt,
                                          VehicleState& state, ModelStepCache& cache) noexcept;

/// The normalised command u = [pitch, roll, vertical speed, yaw rate] / command_per_unit of the identified
/// model, each clamped to [-1, 1] (the SDK's range).
[[nodiscard]] Eigen::Vector4d identified_model_command(const IdentifiedModelParams& params,
                                                       const AttitudeCommand& command) noexcept;

}  // namespace quadpath
