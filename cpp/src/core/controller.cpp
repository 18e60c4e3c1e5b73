#include "quadpath/core/controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "common/validation.hpp"

namespace quadpath {
namespace {

// Floating-point slack when comparing an arc length with the end of a piece [m].
constexpr double kArcSlack = 1e-9;

void validate_gains(const ControllerGains& g, const std::string& owner, const std::string& prefix) {
  static const char* const kAxis[4] = {"x", "y", "z", "psi"};
  for (int i = 0; i < 4; ++i) {
    detail::require_positive(owner, prefix + "k[" + kAxis[i] + "]", g.k[i]);
    detail::require_positive(owner, prefix + "ks[" + kAxis[i] + "]", g.ks[i]);
  }
}

}  // namespace

void ControllerGains::validate() const { validate_gains(*this, "ControllerGains", ""); }

void ControllerConfig::validate() const {
  using namespace detail;
  const char* o = "ControllerConfig";
  validate_gains(gains, o, "gains.");
  profile.validate();
  require_finite(o, "fixed_yaw", fixed_yaw, " [rad]");
  require_positive(o, "window_back", window_back, " [m]");
  require_positive(o, "window_forward", window_forward, " [m]");
  require_positive(o, "reacquire_distance", reacquire_distance, " [m]");
  require_non_negative(o, "stop_deceleration", stop_deceleration, " [m/s^2]");
  require_non_negative(o, "end_tolerance", end_tolerance, " [m]");
  require_non_negative(o, "stop_tolerance", stop_tolerance, " [m]");
  require_non_negative(o, "stall_timeout", stall_timeout, " [s] (0 disables)");
  require_positive(o, "stall_distance", stall_distance, " [m]");
  if (stall_timeout > 0.0) {
    const double slowest = slowest_speed(profile);
    require(stall_distance < slowest * stall_timeout, o, "stall_distance",
            "below what the slowest V_d (" + std::to_string(slowest) + " m/s) covers in stall_timeout (" +
                std::to_string(stall_timeout) + " s) [m]",
            stall_distance);
  }
}

void ControllerConfig::validate_for(const Path& path) const {
  validate();
  if (yaw_mode == YawMode::Waypoint && !path.has_yaw())
    throw std::invalid_argument("ControllerConfig.yaw_mode is Waypoint but the path has no per-point yaw");
  if (profile.mode == SpeedMode::Table && profile.table_s.front() > path.length()) {
    detail::invalid_field("ControllerConfig", "profile.table_s[0]",
                          "within the path's length (" + std::to_string(path.length()) +
                              " m): the table starts beyond the path's end [m]",
                          profile.table_s.front());
  }
  if (profile.mode == SpeedMode::Table && profile.table_s.back() > path.length() + path.spacing() * (1.0 + 1e-9)) {
    detail::invalid_field("ControllerConfig", "profile.table_s (last knot)",
                          "at most the path's length (" + std::to_string(path.length()) +
                              " m) plus one spacing: a table of a longer path [m]",
                          profile.table_s.back());
  }
  if (stall_timeout > 0.0 && path.has_speed_limit()) {
    const double slowest = path.speed_limit().minCoeff();
    detail::require(stall_distance < slowest * stall_timeout, "ControllerConfig", "stall_distance",
                    "below what the path's lowest speed limit (" + std::to_string(slowest) +
                        " m/s) covers in stall_timeout [m]",
                    stall_distance);
  }
}

PathFollowingController::PathFollowingController(Path path, const ControllerConfig& config)
    : path_(std::move(path)),
      config_([&] {
        config.validate_for(path_);
        return config;
      }()),
      profile_(path_, config.profile),
      tracker_(path_, config.window_back, config.window_forward, config.reacquire_distance) {}

void PathFollowingController::reset() noexcept {
  tracker_.reset();
  last_s_ = 0.0;
  end_reached_ = false;
  located_ = false;
  piece_ = -1;
  piece_starts_at_stop_ = piece_ends_at_stop_ = false;
  travelled_ = 0.0;
  stall_armed_ = false;
}

void PathFollowingController::enter_piece_of(int segment) noexcept {
  const std::vector<int>& stops = path_.stops();
  if (stops.empty()) {
    piece_ = -1;
    tracker_.clear_range();
    return;
  }
  const int m = static_cast<int>(stops.size());
  const int n = path_.size();
  const int j = static_cast<int>(std::upper_bound(stops.begin(), stops.end(), segment) - stops.begin());
  if (path_.closed()) {
    // Pieces run from one stop to the next; the last wraps to the first stop.
    piece_ = j == 0 ? m - 1 : j - 1;
    piece_first_ = stops[static_cast<size_t>(piece_)];
    piece_last_ = piece_ + 1 < m ? stops[static_cast<size_t>(piece_) + 1] : stops[0] + n;
    piece_starts_at_stop_ = piece_ends_at_stop_ = true;
  } else {
    // Pieces: [0, stop_0], [stop_0, stop_1], ..., [stop_m-1, end].
    piece_ = j;
    piece_first_ = j == 0 ? 0 : stops[static_cast<size_t>(j) - 1];
    piece_last_ = j == m ? n - 1 : stops[static_cast<size_t>(j)];
    piece_starts_at_stop_ = j > 0;
    piece_ends_at_stop_ = j < m;
  }
  tracker_.set_range(piece_first_, piece_last_ - 1, segment);
}

void PathFollowingController::next_piece() noexcept {
  const int next = path_.closed() ? piece_last_ % path_.size() : piece_last_;
  enter_piece_of(next);
}

bool PathFollowingController::stalled(double s, double time, bool timed, double& stall_time) noexcept {
  stall_time = 0.0;
  if (!timed || !(config_.stall_timeout > 0.0) || !std::isfinite(time)) {
    stall_armed_ = false;
    return false;
  }
  if (stall_armed_) {
    double ds = s - last_s_;
    if (path_.closed()) {
      const double half = 0.5 * path_.length();
      if (ds > half) ds -= path_.length();
      if (ds < -half) ds += path_.length();
    }
    travelled_ += ds;
  }
  if (!stall_armed_ || time < stall_ref_time_) {
    stall_armed_ = true;
    stall_ref_progress_ = travelled_;
    stall_ref_time_ = time;
    return false;
  }
  if (travelled_ - stall_ref_progress_ >= config_.stall_distance) {
    stall_ref_progress_ = travelled_;
    stall_ref_time_ = time;
  }
  stall_time = time - stall_ref_time_;
  return stall_time >= config_.stall_timeout;
}

Status PathFollowingController::update(const Vector4d& state, double time, ControllerOutput& out) noexcept {
  return step(state, time, true, out);
}

Status PathFollowingController::update(const Vector4d& state, ControllerOutput& out) noexcept {
  return step(state, 0.0, false, out);
}

Status PathFollowingController::step(const Vector4d& state, double time, bool timed, ControllerOutput& out) noexcept {
  if (!state.allFinite()) {
    // Hover: a zero body-velocity command; progress and diagnostics of the last valid step are kept.
    out.command_body.setZero();
    out.desired_velocity.setZero();
    out.desired_speed = 0.0;
    out.reacquired = false;
    out.stall_time = 0.0;
    out.status = Status::InvalidState;
    stall_armed_ = false;
    return out.status;
  }
  const Vector3d position = state.head<3>();
  bool reacquired = false;
  PathPoint ref = tracker_.locate(path_, position, reacquired);
  if (!located_) {
    located_ = true;
    enter_piece_of(ref.index);
  }
  const bool closed = path_.closed();
  const double length = path_.length();
  // Arc length of the reference counted within the current piece (a closed path's last piece may wrap).
  auto piece_s = [&](const PathPoint& p) {
    return (closed && piece_ >= 0 && p.index < piece_first_) ? p.s + length : p.s;
  };
  auto piece_end = [&] { return piece_ >= 0 ? path_.unwrapped_arc_length(piece_last_) : length; };
  if (piece_ >= 0 && piece_ends_at_stop_ && piece_end() - piece_s(ref) <= config_.stop_tolerance + kArcSlack) {
    // At the stop point: the next piece starts here, along the next leg.
    next_piece();
    bool again = false;
    ref = tracker_.locate(path_, position, again);
    reacquired = reacquired || again;
  }

  double vd = profile_.at(ref);
  const double a = config_.stop_deceleration;
  const bool ends_at_path_end = !closed && (piece_ < 0 || !piece_ends_at_stop_);
  const double s_in_piece = piece_s(ref);
  const double remaining = piece_end() - s_in_piece;
  if (a > 0.0) {
    if (ends_at_path_end || piece_ends_at_stop_) vd = std::min(vd, std::sqrt(2.0 * a * std::max(remaining, 0.0)));
    if (piece_starts_at_stop_) {
      const double since = s_in_piece - path_.unwrapped_arc_length(piece_first_);
      vd = std::min(vd, std::sqrt(2.0 * a * (std::max(since, 0.0) + path_.spacing())));
    }
  }
  if (ends_at_path_end) {
    if (remaining <= config_.end_tolerance) end_reached_ = true;
    if (end_reached_) {
      // Hold at the end point until reset().
      ref = path_.point_at(length);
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

  Status status = end_reached_ ? Status::EndReached : Status::Tracking;
  double stall_time = 0.0;
  if (status == Status::Tracking) {
    if (stalled(ref.s, time, timed, stall_time)) status = Status::Stalled;
  } else {
    stall_armed_ = false;
  }

  out.command_body = world_to_body(world, state[3]);
  out.error = err;
  out.reference << ref.point, psi_r;
  out.desired_velocity = vdes;
  out.desired_speed = vd;
  out.progress = ref.s;
  out.stall_time = stall_time;
  out.distance = ref.distance;
  out.theta_r = ref.theta_r;
  out.phi_r = ref.phi_r;
  out.index = ref.index;
  out.reacquired = reacquired;
  out.status = status;
  last_s_ = ref.s;
  return out.status;
}

void simulate_kinematic(PathFollowingController& controller, const Vector4d& x0, double dt, int steps,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& poses,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& errors,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& commands,
                        Eigen::VectorXd& desired_speed, Eigen::VectorXi& status, Eigen::VectorXd* progress) {
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::invalid_argument("simulate_kinematic: dt must be positive");
  if (steps < 0) throw std::invalid_argument("simulate_kinematic: steps must be >= 0");
  poses.resize(steps + 1, 4);
  errors.resize(steps, 4);
  commands.resize(steps, 4);
  desired_speed.resize(steps);
  status.resize(steps);
  if (progress != nullptr) progress->resize(steps);
  Vector4d x = x0;
  poses.row(0) = x.transpose();
  ControllerOutput out;
  for (int k = 0; k < steps; ++k) {
    status[k] = static_cast<int>(controller.update(x, k * dt, out));
    errors.row(k) = out.error.transpose();
    commands.row(k) = out.command_body.transpose();
    desired_speed[k] = out.desired_speed;
    if (progress != nullptr) (*progress)[k] = out.progress;
    // Theorem 1's hypothesis: perfect velocity tracking, u = u_c, held over the step.
    x = kinematic_step(x, out.command_body, dt);
    poses.row(k + 1) = x.transpose();
  }
}

}  // namespace quadpath
