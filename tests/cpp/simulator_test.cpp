#include "quadpath/simulator.hpp"

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;

Path ellipse() {
  return Path::from_sampler([](double t) { return Vector3d(8.0 * std::cos(t), 4.0 * std::sin(t), 1.0); }, 0.0,
                            2.0 * kPi, 4000, PathOptions{0.05, true});
}

Path hyperellipse() {
  return Path::from_sampler(
      [](double t) {
        const double c = std::cos(t), s = std::sin(t);
        return Vector3d(6.0 * std::copysign(std::sqrt(std::abs(c)), c), 6.0 * std::copysign(std::sqrt(std::abs(s)), s),
                        1.8);
      },
      0.0, 2.0 * kPi, 4000, PathOptions{0.05, true});
}

PathFollowingController constant_speed(Path path, double v) {
  ControllerConfig c;
  c.profile.mode = SpeedMode::Constant;
  c.profile.vmax = v;
  return PathFollowingController(std::move(path), c);
}

TEST(SimulatedVehicle, HoversOnAZeroCommandAndDrainsTheBatteryAtHoverPower) {
  SimulatedVehicle v;
  v.reset(Vector4d(0.0, 0.0, 1.0, 0.0));
  for (int i = 0; i < 10000; ++i) {
    const SimulatedVehicleStatus s = v.step(Vector4d::Zero(), 1e-3);
    ASSERT_EQ(s.vehicle, VehicleStatus::Ok);
    ASSERT_EQ(s.battery, BatteryStatus::Ok);
  }
  EXPECT_NEAR(v.vehicle().state().position_world.z(), 1.0, 1e-6);
  EXPECT_NEAR(v.power(), v.power_model().hover_power(v.config().vehicle), 1e-9);
  EXPECT_NEAR(v.battery().state().consumed_energy, v.power() * 10.0 / 3600.0, 1e-6);
}

TEST(SimulatedVehicle, FliesABodyVelocityCommand) {
  SimulatedVehicle v;
  v.reset(Vector4d(0.0, 0.0, 1.0, 0.0));
  for (int i = 0; i < 10000; ++i) (void)v.step(Vector4d(1.5, 0.0, 0.2, 0.1), 1e-3);
  const Vector4d u = v.vehicle().velocity_body();
  EXPECT_NEAR(u[0], 1.5, 0.03);
  EXPECT_NEAR(u[1], 0.0, 0.05);
  EXPECT_NEAR(u[2], 0.2, 0.01);
  EXPECT_NEAR(u[3], 0.1, 1e-6);
}

TEST(Simulate, FollowsTheEllipseForAFixedTime) {
  PathFollowingController c = constant_speed(ellipse(), 1.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 30.0;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);
  EXPECT_NEAR(r.metrics.time, 30.0, 1e-9);
  EXPECT_EQ(r.record.rows(), 30 * 50 + 1);
  EXPECT_LT(r.metrics.rmse, 0.1);
  EXPECT_NEAR(r.metrics.distance, 30.0, 1.0);  // V_d = 1 m/s
  EXPECT_NEAR(r.metrics.mean_speed, r.metrics.distance / r.metrics.time, 1e-12);
  // Energy comes from the battery model: ~55 W for 30 s.
  EXPECT_NEAR(r.metrics.consumed_energy, 55.0 * 30.0 / 3600.0, 0.02);
  EXPECT_GT(r.metrics.consumed_soc, 0.0);
  const auto col = [&](RecordColumn k) { return r.record.col(static_cast<int>(k)); };
  EXPECT_NEAR(col(RecordColumn::Time)(1) - col(RecordColumn::Time)(0), 0.02, 1e-12);
  EXPECT_NEAR(col(RecordColumn::Soc)(r.record.rows() - 1), r.metrics.final_soc, 1e-9);
  EXPECT_NEAR(col(RecordColumn::Travelled)(r.record.rows() - 1), r.metrics.distance, 0.05);
  EXPECT_TRUE(r.record.allFinite());
}

TEST(Simulate, ReportsTheControllerRateItFlew) {
  // 30 Hz does not divide 1 kHz: the controller runs every round(1000 / 30) = 33 dynamics steps, at 30.30 Hz.
  PathFollowingController c = constant_speed(ellipse(), 1.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 5.0;
  cfg.controller_rate = 30.0;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_NEAR(r.metrics.controller_rate, 1000.0 / 33.0, 1e-9);
  const auto t = r.record.col(static_cast<int>(RecordColumn::Time));
  EXPECT_NEAR(t(1) - t(0), 0.033, 1e-12);
  cfg.controller_rate = 50.0;
  EXPECT_NEAR(simulate(c, v, cfg).metrics.controller_rate, 50.0, 1e-9);
}

TEST(Simulate, RmseCoversEveryControllerStepWhateverIsRecorded) {
  PathFollowingController c = constant_speed(hyperellipse(), 2.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 20.0;
  const SimulationResult all = simulate(c, v, cfg);
  cfg.record_every = 7;
  const SimulationResult sparse = simulate(c, v, cfg);
  EXPECT_EQ(sparse.record.rows(), 20 * 50 / 7 + 1);
  EXPECT_DOUBLE_EQ(sparse.metrics.rmse, all.metrics.rmse);
  EXPECT_DOUBLE_EQ(sparse.metrics.max_error, all.metrics.max_error);
  const auto d = all.record.col(static_cast<int>(RecordColumn::PathDistance));
  EXPECT_NEAR(all.metrics.rmse, std::sqrt(d.squaredNorm() / static_cast<double>(d.size())), 1e-12);
}

TEST(Simulate, StopsAtTheTravelledDistance) {
  PathFollowingController c = constant_speed(ellipse(), 2.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 1000.0;
  cfg.max_distance = 50.0;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Distance);
  EXPECT_NEAR(r.metrics.distance, 50.0, 0.01);
  EXPECT_NEAR(r.metrics.time, 25.0, 1.5);
}

TEST(Simulate, ConstantThreeMetresPerSecondOnTheHyperellipseIsAForcedLanding) {
  // Table III: at a constant 3 m/s the AR.Drone could not follow the hyperellipse. With the link dead time
  // of the paper's setup the simulated vehicle leaves the 0.75 m error band too; the curvature profile does not.
  SimulationConfig cfg;
  cfg.duration = 60.0;
  cfg.controller_rate = 30.0;
  cfg.command_delay = 0.1;
  cfg.max_tracking_error = 0.75;
  PathFollowingController fast = constant_speed(hyperellipse(), 3.0);
  SimulatedVehicle v;
  const SimulationResult failed = simulate(fast, v, cfg);
  EXPECT_EQ(failed.metrics.stop_reason, StopReason::TrackingError);
  EXPECT_GT(failed.metrics.max_error, 0.75);
  EXPECT_LT(failed.metrics.time, 60.0);

  ControllerConfig profile;
  profile.profile.vmax = 3.0;
  PathFollowingController curvature(hyperellipse(), profile);
  const SimulationResult ok = simulate(curvature, v, cfg);
  EXPECT_EQ(ok.metrics.stop_reason, StopReason::Duration);
  EXPECT_LT(ok.metrics.max_error, 0.4);
}

TEST(Simulate, StopsWhenTheBatteryIsEmpty) {
  SimulatedVehicleConfig vc;
  vc.battery.capacity = 0.01;  // 10 mAh: a few seconds at hover
  SimulatedVehicle v(vc);
  PathFollowingController c = constant_speed(ellipse(), 1.0);
  SimulationConfig cfg;
  cfg.duration = 120.0;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::BatteryEmpty);
  EXPECT_LT(r.metrics.time, 10.0);
  EXPECT_GT(r.metrics.consumed_soc, 0.8);
}

TEST(Simulate, CommandDelayDegradesTracking) {
  SimulationConfig cfg;
  cfg.duration = 40.0;
  PathFollowingController a = constant_speed(hyperellipse(), 2.0);
  PathFollowingController b = constant_speed(hyperellipse(), 2.0);
  SimulatedVehicle v;
  const double direct = simulate(a, v, cfg).metrics.rmse;
  cfg.command_delay = 0.2;
  const double delayed = simulate(b, v, cfg).metrics.rmse;
  EXPECT_GT(delayed, 1.2 * direct);
}

TEST(Simulate, InvalidConfigNamesTheField) {
  PathFollowingController c = constant_speed(ellipse(), 1.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.dynamics_rate = 100.0;
  try {
    (void)simulate(c, v, cfg);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("dynamics_rate"), std::string::npos) << e.what();
  }
  SimulationConfig d;
  d.duration = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW((void)simulate(c, v, d), std::invalid_argument);
  SimulatedVehicleConfig vc;
  vc.battery.capacity = -1.0;
  EXPECT_THROW(SimulatedVehicle{vc}, std::invalid_argument);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(SimulatedVehicle, StepAllocatesNothing) {
  SimulatedVehicleConfig vc;
  vc.vehicle.velocity_noise_std = 0.05;
  SimulatedVehicle v(vc);
  v.reset(Vector4d(0.0, 0.0, 1.0, 0.0));
  (void)v.step(Vector4d(1.0, 0.5, 0.0, 0.1), 1e-3);
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);  // Eigen allocates through malloc, not operator new
  for (int i = 0; i < 5000; ++i) (void)v.step(Vector4d(1.0, 0.5, 0.1, 0.1), 1e-3);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
}

TEST(Simulate, AllocationsDoNotGrowWithTheFlightLength) {
  // The record and the delay line are allocated before the loop; the loop itself allocates nothing, so a
  // 60 s flight makes exactly as many allocations as a 10 s one.
  auto count = [](double duration) {
    PathFollowingController c = constant_speed(ellipse(), 1.5);
    SimulatedVehicle v;
    SimulationConfig cfg;
    cfg.duration = duration;
    cfg.command_delay = 0.1;
    const std::size_t before = test::allocation_count();
    const SimulationResult r = simulate(c, v, cfg);
    EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);
    return test::allocation_count() - before;
  };
  EXPECT_EQ(count(10.0), count(60.0));
}
#endif

/// Adaptation stage that looks at Eigen's malloc flag from inside the flight loop (and optionally allocates).
class ProbeAdaptation final : public AdaptationStage {
 public:
  explicit ProbeAdaptation(bool allocate) : allocate_(allocate) {}
  AttitudeCommand update(const Vector4d& command_body, const Vector4d& measured_body, double dt) noexcept override {
    ++calls;
    if (Eigen::internal::is_malloc_allowed()) ++calls_with_malloc_allowed;
    AttitudeCommand c = inner_.update(command_body, measured_body, dt);
    if (allocate_) {
      Eigen::VectorXd scratch = Eigen::VectorXd::Constant(64, 1e-9);  // a dynamic Eigen allocation
      c.pitch += scratch.sum();
    }
    return c;
  }
  void reset() noexcept override { inner_.reset(); }
  long calls{0};
  long calls_with_malloc_allowed{0};

 private:
  PidVelocityAdaptation inner_{};
  bool allocate_;
};

TEST(Simulate, TheFlightLoopRunsWithEigenMallocForbidden) {
  // The record is allocated before the loop; inside it Eigen's malloc check is armed (test build), and it is
  // restored afterwards.
  auto probe = std::make_unique<ProbeAdaptation>(false);
  ProbeAdaptation* p = probe.get();
  SimulatedVehicle v(SimulatedVehicleConfig{}, std::move(probe));
  PathFollowingController c = constant_speed(ellipse(), 1.5);
  SimulationConfig cfg;
  cfg.duration = 5.0;
  cfg.command_delay = 0.1;
  ASSERT_TRUE(Eigen::internal::is_malloc_allowed());
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);
  EXPECT_GT(p->calls, 200);
  EXPECT_EQ(p->calls_with_malloc_allowed, 0);
  EXPECT_TRUE(Eigen::internal::is_malloc_allowed());
}

TEST(Simulate, AnEigenAllocationInsideTheFlightLoopAborts) {
  EXPECT_DEATH(
      {
        SimulatedVehicle v(SimulatedVehicleConfig{}, std::make_unique<ProbeAdaptation>(true));
        PathFollowingController c = constant_speed(ellipse(), 1.5);
        SimulationConfig cfg;
        cfg.duration = 1.0;
        (void)simulate(c, v, cfg);
      },
      "heap allocation is forbidden");
}

}  // namespace
TEST(Simulate, AHeadwindTheVehicleCannotBeatIsAStall) {
  // 8 m/s of wind against a 1 m/s path: the reference cannot advance; the flight stops as Stalled, not as an
  // endless hover that looks like tracking.
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> pts(2, 3);
  pts << 0, 0, 1, 20, 0, 1;
  PathFollowingController c = constant_speed(Path(pts, PathOptions{0.05, false}), 1.0);
  SimulatedVehicleConfig vc;
  vc.vehicle.wind_world = Vector3d(-8.0, 0.0, 0.0);
  SimulatedVehicle v(vc);
  SimulationConfig sc;
  sc.duration = 60.0;
  sc.max_tracking_error = std::numeric_limits<double>::infinity();
  const SimulationResult r = simulate(c, v, sc);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Stalled);
  EXPECT_LT(r.metrics.time, 30.0);
  const auto last = r.record.row(r.record.rows() - 1);
  EXPECT_EQ(static_cast<int>(last[static_cast<int>(RecordColumn::ControllerStatus)]), static_cast<int>(Status::Stalled));
  EXPECT_LT(last[static_cast<int>(RecordColumn::Progress)], 20.0);
}

TEST(Simulate, EveryConfigStructValidatesItself) {
  EXPECT_NO_THROW(SimulatedVehicleConfig{}.validate());
  SimulatedVehicleConfig bad;
  bad.battery.capacity = -1.0;
  try {
    bad.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("BatteryParams.capacity"), std::string::npos);
  }
  PidGains g;
  g.ki = std::nan("");
  EXPECT_THROW(g.validate(), std::invalid_argument);
}

}  // namespace quadpath
