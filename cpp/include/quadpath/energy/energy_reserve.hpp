#pragma once
/// The energy reserve an onboard loop reports (issue 20, item 2): the in-flight battery estimator
/// (battery_estimator.hpp) fed each battery state as it arrives, and, when asked, what is left:
/// - the time until the cut-off at the mean electrical power drawn so far;
/// - the distance that time covers at the mean speed;
/// - the terminal voltage at the path's end, when the path has one and the vehicle is moving, or the verdict that
///   the cut-off comes first.
/// The forecast holds the mean power (an exponential mean over `mean_time_constant`): it knows nothing of the
/// rest of the path's speed profile, which the planner (quadpath-plan) forecasts before flight.
///
/// Configure once (the constructor validates and may throw); every call after that allocates nothing and throws
/// nothing.
#include <cstdint>
#include <limits>
#include <vector>

#include "quadpath/energy/battery_estimator.hpp"

namespace quadpath {

/// Configuration of an EnergyReserve.
struct EnergyReserveParams {
  BatteryEstimatorParams estimator{};  ///< The pack and the filter (its battery: the vehicle's pack).
  /// Time constant of the mean power and the mean speed the forecast holds [s]; estimate (a few manoeuvres long,
  /// so a turn's peak does not swing the reserve).
  double mean_time_constant{10.0};
  /// A battery state after a longer silence restarts the estimator from its voltage and current [s]; estimate
  /// (the charge drawn during the gap is unknown, the voltage tells it again).
  double max_gap{5.0};
  double forecast_step{1.0};   ///< Step of the forecast [s]; estimate (the pack's slowest dynamics are ~10 s).
  double horizon{3600.0};      ///< Longest forecast [s]: remaining times beyond it are +inf.
  double min_speed{0.1};       ///< Below this mean speed the path's end is not forecast (hovering) [m/s].

  /// Throws std::invalid_argument naming the first bad field ("EnergyReserveParams.max_gap must be ...").
  void validate() const;
};

/// What a battery state did to the reserve.
enum class BatteryInput {
  Used,       ///< The estimator updated.
  Started,    ///< The first state, or the first after a gap longer than max_gap: the estimator (re)started from it.
  Invalid,    ///< Not finite, no current nor power, a voltage <= 0, or a time that did not advance: ignored.
};

/// The reserve after the last forecast. Every figure is NaN until a battery state has been used.
struct ReserveState {
  int64_t states_used{0};      ///< Battery states used (Used or Started).
  int64_t states_invalid{0};   ///< Battery states ignored (Invalid).
  double soc{std::numeric_limits<double>::quiet_NaN()};       ///< Estimated SOC [0-1].
  double soc_std{std::numeric_limits<double>::quiet_NaN()};   ///< Its standard deviation [0-1].
  double r0{std::numeric_limits<double>::quiet_NaN()};        ///< Estimated series resistance per cell [Ohm].
  double voltage{std::numeric_limits<double>::quiet_NaN()};   ///< Last measured terminal voltage [V].
  double power{std::numeric_limits<double>::quiet_NaN()};     ///< Mean electrical power the forecast holds [W].
  double speed{std::numeric_limits<double>::quiet_NaN()};     ///< Mean speed the distance is counted at [m/s].
  /// Time from now until the cut-off at `power` [s]; +inf beyond the horizon; 0 at or below the cut-off.
  double remaining_time{std::numeric_limits<double>::quiet_NaN()};
  double remaining_distance{std::numeric_limits<double>::quiet_NaN()};  ///< remaining_time at `speed` [m].
  /// Time from now to the path's end [s]: as the caller gives it, else the remaining path at `speed`; NaN for a
  /// closed path, or hovering without a time given.
  double time_to_end{std::numeric_limits<double>::quiet_NaN()};
  /// Terminal voltage when the path's end is reached [V]; NaN when time_to_end is NaN or the cut-off comes first.
  double landing_voltage{std::numeric_limits<double>::quiet_NaN()};
  bool empty{false};  ///< The cut-off is reached (measured) or comes before the path's end (forecast).
};

/// The estimator and the forecast of the header comment.
class EnergyReserve {
 public:
  explicit EnergyReserve(const EnergyReserveParams& params = {});

  /// A battery state at `time` [s, any monotonic clock]: terminal `voltage` [V], discharge `current` [A]
  /// (NaN: unknown) and electrical `power` [W] (NaN: unknown; used for the current when it is unknown).
  BatteryInput on_battery(double time, double voltage, double current, double power) noexcept;
  /// The vehicle's speed [m/s] at `time` [s] (the mean the distance is counted at); non-finite input is ignored.
  void on_speed(double time, double speed) noexcept;
  /// Forecasts from the present estimate and returns the reserve. The path's end is `time_to_end` [s] away when
  /// the caller knows it (the speed profile over the rest of the path: SpeedProfile::time_to_end); otherwise
  /// (NaN) `remaining_path` [m] at the mean speed, when moving. +inf or NaN for both: a closed path, or none.
  const ReserveState& forecast(double remaining_path,
                               double time_to_end = std::numeric_limits<double>::quiet_NaN()) noexcept;

  [[nodiscard]] const ReserveState& state() const noexcept { return state_; }
  [[nodiscard]] const BatteryEstimator& estimator() const noexcept { return estimator_; }
  [[nodiscard]] const EnergyReserveParams& params() const noexcept { return params_; }

 private:
  static double blend(double mean, double value, double dt, double tau) noexcept;

  EnergyReserveParams params_;
  BatteryEstimator estimator_;
  ReserveState state_;
  std::vector<double> power_profile_;  // forecast input, sized once (horizon / step)
  double last_battery_time_{std::numeric_limits<double>::quiet_NaN()};
  double last_speed_time_{std::numeric_limits<double>::quiet_NaN()};
  double cutoff_voltage_{0.0};
};

}  // namespace quadpath
