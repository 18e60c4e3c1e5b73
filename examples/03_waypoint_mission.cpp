// 03 - A waypoint mission with corners: a polyline with two gentle turns (34 and 56 degrees), a 90-degree one
// and a sharp 143-degree one, written in the path grammar ("polyline:points=x,y,z,..."). The Path keeps the
// waypoints and says what it did with each corner (rounded by an arc within corner_tolerance, or flown
// stop-and-turn); eq. (22) with a look-ahead slows the vehicle before each corner. Flown against eq. (1) with perfect velocity tracking and the timed update(), which
// also watches for a stall. Exits non-zero unless the end is reached, within the corner tolerance all along.
#include <quadpath/core/controller.hpp>
#include <quadpath/core/path_spec.hpp>

#include <cstdio>

int main() {
  using namespace quadpath;
  PathOptions options;  // corner_radius 1 m, corner_tolerance 0.1 m, stop_angle 60 deg (their defaults)
  Path path = make_path("polyline:points=0,0,1,6,0,1,9,2,1,9,6,1,4,6,1,8,3,1.5", options);
  std::printf("03_waypoint_mission: %zu waypoints, %.2f m, corners:\n", static_cast<std::size_t>(path.waypoints().rows()),
              path.length());
  for (const PathCorner& c : path.corners()) {
    const char* kind = c.kind == CornerKind::Arc ? "arc" : c.kind == CornerKind::Stop ? "stop-and-turn" : "sharp";
    std::printf("  waypoint %d: turn %5.1f deg, %s, radius %.2f m, %.3f m from the waypoint\n", c.waypoint,
                c.turn * 180.0 / 3.141592653589793, kind, c.radius, c.deviation);
  }
  ControllerConfig config;
  config.profile.vmax = 1.5;
  config.profile.lookahead_points = 20;  // N of eq. (22): slow down before the corner, not in it
  PathFollowingController controller(std::move(path), config);
  ControllerOutput out;
  Vector4d x{0.0, 0.0, 1.0, 0.0};
  const double dt = 0.02;
  double t = 0.0;
  Status status = Status::Tracking;
  double worst = 0.0;
  for (; t < 120.0 && status != Status::EndReached; t += dt) {
    status = controller.update(x, t, out);
    if (status == Status::Stalled || status == Status::InvalidState) break;
    x = kinematic_step(x, out.command_body, dt);
    worst = std::max(worst, out.distance);
  }
  std::printf("  %s after %.1f s, largest distance to the reference %.3f m\n",
              status == Status::EndReached ? "end reached" : "end NOT reached", t, worst);
  return status == Status::EndReached && worst < options.corner_tolerance ? 0 : 1;  // within the corner tolerance
}
