#include "quadpath/controller.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace quadpath {
namespace {

void require(bool ok, const std::string& field, double value, const char* rule) {
  if (!ok)
    throw std::invalid_argument("ControllerConfig." + field + " " + rule + ", got " + std::to_string(value));
}

const ControllerConfig& validated(const ControllerConfig& c, const Path& path) {
  static const char* const kAxis[4] = {"x", "y", "z", "psi"};
  for (int i = 0; i < 4; ++i) {
    require(std::isfinite(c.gains.k[i]) && c.gains.k[i] > 0.0, std::string("gains.k[") + kAxis[i] + "]",
            c.gains.k[i], "must be positive and finite");
    require(std::isfinite(c.gains.ks[i]) && c.gains.ks[i] > 0.0, std::string("gains.ks[") + kAxis[i] + "]",
            c.gains.ks[i], "must be positive and finite");
  }
  require(std::isfinite(c.fixed_yaw), "fixed_yaw", c.fixed_yaw, "must be finite [rad]");
  require(std::isfinite(c.window_back) && c.window_back > 0.0, "window_back", c.window_back, "must be positive [m]");
  require(std::isfinite(c.window_forward) && c.window_forward > 0.0, "window_forward", c.window_forward,
          "must be positive [m]");
  require(std::isfinite(c.reacquire_distance) && c.reacquire_distance > 0.0, "reacquire_distance",
          c.reacquire_distance, "must be positive [m]");
  require(std::isfinite(c.stop_deceleration) && c.stop_deceleration >= 0.0, "stop_deceleration",
          c.stop_deceleration, "must be >= 0 [m/s^2]");
  require(std::isfinite(c.end_tolerance) && c.end_tolerance >= 0.0, "end_tolerance", c.end_tolerance,
          "must be >= 0 [m]");
  if (c.yaw_mode == YawMode::Waypoint && !path.has_yaw())
    throw std::invalid_argument("ControllerConfig.yaw_mode is Waypoint but the path has no per-point yaw");
  return c;
}

}  // namespace

PathFollowingController::PathFollowingController(Path path, const ControllerConfig& config)
    : path_(std::move(path)),
      config_(validated(config, path_)),
      profile_(path_, config.profile),
      tracker_(path_, config.window_back, config.window_forward, config.reacquire_distance) {}

void PathFollowingController::reset() noexcept {
  tracker_.reset();
  last_s_ = 0.0;
  end_reached_ = false;
}

Status PathFollowingController::update(const Vector4d& state, ControllerOutput& out) noexcept {
  if (!state.allFinite()) {
    // Hover: a zero body-velocity command; progress and diagnostics of the last valid step are kept.
    out.command_body.setZero();
    out.desired_velocity.setZero();
    out.desired_speed = 0.0;
    out.reacquired = false;
    out.status = Status::InvalidState;
    return out.status;
  }
  const Vector3d position = state.head<3>();
  bool reacquired = false;
  PathPoint ref = tracker_.locate(path_, position, reacquired);

  double vd = profile_.at(ref);
  if (!path_.closed()) {
    const double remaining = path_.length() - ref.s;
    if (config_.stop_deceleration > 0.0) vd = std::min(vd, std::sqrt(2.0 * config_.stop_deceleration * remaining));
    if (remaining <= config_.end_tolerance) end_reached_ = true;
    if (end_reached_) {
      // Hold at the end point until reset().
      ref = path_.point_at(path_.length());
      ref.distance = (position - ref.point).norm();
      vd = 0.0;
    }
  }

  double psi_r = ref.theta_r;
  if (config_.yaw_mode == YawMode::Fixed) psi_r = config_.fixed_yaw;
  if (config_.yaw_mode == YawMode::Waypoint) psi_r = ref.psi_r;

  // Eq. (3): desired velocity along the tangent at x_r.
  const double cphi = std::cos(ref.phi_r);
  const Vector4d vdes{vd * cphi * std::cos(ref.theta_r), vd * cphi * std::sin(ref.theta_r), vd * std::sin(ref.phi_r),
                      0.0};
  Vector4d err;
  err.head<3>() = ref.point - position;
  err[3] = wrap_angle(psi_r - state[3]);
  // Eq. (2): u_c = J^-1 [K_s tanh(K x~) + v_d].
  const Vector4d world = config_.gains.ks.cwiseProduct(config_.gains.k.cwiseProduct(err).array().tanh().matrix()) + vdes;

  out.command_body = world_to_body(world, state[3]);
  out.error = err;
  out.reference << ref.point, psi_r;
  out.desired_velocity = vdes;
  out.desired_speed = vd;
  out.progress = ref.s;
  out.distance = ref.distance;
  out.theta_r = ref.theta_r;
  out.phi_r = ref.phi_r;
  out.index = ref.index;
  out.reacquired = reacquired;
  out.status = end_reached_ ? Status::EndReached : Status::Tracking;
  last_s_ = ref.s;
  return out.status;
}

void simulate_kinematic(PathFollowingController& controller, const Vector4d& x0, double dt, int steps,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& poses,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& errors,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& commands,
                        Eigen::VectorXd& desired_speed, Eigen::VectorXi& status) {
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("simulate_kinematic: dt must be positive");
  if (steps < 0) throw std::invalid_argument("simulate_kinematic: steps must be >= 0");
  poses.resize(steps + 1, 4);
  errors.resize(steps, 4);
  commands.resize(steps, 4);
  desired_speed.resize(steps);
  status.resize(steps);
  Vector4d x = x0;
  poses.row(0) = x.transpose();
  ControllerOutput out;
  for (int k = 0; k < steps; ++k) {
    status[k] = static_cast<int>(controller.update(x, out));
    errors.row(k) = out.error.transpose();
    commands.row(k) = out.command_body.transpose();
    desired_speed[k] = out.desired_speed;
    // Theorem 1's hypothesis: perfect velocity tracking, u = u_c, held over the step.
    x = kinematic_step(x, out.command_body, dt);
    poses.row(k + 1) = x.transpose();
  }
}

}  // namespace quadpath
