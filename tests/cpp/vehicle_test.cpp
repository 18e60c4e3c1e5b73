#include "quadpath/models/vehicle.hpp"
#include "quadpath/models/vehicle_models.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kDt = 1e-3;

Vehicle hovering(const VehicleParams& p = {}) {
  Vehicle v(p);
  v.reset_hover(Vector4d(0.0, 0.0, 1.0, 0.0));
  return v;
}

TEST(ThrustDirection, IsTheBodyZAxisOfTheZyxEulerAngles) {
  constexpr double kTol = 1e-15;
  const double angles[][3] = {{0.0, 0.0, 0.0}, {0.2, -0.1, 1.0}, {-0.3, 0.25, -2.5}, {0.05, 0.4, 3.1}};
  for (const auto& a : angles) {
    IncrementalSinCos roll, pitch, yaw;
    roll.set(a[0]);
    pitch.set(a[1]);
    yaw.set(a[2]);
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(a[2], Vector3d::UnitZ()) * Eigen::AngleAxisd(a[1], Vector3d::UnitY()) *
                               Eigen::AngleAxisd(a[0], Vector3d::UnitX())).toRotationMatrix();
    EXPECT_LT((thrust_direction(roll, pitch, yaw) - r.col(2)).norm(), kTol) << a[0] << " " << a[1] << " " << a[2];
  }
}

void fly(Vehicle& v, const AttitudeCommand& c, double seconds) {
  const int n = static_cast<int>(std::lround(seconds / kDt));
  for (int i = 0; i < n; ++i) (void)v.step(c, kDt);
}

/// Speed V solving m g tan(theta) = D(V) by bisection (the analytic steady state of a held pitch).
double steady_speed_for_tilt(const Vehicle& v, double tilt) {
  const double target = v.params().mass * v.params().gravity * std::tan(tilt);
  double lo = 0.0, hi = 100.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (v.drag_force(mid) < target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(Vehicle, HoversInPlaceWithAZeroCommand) {
  Vehicle v = hovering();
  fly(v, {}, 5.0);
  EXPECT_NEAR(v.state().position_world.x(), 0.0, 1e-9);
  EXPECT_NEAR(v.state().position_world.z(), 1.0, 1e-9);
  EXPECT_NEAR(v.state().thrust, 0.380 * 9.81, 1e-9);
  EXPECT_NEAR(v.state().time, 5.0, 1e-9);
}

TEST(Vehicle, HeldPitchReachesTheAnalyticSteadySpeedAndNeedsMoreThrust) {
  for (double tilt : {0.05, 0.12, 0.2}) {
    Vehicle v = hovering();
    AttitudeCommand c;
    c.pitch = tilt;
    fly(v, c, 20.0);
    const double expected = steady_speed_for_tilt(v, tilt);
    EXPECT_NEAR(v.velocity_body()[0], expected, 1e-3 * expected) << "tilt " << tilt;
    EXPECT_NEAR(v.velocity_body()[1], 0.0, 1e-9);
    EXPECT_NEAR(v.state().position_world.z(), 1.0, 1e-3);
    // Fig. 1: E' = E / cos(tilt) > E.
    EXPECT_NEAR(v.state().thrust, 0.380 * 9.81 / std::cos(tilt), 1e-6);
  }
}

TEST(Vehicle, SteadyTiltAt357MetresPerSecondMatchesTheTumArdroneModel) {
  // models.md section 2: with the linear drag alone a steady 3.57 m/s needs ~11.6 deg of tilt.
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  VehicleParams linear_only;
  linear_only.body_drag_area = 0.0;
  EXPECT_NEAR(Vehicle(linear_only).steady_tilt(3.57) * kDeg, 11.6, 0.4);
  // The body drag (Cd A = 0.0151 m^2) adds 0.12 N to the 0.79 N rotor drag: about 2 deg more.
  const double full = Vehicle().steady_tilt(3.57) * kDeg;
  EXPECT_GT(full, 12.5);
  EXPECT_LT(full, 14.5);
}

TEST(Vehicle, PositiveRollAcceleratesToTheRightAndYawRotatesTheBodyFrame) {
  Vehicle v = hovering();
  AttitudeCommand c;
  c.roll = 0.1;
  fly(v, c, 3.0);
  EXPECT_LT(v.velocity_body()[1], -0.5);
  EXPECT_LT(v.state().velocity_world.y(), -0.5);

  Vehicle w(VehicleParams{});
  w.reset_hover(Vector4d(0.0, 0.0, 1.0, 1.5707963267948966));
  AttitudeCommand f;
  f.pitch = 0.1;
  fly(w, f, 3.0);
  EXPECT_GT(w.state().velocity_world.y(), 0.5);  // forward is +y in the world at yaw = +90 deg
  EXPECT_NEAR(w.state().velocity_world.x(), 0.0, 1e-6);
  EXPECT_GT(w.velocity_body()[0], 0.5);
}

TEST(Vehicle, IncrementalTrigonometryStaysExact) {
  // The thrust direction uses sin/cos advanced by angle addition; after a long manoeuvre with yaw wrapping
  // it must still equal the direct evaluation from the Euler angles.
  Vehicle v = hovering();
  for (int i = 0; i < 60000; ++i) {
    const double t = i * kDt;
    AttitudeCommand c;
    c.roll = 0.2 * std::sin(1.3 * t);
    c.pitch = 0.2 * std::cos(0.7 * t);
    c.yaw_rate = 1.5;
    (void)v.step(c, kDt);
  }
  const VehicleState& s = v.state();
  const double sr = std::sin(s.roll), cr = std::cos(s.roll), sp = std::sin(s.pitch), cp = std::cos(s.pitch);
  const double sy = std::sin(s.yaw), cy = std::cos(s.yaw);
  const Vector3d n(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr);
  EXPECT_LT((s.thrust_direction_world - n).norm(), 1e-12);
  const Vector4d u = v.velocity_body();
  EXPECT_NEAR(u[0], cy * s.velocity_world.x() + sy * s.velocity_world.y(), 1e-12);
}

TEST(Vehicle, AttitudeFollowsAFirstOrderResponse) {
  Vehicle v = hovering();
  AttitudeCommand c;
  c.pitch = 0.1;  // small: the rate limit stays inactive
  fly(v, c, 0.1);
  EXPECT_NEAR(v.state().pitch, 0.1 * (1.0 - std::exp(-1.0)), 1e-9);
}

TEST(Vehicle, ClampsTiltVerticalSpeedAndYawRateCommands) {
  Vehicle v = hovering();
  AttitudeCommand c;
  c.pitch = 2.0;
  c.vertical_speed = 10.0;
  c.yaw_rate = 10.0;
  fly(v, c, 5.0);
  EXPECT_NEAR(v.state().pitch, v.params().max_tilt, 1e-9);
  // The vertical loop does not know the body drag: it lags the 2 m/s command by tau_z * D / m ~ 0.07 m/s.
  EXPECT_NEAR(v.state().velocity_world.z(), v.params().max_vertical_speed, 0.1);
  EXPECT_NEAR(v.state().yaw_rate, v.params().max_yaw_rate, 1e-9);
}

TEST(Vehicle, TiltRateIsLimited) {
  VehicleParams p;
  p.max_tilt_rate = 0.5;
  Vehicle v = hovering(p);
  AttitudeCommand c;
  c.pitch = 0.3;
  fly(v, c, 0.1);
  EXPECT_NEAR(v.state().pitch, 0.05, 1e-9);
}

TEST(Vehicle, VerticalSpeedLoopIsFirstOrder) {
  VehicleParams p;
  p.body_drag_area = 0.0;
  Vehicle v = hovering(p);
  AttitudeCommand c;
  c.vertical_speed = 1.0;
  fly(v, c, 0.7);
  EXPECT_NEAR(v.state().velocity_world.z(), 1.0 - std::exp(-1.0), 2e-3);
}

TEST(Vehicle, DriftsWithAConstantWindWhenLevel) {
  VehicleParams p;
  p.wind_world = Vector3d(1.0, -0.5, 0.0);
  Vehicle v = hovering(p);
  fly(v, {}, 30.0);
  EXPECT_NEAR(v.state().velocity_world.x(), 1.0, 1e-3);
  EXPECT_NEAR(v.state().velocity_world.y(), -0.5, 1e-3);
  EXPECT_NEAR(v.state().airspeed_world.norm(), 0.0, 2e-3);
}

TEST(Vehicle, VelocityNoiseHasTheConfiguredSpreadAndIsReproducible) {
  VehicleParams p;
  p.velocity_noise_std = 0.1;
  p.seed = 42;
  Vehicle a = hovering(p), b = hovering(p);
  double sum = 0.0, sum_sq = 0.0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    (void)a.step({}, kDt);
    (void)b.step({}, kDt);
    ASSERT_EQ(a.measured_velocity_body()[0], b.measured_velocity_body()[0]);
    const double e = a.measured_velocity_body()[0] - a.velocity_body()[0];
    sum += e;
    sum_sq += e * e;
  }
  const double mean = sum / n;
  EXPECT_NEAR(mean, 0.0, 5e-3);
  EXPECT_NEAR(std::sqrt(sum_sq / n - mean * mean), 0.1, 5e-3);
  EXPECT_EQ(a.velocity_body()[0], 0.0);  // the noise is on the measurement, not on the motion
}

TEST(Vehicle, ReportsThrustSaturationWhenAltitudeCannotBeHeld) {
  VehicleParams p;
  p.max_thrust = 0.380 * 9.81 * 1.02;
  p.max_tilt = 0.5;
  Vehicle v = hovering(p);
  AttitudeCommand c;
  c.pitch = 0.5;
  VehicleStatus last = VehicleStatus::Ok;
  for (int i = 0; i < 2000; ++i) last = v.step(c, kDt);
  EXPECT_EQ(last, VehicleStatus::ThrustSaturated);
  EXPECT_LT(v.state().position_world.z(), 0.9);
}

TEST(Vehicle, RejectsNonFiniteCommandsAndLeavesTheStateUnchanged) {
  Vehicle v = hovering();
  AttitudeCommand c;
  c.pitch = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(v.step(c, kDt), VehicleStatus::InvalidCommand);
  EXPECT_EQ(v.step({}, 0.0), VehicleStatus::InvalidCommand);
  EXPECT_EQ(v.state().time, 0.0);
  EXPECT_TRUE(v.velocity_body().allFinite());
}

TEST(Vehicle, RestsOnTheGround) {
  Vehicle v = hovering();
  AttitudeCommand c;
  c.vertical_speed = -1.0;
  fly(v, c, 5.0);
  EXPECT_EQ(v.state().position_world.z(), 0.0);
  EXPECT_TRUE(v.state().on_ground);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(Vehicle, StepAllocatesNothing) {
  VehicleParams p;
  p.velocity_noise_std = 0.05;
  p.wind_world = Vector3d(0.5, -0.2, 0.0);
  Vehicle v = hovering(p);
  AttitudeCommand c;
  c.pitch = 0.1;
  c.roll = -0.05;
  c.vertical_speed = 0.2;
  c.yaw_rate = 0.3;
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);  // Eigen allocates through malloc, not operator new
  for (int i = 0; i < 5000; ++i) (void)v.step(c, kDt);  // > 256 steps: the exact trig recompute too
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
  EXPECT_TRUE(v.state().position_world.allFinite());
}
#endif

TEST(Vehicle, InvalidParametersNameTheField) {
  VehicleParams p;
  p.mass = -1.0;
  try {
    Vehicle v(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mass"), std::string::npos) << e.what();
  }
  VehicleParams q;
  q.rotor_drag = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Vehicle{q}, std::invalid_argument);
  VehicleParams r;
  r.max_thrust = 1.0;  // cannot hover
  EXPECT_THROW(Vehicle{r}, std::invalid_argument);
  EXPECT_THROW((void)vehicle_preset("cessna"), std::invalid_argument);
  EXPECT_DOUBLE_EQ(vehicle_preset("ardrone2").mass, 0.380);
}

}  // namespace
}  // namespace quadpath
