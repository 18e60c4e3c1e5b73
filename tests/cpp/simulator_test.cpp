#include "quadpath/sim/simulator.hpp"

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

// ---- navdata feedback, start offset, overhead (issue 14) ----

SimulatedVehicleConfig with_navdata(const NavdataParams& n) {
  SimulatedVehicleConfig v;
  v.navdata = n;
  v.navdata.enabled = true;
  return v;
}

TEST(Simulate, DeadReckonedFeedbackNeedsNavdata) {
  PathFollowingController c = constant_speed(ellipse(), 1.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.pose_feedback = PoseFeedback::DeadReckoned;
  try {
    (void)simulate(c, v, cfg);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pose_feedback"), std::string::npos) << e.what();
  }
}

TEST(Simulate, TrueErrorEqualsTheFedBackOneWithTheTruePose) {
  PathFollowingController c = constant_speed(ellipse(), 1.5);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 20.0;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.true_rmse, r.metrics.rmse);
  EXPECT_EQ(r.metrics.true_max_error, r.metrics.max_error);
  const auto col = [&](RecordColumn k) { return r.record.col(static_cast<int>(k)); };
  EXPECT_EQ((col(RecordColumn::XEstimate) - col(RecordColumn::X)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((col(RecordColumn::TruePathDistance) - col(RecordColumn::PathDistance)).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Simulate, DeadReckoningFromExactNavdataTracksLikeTheTruth) {
  NavdataParams exact;
  exact.velocity_resolution = exact.altitude_resolution = exact.yaw_resolution = 0.0;
  exact.latency = 0.0;
  exact.rate = 1000.0;
  PathFollowingController a = constant_speed(ellipse(), 1.5), b = constant_speed(ellipse(), 1.5);
  SimulatedVehicle truth_vehicle, nav_vehicle(with_navdata(exact));
  SimulationConfig cfg;
  cfg.duration = 40.0;
  const SimulationResult truth = simulate(a, truth_vehicle, cfg);
  cfg.pose_feedback = PoseFeedback::DeadReckoned;
  const SimulationResult dr = simulate(b, nav_vehicle, cfg);
  // Only the trapezoid's own error over 40 s of flight separates them.
  EXPECT_NEAR(dr.metrics.rmse, truth.metrics.rmse, 5e-3);
  EXPECT_NEAR(dr.metrics.true_rmse, truth.metrics.rmse, 5e-3);
  const auto& rec = dr.record;
  const long last = rec.rows() - 1;
  EXPECT_NEAR(rec(last, static_cast<int>(RecordColumn::XEstimate)), rec(last, static_cast<int>(RecordColumn::X)), 0.02);
}

TEST(Simulate, NoisyNavdataDriftsTheTruePositionAwayFromTheMeasuredOne) {
  NavdataParams n;
  n.velocity_noise_std = 0.03;
  n.velocity_bias_std = 0.02;
  n.yaw_drift_std = 2e-4;
  n.seed = 4;
  PathFollowingController c = constant_speed(ellipse(), 1.5);
  SimulatedVehicle v(with_navdata(n));
  SimulationConfig cfg;
  cfg.duration = 120.0;
  cfg.pose_feedback = PoseFeedback::DeadReckoned;
  const SimulationResult r = simulate(c, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);
  // The controller follows its estimate closely; the truth wanders with the estimate's drift.
  EXPECT_LT(r.metrics.rmse, 0.15);
  EXPECT_GT(r.metrics.true_rmse, r.metrics.rmse);
}

TEST(Simulate, StartsOffsetToTheLeftOfTheFirstTangent) {
  PathFollowingController c = constant_speed(ellipse(), 1.0);  // first point (8, 0, 1), tangent +y
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 1.0;
  cfg.start_offset = 2.5;
  cfg.max_tracking_error = 0.75;
  cfg.error_check_after_reaching_path = true;
  const SimulationResult r = simulate(c, v, cfg);
  const PathPoint p0 = c.path().point_at(0.0);  // the first segment's tangent, ~+y
  const Vector3d left = Vector3d(-p0.tangent.y(), p0.tangent.x(), 0.0).normalized();
  const Vector3d start = p0.point + 2.5 * left;
  EXPECT_NEAR(r.record(0, static_cast<int>(RecordColumn::X)), start.x(), 1e-9);
  EXPECT_NEAR(r.record(0, static_cast<int>(RecordColumn::Y)), start.y(), 1e-9);
  EXPECT_NEAR(start.x(), 5.5, 1e-3);  // inside the counter-clockwise ellipse
  EXPECT_GT(r.record(0, static_cast<int>(RecordColumn::PathDistance)), 2.3);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);  // not armed before the path is reached
  cfg.error_check_after_reaching_path = false;
  PathFollowingController c2 = constant_speed(ellipse(), 1.0);
  EXPECT_EQ(simulate(c2, v, cfg).metrics.stop_reason, StopReason::TrackingError);
}

TEST(Simulate, ArmsTheForcedLandingAtTheClosestApproachToThePath) {
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 40.0;
  cfg.start_offset = 2.5;
  cfg.error_check_after_reaching_path = true;
  PathFollowingController slow = constant_speed(ellipse(), 1.0);
  const SimulationResult r = simulate(slow, v, cfg);
  EXPECT_EQ(r.metrics.stop_reason, StopReason::Duration);
  EXPECT_NEAR(r.metrics.max_error, 2.5, 0.1);            // the start
  EXPECT_GT(r.metrics.max_error_on_path, 0.0);           // armed ...
  EXPECT_LT(r.metrics.max_error_on_path, 0.5);           // ... once on the path: the approach does not count
  // Arriving too fast, the vehicle overshoots the path by more than the limit after reaching it: forced landing.
  PathFollowingController fast = constant_speed(hyperellipse(), 3.0);
  cfg.start_offset = 2.0;
  const SimulationResult f = simulate(fast, v, cfg);
  EXPECT_EQ(f.metrics.stop_reason, StopReason::TrackingError);
  EXPECT_GT(f.metrics.max_error_on_path, cfg.max_tracking_error);
  // Armed from the start (the default), the largest error once armed is the whole flight's.
  SimulationConfig plain;
  plain.duration = 20.0;
  PathFollowingController c = constant_speed(ellipse(), 1.5);
  const SimulationResult p = simulate(c, v, plain);
  EXPECT_EQ(p.metrics.max_error_on_path, p.metrics.max_error);
}

TEST(Simulate, HoverOverheadIsDrawnFromTheBatteryButNotCountedAsFlight) {
  PathFollowingController a = constant_speed(ellipse(), 1.0), b = constant_speed(ellipse(), 1.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.duration = 10.0;
  const SimulationResult plain = simulate(a, v, cfg);
  cfg.hover_overhead = 20.0;
  const SimulationResult with = simulate(b, v, cfg);
  const double hover_wh = v.power_model().hover_power(v.config().vehicle) * 20.0 / 3600.0;
  EXPECT_GT(with.metrics.overhead_soc, 0.0);
  // The flight after the overhead starts on a lower SOC (lower voltage, more current): it costs slightly more.
  EXPECT_GE(with.metrics.consumed_soc, plain.metrics.consumed_soc + with.metrics.overhead_soc);
  EXPECT_NEAR(with.metrics.consumed_soc, plain.metrics.consumed_soc + with.metrics.overhead_soc,
              0.02 * with.metrics.consumed_soc);
  EXPECT_NEAR(with.metrics.consumed_energy - plain.metrics.consumed_energy, hover_wh, 2e-3);
  EXPECT_EQ(with.metrics.time, plain.metrics.time);
  EXPECT_EQ(with.metrics.distance, plain.metrics.distance);
  EXPECT_NEAR(with.metrics.mean_power, plain.metrics.mean_power, 0.05);
}

TEST(Simulate, InvalidNewFieldsNameTheField) {
  PathFollowingController c = constant_speed(ellipse(), 1.0);
  SimulatedVehicle v;
  SimulationConfig cfg;
  cfg.hover_overhead = -1.0;
  try {
    (void)simulate(c, v, cfg);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("hover_overhead"), std::string::npos) << e.what();
  }
  cfg.hover_overhead = 0.0;
  cfg.start_offset = std::numeric_limits<double>::infinity();
  EXPECT_THROW((void)simulate(c, v, cfg), std::invalid_argument);
}

TEST(Simulate, TheDeadReckonedFlightLoopRunsWithEigenMallocForbidden) {
  NavdataParams n;
  n.velocity_noise_std = 0.03;
  PathFollowingController c = constant_speed(hyperellipse(), 2.0);
  SimulatedVehicle v(with_navdata(n));
  SimulationConfig cfg;
  cfg.duration = 30.0;
  cfg.pose_feedback = PoseFeedback::DeadReckoned;
  cfg.hover_overhead = 5.0;
  const SimulationResult r = simulate(c, v, cfg);  // asserts inside on any Eigen allocation (test build)
  EXPECT_TRUE(r.record.allFinite());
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
