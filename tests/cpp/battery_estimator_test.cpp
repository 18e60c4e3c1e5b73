#include "quadpath/energy/battery_estimator.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kDt = 0.05;           // replay step [s]
constexpr double kHoverPower = 8.7;    // a Crazyflie 2.0 with decks [W]
constexpr double kR0Tol = 0.01;        // recovered R0 [Ohm]
constexpr double kSocTol = 0.03;       // recovered SOC [0-1]
constexpr double kForecastTol = 1e-9;  // forecast against the Battery model [V]

/// A flight of a "true" pack (the preset with another R0) at hover power with a 0.2 Hz power wobble: the
/// measured voltages and powers, sampled every kDt.
struct Flight {
  std::vector<double> voltage, power;
};

Flight fly(const BatteryParams& truth, double soc0, double seconds) {
  BatteryParams p = truth;
  p.initial_soc = soc0;
  Battery b(p);
  Flight f;
  const int n = static_cast<int>(seconds / kDt);
  for (int i = 0; i < n; ++i) {
    const double power = kHoverPower * (1.0 + 0.15 * std::sin(2.0 * M_PI * 0.2 * i * kDt));
    if (b.step_power(power, kDt) != BatteryStatus::Ok) break;
    f.voltage.push_back(b.state().voltage);
    f.power.push_back(power);
  }
  return f;
}

BatteryEstimatorParams crazyflie() {
  BatteryEstimatorParams p;  // the firmware-OCV Crazyflie pack
  p.voltage_noise = 0.02;
  return p;
}

TEST(BatteryEstimator, IdentifiesTheSeriesResistanceFromTheSagAtTakeOff) {
  BatteryParams truth = crazyflie2_fw_battery_params();
  truth.r0 = truth.r0 + 0.08;  // this flight's pack sags more than the prior says
  const Flight f = fly(truth, 0.8, 5.0);
  BatteryEstimator e(crazyflie());
  e.reset(0.8, crazyflie2_fw_battery_params().r0);
  ASSERT_EQ(e.update_power_series(f.voltage.data(), f.power.data(), f.voltage.size(), kDt), EstimatorStatus::Ok);
  EXPECT_NEAR(e.estimate().r0, truth.r0, kR0Tol);
  EXPECT_LT(e.estimate().r0_std, crazyflie().r0_std);  // it learned
  EXPECT_NEAR(e.estimate().soc, 0.8 - 5.0 * 2.4 / (3600 * 0.24), kSocTol);
}

TEST(BatteryEstimator, CorrectsAWrongStartSocFromTheVoltageUnderLoad) {
  const BatteryParams truth = crazyflie2_fw_battery_params();
  const Flight f = fly(truth, 0.75, 60.0);
  BatteryEstimatorParams p = crazyflie();
  p.soc_std = 0.2;
  BatteryEstimator e(p);
  e.reset(0.55, truth.r0);  // the resting voltage read low
  (void)e.update_power_series(f.voltage.data(), f.power.data(), f.voltage.size(), kDt);
  Battery b([&] { BatteryParams q = truth; q.initial_soc = 0.75; return q; }());
  for (std::size_t i = 0; i < f.power.size(); ++i) (void)b.step_power(f.power[i], kDt);
  EXPECT_NEAR(e.estimate().soc, b.state().soc, kSocTol);
  EXPECT_NEAR(e.estimate().r0, truth.r0, kR0Tol);
}

TEST(BatteryEstimator, ForecastIsTheBatteryModelFromTheEstimate) {
  BatteryEstimator e(crazyflie());
  e.reset(0.7, 0.2, 0.01);
  std::vector<double> power(400, kHoverPower), v(power.size());
  const BatteryForecast f = e.forecast(power.data(), power.size(), kDt, v.data());
  BatteryParams q = crazyflie2_fw_battery_params();
  q.r0 = 0.2;
  q.initial_soc = 0.7;
  Battery b(q);
  // the Battery starts with V_1 = 0: charge it to 0.01 V with no SOC change is not possible, so compare the
  // estimator started at V_1 = 0 instead
  e.reset(0.7, 0.2, 0.0);
  const BatteryForecast g = e.forecast(power.data(), power.size(), kDt, v.data());
  for (std::size_t i = 0; i < power.size(); ++i) {
    ASSERT_EQ(b.step_power(power[i], kDt), BatteryStatus::Ok);
    ASSERT_NEAR(v[i], b.state().voltage, kForecastTol) << i;
  }
  EXPECT_NEAR(g.final_voltage, b.state().voltage, kForecastTol);
  EXPECT_NEAR(g.final_soc, b.state().soc, 1e-12);
  EXPECT_FALSE(g.empty);
  EXPECT_TRUE(std::isinf(g.empty_after));
  EXPECT_LT(f.final_voltage, g.final_voltage);  // the polarised start ends lower
}

TEST(BatteryEstimator, ReachingTheCutOffIsAVerdictNotAVoltage) {
  BatteryEstimator e(crazyflie());
  e.reset(0.12, 0.2);
  std::vector<double> power(20000, kHoverPower), v(power.size());
  const BatteryForecast f = e.forecast(power.data(), power.size(), kDt, v.data());
  ASSERT_TRUE(f.empty);
  EXPECT_TRUE(std::isnan(f.final_voltage));
  EXPECT_GT(f.empty_after, 0.0);
  EXPECT_LT(f.empty_after, 0.12 * 0.24 * 3600 / 2.0);  // before the charge at ~2.5 A runs out
  const auto k = static_cast<std::size_t>(f.steps);
  ASSERT_GT(k, 1u);
  EXPECT_TRUE(std::isnan(v[k - 1]));  // the step that crossed is not a voltage
  EXPECT_GE(v[k - 2], 3.0);
  EXPECT_GE(f.lowest_voltage, 3.0);
  for (std::size_t i = k; i < v.size(); ++i) ASSERT_TRUE(std::isnan(v[i]));
  EXPECT_NEAR(e.remaining_time(kHoverPower, kDt), f.empty_after, 1e-9);
  EXPECT_TRUE(std::isinf(e.remaining_time(0.0, kDt)));
}

TEST(BatteryEstimator, InvalidInputIsAStatusAndLeavesTheStateUnchanged) {
  BatteryEstimator e(crazyflie());
  e.reset(0.8, 0.2);
  const BatteryEstimate before = e.estimate();
  EXPECT_EQ(e.update_power(kDt, std::nan(""), 8.0), EstimatorStatus::InvalidInput);
  EXPECT_EQ(e.update_power(kDt, 3.5, -1.0), EstimatorStatus::InvalidInput);
  EXPECT_EQ(e.update_current(0.0, 3.5, 2.0), EstimatorStatus::InvalidInput);
  EXPECT_EQ(e.update_current(kDt, 0.0, 2.0), EstimatorStatus::InvalidInput);
  EXPECT_EQ(e.update_current(kDt, 3.5, INFINITY), EstimatorStatus::InvalidInput);
  EXPECT_EQ(e.estimate().soc, before.soc);
  EXPECT_EQ(e.estimate().r0, before.r0);
  EXPECT_EQ(e.estimate().updates, 0);
  EXPECT_EQ(e.update_current(kDt, 2.9, 2.0), EstimatorStatus::Empty);  // below the 3.0 V cut-off
  EXPECT_TRUE(std::isnan(e.remaining_time(NAN)));
  const double p = NAN;
  EXPECT_EQ(e.forecast(&p, 1, kDt).steps, 0);
}

TEST(BatteryEstimator, ResetFromRestCountsTheAvionicsCurrent) {
  BatteryEstimatorParams p = crazyflie();
  BatteryEstimator idle(p);
  idle.reset_from_rest(3.95);
  p.rest_current = 0.24;
  BatteryEstimator loaded(p);
  loaded.reset_from_rest(3.95);
  const BatteryParams& b = p.battery;
  EXPECT_NEAR(idle.estimate().soc, soc_from_open_circuit_voltage(b, 3.95), 1e-12);
  EXPECT_NEAR(loaded.estimate().soc, soc_from_open_circuit_voltage(b, 3.95 + (b.r0 + b.rc_resistance[0]) * 0.24),
              1e-12);
  EXPECT_GT(loaded.estimate().soc, idle.estimate().soc);
  EXPECT_NEAR(loaded.estimate().rc_voltage, b.rc_resistance[0] * 0.24, 1e-12);
  EXPECT_THROW(idle.reset_from_rest(-1.0), std::invalid_argument);
  EXPECT_THROW(idle.reset(1.5, 0.2), std::invalid_argument);
}

TEST(BatteryEstimator, InvalidParametersNameTheField) {
  BatteryEstimatorParams p;
  p.voltage_noise = 0.0;
  try {
    BatteryEstimator e(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("voltage_noise"), std::string::npos) << e.what();
  }
  BatteryEstimatorParams q;
  q.battery.rc_resistance[1] = 0.01;
  EXPECT_THROW(BatteryEstimator{q}, std::invalid_argument);
  BatteryEstimatorParams r;
  r.battery.capacity = -1.0;
  EXPECT_THROW(BatteryEstimator{r}, std::invalid_argument);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(BatteryEstimator, UpdatesAndForecastsAllocateNothing) {
  const Flight f = fly(crazyflie2_fw_battery_params(), 0.8, 20.0);
  std::vector<double> power(2000, kHoverPower), v(power.size());
  BatteryEstimator e(crazyflie());
  e.reset(0.8, 0.2);
  double sum = 0.0;
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  for (std::size_t i = 0; i < f.voltage.size(); ++i) {
    (void)e.update_power(kDt, f.voltage[i], f.power[i]);
    (void)e.update_current(kDt, f.voltage[i], f.power[i] / f.voltage[i]);
  }
  (void)e.update_power_series(f.voltage.data(), f.power.data(), f.voltage.size(), kDt);
  const BatteryForecast g = e.forecast(power.data(), power.size(), kDt, v.data());
  sum += g.final_soc + e.remaining_time(kHoverPower, kDt);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
  EXPECT_TRUE(std::isfinite(sum));
}
#endif

}  // namespace
}  // namespace quadpath
