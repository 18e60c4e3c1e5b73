#include "quadpath/core/controller.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "alloc_counter.hpp"
#include "test_util.hpp"

using namespace quadpath;
using quadpath::test::kPi;
using Rows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowsX4 = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;

namespace {
constexpr double kTol = 1e-12;

Path straight_x(double length = 100.0) {
  Rows pts(2, 3);
  pts << 0, 0, 1, length, 0, 1;
  return Path(pts, PathOptions{0.05, false});
}

ControllerConfig constant_speed(double v) {
  ControllerConfig c;
  c.profile = SpeedProfileParams{SpeedMode::Constant, v, 0.0, 0.0, 0};
  return c;
}

struct Flight {
  RowsX4 poses, errors, commands;
  Eigen::VectorXd vd;
  Eigen::VectorXi status;
};

Flight fly(PathFollowingController& c, const Vector4d& x0, double dt, int steps) {
  Flight f;
  simulate_kinematic(c, x0, dt, steps, f.poses, f.errors, f.commands, f.vd, f.status);
  return f;
}
}  // namespace

TEST(Controller, OnThePathTheCommandIsTheDesiredVelocity) {
  PathFollowingController c(straight_x(), constant_speed(1.5));
  ControllerOutput out;
  ASSERT_EQ(c.update(Vector4d{10.0, 0.0, 1.0, 0.0}, out), Status::Tracking);
  EXPECT_TRUE(out.command_body.isApprox(Vector4d(1.5, 0, 0, 0), kTol));
  EXPECT_NEAR(out.progress, 10.0, 1e-9);
  EXPECT_NEAR(out.desired_speed, 1.5, kTol);
}

TEST(Controller, MatchesEquationTwoByHand) {
  PathFollowingController c(straight_x(), constant_speed(1.0));
  const Vector4d x{10.0, 0.5, 0.8, 0.3};
  ControllerOutput out;
  ASSERT_EQ(c.update(x, out), Status::Tracking);
  // x~ = x_r - x with x_r = (10, 0, 1, psi_r = theta_r = 0).
  const Vector4d err{0.0, -0.5, 0.2, -0.3};
  EXPECT_TRUE(out.error.isApprox(err, 1e-9));
  const Vector4d world{1.5 * std::tanh(1.6 * 0.0) + 1.0, 1.5 * std::tanh(1.4 * -0.5), 1.5 * std::tanh(1.6 * 0.2),
                       1.5 * std::tanh(1.8 * -0.3)};
  const Vector4d expected = jacobian_inverse(0.3) * world;
  EXPECT_TRUE(out.command_body.isApprox(expected, 1e-9));
}

TEST(Controller, WrapsTheYawErrorTheShortWay) {
  ControllerConfig cfg = constant_speed(1.0);
  cfg.yaw_mode = YawMode::Fixed;
  cfg.fixed_yaw = -kPi + 0.1;
  PathFollowingController c(straight_x(), cfg);
  ControllerOutput out;
  (void)c.update(Vector4d{1.0, 0.0, 1.0, kPi - 0.1}, out);
  EXPECT_NEAR(out.error[3], 0.2, 1e-9);
  EXPECT_GT(out.command_body[3], 0.0);
}

TEST(Controller, WaypointYawModeFollowsTheGivenHeading) {
  Rows pts(2, 3);
  pts << 0, 0, 1, 10, 0, 1;
  PathFollowingController c(Path(pts, PathOptions{0.05, false}, {1.0, 1.0}),
                            [] { ControllerConfig k; k.yaw_mode = YawMode::Waypoint; return k; }());
  ControllerOutput out;
  (void)c.update(Vector4d{5.0, 0.0, 1.0, 0.0}, out);
  EXPECT_NEAR(out.reference[3], 1.0, 1e-9);
  EXPECT_NEAR(out.error[3], 1.0, 1e-9);
}

TEST(Controller, CommandNeverExceedsTheTanhBound) {
  // Property: per world axis, |K_s tanh(K x~) + v_d| <= k_s + V_d, so |J u_c| respects it for any state.
  const Path p = quadpath::test::paper_hyperellipse();
  PathFollowingController c(p, ControllerConfig{});
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> pos(-50.0, 50.0), yaw(-10.0, 10.0);
  ControllerOutput out;
  for (int i = 0; i < quadpath::test::property_cases(); ++i) {
    const Vector4d x{pos(rng), pos(rng), pos(rng), yaw(rng)};
    ASSERT_EQ(c.update(x, out), Status::Tracking);
    const Vector4d world = body_to_world(out.command_body, x[3]);
    for (int a = 0; a < 4; ++a) {
      const double bound = c.config().gains.ks[a] + (a < 3 ? out.desired_speed : 0.0);
      ASSERT_LE(std::abs(world[a]), bound + 1e-9) << "axis " << a << " case " << i;
      ASSERT_TRUE(std::isfinite(out.command_body[a]));
    }
    EXPECT_GE(out.desired_speed, c.profile().min_speed() - 1e-12);
    EXPECT_LE(out.desired_speed, c.profile().max_speed() + 1e-12);
  }
}

TEST(Controller, NanOrInfiniteStateGivesAHoverCommand) {
  PathFollowingController c(quadpath::test::paper_ellipse(), ControllerConfig{});
  ControllerOutput out;
  ASSERT_EQ(c.update(Vector4d{8.0, 0.0, 1.0, 1.57}, out), Status::Tracking);
  const double progress = c.progress();
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    for (int axis = 0; axis < 4; ++axis) {
      Vector4d x{8.0, 0.0, 1.0, 1.57};
      x[axis] = bad;
      EXPECT_EQ(c.update(x, out), Status::InvalidState);
      EXPECT_TRUE(out.command_body.isZero(0.0));
      EXPECT_TRUE(out.command_body.allFinite());
      EXPECT_EQ(c.progress(), progress);
    }
  }
  EXPECT_EQ(c.update(Vector4d{8.0, 0.1, 1.0, 1.57}, out), Status::Tracking);
}

TEST(Controller, EigenMallocCheckIsLiveInTheTestBuild) {
  // Guards the next test: with malloc disallowed, a dynamic Eigen allocation must abort.
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::VectorXd v(1000);
        v.setZero();
      },
      "");
}

TEST(Controller, UpdateAllocatesNothing) {
  // Eq. (22) (the default) and a V_d(s) table (SpeedMode::Table, knots every 0.37 m, off the path's points).
  const Path eight = quadpath::test::figure_eight();
  std::vector<double> ts, tv;
  for (double s = 0.0; s < eight.length(); s += 0.37) {
    ts.push_back(s);
    tv.push_back(1.0 + 0.5 * std::sin(s));
  }
  ControllerConfig table_config;
  table_config.profile = SpeedProfileParams::table(ts, tv);
  for (const ControllerConfig& config : {ControllerConfig{}, table_config}) {
    PathFollowingController c(eight, config);
    ControllerOutput out;
    (void)c.update(Vector4d{6.0, 0.0, 1.5, 0.0}, out);
    const std::size_t before = quadpath::test::allocation_count();
    Eigen::internal::set_is_malloc_allowed(false);  // Eigen asserts on any dynamic allocation
    Vector4d x{6.0, 0.0, 1.5, 0.0};
    for (int i = 0; i < 20000; ++i) {
      (void)c.update(x, out);
      x.head<3>() += 0.02 * out.desired_velocity.head<3>() + Vector3d(0.0, 0.0, 0.0);
      if (i % 5000 == 0) x[0] += 30.0;  // forces global re-acquisitions too
      if (i % 7000 == 0) x[1] = std::numeric_limits<double>::quiet_NaN();
      if (i % 7000 == 1) x[1] = 0.0;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(quadpath::test::allocation_count(), before);
  }
}

TEST(Controller, TheoremOneErrorVanishesOnTheEllipseFromAnOffPathStart) {
  PathFollowingController c(quadpath::test::paper_ellipse(), ControllerConfig{});  // V_max = 2, ksc 2, kc 0.8
  const Flight f = fly(c, Vector4d{0.0, 0.0, 0.0, 0.0}, 0.01, 6000);
  const double start = f.errors.row(0).head<3>().norm();
  EXPECT_GT(start, 3.0);
  double late = 0.0;
  for (int k = 5000; k < 6000; ++k) late = std::max(late, f.errors.row(k).head<3>().norm());
  EXPECT_LT(late, 5e-3);
  // Lyapunov: V = |x~|^2 / 2 decreases while the error is large.
  for (int k = 1; k < 200; ++k) EXPECT_LE(f.errors.row(k).head<3>().norm(), f.errors.row(k - 1).head<3>().norm() + 1e-9);
}

TEST(Controller, TheoremOneErrorVanishesOnTheHyperellipse) {
  ControllerConfig cfg;
  cfg.profile.vmax = 3.0;
  PathFollowingController c(quadpath::test::paper_hyperellipse(), cfg);
  const Flight f = fly(c, Vector4d{2.0, -1.0, 0.5, 2.0}, 0.01, 8000);
  double late = 0.0;
  for (int k = 7000; k < 8000; ++k) late = std::max(late, f.errors.row(k).head<3>().norm());
  EXPECT_LT(late, 0.02);
  // Yaw follows theta_r with the lag implied by omega_dz = 0 in eq. (3): bounded, not growing.
  double yaw_late = 0.0;
  for (int k = 7000; k < 8000; ++k) yaw_late = std::max(yaw_late, std::abs(f.errors(k, 3)));
  EXPECT_LT(yaw_late, 0.8);
}

TEST(Controller, FollowsTheFigureEightThroughTheCrossing) {
  PathFollowingController c(quadpath::test::figure_eight(), ControllerConfig{});
  const double dt = 0.01;
  const Flight f = fly(c, Vector4d{6.5, 0.3, 1.5, 1.57}, dt, 8000);
  const double length = c.path().length();
  // Travelled progress is continuous and forward: no jump to the other branch at the crossing.
  Eigen::VectorXd s(8000);
  PathFollowingController probe(quadpath::test::figure_eight(), ControllerConfig{});
  ControllerOutput out;
  double prev = -1.0, total = 0.0;
  int crossings = 0;
  for (int k = 0; k < 8000; ++k) {
    (void)probe.update(f.poses.row(k).transpose(), out);
    if (prev >= 0.0) {
      double ds = out.progress - prev;
      if (ds < -length / 2) ds += length;
      EXPECT_GT(ds, -1e-6);
      EXPECT_LT(ds, 2.0 * 2.0 * dt);
      total += ds;
    }
    if (f.poses.row(k).head<2>().norm() < 0.05) ++crossings;
    prev = out.progress;
    if (k > 2000) {
      EXPECT_LT(out.distance, 0.02);
    }
  }
  EXPECT_GT(total, 1.5 * length);
  EXPECT_GT(crossings, 2);
}

TEST(Controller, BringsTheVehicleToTheEndOfAnOpenPathAndHolds) {
  PathFollowingController c(straight_x(20.0), constant_speed(2.0));
  const Flight f = fly(c, Vector4d{0.0, 1.0, 1.0, 0.0}, 0.01, 3000);
  EXPECT_EQ(f.status[2999], static_cast<int>(Status::EndReached));
  EXPECT_NEAR(f.poses(3000, 0), 20.0, 0.02);
  EXPECT_NEAR(f.poses(3000, 1), 0.0, 0.02);
  EXPECT_NEAR(f.commands.row(2999).head<3>().norm(), 0.0, 0.05);
  EXPECT_EQ(f.vd[2999], 0.0);
  // It never overshoots the end point by more than the end tolerance.
  EXPECT_LT(f.poses.col(0).maxCoeff(), 20.0 + 0.05);
}

TEST(Controller, RejectsBadConfigurationNamingTheField) {
  auto msg = [](ControllerConfig cfg) {
    try {
      PathFollowingController c(quadpath::test::paper_ellipse(), cfg);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  ControllerConfig a;
  a.gains.k[1] = 0.0;
  EXPECT_NE(msg(a).find("gains.k[y]"), std::string::npos);
  ControllerConfig b;
  b.gains.ks[3] = std::nan("");
  EXPECT_NE(msg(b).find("gains.ks[psi]"), std::string::npos);
  ControllerConfig d;
  d.window_forward = -1.0;
  EXPECT_NE(msg(d).find("window_forward"), std::string::npos);
  ControllerConfig e;
  e.yaw_mode = YawMode::Waypoint;
  EXPECT_NE(msg(e).find("per-point yaw"), std::string::npos);
  ControllerConfig g;
  g.profile.vmax = -2.0;
  EXPECT_NE(msg(g).find("vmax"), std::string::npos);
}

// ---- corners (issue 9): every turn is passed, and a stall is reported ----

namespace {
Rows turn_path(double turn_deg, double leg = 4.0) {
  const double t = turn_deg * kPi / 180.0;
  Rows m(3, 3);
  m << 0, 0, 1, leg, 0, 1, leg + leg * std::cos(t), leg * std::sin(t), 1;
  return m;
}

double distance_to_polyline(const Vector3d& q, const Rows& pts) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i + 1 < pts.rows(); ++i) {
    const Vector3d a = pts.row(i).transpose(), b = pts.row(i + 1).transpose();
    const double t = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    best = std::min(best, (q - (a + t * (b - a))).norm());
  }
  return best;
}

// The kinematic flight's own error while the yaw turns: the body command is held over each 0.02 s step while
// the heading rotates (kinematic_step integrates that exactly), a few millimetres [m].
constexpr double kKinematicStepError = 0.02;
}  // namespace

TEST(ControllerCorners, EveryTurnFromOneToOneHundredEightyDegreesIsPassed) {
  // Theorem 1's setting (u = u_c): the paper's reference tied at a vertex from 90 deg on and parked there.
  const double dt = 0.02;
  for (int turn = 1; turn <= 180; ++turn) {
    const Rows w = turn_path(turn);
    for (bool profile : {false, true}) {
      ControllerConfig cfg = constant_speed(1.0);
      if (profile) cfg.profile = SpeedProfileParams{SpeedMode::Curvature, 2.0, 2.0, 0.8, 10, true};
      PathFollowingController c(Path(w, PathOptions{}), cfg);
      const Flight f = fly(c, Vector4d{0.0, 0.0, 1.0, 0.0}, dt, 2000);
      int end = -1;
      for (int k = 0; k < f.status.size() && end < 0; ++k) {
        if (f.status[k] == static_cast<int>(Status::EndReached)) end = k;
      }
      ASSERT_GE(end, 0) << turn << " deg never reached the end";
      const double mean_vd = f.vd.head(end).mean();
      EXPECT_LE(end * dt, 1.5 * c.path().length() / mean_vd) << turn;
      double farthest = 0.0;
      for (int k = 0; k <= end; ++k) farthest = std::max(farthest, distance_to_polyline(f.poses.row(k).head<3>(), w));
      const double tolerance = c.path().max_corner_deviation() + c.config().stop_tolerance + kKinematicStepError;
      EXPECT_LE(farthest, tolerance) << turn << " deg, profile " << profile;
    }
  }
}

TEST(ControllerCorners, VdRampsDownToAStopPointAndUpAfterIt) {
  ControllerConfig cfg = constant_speed(2.0);
  PathFollowingController c(Path(turn_path(120.0), PathOptions{}), cfg);
  ControllerOutput out;
  const double a = cfg.stop_deceleration;
  for (double d : {2.0, 1.0, 0.5, 0.1}) {  // before the stop, on the incoming leg
    c.reset();
    ASSERT_EQ(c.update(Vector4d{4.0 - d, 0.0, 1.0, 0.0}, out), Status::Tracking);
    EXPECT_NEAR(out.desired_speed, std::min(2.0, std::sqrt(2.0 * a * d)), 1e-9) << d;
    EXPECT_NEAR(out.theta_r, 0.0, 1e-12);
  }
  // At the stop the reference leaves along the next leg, V_d ramping up from sqrt(2 a spacing).
  ASSERT_EQ(c.update(Vector4d{4.0, 0.0, 1.0, 0.0}, out), Status::Tracking);
  EXPECT_NEAR(out.theta_r, 120.0 * kPi / 180.0, 1e-9);
  EXPECT_NEAR(out.desired_speed, std::sqrt(2.0 * a * c.path().spacing()), 1e-9);
  EXPECT_NEAR(out.progress, 4.0, 1e-9);
}

TEST(ControllerCorners, TheReferenceNeverLooksPastAStopPoint) {
  // Held 0.3 m past a reversal's tip, on the way in: the reference stays at the tip, pointing back.
  PathFollowingController c(Path(turn_path(180.0), PathOptions{}), constant_speed(1.0));
  ControllerOutput out;
  (void)c.update(Vector4d{3.0, 0.0, 1.0, 0.0}, out);
  ASSERT_EQ(c.update(Vector4d{4.3, 0.0, 1.0, 0.0}, out), Status::Tracking);
  EXPECT_NEAR(out.progress, 4.0, 1e-9);
  EXPECT_LT(out.command_body[0], 0.0);  // back towards the tip and along the way out
}

TEST(Controller, ReportsAStallWhenTheProgressDoesNotAdvance) {
  ControllerConfig cfg = constant_speed(1.0);
  cfg.stall_timeout = 2.0;
  PathFollowingController c(straight_x(), cfg);
  ControllerOutput out;
  const Vector4d held{10.0, 0.5, 1.0, 0.0};  // held in place, as by a wall or a headwind
  const double dt = 0.25;                    // exact in binary: the timeout falls on a step
  int k = 0;
  for (; k < 8; ++k) ASSERT_EQ(c.update(held, k * dt, out), Status::Tracking) << k;
  for (; k < 12; ++k) {
    ASSERT_EQ(c.update(held, k * dt, out), Status::Stalled) << k;
    EXPECT_GE(out.stall_time, 2.0);
    EXPECT_GT(out.command_body[0], 0.5);  // the command of eq. (2) is still issued
  }
  // Moving on again ends the stall; the untimed update never reports one.
  Vector4d x = held;
  for (int j = 0; j < 4; ++j, ++k) {
    x[0] += 0.1;
    (void)c.update(x, k * dt, out);
  }
  EXPECT_EQ(out.status, Status::Tracking);
  PathFollowingController untimed(straight_x(), cfg);
  for (int k = 0; k < 500; ++k) ASSERT_EQ(untimed.update(held, out), Status::Tracking);
  // Time going backwards restarts the check instead of reporting a stall.
  PathFollowingController back(straight_x(), cfg);
  (void)back.update(held, 100.0, out);
  EXPECT_EQ(back.update(held, 0.0, out), Status::Tracking);
  EXPECT_EQ(back.update(held, 1.0, out), Status::Tracking);
}

TEST(Controller, UpdateWithStopsAndTheStallCheckAllocatesNothing) {
  Rows w(4, 3);
  w << 0, 0, 1, 4, 0, 1, 4, 4, 1, 0, 4, 1;  // a closed square: four stops
  PathFollowingController c(Path(w, PathOptions{0.05, true}), constant_speed(1.0));
  ASSERT_EQ(c.path().stops().size(), 4u);
  ControllerOutput out;
  Vector4d x{0.0, 0.0, 1.0, 0.0};
  (void)c.update(x, 0.0, out);
  const std::size_t before = quadpath::test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  double travelled = 0.0;
  for (int i = 1; i < 5000; ++i) {
    (void)c.update(x, 0.02 * i, out);
    x = kinematic_step(x, out.command_body, 0.02);
    travelled += 0.02 * out.desired_speed;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(quadpath::test::allocation_count(), before);
  EXPECT_GT(travelled, 2 * 16.0);  // round the square, through its stops, more than twice
}

TEST(Controller, ConfigValidateNamesTheFieldWithoutAController) {
  auto msg = [](const ControllerConfig& cfg) {
    try {
      cfg.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(msg(ControllerConfig{}), "");
  ControllerConfig a;
  a.stop_tolerance = -1.0;
  EXPECT_NE(msg(a).find("ControllerConfig.stop_tolerance"), std::string::npos);
  ControllerConfig b;
  b.stall_distance = 5.0;  // more than the slowest V_d (2/3 m/s) covers in 3 s
  EXPECT_NE(msg(b).find("stall_distance"), std::string::npos);
  ControllerConfig d;
  d.gains.k[2] = -1.0;
  EXPECT_NE(msg(d).find("ControllerConfig.gains.k[z]"), std::string::npos);
  ControllerGains g;
  g.ks[0] = 0.0;
  EXPECT_THROW(g.validate(), std::invalid_argument);
  ControllerConfig e;
  e.yaw_mode = YawMode::Waypoint;
  EXPECT_NO_THROW(e.validate());
  EXPECT_THROW(e.validate_for(straight_x()), std::invalid_argument);
}
