#include "quadpath/sim/simulation_setup.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace quadpath {
namespace {

TEST(SimulationSetup, DefaultIsTheStructsDefaults) {
  const SimulationSetup s = simulation_setup("default");
  EXPECT_EQ(s.vehicle.vehicle.model, VehicleModel::RigidBody);
  EXPECT_FALSE(s.vehicle.navdata.enabled);
  EXPECT_EQ(s.simulation.pose_feedback, PoseFeedback::Truth);
  EXPECT_EQ(s.simulation.controller_rate, SimulationConfig{}.controller_rate);
  EXPECT_EQ(s.simulation.start_offset, 0.0);
  EXPECT_EQ(s.simulation.hover_overhead, 0.0);
}

TEST(SimulationSetup, PaperFliesTheIdentifiedArdroneOnItsDeadReckonedNavdata) {
  const SimulationSetup s = simulation_setup("paper");
  EXPECT_EQ(s.vehicle.vehicle.model, VehicleModel::Identified);
  EXPECT_TRUE(s.vehicle.navdata.enabled);
  EXPECT_EQ(s.simulation.pose_feedback, PoseFeedback::DeadReckoned);
  EXPECT_EQ(s.vehicle.adaptation.max_tilt, s.vehicle.vehicle.max_tilt);
  EXPECT_GT(s.simulation.command_delay, 0.0);
  EXPECT_GT(s.simulation.start_offset, 0.0);
  EXPECT_GT(s.simulation.hover_overhead, 0.0);
  EXPECT_LT(s.vehicle.battery.capacity, 1.05);  // the aged pack
  EXPECT_NO_THROW(s.vehicle.vehicle.validate());
  EXPECT_NO_THROW(s.vehicle.navdata.validate());
  EXPECT_NO_THROW(s.simulation.validate());
}

TEST(SimulationSetup, PaperSetupFliesTheEllipse) {
  SimulationSetup s = simulation_setup("paper");
  ControllerConfig cc;
  cc.profile.mode = SpeedMode::Constant;
  cc.profile.vmax = 1.5;
  constexpr double kPi = 3.14159265358979323846;
  PathFollowingController c(
      Path::from_sampler([](double t) { return Vector3d(8.0 * std::cos(t), 4.0 * std::sin(t), 1.0); }, 0.0,
                         2.0 * kPi, 4000, PathOptions{0.05, true}),
      cc);
  SimulatedVehicle v(s.vehicle);
  s.simulation.duration = 40.0;
  const SimulationResult r = simulate(c, v, s.simulation);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);
  EXPECT_GT(r.metrics.overhead_soc, 0.0);
  EXPECT_NE(r.metrics.true_rmse, r.metrics.rmse);  // measured on the dead-reckoned pose
  EXPECT_NEAR(r.metrics.controller_rate, 1000.0 / 33.0, 1e-9);
}

TEST(SimulationSetup, TheCrazyflie2SetUpFliesItsPresets) {
  const SimulationSetup s = simulation_setup("crazyflie2_decks");
  EXPECT_DOUBLE_EQ(s.vehicle.vehicle.mass, vehicle_preset("crazyflie2_decks").mass);
  EXPECT_DOUBLE_EQ(s.vehicle.power.motor_efficiency, power_preset("crazyflie2").motor_efficiency);
  EXPECT_EQ(s.vehicle.battery.series_cells, 1);
  EXPECT_DOUBLE_EQ(s.vehicle.adaptation.max_tilt, s.vehicle.vehicle.max_tilt);
  EXPECT_DOUBLE_EQ(simulation_setup("crazyflie2").vehicle.vehicle.mass, 0.027);
  ControllerConfig cc;
  cc.profile.mode = SpeedMode::Constant;
  cc.profile.vmax = 1.0;
  constexpr double kPi = 3.14159265358979323846;
  PathFollowingController c(
      Path::from_sampler([](double t) { return Vector3d(1.5 * std::cos(t), 1.0 * std::sin(t), 1.0); }, 0.0,
                         2.0 * kPi, 1000, PathOptions{0.05, true}),
      cc);
  SimulatedVehicle v(s.vehicle);
  SimulationConfig cfg = s.simulation;
  cfg.duration = 20.0;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);  // flies its 20 s: no stall, no empty pack
  EXPECT_LT(r.metrics.rmse, 0.2);
}

TEST(SimulationSetup, UnknownNameListsTheKnownOnes) {
  try {
    (void)simulation_setup("lab");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("paper"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace quadpath
