#include "quadpath/models/battery.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/validation.hpp"

namespace quadpath {
namespace {

[[noreturn]] void bad_field(const std::string& field, const char* requirement, double value) {
  detail::invalid_field("BatteryParams", field, requirement, value);
}

}  // namespace

void BatteryParams::validate() const {
  if (series_cells < 1) bad_field("series_cells", ">= 1", series_cells);
  if (!std::isfinite(capacity) || capacity <= 0.0) bad_field("capacity", "finite and > 0 [Ah]", capacity);
  if (!std::isfinite(r0) || r0 < 0.0) bad_field("r0", "finite and >= 0 [Ohm]", r0);
  for (int j = 0; j < 2; ++j) {
    const std::string idx = "[" + std::to_string(j) + "]";
    if (!std::isfinite(rc_resistance[j]) || rc_resistance[j] < 0.0) {
      bad_field("rc_resistance" + idx, "finite and >= 0 [Ohm]", rc_resistance[j]);
    }
    if (!std::isfinite(rc_time_constant[j]) || rc_time_constant[j] <= 0.0) {
      bad_field("rc_time_constant" + idx, "finite and > 0 [s]", rc_time_constant[j]);
    }
  }
  for (int i = 0; i < kOcvOrder; ++i) {
    if (!std::isfinite(ocv_coefficients[i])) {
      bad_field("ocv_coefficients[" + std::to_string(i) + "]", "finite", ocv_coefficients[i]);
    }
  }
  if (!std::isfinite(initial_soc) || initial_soc < 0.0 || initial_soc > 1.0) {
    bad_field("initial_soc", "in [0, 1]", initial_soc);
  }
  if (!std::isfinite(cutoff_cell_voltage) || cutoff_cell_voltage < 0.0) {
    bad_field("cutoff_cell_voltage", "finite and >= 0 [V]", cutoff_cell_voltage);
  }
  if (ocv_table_points != 0 && (ocv_table_points < 2 || ocv_table_points > kOcvTableMaxPoints)) {
    bad_field("ocv_table_points", "0 (the polynomial) or 2..11", ocv_table_points);
  }
  for (int i = 0; i < ocv_table_points; ++i) {
    const std::string idx = "ocv_table[" + std::to_string(i) + "]";
    if (!std::isfinite(ocv_table[i]) || ocv_table[i] <= 0.0) bad_field(idx, "finite and > 0 [V]", ocv_table[i]);
    if (i > 0 && ocv_table[i] < ocv_table[i - 1]) {
      bad_field(idx, "non-decreasing in SOC (>= the point before) [V]", ocv_table[i]);
    }
  }
  const double full = cell_open_circuit_voltage(*this, 1.0);
  if (!(full > cutoff_cell_voltage)) {
    bad_field("ocv_coefficients", "such that OCV(SOC = 1) > cutoff_cell_voltage; OCV(1) is", full);
  }
}

BatteryParams battery_preset(const std::string& name) {
  if (name == "ardrone2_3s1050" || name == "3s1050" || name == "ardrone2") return BatteryParams{};
  if (name == "crazyflie2_1s240" || name == "crazyflie2" || name == "crazyflie2_decks") {
    return crazyflie2_battery_params();
  }
  if (name == "crazyflie2_1s240_fw" || name == "crazyflie2_fw") return crazyflie2_fw_battery_params();
  throw std::invalid_argument("battery preset: unknown name '" + name +
                              "' (known: ardrone2_3s1050, 3s1050, ardrone2, crazyflie2_1s240, crazyflie2, "
                              "crazyflie2_decks, crazyflie2_1s240_fw, crazyflie2_fw)");
}

BatteryParams crazyflie2_battery_params() {
  // Every figure's source is in the header's doc comment.
  BatteryParams p;
  p.series_cells = 1;
  p.capacity = 0.240;
  p.r0 = 0.200;
  p.rc_resistance = {0.0, 0.0};
  p.cutoff_cell_voltage = 3.0;
  return p;
}

BatteryParams crazyflie2_fw_battery_params() {
  // Every figure's source is in the header's doc comment; the [C] values are what
  // calibration/predict_crazyflie.py prints (calibration/README.md).
  BatteryParams p;
  p.series_cells = 1;
  p.capacity = 0.240;
  p.ocv_table = kCrazyflieFirmwareOcvTable;
  p.ocv_table_points = kOcvTableMaxPoints;
  p.r0 = 0.214;
  p.rc_resistance = {0.025, 0.0};
  p.rc_time_constant = {10.0, 100.0};
  p.cutoff_cell_voltage = 3.0;
  return p;
}

Battery::Battery(const BatteryParams& params) : params_(params) {
  params_.validate();
  soc_per_coulomb_ = 1.0 / (3600.0 * params_.capacity);
  cutoff_voltage_ = params_.series_cells * params_.cutoff_cell_voltage;
  reset();
}

void Battery::reset(double soc) {
  if (!std::isfinite(soc) || soc < 0.0 || soc > 1.0) {
    throw std::invalid_argument("Battery.reset: soc must be in [0, 1], got " + std::to_string(soc));
  }
  state_ = BatteryState{};
  state_.soc = soc;
  state_.open_circuit_voltage = params_.series_cells * cell_ocv(soc);
  state_.voltage = state_.open_circuit_voltage;
  state_.status = BatteryStatus::Ok;
  initial_soc_ = soc;
}

void Battery::reset() noexcept {
  state_ = BatteryState{};
  state_.soc = params_.initial_soc;
  state_.open_circuit_voltage = params_.series_cells * cell_ocv(params_.initial_soc);
  state_.voltage = state_.open_circuit_voltage;
  state_.status = BatteryStatus::Ok;
  initial_soc_ = params_.initial_soc;
}

double cell_open_circuit_voltage(const BatteryParams& params, double soc) noexcept {
  const double s = std::clamp(soc, 0.0, 1.0);
  if (params.ocv_table_points >= 2) {
    const int last = std::min(params.ocv_table_points, kOcvTableMaxPoints) - 1;
    const double x = s * last;
    const int i = std::min(static_cast<int>(x), last - 1);
    return params.ocv_table[i] + (x - i) * (params.ocv_table[i + 1] - params.ocv_table[i]);
  }
  // Estrin's scheme: the 7th-order polynomial in three levels of independent multiply-adds instead of Horner's
  // chain of seven (the simulator evaluates it every 1 kHz step, on the path from one step's SOC to the next's);
  // the same value to a few ulp.
  static_assert(kOcvOrder == 8, "Estrin's scheme below is written for 8 coefficients");
  const std::array<double, kOcvOrder>& c = params.ocv_coefficients;
  const double s2 = s * s;
  const double s4 = s2 * s2;
  const double low = (c[0] + c[1] * s) + s2 * (c[2] + c[3] * s);
  const double high = (c[4] + c[5] * s) + s2 * (c[6] + c[7] * s);
  return low + s4 * high;
}

double cell_open_circuit_voltage_slope(const BatteryParams& params, double soc) noexcept {
  const double s = std::clamp(soc, 0.0, 1.0);
  if (params.ocv_table_points >= 2) {
    const int last = std::min(params.ocv_table_points, kOcvTableMaxPoints) - 1;
    const int i = std::min(static_cast<int>(s * last), last - 1);
    return (params.ocv_table[i + 1] - params.ocv_table[i]) * last;
  }
  double d = 0.0;
  for (int i = kOcvOrder - 1; i >= 1; --i) d = d * s + i * params.ocv_coefficients[i];
  return d;
}

double soc_from_open_circuit_voltage(const BatteryParams& params, double pack_voltage) noexcept {
  if (!std::isfinite(pack_voltage)) return std::numeric_limits<double>::quiet_NaN();
  const double cell = pack_voltage / params.series_cells;
  // Bisection on the running maximum of the curve (monotone even where a polynomial wiggles).
  double lo = 0.0, hi = 1.0;
  if (cell <= cell_open_circuit_voltage(params, 0.0)) return 0.0;
  if (cell >= cell_open_circuit_voltage(params, 1.0)) return 1.0;
  for (int k = 0; k < 60; ++k) {
    const double mid = 0.5 * (lo + hi);
    if (cell_open_circuit_voltage(params, mid) < cell) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

SteadyDraw steady_draw(const BatteryParams& params, double soc, double power) noexcept {
  SteadyDraw d;
  const double e = params.series_cells * cell_open_circuit_voltage(params, soc);
  const double r = params.series_cells * (params.r0 + params.rc_resistance[0] + params.rc_resistance[1]);
  const double disc = e * e - 4.0 * r * power;
  if (!std::isfinite(power) || power < 0.0 || !(e > 0.0) || disc < 0.0) {
    d.current = d.voltage = d.chemical_power = std::numeric_limits<double>::quiet_NaN();
    return d;
  }
  d.current = 2.0 * power / (e + std::sqrt(disc));  // (E - sqrt(disc)) / (2R), valid for R = 0 too
  d.voltage = e - r * d.current;
  d.chemical_power = e * d.current;
  return d;
}

double Battery::cell_ocv(double soc) const noexcept { return cell_open_circuit_voltage(params_, soc); }

double Battery::max_power() const noexcept {
  const double e = params_.series_cells * (cell_ocv(state_.soc) - polarisation());
  const double r = params_.series_cells * params_.r0;
  if (e <= 0.0) return 0.0;
  return r > 0.0 ? e * e / (4.0 * r) : std::numeric_limits<double>::infinity();
}

double Battery::current_for_power(double power) const noexcept {
  const double e = state_.open_circuit_voltage - params_.series_cells * polarisation();
  const double r = params_.series_cells * params_.r0;
  if (!std::isfinite(power) || power < 0.0) return std::numeric_limits<double>::quiet_NaN();
  if (power == 0.0) return 0.0;
  if (e <= 0.0) return std::numeric_limits<double>::quiet_NaN();
  const double disc = e * e - 4.0 * r * power;
  if (disc < 0.0) return std::numeric_limits<double>::quiet_NaN();
  // 2P / (E + sqrt(disc)) == (E - sqrt(disc)) / (2R), without cancellation and valid for R = 0.
  return 2.0 * power / (e + std::sqrt(disc));
}

void Battery::advance(double current, double dt) noexcept {
  const int ns = params_.series_cells;
  if (decay_cache_dt_ != dt) {
    // The exact RC step V_j <- a_j V_j + R_j (1 - a_j) I, a_j = e^(-dt/tau_j), computed once per dt
    // (a disabled branch, R_j = 0, gets a_j = 0 and holds V_j = 0).
    for (int j = 0; j < 2; ++j) {
      const double a = params_.rc_resistance[j] > 0.0 ? std::exp(-dt / params_.rc_time_constant[j]) : 0.0;
      decay_cache_[j] = a;
      rc_gain_cache_[j] = params_.rc_resistance[j] > 0.0 ? params_.rc_resistance[j] * (1.0 - a) : 0.0;
    }
    decay_cache_dt_ = dt;
  }
  // state_.open_circuit_voltage always holds N_s OCV(SOC) of the present SOC.
  const double v_start = state_.open_circuit_voltage - ns * (params_.r0 * current + polarisation());
  state_.soc = std::clamp(state_.soc - current * dt * soc_per_coulomb_, 0.0, 1.0);
  for (int j = 0; j < 2; ++j) state_.rc_voltage[j] = state_.rc_voltage[j] * decay_cache_[j] + rc_gain_cache_[j] * current;
  state_.time += dt;
  state_.current = current;
  state_.power = v_start * current;
  state_.consumed_energy += v_start * current * dt / 3600.0;
  state_.consumed_charge += current * dt / 3.6;
  state_.consumed_soc = initial_soc_ - state_.soc;
  state_.open_circuit_voltage = ns * cell_ocv(state_.soc);
  // Terminal voltage at the end of the step, still under this step's current (what a sensor reads).
  state_.voltage = state_.open_circuit_voltage - ns * (params_.r0 * current + polarisation());
  const bool empty = state_.soc <= 0.0 || state_.voltage < cutoff_voltage_;
  state_.status = empty ? BatteryStatus::Empty : BatteryStatus::Ok;
}

BatteryStatus Battery::step_power(double power, double dt) noexcept {
  if (!std::isfinite(power) || power < 0.0 || !std::isfinite(dt) || dt <= 0.0) return BatteryStatus::InvalidInput;
  const double current = current_for_power(power);
  if (!std::isfinite(current)) return BatteryStatus::Overload;
  advance(current, dt);
  return state_.status;
}

BatteryStatus Battery::step_current(double current, double dt) noexcept {
  if (!std::isfinite(current) || !std::isfinite(dt) || dt <= 0.0) return BatteryStatus::InvalidInput;
  advance(current, dt);
  return state_.status;
}

}  // namespace quadpath
