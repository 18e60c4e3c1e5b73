#include "quadpath/energy/energy_reserve.hpp"

#include <algorithm>
#include <cmath>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr const char* kOwner = "EnergyReserveParams";
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

void EnergyReserveParams::validate() const {
  estimator.validate();
  detail::require_positive(kOwner, "mean_time_constant", mean_time_constant, " [s]");
  detail::require_positive(kOwner, "max_gap", max_gap, " [s]");
  detail::require_positive(kOwner, "forecast_step", forecast_step, " [s]");
  detail::require_positive(kOwner, "horizon", horizon, " [s]");
  detail::require(horizon / forecast_step <= 1e6, kOwner, "horizon", "at most 1e6 forecast steps", horizon);
  detail::require_non_negative(kOwner, "min_speed", min_speed, " [m/s]");
}

EnergyReserve::EnergyReserve(const EnergyReserveParams& params)
    : params_((params.validate(), params)), estimator_(params.estimator) {
  power_profile_.assign(static_cast<std::size_t>(std::ceil(params_.horizon / params_.forecast_step)), 0.0);
  cutoff_voltage_ = params_.estimator.battery.series_cells * params_.estimator.battery.cutoff_cell_voltage;
}

double EnergyReserve::blend(double mean, double value, double dt, double tau) noexcept {
  if (!std::isfinite(mean)) return value;
  const double a = 1.0 - std::exp(-dt / tau);
  return mean + a * (value - mean);
}

BatteryInput EnergyReserve::on_battery(double time, double voltage, double current, double power) noexcept {
  if (!std::isfinite(time) || !std::isfinite(voltage) || voltage <= 0.0) {
    ++state_.states_invalid;
    return BatteryInput::Invalid;
  }
  if (!std::isfinite(current)) current = std::isfinite(power) ? power / voltage : kNaN;
  if (!std::isfinite(current) || current < 0.0) {
    ++state_.states_invalid;
    return BatteryInput::Invalid;
  }
  const double dt = time - last_battery_time_;  // NaN for the first state
  if (std::isfinite(dt) && dt <= 0.0) {
    ++state_.states_invalid;
    return BatteryInput::Invalid;
  }
  BatteryInput result = BatteryInput::Used;
  if (!std::isfinite(dt) || dt > params_.max_gap) {
    // The inputs were checked above, so the reset cannot throw.
    estimator_.reset_from_load(voltage, current);
    state_.power = kNaN;
    result = BatteryInput::Started;
  } else {
    (void)estimator_.update_current(dt, voltage, current);
  }
  last_battery_time_ = time;
  state_.power = result == BatteryInput::Started ? voltage * current
                                                 : blend(state_.power, voltage * current, dt, params_.mean_time_constant);
  const BatteryEstimate& e = estimator_.estimate();
  state_.soc = e.soc;
  state_.soc_std = e.soc_std;
  state_.r0 = e.r0;
  state_.voltage = voltage;
  ++state_.states_used;
  return result;
}

void EnergyReserve::on_speed(double time, double speed) noexcept {
  if (!std::isfinite(time) || !std::isfinite(speed) || speed < 0.0) return;
  const double dt = time - last_speed_time_;
  if (std::isfinite(dt) && dt <= 0.0) return;
  state_.speed = (!std::isfinite(dt) || dt > params_.max_gap) ? speed
                                                              : blend(state_.speed, speed, dt, params_.mean_time_constant);
  last_speed_time_ = time;
}

const ReserveState& EnergyReserve::forecast(double remaining_path, double time_to_end) noexcept {
  ReserveState& s = state_;
  s.time_to_end = kNaN;
  s.landing_voltage = kNaN;
  if (s.states_used == 0 || !std::isfinite(s.power)) {
    s.remaining_time = s.remaining_distance = kNaN;
    s.empty = false;
    return s;
  }
  const bool measured_empty = s.voltage < cutoff_voltage_;
  s.remaining_time = measured_empty ? 0.0
                                    : estimator_.remaining_time(s.power, params_.forecast_step, params_.horizon);
  const bool moving = std::isfinite(s.speed) && s.speed >= params_.min_speed;
  if (std::isinf(s.remaining_time)) {
    s.remaining_distance = moving ? kInf : (std::isfinite(s.speed) ? 0.0 : kNaN);
  } else {
    s.remaining_distance = std::isfinite(s.speed) ? s.remaining_time * s.speed : kNaN;
  }
  s.empty = measured_empty;
  if (std::isfinite(time_to_end) && time_to_end >= 0.0) {
    s.time_to_end = time_to_end;
  } else if (moving && std::isfinite(remaining_path) && remaining_path >= 0.0) {
    s.time_to_end = remaining_path / s.speed;
  }
  if (std::isfinite(s.time_to_end)) {
    if (s.remaining_time <= s.time_to_end) {
      s.empty = true;
    } else if (s.time_to_end <= params_.horizon) {
      const double step = params_.forecast_step;
      const auto n = std::min(power_profile_.size(),
                              std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(s.time_to_end / step))));
      std::fill_n(power_profile_.begin(), n, s.power);
      const BatteryForecast f = estimator_.forecast(power_profile_.data(), n, step);
      s.empty = f.empty;
      s.landing_voltage = f.empty ? kNaN : f.final_voltage;
    }
  }
  return s;
}

}  // namespace quadpath
