#include "quadpath/models/battery.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kTol = 1e-9;

BatteryParams no_rc() {
  BatteryParams p;
  p.rc_resistance = {0.0, 0.0};
  return p;
}

TEST(Battery, OcvPolynomialAgreesWithHornersRuleToAFewUlp) {
  // cell_open_circuit_voltage evaluates the polynomial by Estrin's scheme; Horner's rule is the oracle.
  // Both round within a few eps of sum |c_k| soc^k (the alternating coefficients cancel to the OCV), so they
  // agree to 8 eps of that sum: below 1e-12 V.
  const BatteryParams b;
  constexpr double kEps = std::numeric_limits<double>::epsilon();
  for (int i = 0; i <= 1000; ++i) {
    const double soc = i / 1000.0;
    double horner = 0.0;
    double magnitude = 0.0;
    for (int k = kOcvOrder - 1; k >= 0; --k) {
      horner = horner * soc + b.ocv_coefficients[k];
      magnitude = magnitude * soc + std::abs(b.ocv_coefficients[k]);
    }
    EXPECT_NEAR(cell_open_circuit_voltage(b, soc), horner, 8.0 * kEps * magnitude) << "soc " << soc;
  }
}

TEST(Battery, PresetIsThePapersThreeCellPack) {
  const Battery b(battery_preset("3s1050"));
  EXPECT_EQ(b.params().series_cells, 3);
  EXPECT_DOUBLE_EQ(b.params().capacity, 1.05);
  EXPECT_NEAR(b.state().voltage, 3 * 4.2167, 1e-3);  // models.md section 4: OCV(1) = 4.217 V per cell
  EXPECT_NEAR(b.cell_ocv(0.5), 3.833, 1e-3);
  EXPECT_NEAR(b.cell_ocv(0.3), 3.749, 1e-3);
  EXPECT_NEAR(b.cell_ocv(0.0), 2.588, 1e-3);
}

TEST(Battery, ConstantCurrentDischargeMatchesTheAnalyticSoc) {
  Battery b;
  const double current = 5.0, dt = 0.01;
  for (int i = 0; i < 36000; ++i) ASSERT_EQ(b.step_current(current, dt), BatteryStatus::Ok);
  const double expected = 1.0 - current * 360.0 / (3600.0 * 1.05);
  EXPECT_NEAR(b.state().soc, expected, 1e-9);
  EXPECT_NEAR(b.state().consumed_charge, 500.0, 1e-6);  // 5 A for 0.1 h = 500 mAh
  EXPECT_NEAR(b.state().consumed_soc * 1050.0, 500.0, 1e-6);
}

TEST(Battery, VoltageSagsByR0TimesCurrentAtOnce) {
  Battery b(no_rc());
  const double ocv = b.state().voltage;
  (void)b.step_current(10.0, 1e-6);
  EXPECT_NEAR(b.state().voltage, 3.0 * (b.cell_ocv(b.state().soc) - 0.025 * 10.0), kTol);
  EXPECT_NEAR(ocv - b.state().voltage, 0.75, 1e-3);
}

TEST(Battery, RcBranchHasAnExactStepResponse) {
  BatteryParams p;
  p.rc_resistance = {0.015, 0.0};
  p.rc_time_constant = {20.0, 100.0};
  Battery b(p);
  const double current = 4.0;
  for (int i = 0; i < 2000; ++i) (void)b.step_current(current, 0.01);  // 20 s = one time constant
  EXPECT_NEAR(b.state().rc_voltage[0], 0.015 * current * (1.0 - std::exp(-1.0)), 1e-12);
  const double v_expected = 3.0 * (b.cell_ocv(b.state().soc) - 0.025 * current - b.state().rc_voltage[0]);
  EXPECT_NEAR(b.state().voltage, v_expected, kTol);
  // Relaxation after the load is removed.
  for (int i = 0; i < 2000; ++i) (void)b.step_current(0.0, 0.01);
  EXPECT_NEAR(b.state().rc_voltage[0], 0.015 * current * (1.0 - std::exp(-1.0)) * std::exp(-1.0), 1e-12);
}

TEST(Battery, ConstantPowerLoadSolvesPEqualsVI) {
  Battery b;
  for (int i = 0; i < 1000; ++i) (void)b.step_current(4.0, 0.1);  // polarise the RC branch first
  const double power = 55.0;
  const double i = b.current_for_power(power);
  const BatteryParams& p = b.params();
  const double v = 3.0 * (b.cell_ocv(b.state().soc) - p.r0 * i - b.state().rc_voltage[0] - b.state().rc_voltage[1]);
  EXPECT_NEAR(v * i, power, 1e-9);
  ASSERT_EQ(b.step_power(power, 0.01), BatteryStatus::Ok);
  EXPECT_NEAR(b.state().power, power, 1e-9);
  EXPECT_NEAR(b.state().current, i, kTol);
}

TEST(Battery, HoverLoadReachesTenPercentInAboutElevenMinutes) {
  // models.md section 4 [E]: R0 = 25 mOhm/cell, one RC, 55 W -> 10 % SOC in ~11 min.
  Battery b;
  double t = 0.0;
  while (b.state().soc > 0.10) {
    ASSERT_EQ(b.step_power(55.0, 0.1), BatteryStatus::Ok);
    t += 0.1;
  }
  EXPECT_GT(t / 60.0, 10.0);
  EXPECT_LT(t / 60.0, 12.5);
  EXPECT_NEAR(b.state().consumed_energy, 55.0 * t / 3600.0, 1e-6);
}

TEST(Battery, RefusesALoadItCannotCarryAndKeepsItsState) {
  Battery b;
  const double pmax = b.max_power();
  EXPECT_NEAR(pmax, std::pow(3.0 * b.cell_ocv(1.0), 2) / (4.0 * 3.0 * 0.025), 1e-9);
  const BatteryState before = b.state();
  EXPECT_EQ(b.step_power(1.01 * pmax, 0.01), BatteryStatus::Overload);
  EXPECT_EQ(b.state().soc, before.soc);
  EXPECT_EQ(b.state().time, before.time);
  EXPECT_TRUE(std::isnan(b.current_for_power(1.01 * pmax)));
  EXPECT_EQ(b.step_power(0.99 * pmax, 0.01), BatteryStatus::Empty);  // deliverable, but the voltage is below cut-off
}

/// Discharges at 55 W until the status leaves Ok; returns the state of the last Ok step.
BatteryState discharge_until_not_ok(Battery& b, BatteryStatus& s) {
  BatteryState last_ok = b.state();
  s = BatteryStatus::Ok;
  for (int steps = 0; s == BatteryStatus::Ok && steps < 100000; ++steps) {
    last_ok = b.state();
    s = b.step_power(55.0, 0.1);
  }
  return last_ok;
}

TEST(Battery, ReportsEmptyAtTheCutOffOrZeroSoc) {
  // Empty = SOC 0 or terminal voltage below N_s x cutoff_cell_voltage, reported on the step that crosses it.
  double soc_at_empty_3v = 0.0;
  for (const double cutoff : {3.0, 3.5}) {
    BatteryParams p;
    p.cutoff_cell_voltage = cutoff;
    Battery b(p);
    const double v_cut = 3.0 * cutoff;  // 9.0 V / 10.5 V for the 3S pack
    BatteryStatus s{};
    const BatteryState last_ok = discharge_until_not_ok(b, s);
    ASSERT_EQ(s, BatteryStatus::Empty) << "cutoff " << cutoff;
    // Not early: the Empty step is below the cut-off (or at SOC 0) ...
    EXPECT_TRUE(b.state().voltage < v_cut || b.state().soc <= 0.0)
        << "cutoff " << cutoff << ": voltage " << b.state().voltage << ", soc " << b.state().soc;
    // ... nor late: the step before it was still above, with charge left.
    EXPECT_GE(last_ok.voltage, v_cut) << "cutoff " << cutoff;
    EXPECT_GT(last_ok.soc, 0.0);
    if (cutoff == 3.0) soc_at_empty_3v = b.state().soc;
    else EXPECT_GT(b.state().soc, soc_at_empty_3v + 0.05);  // a higher cut-off stops with more charge left
  }
  EXPECT_LT(soc_at_empty_3v, 0.15);
  // Without a voltage cut-off the pack runs to SOC 0.
  BatteryParams p;
  p.cutoff_cell_voltage = 0.0;
  Battery b(p);
  BatteryStatus s{};
  (void)discharge_until_not_ok(b, s);
  EXPECT_EQ(s, BatteryStatus::Empty);
  EXPECT_EQ(b.state().soc, 0.0);
}

TEST(Battery, RejectsInvalidLoads) {
  Battery b;
  EXPECT_EQ(b.step_power(-1.0, 0.1), BatteryStatus::InvalidInput);
  EXPECT_EQ(b.step_power(std::numeric_limits<double>::quiet_NaN(), 0.1), BatteryStatus::InvalidInput);
  EXPECT_EQ(b.step_current(1.0, 0.0), BatteryStatus::InvalidInput);
  EXPECT_EQ(b.state().time, 0.0);
}

TEST(Battery, ResetRestoresTheStartState) {
  Battery b;
  for (int i = 0; i < 100; ++i) (void)b.step_current(5.0, 1.0);
  b.reset(0.5);
  EXPECT_DOUBLE_EQ(b.state().soc, 0.5);
  EXPECT_DOUBLE_EQ(b.state().consumed_charge, 0.0);
  EXPECT_DOUBLE_EQ(b.state().rc_voltage[0], 0.0);
  EXPECT_THROW(b.reset(1.5), std::invalid_argument);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(Battery, StepsAllocateNothing) {
  Battery b;
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 5000; ++i) {
    (void)b.step_power(55.0 + 0.01 * (i % 100), 0.01);
    (void)b.step_current(1.0, 0.001);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
  EXPECT_LT(b.state().soc, 1.0);
}
#endif

TEST(Battery, SteadyDrawAddsTheLossesOfEveryResistance) {
  const BatteryParams b = battery_preset("3s1050");
  const double e = 3.0 * cell_open_circuit_voltage(b, 0.7);
  const double r = 3.0 * (b.r0 + b.rc_resistance[0] + b.rc_resistance[1]);
  const SteadyDraw d = steady_draw(b, 0.7, 55.0);
  EXPECT_NEAR(d.voltage * d.current, 55.0, 1e-9);                       // delivers P
  EXPECT_NEAR(d.voltage, e - r * d.current, 1e-12);                     // through the settled resistances
  EXPECT_NEAR(d.chemical_power, 55.0 + r * d.current * d.current, 1e-9);  // and loses R I^2 on top
  EXPECT_NEAR(cell_open_circuit_voltage(b, 0.7), Battery(b).cell_ocv(0.7), 1e-15);
  EXPECT_EQ(steady_draw(b, 0.7, 0.0).current, 0.0);
  // Beyond E^2 / (4 R) the pack cannot deliver: NaN, as Battery::current_for_power.
  EXPECT_TRUE(std::isnan(steady_draw(b, 0.7, 1.01 * e * e / (4.0 * r)).current));
  EXPECT_TRUE(std::isnan(steady_draw(b, 0.7, -1.0).current));
  EXPECT_TRUE(std::isnan(steady_draw(b, 0.7, std::nan("")).chemical_power));
}

TEST(Battery, InvalidParametersNameTheField) {
  BatteryParams p;
  p.capacity = -1.0;
  try {
    Battery b(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("capacity"), std::string::npos) << e.what();
  }
  BatteryParams q;
  q.r0 = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Battery{q}, std::invalid_argument);
  BatteryParams r;
  r.series_cells = 0;
  EXPECT_THROW(Battery{r}, std::invalid_argument);
  EXPECT_THROW((void)battery_preset("6s"), std::invalid_argument);
}

TEST(Battery, FirmwareOcvTableIsTheCrazyflieFirmwaresOwn) {
  // bat671723HS25C of bitcraze/crazyflie-firmware src/hal/src/pm_stm32f4.c: 3.00 V at 0 %, ..., 4.10 V at 90 %.
  const BatteryParams b = battery_preset("crazyflie2_fw");
  EXPECT_EQ(b.ocv_table_points, kOcvTableMaxPoints);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 0.0), 3.00, kTol);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 0.1), 3.78, kTol);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 0.5), 3.92, kTol);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 0.9), 4.10, kTol);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 1.0), 4.20, kTol);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 0.55), 0.5 * (3.92 + 3.96), kTol);  // linear in between
  EXPECT_NEAR(cell_open_circuit_voltage_slope(b, 0.55), (3.96 - 3.92) * 10.0, kTol);
  EXPECT_NEAR(cell_open_circuit_voltage(b, 1.5), 4.20, kTol);  // clamped
  for (const double soc : {0.03, 0.25, 0.5, 0.83, 0.97}) {
    EXPECT_NEAR(soc_from_open_circuit_voltage(b, cell_open_circuit_voltage(b, soc)), soc, 1e-9);
  }
  EXPECT_EQ(soc_from_open_circuit_voltage(b, 2.5), 0.0);
  EXPECT_EQ(soc_from_open_circuit_voltage(b, 4.5), 1.0);
  EXPECT_TRUE(std::isnan(soc_from_open_circuit_voltage(b, std::nan(""))));
  EXPECT_EQ(b.series_cells, 1);
  EXPECT_DOUBLE_EQ(b.capacity, 0.240);
  // The polynomial's slope is its derivative (checked by a central difference).
  const BatteryParams poly;
  const double h = 1e-6;
  EXPECT_NEAR(cell_open_circuit_voltage_slope(poly, 0.4),
              (cell_open_circuit_voltage(poly, 0.4 + h) - cell_open_circuit_voltage(poly, 0.4 - h)) / (2 * h), 1e-5);
  // The default pack keeps its polynomial.
  EXPECT_EQ(BatteryParams{}.ocv_table_points, 0);
}

TEST(Battery, OcvTableThatIsNotATableIsRefusedNamingTheField) {
  BatteryParams p = crazyflie2_fw_battery_params();
  p.ocv_table[4] = 3.0;  // below ocv_table[3]
  try {
    p.validate();
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ocv_table[4]"), std::string::npos) << e.what();
  }
  BatteryParams q = crazyflie2_fw_battery_params();
  q.ocv_table_points = 1;
  EXPECT_THROW(q.validate(), std::invalid_argument);
  q.ocv_table_points = 12;
  EXPECT_THROW(q.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace quadpath
