#pragma once
/// Translational rigid-body dynamics of a multirotor flown through its onboard attitude loops: thrust follows
/// the tilt (Fig. 1 of Gandolfo et al. 2017: a faster flight tilts more and needs more thrust), linear rotor
/// drag plus quadratic body drag, first-order responses of the onboard pitch/roll, vertical-speed and yaw-rate
/// loops, tilt / rate / thrust limits, optional constant wind and velocity-sensor noise.
///
/// VehicleParams::model selects this rigid-body response (the default) or one of the identified AR.Drone models
/// of vehicle_models.hpp (Santana et al. ICUAS 2014; tum_ardrone).
///
/// Frames: world x-y-z with z up (the paper's frame, z = altitude); body x forward, y left, z up (FLU);
/// attitude as Z-Y-X Euler angles (yaw psi, pitch theta, roll phi). Positive pitch tilts the thrust toward
/// +x_body (accelerates forward); positive roll tilts it toward -y_body (accelerates to the right).
#include <cstdint>
#include <random>
#include <string>

#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"
#include "quadpath/models/vehicle_models.hpp"

namespace quadpath {

/// Commands accepted by the onboard (low-level) loops of an AR.Drone-like vehicle, models.md section 2.
struct AttitudeCommand {
  double roll{0.0};            ///< Roll angle command phi_c [rad] (positive: accelerate toward -y_body).
  double pitch{0.0};           ///< Pitch angle command theta_c [rad] (positive: accelerate toward +x_body).
  double vertical_speed{0.0};  ///< Vertical speed command v_azc, world z [m/s].
  double yaw_rate{0.0};        ///< Yaw rate command w_azc [rad/s].
};

/// Physical and onboard-loop parameters of a multirotor. Plain values; validate() checks them once.
struct VehicleParams {
  double mass{0.380};                   ///< Take-off mass [kg]; AR.Drone 2.0 outdoor hull, models.md section 2 (Paparazzi AR_Drone2.xml).
  double gravity{9.81};                 ///< Gravitational acceleration [m/s^2] (standard value).
  double air_density{1.225};            ///< Air density rho [kg/m^3] (ISA sea level, standard value).
  double rotor_drag{0.58};              ///< Linear (rotor) drag coefficient per unit mass on horizontal airspeed [1/s]; tum_ardrone model, models.md section 2.
  double body_drag_area{0.0151};        ///< Body drag area Cd*A [m^2]; Paparazzi JSBSim model, models.md section 2.
  double max_thrust{6.24};              ///< Total maximum thrust [N]; 4 x 1.56 N, Paparazzi simple_ardrone2.xml, models.md section 2.
  double attitude_time_constant{0.1};   ///< First-order time constant of the onboard pitch/roll loops [s]; tum_ardrone (10 1/s), models.md section 2.
  double max_tilt{0.25};                ///< Limit on |pitch| and |roll| commands [rad]; AR.Drone SDK default 0.21-0.25 rad (max setting 0.52), models.md section 2.
  double max_tilt_rate{3.5};            ///< Limit on the pitch/roll rate [rad/s]; estimate (35 deg step in 0.1 s, tum_ardrone), models.md section 2.
  double vertical_time_constant{0.7};   ///< First-order time constant of the onboard vertical-speed loop [s]; tum_ardrone (1.4 1/s), models.md section 2.
  double max_vertical_speed{2.0};       ///< Limit on |vertical speed command| [m/s]; AR.Drone SDK, models.md section 2.
  double yaw_time_constant{0.1};        ///< First-order time constant of the onboard yaw-rate loop [s]; tum_ardrone (10 1/s), models.md section 2.
  double max_yaw_rate{1.75};            ///< Limit on |yaw rate command| [rad/s]; estimate (AR.Drone SDK default ~100 deg/s).
  Vector3d wind_world{Vector3d::Zero()};  ///< Constant wind velocity, world frame [m/s].
  double velocity_noise_std{0.0};       ///< Std. dev. of white noise on the measured body velocities [m/s] (0 = exact; off by default).
  std::uint64_t seed{1};                ///< Seed of the velocity-noise generator.
  /// Which response step() integrates (vehicle_models.hpp). RigidBody uses the fields above; Identified and
  /// TumArdrone use their coefficients below plus mass, gravity, max_thrust (reported only), the command limits
  /// and the wind.
  VehicleModel model{VehicleModel::RigidBody};
  IdentifiedModelParams identified{};   ///< Santana et al. ICUAS 2014 coefficients (model == Identified), models.md section 2.
  TumArdroneModelParams tum_ardrone{};  ///< tum_ardrone coefficients (model == TumArdrone), models.md section 2.

  /// Throws std::invalid_argument naming the first bad field (non-finite, non-positive where required, ...).
  void validate() const;
};

/// Preset parameters by name. The AR.Drone 2.0 (0.38 kg outdoor hull, models.md section 2): "ardrone2" (the
/// rigid-body model), "ardrone2_identified" (Santana et al. ICUAS 2014, the paper's group) and "ardrone2_tum"
/// (tum_ardrone's model). The Bitcraze Crazyflie 2.0 (rigid-body model, crazyflie2_params()): "crazyflie2" (27 g
/// bare) and "crazyflie2_decks" (33 g: the shared real flights' deck-loaded estimate). Throws
/// std::invalid_argument for an unknown name.
[[nodiscard]] VehicleParams vehicle_preset(const std::string& name);

/// Take-off mass of the Crazyflie 2.0 as flown in the shared real flights (shared/samples/crazyflie, MANIFEST.md):
/// 27 g bare (Bitcraze datasheet) plus the Multi-ranger, Qi 1.2 and Loco Positioning decks, about 2 g each [kg].
/// An estimate [E]: the dataset does not give the flown mass. Stated, not fitted: the battery calibration on those
/// flights (calibration/calibrate_crazyflie.py) is made at this mass, and its hover power scales as mass^1.5.
inline constexpr double kCrazyflie2DeckMass = 0.033;

/// The Bitcraze Crazyflie 2.0 (the "crazyflie2" preset), rigid-body model:
/// - mass 0.027 kg: the Crazyflie 2.0 datasheet's take-off weight (27 g; 92 mm motor to motor, 42 g maximum
///   take-off weight) [S];
/// - max_thrust 0.568 N: 57.9 g, the largest total thrust of Bitcraze's thrust-stand table (2015, 93.75 % PWM,
///   crazyflie-firmware docs/functional-areas/pwm-to-thrust.md) [S];
/// - rotor_drag 0.3 1/s, body_drag_area 0.002 m^2 [E] (the shared flights fly below 1.5 m/s, where drag power is
///   under 1 % of hover);
/// - onboard loops [E]: attitude time constant 0.05 s, tilt limit 0.35 rad (20 deg), tilt rate 10 rad/s, vertical
///   time constant 0.3 s and speed 1 m/s, yaw time constant 0.1 s and rate 3 rad/s.
/// VehicleParams holds no inertia (the attitude is a first-order loop); Förster's identified inertia
/// (Förster 2015, ETH BSc thesis "System Identification of the Crazyflie 2.0 Nano Quadrocopter", as
/// crazyflie-firmware's physical_constants.c carries it: 16.6e-6, 16.6e-6, 29.3e-6 kg m^2) is not used.
[[nodiscard]] VehicleParams crazyflie2_params();

/// Drag force opposing steady level flight along x_body at horizontal airspeed `speed` [m/s], by model [N]:
/// RigidBody m k_d V + 0.5 rho CdA V^2; Identified m Kv_x V; TumArdrone m c1 V.
[[nodiscard]] double horizontal_drag(const VehicleParams& params, double speed) noexcept;

/// The AR.Drone 2.0 preset (the defaults of VehicleParams).
[[nodiscard]] inline VehicleParams ardrone2_params() { return VehicleParams{}; }

/// Full state of the simulated vehicle.
struct VehicleState {
  double time{0.0};                              ///< Simulated time [s].
  Vector3d position_world{Vector3d::Zero()};     ///< Position [m].
  Vector3d velocity_world{Vector3d::Zero()};     ///< Ground velocity, world frame [m/s].
  double roll{0.0};                              ///< Roll phi [rad].
  double pitch{0.0};                             ///< Pitch theta [rad].
  double yaw{0.0};                               ///< Yaw psi, wrapped to (-pi, pi] [rad].
  double yaw_rate{0.0};                          ///< Yaw rate w_az [rad/s].
  double thrust{0.0};                            ///< Total thrust T along body z [N].
  Vector3d thrust_direction_world{Vector3d::UnitZ()};  ///< Unit vector of the thrust (body z) in the world frame.
  Vector3d airspeed_world{Vector3d::Zero()};     ///< Air-relative velocity (ground velocity minus wind) [m/s].
  bool thrust_saturated{false};                  ///< The vertical loop asked for more than max_thrust (or < 0) this step.
  bool on_ground{false};                         ///< Resting on z = 0.
};

/// Result of Vehicle::step.
enum class VehicleStatus {
  Ok,                ///< Stepped normally.
  ThrustSaturated,   ///< Stepped, but the thrust was clamped to [0, max_thrust] (altitude cannot be held).
  InvalidCommand,    ///< NaN/inf command or dt <= 0: state unchanged.
};

/// The vehicle dynamics, integrated one fixed step at a time. Construct (validates, may throw); step()
/// allocates nothing and throws nothing.
class Vehicle {
 public:
  explicit Vehicle(const VehicleParams& params = {}, const VehicleState& initial = {});

  /// Advances by dt [s] under a low-level command (clamped to the tilt / vertical-speed / yaw-rate limits).
  /// Attitude and yaw rate: exact first-order step toward the command (rate-limited); vertical loop:
  /// thrust T = m (g + (v_zc - v_z)/tau_z) / (cos phi cos theta), clamped; translation: semi-implicit Euler of
  /// m a = T n - m g e_z - m k_d v_air,xy - 0.5 rho CdA |v_air| v_air.
  [[nodiscard]] VehicleStatus step(const AttitudeCommand& command, double dt) noexcept;

  /// Current state.
  [[nodiscard]] const VehicleState& state() const noexcept {
    if (attitude_stale_) resolve_attitude();
    return state_;
  }
  /// The current state without bringing the Identified model's roll and pitch up to date (computed from the
  /// thrust direction when state() is read; two inverse trigonometric calls): for a per-step reader of the
  /// position, velocities, yaw, thrust and airspeed only, such as the simulator's 1 kHz loop. roll and pitch
  /// may be those of an earlier step; every other field is current.
  [[nodiscard]] const VehicleState& motion_state() const noexcept { return state_; }
  /// Pose x = [x, y, z, psi] for the controller, eq. (1) [m, rad].
  [[nodiscard]] Vector4d pose() const noexcept;
  /// True body velocity u = [v_ax, v_ay, v_az, w_az] (v_ax, v_ay in the yaw frame, as eq. (1)) [m/s, rad/s].
  [[nodiscard]] Vector4d velocity_body() const noexcept;
  /// Measured body velocity: velocity_body() plus the configured sensor noise (drawn once per step) [m/s, rad/s].
  /// Without noise it is computed on the first call after a step (not thread-safe against a concurrent step).
  [[nodiscard]] const Vector4d& measured_velocity_body() const noexcept;
  /// Steady level-flight tilt for a horizontal airspeed [rad]: tan(alpha) = D / (m g) with this vehicle's drag.
  [[nodiscard]] double steady_tilt(double speed) const noexcept;
  /// Total drag force magnitude at a horizontal airspeed [N]: horizontal_drag() of this vehicle's model.
  [[nodiscard]] double drag_force(double speed) const noexcept;

  /// Puts the vehicle in `initial` (thrust set to hover when it is zero and the vehicle is airborne).
  void reset(const VehicleState& initial) noexcept;
  /// Hover at `pose` = [x, y, z, psi], at rest, thrust = m g.
  void reset_hover(const Vector4d& pose) noexcept;

  [[nodiscard]] const VehicleParams& params() const noexcept { return params_; }

 private:
  void update_measurement() noexcept;
  /// step() of the Identified / TumArdrone models (command already clamped to the limits).
  VehicleStatus step_response_model(const AttitudeCommand& command, double dt) noexcept;
  /// Common end of a step: ground contact, airspeed, time, measurement, status.
  VehicleStatus finish_step(double dt) noexcept;

  /// The Identified model's roll and pitch, computed from the thrust direction when first read after a step.
  void resolve_attitude() const noexcept;

  VehicleParams params_;
  // mutable: the Identified model's roll and pitch are filled in when read (state()); not thread-safe against a
  // concurrent step, as measured_ below.
  mutable VehicleState state_;
  mutable bool attitude_stale_{false};
  mutable Vector4d measured_{Vector4d::Zero()};
  mutable bool measured_stale_{false};  // measured_ is to be recomputed (no noise: computed when read)
  IncrementalSinCos roll_sc_, pitch_sc_, yaw_sc_;  // of the state's angles (rigid body: saves three sincos a step)
  double inv_mass_{0.0};          // 1 / mass
  double inv_vertical_time_constant_{0.0};  // 1 / vertical_time_constant
  double body_drag_per_mass_{0.0};  // 0.5 rho CdA / mass
  double cached_dt_{-1.0};       // dt of the cached first-order factors below
  double attitude_factor_{0.0};  // 1 - exp(-dt / tau_attitude)
  double yaw_factor_{0.0};       // 1 - exp(-dt / tau_yaw)
  ModelStepCache model_cache_{};  // factors of the Identified / TumArdrone responses
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
};

}  // namespace quadpath
