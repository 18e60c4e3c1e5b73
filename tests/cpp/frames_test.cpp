#include "quadpath/core/frames.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "test_util.hpp"

using namespace quadpath;
using namespace quadpath::frames;
using quadpath::test::kPi;

namespace {
constexpr double kTol = 1e-12;

/// Rotation of Z-Y-X Euler angles: R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix3d rotation(const Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vector3d::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vector3d::UnitX()))
      .toRotationMatrix();
}

/// The NED <-> ENU swap and the FRD <-> FLU flip as matrices: the definitions, independent of the code.
Eigen::Matrix3d swap_ned_enu() {
  Eigen::Matrix3d t;
  t << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return t;
}
Eigen::Matrix3d flip_frd_flu() { return Vector3d(1, -1, -1).asDiagonal(); }
}  // namespace

TEST(Frames, NorthInNedIsEnuY) {
  EXPECT_TRUE(enu_from_ned(Vector3d(1, 0, 0)).isApprox(Vector3d(0, 1, 0), kTol));
  EXPECT_TRUE(ned_from_enu(Vector3d(0, 1, 0)).isApprox(Vector3d(1, 0, 0), kTol));
}

TEST(Frames, EastInNedIsEnuX) {
  EXPECT_TRUE(enu_from_ned(Vector3d(0, 1, 0)).isApprox(Vector3d(1, 0, 0), kTol));
  EXPECT_TRUE(ned_from_enu(Vector3d(1, 0, 0)).isApprox(Vector3d(0, 1, 0), kTol));
}

TEST(Frames, DownInNedIsMinusEnuZ) {
  EXPECT_TRUE(enu_from_ned(Vector3d(0, 0, 1)).isApprox(Vector3d(0, 0, -1), kTol));
  EXPECT_TRUE(ned_from_enu(Vector3d(0, 0, 1)).isApprox(Vector3d(0, 0, -1), kTol));
  // 1 m above the origin: z = -1 in NED, +1 in ENU
  EXPECT_DOUBLE_EQ(enu_from_ned(Vector3d(0, 0, -1)).z(), 1.0);
}

TEST(Frames, BodyForwardKeptRightIsMinusLeftDownIsMinusUp) {
  EXPECT_TRUE(flu_from_frd(Vector3d(1, 0, 0)).isApprox(Vector3d(1, 0, 0), kTol));
  EXPECT_TRUE(flu_from_frd(Vector3d(0, 1, 0)).isApprox(Vector3d(0, -1, 0), kTol));
  EXPECT_TRUE(flu_from_frd(Vector3d(0, 0, 1)).isApprox(Vector3d(0, 0, -1), kTol));
  EXPECT_TRUE(frd_from_flu(Vector3d(1, 0, 0)).isApprox(Vector3d(1, 0, 0), kTol));
  EXPECT_TRUE(frd_from_flu(Vector3d(0, 1, 0)).isApprox(Vector3d(0, -1, 0), kTol));
  EXPECT_TRUE(frd_from_flu(Vector3d(0, 0, 1)).isApprox(Vector3d(0, 0, -1), kTol));
}

TEST(Frames, VectorConversionsAreTheMatricesOfTheirDefinitionAndInvolutions) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-10, 10);
  for (int i = 0; i < 100; ++i) {
    const Vector3d v(u(rng), u(rng), u(rng));
    EXPECT_TRUE(enu_from_ned(v).isApprox(swap_ned_enu() * v, kTol));
    EXPECT_TRUE(flu_from_frd(v).isApprox(flip_frd_flu() * v, kTol));
    EXPECT_TRUE(ned_from_enu(enu_from_ned(v)).isApprox(v, kTol));
    EXPECT_TRUE(frd_from_flu(flu_from_frd(v)).isApprox(v, kTol));
  }
}

TEST(Frames, YawSignFacingNorthEastAndWest) {
  // Facing north: NED yaw 0, ENU yaw +pi/2 (counter-clockwise from east).
  EXPECT_NEAR(yaw_enu_from_ned(0.0), kPi / 2, kTol);
  // Facing east: NED yaw +pi/2 (clockwise from north), ENU yaw 0.
  EXPECT_NEAR(yaw_enu_from_ned(kPi / 2), 0.0, kTol);
  // Facing west: NED yaw -pi/2, ENU yaw pi.
  EXPECT_NEAR(yaw_enu_from_ned(-kPi / 2), kPi, kTol);
  // Turning clockwise seen from above increases the NED yaw and decreases the ENU yaw.
  EXPECT_LT(yaw_enu_from_ned(0.1), yaw_enu_from_ned(0.0));
  EXPECT_NEAR(yaw_ned_from_enu(kPi / 2), 0.0, kTol);
  EXPECT_NEAR(yaw_ned_from_enu(0.0), kPi / 2, kTol);
  EXPECT_NEAR(yaw_ned_from_enu(kPi), -kPi / 2, kTol);
  EXPECT_DOUBLE_EQ(yaw_rate_flip(0.3), -0.3);
}

TEST(Frames, YawRoundTripsAndStaysWrapped) {
  for (double yaw = -3.1; yaw <= 3.1; yaw += 0.05) {
    const double e = yaw_enu_from_ned(yaw);
    EXPECT_GT(e, -kPi);
    EXPECT_LE(e, kPi);
    EXPECT_NEAR(wrap_angle(yaw_ned_from_enu(e) - yaw), 0.0, 1e-12);
  }
}

TEST(Frames, AttitudeMatchesTheRotationMatrices) {
  // R_enu_flu = T R_ned_frd F: the Euler angles of the right-hand side are what attitude_enu_from_ned gives.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(-1.2, 1.2), yaw(-3.1, 3.1);
  for (int i = 0; i < 200; ++i) {
    const Vector3d ned(angle(rng), angle(rng), yaw(rng));
    const Eigen::Matrix3d expected = swap_ned_enu() * rotation(ned) * flip_frd_flu();
    const Vector3d enu = attitude_enu_from_ned(ned);
    EXPECT_TRUE(rotation(enu).isApprox(expected, 1e-9)) << ned.transpose();
    EXPECT_TRUE(rotation(attitude_ned_from_enu(enu)).isApprox(rotation(ned), 1e-9));
  }
}

TEST(Frames, NoseUpIsPositiveNedPitchAndNegativeEnuPitch) {
  // Nose up in FRD/NED: pitch > 0. In FLU/ENU a positive rotation about y (left) lowers the nose.
  EXPECT_DOUBLE_EQ(attitude_enu_from_ned(Vector3d(0, 0.2, 0)).y(), -0.2);
  // Right side down: roll > 0 in both.
  EXPECT_DOUBLE_EQ(attitude_enu_from_ned(Vector3d(0.3, 0, 0)).x(), 0.3);
}

TEST(Frames, QuaternionToEulerKnownRotations) {
  EXPECT_LT(euler_from_quaternion(1, 0, 0, 0).norm(), kTol);
  const double h = std::sqrt(0.5);
  EXPECT_TRUE(euler_from_quaternion(h, 0, 0, h).isApprox(Vector3d(0, 0, kPi / 2), kTol));  // yaw 90 deg
  EXPECT_TRUE(euler_from_quaternion(h, h, 0, 0).isApprox(Vector3d(kPi / 2, 0, 0), kTol));  // roll 90 deg
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(-1.2, 1.2), yaw(-3.1, 3.1);
  for (int i = 0; i < 100; ++i) {
    const Vector3d rpy(angle(rng), angle(rng), yaw(rng));
    const Eigen::Quaterniond q(rotation(rpy));
    // scaled: a non-unit quaternion gives the same angles
    EXPECT_TRUE(euler_from_quaternion(2 * q.w(), 2 * q.x(), 2 * q.y(), 2 * q.z()).isApprox(rpy, 1e-9));
  }
}

TEST(Frames, EulerYawRateFromBodyRates) {
  EXPECT_DOUBLE_EQ(euler_yaw_rate(0, 0, 0.4, 0.3), 0.3);  // level: the yaw rate is r
  // Banked 90 deg: the pitch rate q turns the heading.
  EXPECT_NEAR(euler_yaw_rate(kPi / 2, 0, 0.4, 0.3), 0.4, kTol);
}

TEST(Frames, YawFrameVelocity) {
  // Facing north (ENU yaw pi/2), flying north is forward; flying east is to the right (-y, left negative).
  EXPECT_TRUE(yaw_frame_from_world(Vector3d(0, 1, 0), kPi / 2).isApprox(Vector3d(1, 0, 0), kTol));
  EXPECT_TRUE(yaw_frame_from_world(Vector3d(1, 0, 0.5), kPi / 2).isApprox(Vector3d(0, -1, 0.5), kTol));
  EXPECT_TRUE(world_from_yaw_frame(Vector3d(1, 0, 0), kPi / 2).isApprox(Vector3d(0, 1, 0), kTol));
  EXPECT_TRUE(world_from_yaw_frame(yaw_frame_from_world(Vector3d(1, 2, 3), 0.7), 0.7).isApprox(Vector3d(1, 2, 3), kTol));
  // The same as eq. (1)'s J^-1 on the horizontal part.
  const Vector4d j = world_to_body(Vector4d(1, 2, 3, 0), 0.7);
  EXPECT_TRUE(yaw_frame_from_world(Vector3d(1, 2, 3), 0.7).isApprox(j.head<3>(), kTol));
}

TEST(Frames, CommandToBodyNedPerAxisAndYawRateSign) {
  // forward stays forward; left becomes -right; up becomes -down; counter-clockwise becomes -clockwise
  EXPECT_TRUE(body_ned_from_flu(Vector4d(0.5, 0, 0, 0)).isApprox(Vector4d(0.5, 0, 0, 0), kTol));
  EXPECT_TRUE(body_ned_from_flu(Vector4d(0, 0.3, 0, 0)).isApprox(Vector4d(0, -0.3, 0, 0), kTol));
  EXPECT_TRUE(body_ned_from_flu(Vector4d(0, 0, 0.2, 0)).isApprox(Vector4d(0, 0, -0.2, 0), kTol));
  EXPECT_TRUE(body_ned_from_flu(Vector4d(0, 0, 0, 0.1)).isApprox(Vector4d(0, 0, 0, -0.1), kTol));
  EXPECT_TRUE(flu_from_body_ned(Vector4d(0.5, -0.3, -0.2, -0.1)).isApprox(Vector4d(0.5, 0.3, 0.2, 0.1), kTol));
}
