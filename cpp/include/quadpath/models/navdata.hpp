#pragma once
/// Navdata-like measurement of an AR.Drone: the body velocities, altitude and yaw that the paper's controller
/// received over WiFi (Section V, Fig. 3 of Gandolfo et al. 2017), from which it dead-reckoned its position
/// (dead_reckoning.hpp). Each sample is taken from the simulated vehicle's true state at `rate`, corrupted by a
/// per-flight scale error and bias, white noise, a yaw offset and drift, quantised to the navdata's units, and
/// delivered `latency` later. Every random draw comes from `seed`: a flight is reproducible, and its per-flight
/// draws (bias, scale, yaw offset and drift) are made again at each reset.
///
/// Magnitudes: the units and the rate are sourced (cvdrone, the paper's proxy, and tum_ardrone); the noise,
/// bias, scale and yaw figures are not published for the paper's vehicle and default to 0 here (exact
/// measurement); the paper's set-up (simulation_setup.hpp) sets estimates, each labelled there.
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"
#include "quadpath/models/vehicle.hpp"

namespace quadpath {

/// Parameters of the navdata measurement. Plain values; validate() checks them once.
struct NavdataParams {
  /// Off: SimulatedVehicle feeds its adaptation stage Vehicle::measured_velocity_body() (the behaviour without
  /// navdata) and no dead reckoning is possible.
  bool enabled{false};
  /// Samples reaching the controller PC [Hz]. cvdrone (the paper's proxy, footnote 2) asks for the full navdata
  /// (general:navdata_demo FALSE, 200 Hz) and reads one packet per 10 ms loop: <= 100 Hz [S: cvdrone navdata.cpp].
  double rate{100.0};
  /// Transport delay of each sample to the PC [s]: 40 ms, tum_ardrone's assumed navdata delay (delayXYZ,
  /// DroneKalmanFilter.cpp) [S].
  double latency{0.04};
  /// Quantisation of the body velocities [m/s]: navdata carries them in mm/s (ardrone_autonomy Navdata.msg;
  /// cvdrone scales by 0.001) [S: the unit; the sensor's own resolution is not published].
  double velocity_resolution{0.001};
  double velocity_noise_std{0.0};   ///< White noise on each body velocity, per sample [m/s].
  double velocity_bias_std{0.0};    ///< Std. dev. of the per-flight constant bias of v_ax and v_ay (body) [m/s].
  double velocity_scale_std{0.0};   ///< Std. dev. of the per-flight scale error of v_ax and v_ay [-] (1 + s).
  double altitude_resolution{0.001};  ///< Quantisation of the altitude [m]: navdata altitude in mm (int32; cvdrone x 0.001) [S].
  double altitude_noise_std{0.0};   ///< White noise on the altitude, per sample [m].
  /// Quantisation of the yaw [rad]: navdata psi in millidegrees (cvdrone x 0.001 deg) [S].
  double yaw_resolution{1e-3 * 3.14159265358979323846 / 180.0};
  double yaw_noise_std{0.0};        ///< White noise on the yaw, per sample [rad].
  double yaw_offset_std{0.0};       ///< Std. dev. of the per-flight constant yaw offset [rad].
  double yaw_drift_std{0.0};        ///< Std. dev. of the per-flight yaw drift rate [rad/s].
  std::uint64_t seed{1};            ///< Seed of every draw (per-flight and per-sample).

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// One navdata sample as the PC receives it.
struct NavdataSample {
  long sequence{-1};                          ///< Index k of its due time (reset + k / rate); increasing (-1: none yet).
  double time{0.0};                           ///< When it was taken on the vehicle [s].
  double arrival{0.0};                        ///< When it reaches the PC, time + latency [s].
  Vector3d velocity_body{Vector3d::Zero()};   ///< [v_ax, v_ay, v_az]: ground velocity in the yaw frame [m/s].
  double yaw_rate{0.0};                       ///< w_az, the true yaw rate quantised like the yaw [rad/s].
  double altitude{0.0};                       ///< z [m].
  double yaw{0.0};                            ///< psi, wrapped to (-pi, pi] [rad].
};

/// The sensor. Construct (validates and allocates the latency buffer; may throw), reset() at the start of each
/// flight, update() after each vehicle step: allocates nothing, throws nothing.
class NavdataSensor {
 public:
  explicit NavdataSensor(const NavdataParams& params = {});

  /// Starts a flight at `truth`: draws the per-flight errors again from the seed, empties the buffer and
  /// delivers a first sample of `truth` at once (the PC has navdata before the flight starts).
  void reset(const VehicleState& truth) noexcept;
  /// Takes a sample of `truth` when one is due (every 1 / rate from the reset, at the first step at or after the
  /// due time) and delivers those whose arrival time has come. Returns how many were delivered.
  int update(const VehicleState& truth) noexcept;
  /// The most recent delivered sample.
  [[nodiscard]] const NavdataSample& latest() const noexcept { return latest_; }

  /// Per-flight draws of the current flight: bias of v_ax, v_ay [m/s], scale error [-], yaw offset [rad],
  /// yaw drift rate [rad/s].
  [[nodiscard]] const Eigen::Vector2d& velocity_bias() const noexcept { return bias_; }
  [[nodiscard]] double velocity_scale_error() const noexcept { return scale_; }
  [[nodiscard]] double yaw_offset() const noexcept { return yaw_offset_; }
  [[nodiscard]] double yaw_drift() const noexcept { return yaw_drift_; }
  [[nodiscard]] const NavdataParams& params() const noexcept { return params_; }

 private:
  NavdataSample measure(const VehicleState& truth) noexcept;
  double quantise(double value, double resolution) const noexcept;

  NavdataParams params_;
  std::vector<NavdataSample> buffer_;  // samples in flight to the PC (ring, allocated once)
  std::size_t head_{0}, count_{0};
  NavdataSample latest_{};
  long next_sequence_{0};
  double start_time_{0.0};
  double period_{0.01};
  Eigen::Vector2d bias_{Eigen::Vector2d::Zero()};
  double scale_{0.0};
  double yaw_offset_{0.0};
  double yaw_drift_{0.0};
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace quadpath
