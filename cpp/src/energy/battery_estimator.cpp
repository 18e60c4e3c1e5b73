#include "quadpath/energy/battery_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr const char* kOwner = "BatteryEstimatorParams";

}  // namespace

void BatteryEstimatorParams::validate() const {
  battery.validate();
  if (battery.rc_resistance[1] != 0.0) {
    detail::invalid_field(kOwner, "battery.rc_resistance[1]", "0 (the estimator models one RC branch)",
                          battery.rc_resistance[1]);
  }
  detail::require_positive(kOwner, "soc_std", soc_std);
  detail::require_positive(kOwner, "r0_std", r0_std, " [Ohm]");
  detail::require_positive(kOwner, "rc_voltage_std", rc_voltage_std, " [V]");
  detail::require_non_negative(kOwner, "soc_random_walk", soc_random_walk);
  detail::require_non_negative(kOwner, "r0_random_walk", r0_random_walk);
  detail::require_non_negative(kOwner, "rc_random_walk", rc_random_walk);
  detail::require_positive(kOwner, "voltage_noise", voltage_noise, " [V]");
  detail::require_non_negative(kOwner, "rest_current", rest_current, " [A]");
}

BatteryEstimator::BatteryEstimator(const BatteryEstimatorParams& params) : params_(params) {
  params_.validate();
  soc_per_coulomb_ = 1.0 / (3600.0 * params_.battery.capacity);
  cutoff_voltage_ = params_.battery.series_cells * params_.battery.cutoff_cell_voltage;
  reset(params_.battery.initial_soc, params_.battery.r0, 0.0);
}

void BatteryEstimator::reset(double soc, double r0, double rc_voltage) {
  if (!std::isfinite(soc) || soc < 0.0 || soc > 1.0) {
    throw std::invalid_argument("BatteryEstimator.reset: soc must be in [0, 1], got " + std::to_string(soc));
  }
  if (!std::isfinite(r0) || r0 < 0.0) {
    throw std::invalid_argument("BatteryEstimator.reset: r0 must be finite and >= 0 [Ohm], got " +
                                std::to_string(r0));
  }
  if (!std::isfinite(rc_voltage)) {
    throw std::invalid_argument("BatteryEstimator.reset: rc_voltage must be finite [V], got " +
                                std::to_string(rc_voltage));
  }
  estimate_ = BatteryEstimate{};
  estimate_.soc = soc;
  estimate_.r0 = r0;
  estimate_.rc_voltage = params_.battery.rc_resistance[0] > 0.0 ? rc_voltage : 0.0;
  cov_.setZero();
  cov_(0, 0) = params_.soc_std * params_.soc_std;
  cov_(1, 1) = params_.r0_std * params_.r0_std;
  cov_(2, 2) = params_.battery.rc_resistance[0] > 0.0 ? params_.rc_voltage_std * params_.rc_voltage_std : 0.0;
  estimate_.soc_std = params_.soc_std;
  estimate_.r0_std = params_.r0_std;
  const BatteryParams& b = params_.battery;
  estimate_.voltage = b.series_cells * (cell_open_circuit_voltage(b, soc) - estimate_.rc_voltage);
}

void BatteryEstimator::reset_from_rest(double resting_voltage) {
  if (!std::isfinite(resting_voltage) || resting_voltage <= 0.0) {
    throw std::invalid_argument("BatteryEstimator.reset_from_rest: the resting voltage must be finite and > 0 V, got " +
                                std::to_string(resting_voltage));
  }
  const BatteryParams& b = params_.battery;
  const double i_rest = params_.rest_current;
  const double ocv = resting_voltage + b.series_cells * (b.r0 + b.rc_resistance[0]) * i_rest;
  reset(soc_from_open_circuit_voltage(b, ocv), b.r0, b.rc_resistance[0] * i_rest);
}

void BatteryEstimator::reset_from_load(double voltage, double current) {
  if (!std::isfinite(voltage) || voltage <= 0.0) {
    throw std::invalid_argument("BatteryEstimator.reset_from_load: the voltage must be finite and > 0 V, got " +
                                std::to_string(voltage));
  }
  if (!std::isfinite(current) || current < 0.0) {
    throw std::invalid_argument("BatteryEstimator.reset_from_load: the current must be finite and >= 0 A, got " +
                                std::to_string(current));
  }
  const BatteryParams& b = params_.battery;
  reset(soc_from_open_circuit_voltage(b, voltage + b.series_cells * b.r0 * current), b.r0, 0.0);
  if (b.rc_resistance[0] > 0.0) {
    const double spread = b.rc_resistance[0] * current;
    cov_(2, 2) = std::max(cov_(2, 2), spread * spread);
  }
}

void BatteryEstimator::predict(double dt, double current) noexcept {
  const BatteryParams& b = params_.battery;
  const bool rc = b.rc_resistance[0] > 0.0;
  const double a = rc ? std::exp(-dt / b.rc_time_constant[0]) : 0.0;
  // The input current is known; F = diag(1, 1, a).
  estimate_.soc = std::clamp(estimate_.soc - current * dt * soc_per_coulomb_, 0.0, 1.0);
  estimate_.rc_voltage = rc ? a * estimate_.rc_voltage + b.rc_resistance[0] * (1.0 - a) * current : 0.0;
  const Eigen::Vector3d f(1.0, 1.0, a);
  cov_ = f.asDiagonal() * cov_ * f.asDiagonal();
  cov_(0, 0) += params_.soc_random_walk * params_.soc_random_walk * dt;
  cov_(1, 1) += params_.r0_random_walk * params_.r0_random_walk * dt;
  if (rc) cov_(2, 2) += params_.rc_random_walk * params_.rc_random_walk * dt;
  estimate_.time += dt;
  estimate_.current = current;
}

void BatteryEstimator::correct(double voltage, double current) noexcept {
  const BatteryParams& b = params_.battery;
  const double ns = b.series_cells;
  const bool rc = b.rc_resistance[0] > 0.0;
  double soc = estimate_.soc, r0 = estimate_.r0, v1 = estimate_.rc_voltage;
  // Measurement V = N_s (OCV(SOC) - R0 I - V_1), linearised at the predicted state.
  const double predicted = ns * (cell_open_circuit_voltage(b, soc) - r0 * current - v1);
  const Eigen::RowVector3d h(ns * cell_open_circuit_voltage_slope(b, soc), -ns * current, rc ? -ns : 0.0);
  const double noise = params_.voltage_noise * params_.voltage_noise;
  const double s = (h * cov_ * h.transpose())(0, 0) + noise;
  const Eigen::Vector3d k = cov_ * h.transpose() / s;
  const double innovation = voltage - predicted;
  soc = std::clamp(soc + k(0) * innovation, 0.0, 1.0);
  r0 = std::max(0.0, r0 + k(1) * innovation);
  v1 = rc ? v1 + k(2) * innovation : 0.0;
  // Joseph form: stays symmetric positive semi-definite.
  const Eigen::Matrix3d ikh = Eigen::Matrix3d::Identity() - k * h;
  cov_ = ikh * cov_ * ikh.transpose() + noise * k * k.transpose();
  estimate_.soc = soc;
  estimate_.r0 = r0;
  estimate_.rc_voltage = v1;
  estimate_.soc_std = std::sqrt(std::max(0.0, cov_(0, 0)));
  estimate_.r0_std = std::sqrt(std::max(0.0, cov_(1, 1)));
  estimate_.voltage = ns * (cell_open_circuit_voltage(b, soc) - r0 * current - v1);
  estimate_.innovation = innovation;
  estimate_.updates += 1;
  estimate_.status = voltage < cutoff_voltage_ ? EstimatorStatus::Empty : EstimatorStatus::Ok;
}

EstimatorStatus BatteryEstimator::update_current(double dt, double voltage, double current) noexcept {
  if (!std::isfinite(dt) || dt <= 0.0 || !std::isfinite(voltage) || voltage <= 0.0 || !std::isfinite(current)) {
    return EstimatorStatus::InvalidInput;
  }
  predict(dt, current);
  correct(voltage, current);
  return estimate_.status;
}

EstimatorStatus BatteryEstimator::update_power(double dt, double voltage, double power) noexcept {
  if (!std::isfinite(power) || power < 0.0 || !std::isfinite(voltage) || voltage <= 0.0) {
    return EstimatorStatus::InvalidInput;
  }
  return update_current(dt, voltage, power / voltage);
}

EstimatorStatus BatteryEstimator::update_power_series(const double* voltage, const double* power, std::size_t n,
                                                      double dt) noexcept {
  if (voltage == nullptr || power == nullptr || !std::isfinite(dt) || dt <= 0.0) return EstimatorStatus::InvalidInput;
  EstimatorStatus last = EstimatorStatus::InvalidInput;
  for (std::size_t i = 0; i < n; ++i) {
    const EstimatorStatus s = update_power(dt, voltage[i], power[i]);
    if (s == EstimatorStatus::InvalidInput) {
      predict(dt, estimate_.current);  // no measurement: the charge still flows at the last current
      continue;
    }
    last = s;
  }
  return last;
}

BatteryForecast BatteryEstimator::forecast(const double* power, std::size_t n, double dt,
                                           double* voltage_out) const noexcept {
  BatteryForecast f;
  const BatteryParams& b = params_.battery;
  const double ns = b.series_cells;
  const bool rc = b.rc_resistance[0] > 0.0;
  if (power == nullptr || !std::isfinite(dt) || dt <= 0.0) return f;
  const double a = rc ? std::exp(-dt / b.rc_time_constant[0]) : 0.0;
  double soc = estimate_.soc, v1 = estimate_.rc_voltage;
  const double r = ns * estimate_.r0;
  double lowest = std::numeric_limits<double>::infinity();
  std::size_t i = 0;
  std::size_t written = 0;
  for (; i < n; ++i) {
    const double p = power[i];
    if (!std::isfinite(p) || p < 0.0) break;
    const double e = ns * (cell_open_circuit_voltage(b, soc) - v1);
    const double disc = e * e - 4.0 * r * p;
    if (!(e > 0.0) || disc < 0.0) {  // the pack cannot deliver p: empty now
      f.empty = true;
      f.empty_after = static_cast<double>(i) * dt;
      break;
    }
    const double current = p > 0.0 ? 2.0 * p / (e + std::sqrt(disc)) : 0.0;
    soc = std::clamp(soc - current * dt * soc_per_coulomb_, 0.0, 1.0);
    if (rc) v1 = a * v1 + b.rc_resistance[0] * (1.0 - a) * current;
    const double v = ns * (cell_open_circuit_voltage(b, soc) - v1) - r * current;
    if (v < cutoff_voltage_ || soc <= 0.0) {
      f.empty = true;
      f.empty_after = static_cast<double>(i + 1) * dt;
      ++i;
      break;
    }
    lowest = std::min(lowest, v);
    if (voltage_out != nullptr) voltage_out[i] = v;
    written = i + 1;
    f.final_voltage = v;
  }
  if (voltage_out != nullptr) {
    for (std::size_t j = written; j < n; ++j) voltage_out[j] = std::numeric_limits<double>::quiet_NaN();
  }
  f.steps = static_cast<int>(i);
  f.duration = static_cast<double>(i) * dt;
  f.final_soc = soc;
  f.lowest_voltage = std::isfinite(lowest) ? lowest : std::numeric_limits<double>::quiet_NaN();
  if (f.empty) f.final_voltage = std::numeric_limits<double>::quiet_NaN();
  return f;
}

double BatteryEstimator::remaining_time(double power, double dt, double horizon) const noexcept {
  if (!std::isfinite(power) || power < 0.0 || !std::isfinite(dt) || dt <= 0.0 || !std::isfinite(horizon) ||
      horizon <= 0.0) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const BatteryParams& b = params_.battery;
  const double ns = b.series_cells;
  const bool rc = b.rc_resistance[0] > 0.0;
  const double a = rc ? std::exp(-dt / b.rc_time_constant[0]) : 0.0;
  double soc = estimate_.soc, v1 = estimate_.rc_voltage;
  const double r = ns * estimate_.r0;
  const auto steps = static_cast<long>(std::ceil(horizon / dt));
  for (long i = 0; i < steps; ++i) {
    const double e = ns * (cell_open_circuit_voltage(b, soc) - v1);
    const double disc = e * e - 4.0 * r * power;
    if (!(e > 0.0) || disc < 0.0) return static_cast<double>(i) * dt;
    const double current = power > 0.0 ? 2.0 * power / (e + std::sqrt(disc)) : 0.0;
    soc = std::clamp(soc - current * dt * soc_per_coulomb_, 0.0, 1.0);
    if (rc) v1 = a * v1 + b.rc_resistance[0] * (1.0 - a) * current;
    const double v = ns * (cell_open_circuit_voltage(b, soc) - v1) - r * current;
    if (v < cutoff_voltage_ || soc <= 0.0) return static_cast<double>(i + 1) * dt;
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace quadpath
