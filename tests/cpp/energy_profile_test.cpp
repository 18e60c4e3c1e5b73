#include "quadpath/energy/energy_profile.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "quadpath/core/controller.hpp"
#include "quadpath/sim/simulation_setup.hpp"
#include "quadpath/sim/simulator.hpp"
#include "test_util.hpp"

using namespace quadpath;
using Rows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

namespace {

/// Relative slack allowed on a bound: the optimiser's own floating-point slack.
constexpr double kBoundSlack = 1e-6;

Path straight(double length, double spacing = 0.05) {
  Rows pts(2, 3);
  pts << 0, 0, 1, length, 0, 1;
  return Path(pts, PathOptions{spacing, false});
}

Path circle(double radius) {
  return Path::from_sampler([radius](double t) { return Vector3d(radius * std::cos(t), radius * std::sin(t), 1.0); },
                            0.0, 2.0 * quadpath::test::kPi, 4000, PathOptions{0.05, true});
}

/// A waypoint mission with a stop (a 90 deg turn), a rounded corner, a climb and a speed limit on one leg.
Path mission() {
  Rows pts(5, 3);
  pts << 0, 0, 1, 12, 0, 1, 12, 10, 2, 20, 16, 2, 30, 16, 1;
  return Path(pts, PathOptions{}, {}, {3.0, 3.0, 0.8, 3.0, 3.0});
}

/// Every bound of the formulation holds on the profile found.
void expect_within_bounds(const Path& path, const EnergyProfile& e, const EnergyProfileParams& prm) {
  const Eigen::VectorXd& gamma = path.curvature();
  for (int i = 0; i < path.size(); ++i) {
    EXPECT_GE(e.speed[i], 0.0);
    EXPECT_LE(e.speed[i], prm.vmax * (1.0 + kBoundSlack)) << i;
    if (path.has_speed_limit()) {
      EXPECT_LE(e.speed[i], path.speed_limit()[i] * (1.0 + kBoundSlack)) << i;
    }
    EXPECT_LE(e.speed[i] * e.speed[i] * std::abs(gamma[i]), e.lateral_limit * (1.0 + kBoundSlack)) << i;
  }
  for (int s : path.stops()) EXPECT_EQ(e.speed[s], 0.0) << "stop " << s;
  for (Eigen::Index i = 0; i < e.acceleration.size(); ++i) {
    EXPECT_LE(std::abs(e.acceleration[i]), prm.max_acceleration * (1.0 + kBoundSlack)) << i;
    EXPECT_LE(e.lateral_acceleration[i], e.lateral_limit * (1.0 + kBoundSlack)) << i;
    EXPECT_LE(e.tilt[i], e.tilt_limit * (1.0 + kBoundSlack)) << i;
  }
}

}  // namespace

TEST(EnergyProfile, OnAStraightLineItReachesTheSpeedCheapestPerMetre) {
  // No curvature: away from the ends the optimum cruises at the v minimising P_bat(v) / v of the power model at
  // zero acceleration, or at V_max when that is lower.
  VehicleParams vehicle = vehicle_preset("ardrone2");  // the rigid body: quadratic body drag, a cheapest speed
  vehicle.max_tilt = 0.8;                               // so the tilt limit does not bind first
  const PowerParams power = power_preset("ardrone2");
  const BatteryParams battery = battery_preset("3s1050");
  const PowerModel model(power);
  EnergyProfileParams prm;
  prm.vmax = 15.0;
  prm.tilt_fraction = 1.0;
  double best_v = 0.0, best = 1e300;
  for (double v = 0.5; v <= 15.0; v += 0.001) {
    const double per_metre = steady_draw(battery, 1.0, model.path_flight_power(vehicle, v, 0.0, 0.0)).chemical_power / v;
    if (per_metre < best) {
      best = per_metre;
      best_v = v;
    }
  }
  ASSERT_GT(best_v, 2.0);
  ASSERT_LT(best_v, 14.0);  // an interior minimum, below V_max
  const Path line = straight(400.0, 0.25);
  const EnergyProfile e = optimal_speed_profile(line, vehicle, power, battery, prm);
  const int mid = line.size() / 2;
  // The b grid's resolution at best_v: db / (2 v); plus the flatness of the cost near its minimum.
  const double resolution = e.level_step / (2.0 * best_v);
  EXPECT_NEAR(e.speed[mid], best_v, 0.05 + resolution) << "level step " << e.level_step;
  expect_within_bounds(line, e, prm);
  // Bounded by V_max: with V_max below the cheapest speed, the cruise is V_max (to the grid's top level).
  prm.vmax = 0.5 * best_v;
  const EnergyProfile capped = optimal_speed_profile(line, vehicle, power, battery, prm);
  EXPECT_LE(capped.speed[mid], prm.vmax);
  EXPECT_GT(capped.speed[mid], prm.vmax - capped.level_step / (2.0 * prm.vmax) - 1e-12);
  expect_within_bounds(line, capped, prm);
}

TEST(EnergyProfile, TheResultSatisfiesEveryBound) {
  const SimulationSetup paper = simulation_setup("paper");
  const VehicleParams& vehicle = paper.vehicle.vehicle;
  EnergyProfileParams prm;
  prm.vmax = 3.0;
  prm.max_acceleration = 0.6;
  prm.max_lateral_acceleration = 0.8;
  for (const Path& path : {quadpath::test::paper_ellipse(), quadpath::test::paper_hyperellipse(), mission()}) {
    const EnergyProfile e = optimal_speed_profile(path, vehicle, paper.vehicle.power, paper.vehicle.battery, prm);
    expect_within_bounds(path, e, prm);
    EXPECT_GT(e.time, 0.0);
    EXPECT_GT(e.battery_energy, e.electrical_energy);  // the pack's own losses come on top
    if (!path.closed()) {
      EXPECT_EQ(e.speed[0], 0.0);
      EXPECT_EQ(e.speed[path.size() - 1], 0.0);
    }
  }
  // The tilt limit binds when no lateral bound is given.
  prm.max_lateral_acceleration = std::numeric_limits<double>::infinity();
  const Path path = quadpath::test::paper_hyperellipse();
  const EnergyProfile e = optimal_speed_profile(path, vehicle, paper.vehicle.power, paper.vehicle.battery, prm);
  expect_within_bounds(path, e, prm);
  EXPECT_NEAR(e.tilt_limit, 0.7 * vehicle.max_tilt, 1e-12);
  EXPECT_GT(e.tilt.maxCoeff(), 0.9 * e.tilt_limit);
}

TEST(EnergyProfile, NeverExceedsTheLateralBoundOnACircle) {
  const VehicleParams vehicle = vehicle_preset("ardrone2_identified");
  for (double a_lat : {0.2, 0.5, 1.0}) {
    EnergyProfileParams prm;
    prm.vmax = 5.0;
    prm.max_lateral_acceleration = a_lat;
    const Path c = circle(3.0);
    const EnergyProfile e = optimal_speed_profile(c, vehicle, power_preset("ardrone2"), battery_preset("3s1050"), prm);
    expect_within_bounds(c, e, prm);
    EXPECT_LE(e.lateral_acceleration.maxCoeff(), a_lat * (1.0 + kBoundSlack));
    // ... and flies close to it: on a circle the cheapest speed per metre is above sqrt(a_lat R).
    EXPECT_GT(e.lateral_acceleration.minCoeff(), 0.9 * a_lat);
  }
}

TEST(EnergyProfile, CostsNoMoreThanTheTimeOptimalAndEquation22Profiles) {
  // The optimum under its own model: no dearer than the other profiles evaluated with the same model and bounds,
  // but for its grid: speeds on levels of b spaced db lie up to db / (2 v^2) (relative) below a continuous cap, so
  // the time-optimal profile (on no grid) may be cheaper by that much where, as here, power is nearly flat in speed.
  // A finer grid closes the gap.
  const SimulationSetup paper = simulation_setup("paper");
  const VehicleParams& vehicle = paper.vehicle.vehicle;
  EnergyProfileParams prm;
  prm.vmax = 2.0;
  prm.max_lateral_acceleration = 0.6;
  prm.max_acceleration = 0.5;  // bounds under which the time-optimal profile keeps the tilt limit too
  const Path path = quadpath::test::paper_ellipse();
  const EnergyProfile opt = optimal_speed_profile(path, vehicle, paper.vehicle.power, paper.vehicle.battery, prm);
  const EnergyProfile fast = time_optimal_speed_profile(path, vehicle, paper.vehicle.power, paper.vehicle.battery, prm);
  ASSERT_LE(fast.tilt.maxCoeff(), fast.tilt_limit);  // a fair rival: it keeps every bound as well
  ASSERT_LE(fast.acceleration.cwiseAbs().maxCoeff(), prm.max_acceleration * (1.0 + kBoundSlack));
  const double grid_gap = opt.level_step / (2.0 * fast.speed.minCoeff() * fast.speed.minCoeff());
  EXPECT_LE(opt.cost, (1.0 + grid_gap) * fast.cost);
  EnergyProfileParams fine = prm;
  fine.levels_per_step = 16;
  const EnergyProfile opt_fine = optimal_speed_profile(path, vehicle, paper.vehicle.power, paper.vehicle.battery, fine);
  EXPECT_LT(opt_fine.level_step, 0.5 * opt.level_step);
  EXPECT_LT(opt_fine.cost / fast.cost - 1.0, 0.5 * std::max(opt.cost / fast.cost - 1.0, 1e-5));
  EXPECT_LE(fast.time, opt.time * (1.0 + 1e-9));
  const SpeedProfile eq22(path, SpeedProfileParams{SpeedMode::Curvature, 2.0, 2.0, 0.8, 0});
  const EnergyProfile e22 = evaluate_speed_profile(path, eq22.table(), vehicle, paper.vehicle.power,
                                                   paper.vehicle.battery, prm);
  EXPECT_LE(opt.cost, (1.0 + grid_gap) * e22.cost);
  EXPECT_LT(opt_fine.cost, e22.cost);
  // A heavy price on time makes the optimum the time-optimal profile.
  prm.time_weight = 1e4;
  const EnergyProfile hurry = optimal_speed_profile(path, vehicle, paper.vehicle.power, paper.vehicle.battery, prm);
  EXPECT_LT(hurry.time, 1.01 * fast.time);
}

TEST(EnergyProfile, ItsPredictedEnergyMatchesTheClosedLoopSimulator) {
  // Flown as a table by the controller in closed loop (true pose fed back, identified AR.Drone, 5 laps of the
  // ellipse), the electrical energy per metre is the optimiser's within 3 %: the simulator adds the tracking
  // corrections of eq. (2) and the inner loop's transients, which the optimiser leaves out.
  SimulationSetup setup = simulation_setup("default");
  setup.vehicle.vehicle = vehicle_preset("ardrone2_identified");
  setup.vehicle.adaptation.max_tilt = setup.vehicle.vehicle.max_tilt;
  EnergyProfileParams prm;
  prm.vmax = 2.0;
  prm.max_lateral_acceleration = 0.8;
  const Path path = quadpath::test::paper_ellipse();
  const EnergyProfile e = optimal_speed_profile(path, setup.vehicle.vehicle, setup.vehicle.power,
                                                setup.vehicle.battery, prm);
  ControllerConfig cc;
  cc.profile = e.table();
  PathFollowingController controller(path, cc);
  SimulatedVehicle vehicle(setup.vehicle);
  SimulationConfig sc = setup.simulation;
  sc.max_distance = 5.0 * path.length();
  sc.duration = 10.0 * e.time * 5.0;
  const SimulationResult r = simulate(controller, vehicle, sc);
  ASSERT_EQ(r.metrics.stop_reason, StopReason::Distance);
  const double predicted = e.electrical_energy / e.length;
  const double flown = r.metrics.consumed_energy / r.metrics.distance;
  EXPECT_NEAR(flown / predicted, 1.0, 0.03) << "predicted " << predicted * 1000 << " mWh/m, flown " << flown * 1000;
  const double predicted_speed = e.length / e.time;
  EXPECT_NEAR(r.metrics.mean_speed / predicted_speed, 1.0, 0.05);
}

TEST(EnergyProfile, ATableFromTheOptimumFliesItsSpeeds) {
  const Path path = mission();
  const EnergyProfile e = optimal_speed_profile(path, vehicle_preset("ardrone2_identified"), power_preset("ardrone2"),
                                                battery_preset("3s1050"));
  const SpeedProfileParams t = e.table(0.1);
  ASSERT_EQ(t.table_s.size(), static_cast<std::size_t>(path.size()));
  const SpeedProfile sp(path, t);
  for (int i = 0; i < path.size(); ++i) {
    if (e.speed[i] >= 0.1) {
      EXPECT_NEAR(sp.at_index(i), e.speed[i], 1e-12) << i;
    } else {  // a stop or an end: its neighbours' speed (the controller's stop ramp brings V_d to 0 there)
      const double neighbours = std::max(e.speed[std::max(i - 1, 0)], e.speed[std::min(i + 1, path.size() - 1)]);
      EXPECT_NEAR(sp.at_index(i), std::max(0.1, neighbours), 1e-12) << i;
    }
  }
  for (int stop : path.stops()) EXPECT_GT(sp.at_index(stop), 0.1) << "stop " << stop;
  EXPECT_THROW((void)e.table(0.0), std::invalid_argument);
}

TEST(EnergyProfile, RejectsBadParametersNamingTheField) {
  auto message = [](const EnergyProfileParams& p) {
    try {
      p.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message(EnergyProfileParams{}), "");
  EnergyProfileParams p;
  p.vmax = 0.0;
  EXPECT_NE(message(p).find("EnergyProfileParams.vmax"), std::string::npos);
  p = {};
  p.max_acceleration = -1.0;
  EXPECT_NE(message(p).find("max_acceleration"), std::string::npos);
  p = {};
  p.tilt_fraction = 1.5;
  EXPECT_NE(message(p).find("tilt_fraction"), std::string::npos);
  p = {};
  p.max_lateral_acceleration = std::nan("");
  EXPECT_NE(message(p).find("max_lateral_acceleration"), std::string::npos);
  p = {};
  p.levels_per_step = 0;
  EXPECT_NE(message(p).find("levels_per_step"), std::string::npos);
  p = {};
  p.time_weight = -1.0;
  EXPECT_NE(message(p).find("time_weight"), std::string::npos);
  // A problem over max_decisions is refused before it is allocated.
  p = {};
  p.max_decisions = 1000;
  EXPECT_THROW((void)optimal_speed_profile(straight(100.0), VehicleParams{}, PowerParams{}, BatteryParams{}, p),
               std::invalid_argument);
  EXPECT_THROW((void)evaluate_speed_profile(straight(10.0), Eigen::VectorXd::Ones(3), VehicleParams{}, PowerParams{},
                                            BatteryParams{}),
               std::invalid_argument);
}
