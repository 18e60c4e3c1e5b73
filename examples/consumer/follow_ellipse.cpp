// Follows the paper's ellipse with the installed quadpath::core under perfect velocity tracking (Theorem 1)
// and exits non-zero unless the tracking error converges.
#include <quadpath/controller.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace quadpath;
  const double pi = std::acos(-1.0);
  Path path = Path::from_sampler([](double t) { return Vector3d(8.0 * std::cos(t), 4.0 * std::sin(t), 1.0); }, 0.0,
                                 2.0 * pi, 4000, PathOptions{0.05, true});
  PathFollowingController controller(std::move(path));  // the paper's gains and profile
  ControllerOutput out;
  Vector4d x{0.0, 0.0, 0.0, 0.0};
  const double dt = 0.02;
  double max_late_error = 0.0;
  for (int k = 0; k < 3000; ++k) {
    if (controller.update(x, out) == Status::InvalidState) return 2;
    x = kinematic_step(x, out.command_body, dt);
    if (k >= 2500) max_late_error = std::fmax(max_late_error, out.error.head<3>().norm());
  }
  std::printf("follow_ellipse: 60 s on the ellipse, progress %.2f m, V_d %.2f m/s, late error %.4f m\n",
              out.progress, out.desired_speed, max_late_error);
  return max_late_error < 0.01 ? 0 : 1;
}
