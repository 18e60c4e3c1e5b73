#pragma once
/// Curvature-based speed profile, eq. (22), bounded by eq. (23) (Section IV-B).
#include <Eigen/Core>

#include "quadpath/path.hpp"

namespace quadpath {

/// Constant speed (the paper's baselines) or the curvature profile of eq. (22).
enum class SpeedMode { Constant, Curvature };

/// Parameters of the speed profile.
struct SpeedProfileParams {
  SpeedMode mode{SpeedMode::Curvature};
  double vmax{2.0};          ///< V_max of eq. (22); also the constant speed in Constant mode [m/s].
  double ksc{2.0};           ///< k_sc of eq. (22): sets the minimum V_max / (1 + k_sc) [-].
  double kc{0.8};            ///< k_c of eq. (22): tanh mapping of the curvature [m].
  int lookahead_points{0};   ///< N of eq. (22): look-ahead in points (the paper uses 0).
  /// Look over the whole window: |Gamma(i + N)| of eq. (22) replaced by the largest |Gamma| of the points
  /// i..i+N, so V_d slows N points before a corner and stays slow until it is passed. The paper's Gamma(i + N)
  /// (false) speeds up again N points before a corner ends, and skips a corner shorter than N points.
  bool lookahead_window{false};

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// V_d along a path: precomputed per point at construction, evaluated without allocation.
/// A path with per-waypoint speed limits caps the table by them (Path::speed_limit(), a step at the waypoint
/// where the limit changes; eq. (23)'s bounds then hold below the limit).
class SpeedProfile {
 public:
  /// Validates the parameters (std::invalid_argument naming the field) and tabulates V_d per point.
  SpeedProfile(const Path& path, const SpeedProfileParams& params);
  /// V_d at point i, eq. (22): V_max / (1 + k_sc tanh(k_c |Gamma(i + N)|)) (the window's largest |Gamma| with
  /// lookahead_window), capped by the point's speed limit [m/s].
  [[nodiscard]] double at_index(int i) const noexcept;
  /// V_d at a path point, interpolated between the two ends of its segment [m/s].
  [[nodiscard]] double at(const PathPoint& p) const noexcept;
  /// The lower bound of eq. (23), V_max / (1 + k_sc) (V_max in Constant mode) [m/s].
  [[nodiscard]] double min_speed() const noexcept;
  [[nodiscard]] double max_speed() const noexcept { return params_.vmax; }
  [[nodiscard]] const SpeedProfileParams& params() const noexcept { return params_; }
  /// Tabulated V_d per point [m/s].
  [[nodiscard]] const Eigen::VectorXd& table() const noexcept { return table_; }

 private:
  SpeedProfileParams params_;
  Eigen::VectorXd table_;
  bool closed_{false};
};

/// Eq. (22) for one curvature value [m/s].
[[nodiscard]] double speed_from_curvature(double curvature, double vmax, double ksc, double kc) noexcept;

}  // namespace quadpath
