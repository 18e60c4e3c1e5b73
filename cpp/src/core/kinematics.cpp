#include "quadpath/core/kinematics.hpp"

#include <cmath>

namespace quadpath {

Matrix4d jacobian(double psi) noexcept {
  const double c = std::cos(psi);
  const double s = std::sin(psi);
  Matrix4d j = Matrix4d::Identity();
  j(0, 0) = c;
  j(0, 1) = -s;
  j(1, 0) = s;
  j(1, 1) = c;
  return j;
}

Matrix4d jacobian_inverse(double psi) noexcept { return jacobian(psi).transpose(); }

Vector4d body_to_world(const Vector4d& velocity_body, double psi) noexcept {
  const double c = std::cos(psi);
  const double s = std::sin(psi);
  return {c * velocity_body[0] - s * velocity_body[1], s * velocity_body[0] + c * velocity_body[1],
          velocity_body[2], velocity_body[3]};
}

Vector4d world_to_body(const Vector4d& velocity_world, double psi) noexcept {
  const double c = std::cos(psi);
  const double s = std::sin(psi);
  return {c * velocity_world[0] + s * velocity_world[1], -s * velocity_world[0] + c * velocity_world[1],
          velocity_world[2], velocity_world[3]};
}

double wrap_angle(double angle) noexcept {
  constexpr double kPi = 3.14159265358979323846;
  if (angle > -kPi && angle <= kPi) return angle;  // already wrapped (remainder() would return it unchanged)
  double a = std::remainder(angle, 2.0 * kPi);  // in [-pi, pi]
  if (a <= -kPi) a += 2.0 * kPi;
  return a;
}

Vector4d kinematic_step(const Vector4d& pose, const Vector4d& velocity_body, double dt) noexcept {
  const double psi0 = pose[3];
  const double w = velocity_body[3];
  const double vx = velocity_body[0];
  const double vy = velocity_body[1];
  Vector4d next = pose;
  // Integral over [0, dt] of R(psi0 + w t) [vx, vy]: exact for a constant body velocity.
  double ix;  // integral of cos(psi)
  double iy;  // integral of sin(psi)
  if (std::abs(w * dt) < 1e-9) {
    const double psim = psi0 + 0.5 * w * dt;
    ix = std::cos(psim) * dt;
    iy = std::sin(psim) * dt;
  } else {
    const double psi1 = psi0 + w * dt;
    ix = (std::sin(psi1) - std::sin(psi0)) / w;
    iy = (std::cos(psi0) - std::cos(psi1)) / w;
  }
  next[0] += ix * vx - iy * vy;
  next[1] += iy * vx + ix * vy;
  next[2] += velocity_body[2] * dt;
  next[3] = wrap_angle(psi0 + w * dt);
  return next;
}

}  // namespace quadpath
