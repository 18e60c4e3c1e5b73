#include "quadpath/energy/energy_reserve.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Core>
#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kRate = 10.0;          // battery_state_t rate of quadpath-sim-vehicle [Hz]
constexpr double kDt = 1.0 / kRate;     // [s]
constexpr double kIdlePower = 5.0;      // on the ground, motors idle [W]
constexpr double kFlightPower = 100.0;  // an AR.Drone 2.0 cruising on the paper's 3S pack [W]
constexpr double kSpeed = 1.5;          // [m/s]
const double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The "true" pack: the paper's 3S 1050 mAh with more series resistance than the estimator's prior.
BatteryParams true_pack() {
  BatteryParams p;
  p.r0 += 0.010;
  p.initial_soc = 0.9;
  return p;
}

/// The reserve of the paper's pack, with the estimator's prior R0 the preset's.
EnergyReserveParams paper_pack() {
  EnergyReserveParams p;
  p.estimator.battery = BatteryParams{};
  p.estimator.r0_std = 0.01;        // per cell: the spread of a 25 mOhm cell [Ohm]
  p.estimator.voltage_noise = 0.02;  // [V]
  return p;
}

/// Steps the true pack at `power` until the cut-off: the true time left [s] (or the voltage after `until` [s]).
double time_to_cutoff(Battery b, double power) {
  double t = 0.0;
  while (t < 7200.0) {
    if (b.step_power(power, kDt) != BatteryStatus::Ok) return t;
    t += kDt;
  }
  return std::numeric_limits<double>::infinity();
}

double voltage_after(Battery b, double power, double seconds) {
  for (double t = 0.0; t < seconds - 1e-9; t += kDt) (void)b.step_power(power, kDt);
  return b.state().voltage;
}

/// 10 s at idle, then `flight_s` at cruise power: the true pack after it, and the reserve fed its states.
struct Flown {
  Battery truth{true_pack()};
  EnergyReserve reserve{paper_pack()};
  double time{0.0};
};

void fly(Flown& f, double seconds, double power, bool with_current = true) {
  for (double t = 0.0; t < seconds - 1e-9; t += kDt) {
    ASSERT_EQ(f.truth.step_power(power, kDt), BatteryStatus::Ok);
    f.time += kDt;
    const BatteryState& s = f.truth.state();
    (void)f.reserve.on_battery(f.time, s.voltage, with_current ? s.current : kNaN, s.power);
    f.reserve.on_speed(f.time, power > kIdlePower ? kSpeed : 0.0);
  }
}

TEST(EnergyReserve, SaysNothingBeforeABatteryState) {
  EnergyReserve r;
  const ReserveState& s = r.forecast(100.0);
  EXPECT_EQ(s.states_used, 0);
  EXPECT_TRUE(std::isnan(s.soc));
  EXPECT_TRUE(std::isnan(s.remaining_time));
  EXPECT_TRUE(std::isnan(s.landing_voltage));
  EXPECT_FALSE(s.empty);
}

TEST(EnergyReserve, TimeLeftMatchesTheTruePack) {
  Flown f;
  fly(f, 10.0, kIdlePower);
  fly(f, 120.0, kFlightPower);
  const ReserveState& s = f.reserve.forecast(std::numeric_limits<double>::infinity());
  const double truth = time_to_cutoff(f.truth, kFlightPower);
  ASSERT_TRUE(std::isfinite(truth));
  EXPECT_NEAR(s.remaining_time, truth, 0.05 * truth) << "true time left " << truth << " s";
  EXPECT_NEAR(s.soc, f.truth.state().soc, 0.03);
  EXPECT_NEAR(s.r0, true_pack().r0, 0.005);  // learned from the sag at take-off
  EXPECT_NEAR(s.power, kFlightPower, 1.0);
  EXPECT_NEAR(s.remaining_distance, s.remaining_time * kSpeed, 0.05 * s.remaining_distance);
  EXPECT_TRUE(std::isnan(s.landing_voltage));  // a closed path has no end
  EXPECT_FALSE(s.empty);
}

TEST(EnergyReserve, TheSameFromPowerAloneWhenNoCurrentIsLogged) {
  Flown f;
  fly(f, 10.0, kIdlePower, false);
  fly(f, 120.0, kFlightPower, false);
  const double truth = time_to_cutoff(f.truth, kFlightPower);
  EXPECT_NEAR(f.reserve.forecast(kNaN).remaining_time, truth, 0.05 * truth);
}

TEST(EnergyReserve, LandingVoltageAtThePathsEnd) {
  Flown f;
  fly(f, 10.0, kIdlePower);
  fly(f, 60.0, kFlightPower);
  const double remaining_path = 90.0;  // 60 s at kSpeed
  const ReserveState& s = f.reserve.forecast(remaining_path);
  ASSERT_NEAR(s.time_to_end, remaining_path / kSpeed, 1.0);
  EXPECT_NEAR(s.landing_voltage, voltage_after(f.truth, kFlightPower, s.time_to_end), 0.05);
  EXPECT_FALSE(s.empty);
  // The time to the end as the caller knows it (the speed profile's) wins over the remaining path at the mean speed.
  const ReserveState& t = f.reserve.forecast(remaining_path, 20.0);
  EXPECT_EQ(t.time_to_end, 20.0);
  EXPECT_NEAR(t.landing_voltage, voltage_after(f.truth, kFlightPower, 20.0), 0.05);
}

TEST(EnergyReserve, ACutOffBeforeThePathsEndIsAVerdictNotAVoltage) {
  Flown f;
  fly(f, 10.0, kIdlePower);
  fly(f, 60.0, kFlightPower);
  const double truth = time_to_cutoff(f.truth, kFlightPower);
  const ReserveState& s = f.reserve.forecast(2.0 * truth * kSpeed);
  EXPECT_TRUE(s.empty);
  EXPECT_TRUE(std::isnan(s.landing_voltage));
  EXPECT_LT(s.remaining_time, s.time_to_end);
}

TEST(EnergyReserve, HoveringHasNoTimeToThePathsEnd) {
  Flown f;
  fly(f, 20.0, kIdlePower);  // speed 0
  const ReserveState& s = f.reserve.forecast(50.0);
  EXPECT_TRUE(std::isnan(s.time_to_end));
  EXPECT_TRUE(std::isnan(s.landing_voltage));
  EXPECT_EQ(s.remaining_distance, 0.0);
}

TEST(EnergyReserve, IgnoresBadStatesAndNeverReturnsNaNFromGoodOnes) {
  EnergyReserve r(paper_pack());
  EXPECT_EQ(r.on_battery(0.0, kNaN, 1.0, 10.0), BatteryInput::Invalid);
  EXPECT_EQ(r.on_battery(0.0, 11.0, kNaN, kNaN), BatteryInput::Invalid);  // neither current nor power
  EXPECT_EQ(r.on_battery(0.0, -1.0, 1.0, 10.0), BatteryInput::Invalid);
  EXPECT_EQ(r.on_battery(0.0, 11.0, -2.0, 10.0), BatteryInput::Invalid);
  EXPECT_EQ(r.on_battery(std::numeric_limits<double>::infinity(), 11.0, 1.0, 11.0), BatteryInput::Invalid);
  EXPECT_EQ(r.on_battery(1.0, 11.8, 0.5, kNaN), BatteryInput::Started);
  EXPECT_EQ(r.on_battery(1.0, 11.8, 0.5, kNaN), BatteryInput::Invalid);  // time did not advance
  EXPECT_EQ(r.on_battery(0.5, 11.8, 0.5, kNaN), BatteryInput::Invalid);  // went back
  EXPECT_EQ(r.on_battery(1.1, 11.7, 8.0, kNaN), BatteryInput::Used);
  EXPECT_EQ(r.on_battery(100.0, 11.5, 8.0, kNaN), BatteryInput::Started);  // after a gap: from its voltage again
  r.on_speed(kNaN, 1.0);
  const ReserveState& s = r.forecast(10.0);
  EXPECT_EQ(s.states_invalid, 7);
  EXPECT_EQ(s.states_used, 3);
  EXPECT_TRUE(std::isfinite(s.soc) && std::isfinite(s.r0) && std::isfinite(s.power) && std::isfinite(s.remaining_time));
}

TEST(EnergyReserve, BelowTheCutOffIsEmptyNow) {
  EnergyReserve r(paper_pack());
  (void)r.on_battery(0.0, 8.5, 9.0, kNaN);  // 2.83 V per cell on the 3S pack: below 3.0 V
  const ReserveState& s = r.forecast(10.0);
  EXPECT_TRUE(s.empty);
  EXPECT_EQ(s.remaining_time, 0.0);
}

TEST(EnergyReserve, RefusesABadConfigurationNamingTheField) {
  EnergyReserveParams p;
  p.max_gap = 0.0;
  try {
    EnergyReserve r(p);
    FAIL() << "accepted max_gap = 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_gap"), std::string::npos) << e.what();
  }
  p = EnergyReserveParams{};
  p.estimator.battery.rc_resistance[1] = 0.01;  // the estimator models one RC branch
  EXPECT_THROW(EnergyReserve{p}, std::invalid_argument);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(EnergyReserve, UpdatesAndForecastsAllocateNothing) {
  EnergyReserve r(paper_pack());
  double sum = 0.0;
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 600; ++i) {
    (void)r.on_battery(i * kDt, 11.5 - 1e-4 * i, 8.0, kNaN);
    r.on_speed(i * kDt, kSpeed);
    if (i % 10 == 0) sum += r.forecast(100.0).remaining_time;
  }
  (void)r.on_battery(1000.0, 11.0, 8.0, kNaN);  // a restart
  sum += r.forecast(100.0).soc;
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
  EXPECT_TRUE(std::isfinite(sum));
}
#endif

}  // namespace
}  // namespace quadpath
