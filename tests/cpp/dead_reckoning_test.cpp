#include "quadpath/models/dead_reckoning.hpp"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "quadpath/models/navdata.hpp"

namespace quadpath {
namespace {

constexpr double kDt = 1e-3;
constexpr double kPi = 3.14159265358979323846;

/// Flies a truth trajectory through a navdata sensor into the estimator; returns the final estimate.
template <class Truth>
Vector4d reckon(const NavdataParams& p, double seconds, Truth truth, NavdataSensor* sensor_out = nullptr) {
  NavdataSensor n(p);
  const VehicleState s0 = truth(0.0);
  n.reset(s0);
  DeadReckoning dr;
  dr.reset(Vector4d(s0.position_world.x(), s0.position_world.y(), s0.position_world.z(), s0.yaw));
  (void)dr.update(n.latest());
  const int steps = static_cast<int>(std::lround(seconds / kDt));
  for (int i = 1; i <= steps; ++i) {
    (void)n.update(truth(i * kDt));
    (void)dr.update(n.latest());
  }
  if (sensor_out != nullptr) *sensor_out = n;
  return dr.pose();
}

VehicleState hover_at_origin(double t) {
  VehicleState s;
  s.time = t;
  s.position_world = Vector3d(0.0, 0.0, 1.0);
  return s;
}

TEST(DeadReckoning, IntegratesTheRotatedBodyVelocityOfEquationOne) {
  NavdataParams exact;
  exact.velocity_resolution = exact.altitude_resolution = exact.yaw_resolution = 0.0;
  exact.latency = 0.0;
  // Straight line at 1.5 m/s, heading 30 degrees: exact for the trapezoidal rule.
  const double yaw = kPi / 6.0;
  auto line = [&](double t) {
    VehicleState s;
    s.time = t;
    s.yaw = yaw;
    s.velocity_world = Vector3d(1.5 * std::cos(yaw), 1.5 * std::sin(yaw), 0.0);
    s.position_world = Vector3d(1.0, 2.0, 1.0) + s.velocity_world * t;
    return s;
  };
  const Vector4d end = reckon(exact, 20.0, line);
  EXPECT_NEAR(end[0], line(20.0).position_world.x(), 1e-9);
  EXPECT_NEAR(end[1], line(20.0).position_world.y(), 1e-9);
  EXPECT_NEAR(end[3], yaw, 1e-12);
  // Circle of radius 4 m in 12 s (2.09 m/s), nose along the tangent: the trapezoid's error at 100 Hz stays
  // below 1 mm over the lap.
  const double w = 2.0 * kPi / 12.0;
  auto circle = [w](double t) {
    VehicleState s;
    s.time = t;
    s.position_world = Vector3d(4.0 * std::cos(w * t), 4.0 * std::sin(w * t), 1.0);
    s.velocity_world = Vector3d(-4.0 * w * std::sin(w * t), 4.0 * w * std::cos(w * t), 0.0);
    s.yaw = std::remainder(w * t + kPi / 2.0, 2.0 * kPi);
    return s;
  };
  const Vector4d c = reckon(exact, 12.0, circle);  // one lap, the last sample at 12 s
  EXPECT_NEAR(c[0], 4.0, 1e-3);
  EXPECT_NEAR(c[1], 0.0, 1e-3);
}

TEST(DeadReckoning, ZAndYawAreTheNavdataOnes) {
  NavdataParams p;
  p.altitude_noise_std = 0.01;
  p.seed = 5;
  NavdataSensor n(p);
  VehicleState s = hover_at_origin(0.0);
  n.reset(s);
  DeadReckoning dr;
  dr.reset(Vector4d(0.0, 0.0, 1.0, 0.0));
  for (int i = 1; i <= 100; ++i) {
    s.time = i * kDt;
    (void)n.update(s);
    (void)dr.update(n.latest());
  }
  EXPECT_EQ(dr.pose()[2], n.latest().altitude);
  EXPECT_EQ(dr.pose()[3], n.latest().yaw);
}

TEST(DeadReckoning, DriftOfAHoveringVehicleHasTheStatedStatistics) {
  // White noise sigma_n per sample at rate f and a per-flight bias sigma_b: after T seconds the trapezoidal sum
  // gives var(x) = sigma_b^2 T^2 + sigma_n^2 (N - 1/2) / f^2 with N = T f samples.
  NavdataParams p;
  p.velocity_noise_std = 0.03;
  p.velocity_bias_std = 0.004;
  p.velocity_resolution = 0.0;
  const double T = 60.0, f = p.rate;
  const double n_samples = T * f;
  const double expected = std::sqrt(std::pow(p.velocity_bias_std * T, 2) +
                                    p.velocity_noise_std * p.velocity_noise_std * (n_samples - 0.5) / (f * f));
  const int flights = 300;
  double sum = 0.0, sum_sq = 0.0;
  for (int k = 0; k < flights; ++k) {
    p.seed = 500 + k;
    const Vector4d e = reckon(p, T, hover_at_origin);
    sum += e[0];
    sum_sq += e[0] * e[0];
  }
  const double mean = sum / flights;
  const double sd = std::sqrt(sum_sq / flights - mean * mean);
  EXPECT_NEAR(mean, 0.0, 3.0 * expected / std::sqrt(flights));  // 3 standard errors
  EXPECT_NEAR(sd, expected, 0.12 * expected);                    // ~3 standard errors of a 300-sample spread
  EXPECT_GT(expected, 0.2);  // the bias dominates after a minute: 0.24 m against 0.03 m of white noise
}

TEST(DeadReckoning, YawDriftBendsAStraightFlightByHalfVOmegaTSquared) {
  NavdataParams p;
  p.yaw_drift_std = 2e-3;
  p.yaw_resolution = p.velocity_resolution = 0.0;
  p.latency = 0.0;
  p.seed = 11;
  auto east = [](double t) {
    VehicleState s;
    s.time = t;
    s.velocity_world = Vector3d(2.0, 0.0, 0.0);
    s.position_world = Vector3d(2.0 * t, 0.0, 1.0);
    return s;
  };
  NavdataSensor sensor(p);
  const double T = 30.0;
  const Vector4d e = reckon(p, T, east, &sensor);
  const double w = sensor.yaw_drift();
  ASSERT_NE(w, 0.0);
  // The estimate turns by w t: cross-track error int_0^T 2 sin(w t) dt ~ w T^2 (for 2 m/s).
  EXPECT_NEAR(e[1], 2.0 * (1.0 - std::cos(w * T)) / w, 2e-3);
  EXPECT_NEAR(e[1], w * T * T, 0.02 * std::abs(w) * T * T);
}

TEST(DeadReckoning, IgnoresOldAndNonFiniteSamples) {
  DeadReckoning dr;
  dr.reset(Vector4d(1.0, 2.0, 3.0, 0.0));
  NavdataSample s;
  s.sequence = 0;
  s.time = 0.0;
  s.velocity_body = Vector3d(1.0, 0.0, 0.0);
  s.altitude = 1.0;
  EXPECT_TRUE(dr.update(s));
  EXPECT_FALSE(dr.update(s));  // same sequence
  NavdataSample bad = s;
  bad.sequence = 1;
  bad.time = 0.1;
  bad.velocity_body.x() = std::nan("");
  EXPECT_FALSE(dr.update(bad));
  EXPECT_TRUE(dr.pose().allFinite());
  NavdataSample next = s;
  next.sequence = 2;
  next.time = 1.0;
  EXPECT_TRUE(dr.update(next));
  EXPECT_NEAR(dr.pose()[0], 2.0, 1e-12);  // 1 m/s for 1 s from x = 1
  EXPECT_EQ(dr.samples(), 2);
}

}  // namespace
}  // namespace quadpath
