#pragma once
/// Simplified kinematic model of a multirotor, eq. (1) of Gandolfo et al. (2017).
#include <Eigen/Core>

namespace quadpath {

/// 4-vector: a pose [x, y, z, psi] in the world frame, or a body velocity [v_ax, v_ay, v_az, w_az].
using Vector4d = Eigen::Matrix<double, 4, 1>;
using Matrix4d = Eigen::Matrix<double, 4, 4>;
using Eigen::Vector3d;

/// Jacobian J(psi) of eq. (1): world rates x' = J(psi) u for a body velocity u.
[[nodiscard]] Matrix4d jacobian(double psi) noexcept;

/// Inverse J^-1(psi) = J(psi)^T of eq. (1) (J is a rotation about z plus identity).
[[nodiscard]] Matrix4d jacobian_inverse(double psi) noexcept;

/// World-frame rates x' = J(psi) u, eq. (1).
[[nodiscard]] Vector4d body_to_world(const Vector4d& velocity_body, double psi) noexcept;

/// Body-frame velocity u = J^-1(psi) x', inverse of eq. (1).
[[nodiscard]] Vector4d world_to_body(const Vector4d& velocity_world, double psi) noexcept;

/// Wraps an angle to (-pi, pi] [rad].
[[nodiscard]] double wrap_angle(double angle) noexcept;

/// Exact step of eq. (1) for a body velocity u held constant over dt [s] (yaw rate included:
/// the body velocity rotates with psi during the step). Returns the new pose [x, y, z, psi].
[[nodiscard]] Vector4d kinematic_step(const Vector4d& pose, const Vector4d& velocity_body, double dt) noexcept;

}  // namespace quadpath
