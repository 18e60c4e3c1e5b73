#include "quadpath/models/adaptation.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kDtControl = 0.02;  // 50 Hz
constexpr double kDtDynamics = 1e-3;

TEST(PidVelocityAdaptation, PassesVerticalSpeedAndYawRateThrough) {
  PidVelocityAdaptation a;
  const AttitudeCommand c = a.update(Vector4d(0.0, 0.0, 0.7, -0.3), Vector4d::Zero(), kDtControl);
  EXPECT_DOUBLE_EQ(c.vertical_speed, 0.7);
  EXPECT_DOUBLE_EQ(c.yaw_rate, -0.3);
  EXPECT_DOUBLE_EQ(c.pitch, 0.0);
  EXPECT_DOUBLE_EQ(c.roll, 0.0);
}

TEST(PidVelocityAdaptation, ForwardErrorPitchesForwardAndLeftErrorRollsNegative) {
  PidVelocityAdaptation a;
  const AttitudeCommand c = a.update(Vector4d(0.5, 0.5, 0.0, 0.0), Vector4d::Zero(), kDtControl);
  EXPECT_GT(c.pitch, 0.0);
  EXPECT_LT(c.roll, 0.0);
  const PidGains& g = a.params().x;
  EXPECT_NEAR(c.pitch, g.kp * 0.5 + g.ki * 0.5 * kDtControl, 1e-12);
}

TEST(PidVelocityAdaptation, ClampsTheTiltAndDoesNotWindUp) {
  PidAdaptationParams p;
  PidVelocityAdaptation a(p);
  AttitudeCommand c;
  for (int i = 0; i < 1000; ++i) c = a.update(Vector4d(10.0, -10.0, 0.0, 0.0), Vector4d::Zero(), kDtControl);
  EXPECT_DOUBLE_EQ(c.pitch, p.max_tilt);
  EXPECT_DOUBLE_EQ(c.roll, p.max_tilt);
  EXPECT_LE(std::abs(p.x.ki * a.integral_x()), p.x.integral_limit + 1e-12);
  // After the error reverses the output leaves saturation at once (no stored windup to unwind).
  c = a.update(Vector4d(-0.2, 0.0, 0.0, 0.0), Vector4d::Zero(), kDtControl);
  EXPECT_LT(c.pitch, p.max_tilt);
}

TEST(PidVelocityAdaptation, NonFiniteInputGivesALevelCommand) {
  PidVelocityAdaptation a;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const AttitudeCommand c = a.update(Vector4d(nan, 0.0, 0.3, 0.0), Vector4d::Zero(), kDtControl);
  EXPECT_EQ(c.pitch, 0.0);
  EXPECT_EQ(c.roll, 0.0);
  EXPECT_EQ(c.vertical_speed, 0.0);
  EXPECT_EQ(a.integral_x(), 0.0);
}

TEST(PidVelocityAdaptation, WithTheVehicleTracksABodySpeedStepWithoutSteadyError) {
  for (double vc : {1.0, 2.0, 3.0}) {
    Vehicle v;
    v.reset_hover(Vector4d(0.0, 0.0, 1.0, 0.3));
    PidVelocityAdaptation a;
    const Vector4d cmd(vc, -0.5, 0.0, 0.0);
    const int sub = static_cast<int>(std::lround(kDtControl / kDtDynamics));
    double peak = 0.0;
    for (int k = 0; k < 15 * 50; ++k) {
      const AttitudeCommand c = a.update(cmd, v.measured_velocity_body(), kDtControl);
      for (int i = 0; i < sub; ++i) (void)v.step(c, kDtDynamics);
      peak = std::max(peak, v.velocity_body()[0]);
    }
    EXPECT_NEAR(v.velocity_body()[0], vc, 0.01 * vc) << vc;
    EXPECT_NEAR(v.velocity_body()[1], -0.5, 0.01) << vc;
    EXPECT_LT(peak, 1.3 * vc) << "overshoot at " << vc;
    EXPECT_NEAR(v.state().pitch, v.steady_tilt(std::hypot(vc, 0.5)) * vc / std::hypot(vc, 0.5), 0.01);
  }
}

TEST(PidVelocityAdaptation, ResetClearsTheIntegrators) {
  PidVelocityAdaptation a;
  for (int i = 0; i < 10; ++i) (void)a.update(Vector4d(0.2, 0.2, 0.0, 0.0), Vector4d::Zero(), kDtControl);
  EXPECT_NE(a.integral_x(), 0.0);
  a.reset();
  EXPECT_EQ(a.integral_x(), 0.0);
  EXPECT_EQ(a.integral_y(), 0.0);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(PidVelocityAdaptation, UpdateAllocatesNothing) {
  PidVelocityAdaptation a;
  double sum = 0.0;
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 5000; ++i) {
    const AttitudeCommand c = a.update(Vector4d(1.0, -0.5, 0.1, 0.2), Vector4d(0.001 * i, 0.0, 0.0, 0.0), kDtControl);
    sum += c.pitch + c.roll;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
  EXPECT_TRUE(std::isfinite(sum));
}
#endif

TEST(PidVelocityAdaptation, InvalidParametersNameTheField) {
  PidAdaptationParams p;
  p.x.kp = -1.0;
  try {
    PidVelocityAdaptation a(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("x.kp"), std::string::npos) << e.what();
  }
  PidAdaptationParams q;
  q.max_tilt = 2.0;
  EXPECT_THROW(PidVelocityAdaptation{q}, std::invalid_argument);
}

}  // namespace
}  // namespace quadpath
