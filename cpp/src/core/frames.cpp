#include "quadpath/core/frames.hpp"

#include <cmath>

namespace quadpath::frames {
namespace {
constexpr double kHalfPi = 1.57079632679489661923;
}  // namespace

Vector3d enu_from_ned(const Vector3d& ned) noexcept { return {ned.y(), ned.x(), -ned.z()}; }
Vector3d ned_from_enu(const Vector3d& enu) noexcept { return {enu.y(), enu.x(), -enu.z()}; }

Vector3d flu_from_frd(const Vector3d& frd) noexcept { return {frd.x(), -frd.y(), -frd.z()}; }
Vector3d frd_from_flu(const Vector3d& flu) noexcept { return {flu.x(), -flu.y(), -flu.z()}; }

double yaw_enu_from_ned(double yaw_ned) noexcept { return wrap_angle(kHalfPi - yaw_ned); }
double yaw_ned_from_enu(double yaw_enu) noexcept { return wrap_angle(kHalfPi - yaw_enu); }

// R_enu_flu = T * R_ned_frd * F with T the NED<->ENU swap and F = diag(1, -1, -1): for Z-Y-X angles this keeps
// the roll, negates the pitch and maps the yaw as above (the same map MAVROS's ftf::transform_orientation uses).
Vector3d attitude_enu_from_ned(const Vector3d& rpy_ned) noexcept {
  return {rpy_ned.x(), -rpy_ned.y(), yaw_enu_from_ned(rpy_ned.z())};
}
Vector3d attitude_ned_from_enu(const Vector3d& rpy_enu) noexcept {
  return {rpy_enu.x(), -rpy_enu.y(), yaw_ned_from_enu(rpy_enu.z())};
}

Vector3d euler_from_quaternion(double w, double x, double y, double z) noexcept {
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  if (n > 0.0) {
    w /= n;
    x /= n;
    y /= n;
    z /= n;
  }
  const double roll = std::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
  double sp = 2.0 * (w * y - z * x);
  sp = sp > 1.0 ? 1.0 : (sp < -1.0 ? -1.0 : sp);
  const double pitch = std::asin(sp);
  const double yaw = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
  return {roll, pitch, yaw};
}

double euler_yaw_rate(double roll, double pitch, double q, double r) noexcept {
  return (q * std::sin(roll) + r * std::cos(roll)) / std::cos(pitch);
}

Vector3d yaw_frame_from_world(const Vector3d& v_world, double psi) noexcept {
  const double c = std::cos(psi);
  const double s = std::sin(psi);
  return {c * v_world.x() + s * v_world.y(), -s * v_world.x() + c * v_world.y(), v_world.z()};
}

Vector3d world_from_yaw_frame(const Vector3d& v_yaw, double psi) noexcept {
  const double c = std::cos(psi);
  const double s = std::sin(psi);
  return {c * v_yaw.x() - s * v_yaw.y(), s * v_yaw.x() + c * v_yaw.y(), v_yaw.z()};
}

Vector4d body_ned_from_flu(const Vector4d& c) noexcept { return {c[0], -c[1], -c[2], yaw_rate_flip(c[3])}; }
Vector4d flu_from_body_ned(const Vector4d& c) noexcept { return {c[0], -c[1], -c[2], yaw_rate_flip(c[3])}; }

}  // namespace quadpath::frames
