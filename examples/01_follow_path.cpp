// 01 - Follow a path: the paper's ellipse (a spec of the one path grammar) with the controller of eqs. (2)-(3)
// and the speed profile of eq. (22), flown against the kinematic model of eq. (1) with perfect velocity tracking
// (Theorem 1). Built against the installed library: find_package(quadpath), target quadpath::core.
// Exits non-zero unless the tracking error converges.
#include <quadpath/core/controller.hpp>
#include <quadpath/core/path_spec.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace quadpath;
  // Configure once (validates, allocates, may throw std::invalid_argument naming the field)...
  PathFollowingController controller(make_path("ellipse:a=8,b=4,z=1"));  // the paper's gains and profile
  ControllerOutput out;
  Vector4d x{0.0, 0.0, 0.0, 0.0};  // start off the path: [x, y, z, psi], world ENU [m, rad]
  const double dt = 0.02;
  double late_error = 0.0;
  // ... then update every cycle: no allocation, no exception, a status.
  for (int k = 0; k < 3000; ++k) {
    if (controller.update(x, out) == Status::InvalidState) return 2;
    x = kinematic_step(x, out.command_body, dt);  // eq. (1): the vehicle does what it is told
    if (k >= 2500) late_error = std::fmax(late_error, out.error.head<3>().norm());
  }
  std::printf("01_follow_path: 60 s on the ellipse, progress %.2f m, V_d %.2f m/s, late error %.4f m\n", out.progress,
              out.desired_speed, late_error);
  return late_error < 0.01 ? 0 : 1;
}
