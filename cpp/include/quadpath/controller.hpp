#pragma once
/// The path-following control law of eqs. (2)-(3) (Section III of Gandolfo et al. 2017).
#include <Eigen/Core>

#include "quadpath/kinematics.hpp"
#include "quadpath/path.hpp"
#include "quadpath/speed_profile.hpp"

namespace quadpath {

/// Where the yaw reference psi_r comes from.
enum class YawMode {
  PathTangent,  ///< psi_r = theta_r, the path tangent of eq. (3).
  Fixed,        ///< psi_r = a constant heading.
  Waypoint,     ///< psi_r interpolated from the per-point yaw given with the waypoints.
};

/// Result of one update.
enum class Status {
  Tracking,      ///< Following the path.
  EndReached,    ///< Open path: at its end point, V_d = 0, holding position there.
  InvalidState,  ///< NaN/inf in the state: hover (zero) command issued.
};

/// Gains of eq. (2), defaults from the paper's experiments (Section VI; models.md section 1).
struct ControllerGains {
  Vector4d k{1.6, 1.4, 1.6, 1.8};   ///< K = diag(k_x, k_y, k_z, k_psi) [1/m, 1/m, 1/m, 1/rad].
  Vector4d ks{1.5, 1.5, 1.5, 1.5};  ///< K_s = diag(k_sx, k_sy, k_sz, k_spsi) [m/s, m/s, m/s, rad/s].
};

/// Everything the controller is configured with, once.
struct ControllerConfig {
  ControllerGains gains{};
  SpeedProfileParams profile{};
  YawMode yaw_mode{YawMode::PathTangent};
  double fixed_yaw{0.0};            ///< psi_r in YawMode::Fixed [rad].
  double window_back{0.5};          ///< Closest-point search window behind the last progress [m].
  double window_forward{1.0};       ///< Closest-point search window ahead of the last progress [m].
  double reacquire_distance{1.0};   ///< A jump of the distance to the path above this re-searches the whole path [m].
  double stop_deceleration{1.0};    ///< Open path: V_d <= sqrt(2 a (L - s)) near the end; 0 disables [m/s^2].
  double end_tolerance{0.05};       ///< Open path: progress within this of the end counts as the end [m].
};

/// Output of one update: the command plus diagnostics.
struct ControllerOutput {
  Vector4d command_body{Vector4d::Zero()};      ///< u_c = [v_axc, v_ayc, v_azc, w_azc], eq. (2) [m/s, rad/s].
  Vector4d error{Vector4d::Zero()};             ///< x~ = x_r - x, yaw wrapped to (-pi, pi] [m, rad].
  Vector4d reference{Vector4d::Zero()};         ///< x_r = [x_r, y_r, z_r, psi_r] [m, rad].
  Vector4d desired_velocity{Vector4d::Zero()};  ///< v_d of eq. (3), world frame [m/s, rad/s].
  double desired_speed{0.0};                     ///< V_d of eq. (22) (or constant) [m/s].
  double progress{0.0};                          ///< Arc length s of x_r [m].
  double distance{0.0};                          ///< Distance from the vehicle to x_r [m].
  double theta_r{0.0};                           ///< Eq. (3) [rad].
  double phi_r{0.0};                             ///< Eq. (3) [rad].
  int index{0};                                  ///< Segment index of x_r.
  bool reacquired{false};                        ///< A global closest-point search was used this step.
  Status status{Status::InvalidState};
};

/// Kinematic path-following controller, eqs. (2)-(3): u_c = J^-1 [K_s tanh(K x~) + v_d].
/// Construct (validates, may throw std::invalid_argument), then call update() every cycle:
/// update() allocates nothing and throws nothing.
class PathFollowingController {
 public:
  PathFollowingController(Path path, const ControllerConfig& config = {});

  /// One control step for the state x = [x, y, z, psi] (world frame) [m, rad]. Writes `out` and returns its
  /// status. NaN/inf in x gives Status::InvalidState and a zero (hover) command; progress is kept.
  [[nodiscard]] Status update(const Vector4d& state, ControllerOutput& out) noexcept;
  /// Forgets the progress: the next update searches the whole path.
  void reset() noexcept;

  [[nodiscard]] const Path& path() const noexcept { return path_; }
  [[nodiscard]] const SpeedProfile& profile() const noexcept { return profile_; }
  [[nodiscard]] const ControllerConfig& config() const noexcept { return config_; }
  /// Progress of the last valid update [m] (0 before the first).
  [[nodiscard]] double progress() const noexcept { return last_s_; }

 private:
  Path path_;
  ControllerConfig config_;
  SpeedProfile profile_;
  ProgressTracker tracker_;
  double last_s_{0.0};
  bool end_reached_{false};
};

/// Flies the controller against eq. (1) with perfect velocity tracking (u = u_c, Theorem 1) for `steps`
/// steps of dt [s] from pose x0; fills poses (steps+1 x 4), errors and commands (steps x 4). Allocates only
/// its outputs; a test and Python helper.
void simulate_kinematic(PathFollowingController& controller, const Vector4d& x0, double dt, int steps,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& poses,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& errors,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& commands,
                        Eigen::VectorXd& desired_speed, Eigen::VectorXi& status);

}  // namespace quadpath
