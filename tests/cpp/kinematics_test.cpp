#include "quadpath/core/kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "test_util.hpp"

using namespace quadpath;
using quadpath::test::kPi;

namespace {
constexpr double kTol = 1e-12;
}

TEST(Kinematics, JacobianIsTheMatrixOfEquationOne) {
  const double psi = 0.3;
  const Matrix4d j = jacobian(psi);
  Matrix4d expected;
  expected << std::cos(psi), -std::sin(psi), 0, 0, std::sin(psi), std::cos(psi), 0, 0, 0, 0, 1, 0, 0, 0, 0, 1;
  EXPECT_TRUE(j.isApprox(expected, kTol));
}

TEST(Kinematics, InverseUndoesJacobian) {
  for (double psi : {-3.0, -1.0, 0.0, 0.7, 2.9}) {
    EXPECT_TRUE((jacobian(psi) * jacobian_inverse(psi)).isApprox(Matrix4d::Identity(), kTol));
    const Vector4d u{1.0, -2.0, 0.5, 0.3};
    EXPECT_TRUE(world_to_body(body_to_world(u, psi), psi).isApprox(u, kTol));
    EXPECT_TRUE(body_to_world(u, psi).isApprox(jacobian(psi) * u, kTol));
  }
}

TEST(Kinematics, ForwardVelocityAtNinetyDegreesMovesAlongY) {
  const Vector4d w = body_to_world(Vector4d{1.0, 0.0, 0.0, 0.0}, kPi / 2);
  EXPECT_NEAR(w[0], 0.0, kTol);
  EXPECT_NEAR(w[1], 1.0, kTol);
}

TEST(Kinematics, WrapAngleMapsIntoHalfOpenInterval) {
  EXPECT_NEAR(wrap_angle(kPi), kPi, kTol);
  EXPECT_NEAR(wrap_angle(-kPi), kPi, kTol);
  EXPECT_NEAR(wrap_angle(3 * kPi), kPi, 1e-9);
  EXPECT_NEAR(wrap_angle(2 * kPi + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(wrap_angle(-0.1), -0.1, kTol);
  for (double a = -20.0; a < 20.0; a += 0.37) {
    const double w = wrap_angle(a);
    EXPECT_GT(w, -kPi);
    EXPECT_LE(w, kPi);
    EXPECT_NEAR(std::remainder(w - a, 2 * kPi), 0.0, 1e-9);
  }
}

TEST(Kinematics, StepIsExactForConstantBodyVelocityAndYawRate) {
  // A body velocity (1, 0) with yaw rate w traces a circle of radius 1/w: after a half turn, y = 2/w.
  const double w = 0.5;
  const Vector4d x0{0.0, 0.0, 1.0, 0.0};
  const Vector4d u{1.0, 0.0, 0.2, w};
  const Vector4d x1 = kinematic_step(x0, u, kPi / w);
  EXPECT_NEAR(x1[0], 0.0, 1e-9);
  EXPECT_NEAR(x1[1], 2.0 / w, 1e-9);
  EXPECT_NEAR(x1[2], 1.0 + 0.2 * kPi / w, 1e-9);
  EXPECT_NEAR(std::abs(x1[3]), kPi, 1e-9);
  // Same answer as many small steps.
  Vector4d x = x0;
  for (int i = 0; i < 1000; ++i) x = kinematic_step(x, u, kPi / w / 1000);
  EXPECT_TRUE(x.head<3>().isApprox(x1.head<3>(), 1e-9));
}

TEST(Kinematics, StepWithoutYawRateIsStraight) {
  const Vector4d x1 = kinematic_step(Vector4d{1.0, 2.0, 3.0, kPi / 2}, Vector4d{2.0, 1.0, -1.0, 0.0}, 0.5);
  EXPECT_NEAR(x1[0], 1.0 - 0.5, kTol);
  EXPECT_NEAR(x1[1], 2.0 + 1.0, kTol);
  EXPECT_NEAR(x1[2], 2.5, kTol);
}
