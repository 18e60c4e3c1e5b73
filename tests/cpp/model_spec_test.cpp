#include "quadpath/models/model_spec.hpp"

#include "quadpath/models/power.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace quadpath {
namespace {

constexpr double kTol = 1e-12;

TEST(ModelSpec, APresetNameGivesThePreset) {
  const BatteryParams p = battery_from_spec("ardrone2_3s1050");
  const BatteryParams d = battery_preset("ardrone2_3s1050");
  EXPECT_EQ(p.series_cells, d.series_cells);
  EXPECT_NEAR(p.capacity, d.capacity, kTol);
  EXPECT_NEAR(p.r0, d.r0, kTol);
}

TEST(ModelSpec, CellsAndCapacityScaleTheResistancesInverselyToCapacity) {
  const BatteryParams base = battery_preset("ardrone2_3s1050");
  const BatteryParams p = battery_from_spec("4s5000");
  EXPECT_EQ(p.series_cells, 4);
  EXPECT_NEAR(p.capacity, 5.0, kTol);
  EXPECT_NEAR(p.r0, base.r0 * 1.05 / 5.0, kTol);
  EXPECT_NEAR(p.rc_resistance[0], base.rc_resistance[0] * 1.05 / 5.0, kTol);
  EXPECT_EQ(battery_from_spec("1S240").series_cells, 1);
}

TEST(ModelSpec, FieldOverridesApplyAfterTheBase) {
  const BatteryParams p = battery_from_spec("6s5000, r0=0.004,capacity_mah=4800");
  EXPECT_EQ(p.series_cells, 6);
  EXPECT_NEAR(p.capacity, 4.8, kTol);
  EXPECT_NEAR(p.r0, 0.004, kTol);
  const BatteryParams q = battery_from_spec("series_cells=2,capacity=2.2");
  EXPECT_EQ(q.series_cells, 2);
  EXPECT_NEAR(q.capacity, 2.2, kTol);
}

TEST(ModelSpec, BadBatterySpecsNameTheProblem) {
  for (const std::string bad : {"", "lipo", "4s", "s5000", "4s0", "r0=abc", "r0=-1", "voltage=12", "4s5000,3s1000",
                                "series_cells=2.5", "capacity=nan"}) {
    EXPECT_THROW((void)battery_from_spec(bad), std::invalid_argument) << bad;
  }
  try {
    (void)battery_from_spec("voltage=12");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("series_cells"), std::string::npos) << e.what();  // names the fields
  }
}

TEST(ModelSpec, OneVehicleSpecFeedsTheVehicleAndThePowerModel) {
  const std::string spec = "mass=1.5,max_thrust=30,rotor_radius=0.12,avionics_power=8";
  const VehicleParams v = vehicle_from_spec(spec);
  const PowerParams p = power_from_spec(spec);
  EXPECT_NEAR(v.mass, 1.5, kTol);
  EXPECT_NEAR(v.max_thrust, 30.0, kTol);
  EXPECT_NEAR(p.rotor_radius, 0.12, kTol);
  EXPECT_NEAR(p.avionics_power, 8.0, kTol);
  EXPECT_NEAR(vehicle_from_spec("ardrone2").mass, vehicle_preset("ardrone2").mass, kTol);
  EXPECT_NEAR(vehicle_from_spec("ardrone2,mass=0.42").mass, 0.42, kTol);
  EXPECT_THROW((void)vehicle_from_spec("wingspan=2"), std::invalid_argument);
  EXPECT_THROW((void)vehicle_from_spec("mass=-1"), std::invalid_argument);  // validate()
  EXPECT_THROW((void)power_from_spec("rotor_count=0"), std::invalid_argument);
}

TEST(ModelSpec, TheCrazyflie2PresetsParseAndValidate) {
  const VehicleParams bare = vehicle_from_spec("crazyflie2");
  const VehicleParams decks = vehicle_from_spec("crazyflie2_decks");
  EXPECT_NEAR(bare.mass, 0.027, kTol);  // Bitcraze datasheet
  EXPECT_NEAR(decks.mass, kCrazyflie2DeckMass, kTol);
  EXPECT_NEAR(vehicle_from_spec("crazyflie2_decks,mass=0.035").mass, 0.035, kTol);  // the stated mass, overridden
  EXPECT_GT(bare.max_thrust, decks.mass * decks.gravity);  // it hovers with its decks
  const PowerParams p = power_from_spec("crazyflie2_decks");
  EXPECT_NEAR(p.rotor_radius, 0.0225, kTol);
  EXPECT_NEAR(p.avionics_power, 0.24 * 4.01, kTol);
  const double hover = PowerModel(p).hover_power(decks);
  EXPECT_GT(hover, 7.0);  // Bitcraze's stand: 8.72 W at 32.8 g
  EXPECT_LT(hover, 10.0);
  const BatteryParams b = battery_from_spec("crazyflie2");
  EXPECT_EQ(b.series_cells, 1);
  EXPECT_NEAR(b.capacity, 0.240, kTol);
  EXPECT_NEAR(battery_from_spec("crazyflie2_1s240,r0=0.25").r0, 0.25, kTol);
  EXPECT_NO_THROW(b.validate());
  EXPECT_NO_THROW(bare.validate());
  EXPECT_NO_THROW(p.validate());
}

TEST(ModelSpec, ASpecFileIsOneItemPerLineWithComments) {
  EXPECT_EQ(spec_from_text("# my pack\n4s5000\n\nr0 = 0.004  # measured\n"), "4s5000,r0 = 0.004");
  EXPECT_NEAR(battery_from_spec(spec_from_text("4s5000\nr0 = 0.004\n")).r0, 0.004, kTol);
}

}  // namespace
}  // namespace quadpath
