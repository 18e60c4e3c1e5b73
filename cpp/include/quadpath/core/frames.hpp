#pragma once
/// Frame conventions, stated once, and the conversions at the edges where data in other conventions enters.
///
/// quadpath (REP-103):
///   - world: ENU, x east, y north, z up [m];
///   - body: the yaw frame (the world frame turned by psi about z): x forward, y left, z up (FLU);
///   - psi (yaw): counter-clockwise from east (from world x), seen from above [rad]; w_az is its rate.
///   - attitude [roll, pitch, yaw]: Z-Y-X Euler angles of the FLU body in the ENU world (REP-103).
///
/// MAVLink, PX4 ULog and ArduPilot DataFlash:
///   - world: NED, x north, y east, z down; yaw clockwise from north;
///   - body: FRD, x forward, y right, z down. MAVLink defines MAV_FRAME_BODY_NED velocities as MAV_FRAME_BODY_FRD
///     (aligned with the vehicle's attitude); ArduPilot rotates them by the heading only (body_to_earth2D), i.e.
///     takes them in the yaw frame with z down, as quadpath's commands are. The two differ by the tilt (a few
///     degrees in flight), which body_ned_from_flu() does not correct. PX4's reading was not checked here.
///
/// Every conversion is its own inverse except the Euler-angle ones, which come in pairs. All are pure,
/// allocate nothing and throw nothing.
#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"

namespace quadpath::frames {

/// A world vector NED -> ENU: (north, east, down) -> (east, north, up). Its own inverse.
[[nodiscard]] Vector3d enu_from_ned(const Vector3d& ned) noexcept;
/// A world vector ENU -> NED. Same map as enu_from_ned().
[[nodiscard]] Vector3d ned_from_enu(const Vector3d& enu) noexcept;

/// A body vector FRD -> FLU: (forward, right, down) -> (forward, left, up). Its own inverse.
[[nodiscard]] Vector3d flu_from_frd(const Vector3d& frd) noexcept;
/// A body vector FLU -> FRD. Same map as flu_from_frd().
[[nodiscard]] Vector3d frd_from_flu(const Vector3d& flu) noexcept;

/// Yaw clockwise from north (NED) -> counter-clockwise from east (ENU): pi/2 - yaw, wrapped to (-pi, pi] [rad].
[[nodiscard]] double yaw_enu_from_ned(double yaw_ned) noexcept;
/// Yaw counter-clockwise from east (ENU) -> clockwise from north (NED), wrapped to (-pi, pi] [rad].
[[nodiscard]] double yaw_ned_from_enu(double yaw_enu) noexcept;

/// A rate about the vertical (yaw rate): NED (positive clockwise) <-> ENU (positive counter-clockwise) [rad/s].
[[nodiscard]] constexpr double yaw_rate_flip(double rate) noexcept { return -rate; }

/// Euler angles [roll, pitch, yaw] (Z-Y-X) of an FRD body in NED -> those of the same body as FLU in ENU:
/// roll kept, pitch negated, yaw = pi/2 - yaw [rad].
[[nodiscard]] Vector3d attitude_enu_from_ned(const Vector3d& rpy_ned) noexcept;
/// The inverse of attitude_enu_from_ned() [rad].
[[nodiscard]] Vector3d attitude_ned_from_enu(const Vector3d& rpy_enu) noexcept;

/// Z-Y-X Euler angles [roll, pitch, yaw] of a unit quaternion (w, x, y, z) rotating the body into the world [rad]
/// (MAVLink ATTITUDE_QUATERNION / ODOMETRY: FRD body into NED). A non-unit quaternion is normalised first.
[[nodiscard]] Vector3d euler_from_quaternion(double w, double x, double y, double z) noexcept;

/// The rate of the Z-Y-X yaw angle from body rates p, q, r about the body's x, y, z (any right-handed convention,
/// its own axes) and the roll and pitch of that body: psi' = (q sin(roll) + r cos(roll)) / cos(pitch) [rad/s].
[[nodiscard]] double euler_yaw_rate(double roll, double pitch, double q, double r) noexcept;

/// A world ENU velocity expressed in the yaw frame (x forward, y left, z up) of yaw psi (ENU) [m/s].
[[nodiscard]] Vector3d yaw_frame_from_world(const Vector3d& v_world, double psi) noexcept;
/// A yaw-frame velocity (x forward, y left, z up) expressed in the ENU world, for yaw psi (ENU) [m/s].
[[nodiscard]] Vector3d world_from_yaw_frame(const Vector3d& v_yaw, double psi) noexcept;

/// A body velocity command u_c = [v_ax, v_ay, v_az, w_az] in quadpath's yaw frame (FLU, w_az counter-clockwise)
/// -> MAV_FRAME_BODY_NED [vx forward, vy right, vz down, yaw rate clockwise] [m/s, rad/s]. Its own inverse.
[[nodiscard]] Vector4d body_ned_from_flu(const Vector4d& command_flu) noexcept;
/// MAV_FRAME_BODY_NED [vx, vy, vz, yaw rate] -> quadpath's u_c (FLU). Same map as body_ned_from_flu().
[[nodiscard]] Vector4d flu_from_body_ned(const Vector4d& command_body_ned) noexcept;

}  // namespace quadpath::frames
