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
};

/// V_d along a path: precomputed per point at construction, evaluated without allocation.
class SpeedProfile {
 public:
  /// Validates the parameters (std::invalid_argument naming the field) and tabulates V_d per point.
  SpeedProfile(const Path& path, const SpeedProfileParams& params);
  /// V_d at point i, eq. (22): V_max / (1 + k_sc tanh(k_c |Gamma(i + N)|)) [m/s].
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
