#pragma once
/// The path-following control law of eqs. (2)-(3) (Section III of Gandolfo et al. 2017).
#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"
#include "quadpath/core/path.hpp"
#include "quadpath/core/speed_profile.hpp"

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
  /// Tracking, but the progress s has advanced less than stall_distance for stall_timeout: the vehicle is not
  /// getting along the path (held back, or a reference that cannot move). The command of eq. (2) is still
  /// issued; what to do about it (hover, land, re-plan) is the caller's policy. Needs the timed update().
  Stalled,
};

/// Gains of eq. (2), defaults from the paper's experiments (Section VI; models.md section 1).
struct ControllerGains {
  Vector4d k{1.6, 1.4, 1.6, 1.8};   ///< K = diag(k_x, k_y, k_z, k_psi) [1/m, 1/m, 1/m, 1/rad].
  Vector4d ks{1.5, 1.5, 1.5, 1.5};  ///< K_s = diag(k_sx, k_sy, k_sz, k_spsi) [m/s, m/s, m/s, rad/s].

  /// Throws std::invalid_argument naming the first bad gain (each must be positive and finite).
  void validate() const;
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
  /// V_d <= sqrt(2 a d) at the distance d before the end of an open path and before a stop point, and
  /// V_d <= sqrt(2 a (d + spacing)) at the distance d after a stop point; 0 disables [m/s^2].
  double stop_deceleration{1.0};
  /// Open path: progress within this of the end counts as the end [m].
  double end_tolerance{0.05};
  /// Progress within this of a stop point counts as reaching it: the reference then leaves along the next leg, so
  /// a stop corner is cut by at most this much [m].
  double stop_tolerance{0.01};
  /// Status::Stalled when the progress advances less than stall_distance over this long while tracking [s];
  /// 0 disables. Only the timed update() measures it.
  double stall_timeout{3.0};
  /// Progress the vehicle must make within stall_timeout not to be stalled [m]; must stay below what the
  /// slowest V_d of the profile covers in that time.
  double stall_distance{0.05};

  /// Throws std::invalid_argument naming the first bad field (gains and profile included).
  void validate() const;
  /// validate(), plus what depends on the path: YawMode::Waypoint needs a per-point yaw.
  void validate_for(const Path& path) const;
};

/// Output of one update: the command plus diagnostics.
struct ControllerOutput {
  Vector4d command_body{Vector4d::Zero()};      ///< u_c = [v_axc, v_ayc, v_azc, w_azc], eq. (2) [m/s, rad/s].
  Vector4d error{Vector4d::Zero()};             ///< x~ = x_r - x, yaw wrapped to (-pi, pi] [m, rad].
  Vector4d reference{Vector4d::Zero()};         ///< x_r = [x_r, y_r, z_r, psi_r] [m, rad].
  Vector4d desired_velocity{Vector4d::Zero()};  ///< v_d of eq. (3), world frame [m/s, rad/s].
  double desired_speed{0.0};                     ///< V_d of eq. (22) (or constant) [m/s].
  double progress{0.0};                          ///< Arc length s of x_r [m].
  double stall_time{0.0};                        ///< Time since the progress last advanced by stall_distance [s].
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
///
/// Stop points (Path::stops(), the sharp corners of a waypoint path) split the path into pieces. The reference
/// is searched within the current piece only, so past a stop it can never stay on the incoming leg: V_d ramps
/// down to the stop point (stop_deceleration), the piece ends when the progress is within stop_tolerance of it,
/// and the next piece starts there, V_d ramping up again along the next leg.
class PathFollowingController {
 public:
  PathFollowingController(Path path, const ControllerConfig& config = {});

  /// One control step for the state x = [x, y, z, psi] (world frame) [m, rad] at `time` [s] on any clock of the
  /// caller's that does not go back (the core has none): the time only serves the stall check, Status::Stalled.
  /// Writes `out` and returns its status. NaN/inf in x gives Status::InvalidState and a zero (hover) command;
  /// progress is kept. A non-finite or decreasing time restarts the stall check.
  [[nodiscard]] Status update(const Vector4d& state, double time, ControllerOutput& out) noexcept;
  /// The same step without a time: no stall check (never Status::Stalled).
  [[nodiscard]] Status update(const Vector4d& state, ControllerOutput& out) noexcept;
  /// Forgets the progress: the next update searches the whole path.
  void reset() noexcept;

  [[nodiscard]] const Path& path() const noexcept { return path_; }
  [[nodiscard]] const SpeedProfile& profile() const noexcept { return profile_; }
  [[nodiscard]] const ControllerConfig& config() const noexcept { return config_; }
  /// Progress of the last valid update [m] (0 before the first).
  [[nodiscard]] double progress() const noexcept { return last_s_; }

 private:
  Status step(const Vector4d& state, double time, bool timed, ControllerOutput& out) noexcept;
  void enter_piece_of(int segment) noexcept;
  void next_piece() noexcept;
  bool stalled(double s, double time, bool timed, double& stall_time) noexcept;

  Path path_;
  ControllerConfig config_;
  SpeedProfile profile_;
  ProgressTracker tracker_;
  double last_s_{0.0};
  bool end_reached_{false};
  bool located_{false};
  // The current piece between stops: points [piece_first_, piece_last_] (unwrapped on a closed path).
  int piece_{-1};
  int piece_first_{0};
  int piece_last_{0};
  bool piece_starts_at_stop_{false};
  bool piece_ends_at_stop_{false};
  // Stall check: progress counted without wrapping, and where / when it last advanced by stall_distance.
  double travelled_{0.0};
  double stall_ref_progress_{0.0};
  double stall_ref_time_{0.0};
  bool stall_armed_{false};
};

/// Flies the controller against eq. (1) with perfect velocity tracking (u = u_c, Theorem 1) for `steps`
/// steps of dt [s] from pose x0 (the timed update() at t = k dt); fills poses (steps+1 x 4), errors and
/// commands (steps x 4). Allocates only its outputs; a test and Python helper.
void simulate_kinematic(PathFollowingController& controller, const Vector4d& x0, double dt, int steps,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& poses,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& errors,
                        Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>& commands,
                        Eigen::VectorXd& desired_speed, Eigen::VectorXi& status,
                        Eigen::VectorXd* progress = nullptr);

}  // namespace quadpath
