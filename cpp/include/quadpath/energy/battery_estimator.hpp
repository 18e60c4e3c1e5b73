#pragma once
/// In-flight battery estimator (issue 20, item 2): an extended Kalman filter over the state of charge, the series
/// resistance R0 and the RC polarisation V_1 of the Thevenin pack of battery.hpp, fed the measured terminal voltage
/// and the current (logged, or the electrical power over the measured voltage), and a forecast of the rest of a
/// flight from its estimate: the voltage trace, the landing voltage, and when the cut-off is reached.
///
/// State x = [SOC, R0, V_1] (R0 and V_1 per cell). Over a step dt at current I (zero-order hold):
///   SOC <- SOC - I dt / (3600 Q),  R0 <- R0 (random walk),  V_1 <- a V_1 + R_1 (1 - a) I,  a = e^(-dt/tau_1);
/// measurement V = N_s (OCV(SOC) - R0 I - V_1), linearised at the predicted state (H = N_s [OCV'(SOC), -I, -1]).
/// The capacity, the OCV curve and the RC branch (R_1, tau_1) are the pack's stated parameters (BatteryParams);
/// the second RC branch of BatteryParams is not modelled here (it must be disabled, rc_resistance[1] = 0).
#include <cstddef>
#include <limits>

#include <Eigen/Core>

#include "quadpath/models/battery.hpp"

namespace quadpath {

/// Configuration of a BatteryEstimator: the pack and the filter's noise figures.
struct BatteryEstimatorParams {
  BatteryParams battery{crazyflie2_fw_battery_params()};  ///< The pack (default: the Crazyflie 2.0 firmware-OCV preset).
  double soc_std{0.05};          ///< Prior standard deviation of the SOC read from the resting voltage [0-1].
  double r0_std{0.05};           ///< Prior standard deviation of R0 per cell, its spread between flights [Ohm].
  double rc_voltage_std{0.01};   ///< Prior standard deviation of V_1 per cell [V].
  double soc_random_walk{1e-4};  ///< Process noise of the SOC [1/sqrt(s)].
  double r0_random_walk{1e-3};   ///< Process noise of R0 (it drifts as the cell warms) [Ohm/sqrt(s)].
  double rc_random_walk{1e-3};   ///< Process noise of V_1 [V/sqrt(s)].
  double voltage_noise{0.05};    ///< Standard deviation of one voltage measurement, sensor and load model [V].
  double rest_current{0.0};      ///< Current drawn while the resting voltage is read (avionics, motors off) [A].

  /// Throws std::invalid_argument naming the first bad field ("BatteryEstimatorParams.voltage_noise must be ...").
  void validate() const;
};

/// Outcome of an estimator update.
enum class EstimatorStatus {
  Ok,            ///< Measurement used.
  Empty,         ///< Measurement used; the measured voltage is below the pack's cut-off (N_s cutoff_cell_voltage).
  InvalidInput,  ///< NaN/inf input, dt <= 0 or a voltage <= 0: state unchanged.
};

/// The estimator's state after the last update.
struct BatteryEstimate {
  double time{0.0};          ///< Time integrated since the last reset [s].
  double soc{1.0};           ///< State of charge [0-1].
  double r0{0.0};            ///< Series resistance per cell [Ohm].
  double rc_voltage{0.0};    ///< Polarisation V_1 per cell [V].
  double soc_std{0.0};       ///< Standard deviation of soc [0-1].
  double r0_std{0.0};        ///< Standard deviation of r0 [Ohm].
  double voltage{0.0};       ///< Terminal voltage of the updated state at the last current [V].
  double innovation{0.0};    ///< Measured minus predicted voltage at the last update [V].
  double current{0.0};       ///< Current of the last update [A].
  int updates{0};            ///< Measurements used since the last reset.
  EstimatorStatus status{EstimatorStatus::Ok};
};

/// What a forecast from the present estimate gives for a power profile.
struct BatteryForecast {
  double final_voltage{std::numeric_limits<double>::quiet_NaN()};  ///< Terminal voltage at the profile's end [V]; NaN when empty before.
  double lowest_voltage{std::numeric_limits<double>::quiet_NaN()}; ///< Lowest terminal voltage before the end or the cut-off [V].
  double final_soc{std::numeric_limits<double>::quiet_NaN()};      ///< SOC at the end, or where the cut-off is reached [0-1].
  bool empty{false};         ///< The cut-off is reached (or the pack cannot deliver the power) within the profile.
  double empty_after{std::numeric_limits<double>::infinity()};  ///< Time from now to the cut-off [s]; +inf if not reached.
  double duration{0.0};      ///< Span forecast [s].
  int steps{0};              ///< Steps taken (up to the cut-off).
};

/// The extended Kalman filter of the header comment. Construct / reset once (validate, may throw); updates and
/// forecasts allocate nothing and throw nothing.
class BatteryEstimator {
 public:
  explicit BatteryEstimator(const BatteryEstimatorParams& params = {});

  /// Starts from the pack at rest reading `resting_voltage` [V] while it draws params().rest_current: OCV =
  /// V + N_s (R0 + R_1) I_rest, SOC from the OCV curve, V_1 = R_1 I_rest, R0 the pack's prior. Throws
  /// std::invalid_argument for a voltage that is not finite and > 0.
  void reset_from_rest(double resting_voltage);
  /// Starts from the pack reading `voltage` [V] as it begins to draw `current` [A] after a rest (the first sample of
  /// a take-off): its RC branch not yet charged, so OCV = V + N_s R0 I and V_1 = 0, with V_1's prior standard
  /// deviation widened to R_1 I (the branch may have charged already: the node started in flight); R0 the pack's
  /// prior. Throws std::invalid_argument for a voltage that is not finite and > 0, or a current that is not
  /// finite and >= 0.
  void reset_from_load(double voltage, double current);
  /// Starts from `soc` [0-1], `r0` per cell [Ohm] and `rc_voltage` per cell [V] with the prior's covariance.
  /// Throws std::invalid_argument outside the ranges.
  void reset(double soc, double r0, double rc_voltage = 0.0);

  /// One step of dt [s] at the measured current [A] (positive out of the pack), then the measured voltage [V].
  [[nodiscard]] EstimatorStatus update_current(double dt, double voltage, double current) noexcept;
  /// As update_current, the current being the electrical power drawn [W] over the measured voltage.
  [[nodiscard]] EstimatorStatus update_power(double dt, double voltage, double power) noexcept;
  /// update_power over n samples at a fixed dt (a replay); a sample with a NaN voltage or power is skipped with
  /// its time still integrated at the last good current. Returns the status of the last sample used.
  [[nodiscard]] EstimatorStatus update_power_series(const double* voltage, const double* power, std::size_t n,
                                                    double dt) noexcept;

  /// The pack from the present estimate under `n` powers [W] held for `dt` [s] each: the terminal voltage after
  /// each step into `voltage_out` (if not null; NaN from the cut-off on), and the summary. A non-finite or
  /// negative power, or dt <= 0, gives a forecast of 0 steps.
  [[nodiscard]] BatteryForecast forecast(const double* power, std::size_t n, double dt,
                                         double* voltage_out = nullptr) const noexcept;
  /// Time [s] from now until the cut-off drawing constant `power` [W] (steps of `dt` [s], at most `horizon` [s]);
  /// +inf if not reached within the horizon, NaN for a bad argument.
  [[nodiscard]] double remaining_time(double power, double dt = 0.1, double horizon = 3600.0) const noexcept;

  [[nodiscard]] const BatteryEstimate& estimate() const noexcept { return estimate_; }
  [[nodiscard]] const BatteryEstimatorParams& params() const noexcept { return params_; }
  /// Covariance of [SOC, R0, V_1].
  [[nodiscard]] const Eigen::Matrix3d& covariance() const noexcept { return cov_; }

 private:
  void predict(double dt, double current) noexcept;   // the state over dt at `current` (no measurement)
  void correct(double voltage, double current) noexcept;  // the measurement update

  BatteryEstimatorParams params_;
  BatteryEstimate estimate_;
  Eigen::Matrix3d cov_{Eigen::Matrix3d::Zero()};
  double soc_per_coulomb_{0.0};  // 1 / (3600 Q)
  double cutoff_voltage_{0.0};   // N_s cutoff_cell_voltage [V]
};

}  // namespace quadpath
