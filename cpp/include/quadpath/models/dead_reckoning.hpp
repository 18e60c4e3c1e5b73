#pragma once
/// Dead reckoning of Section V (Gandolfo et al. 2017): "the aircraft position (x_a, y_a) is obtained by
/// integrating the rotated speeds" -- the navdata body velocities (v_ax, v_ay) rotated into the world frame by
/// J(psi_a) of eq. (1) with the navdata yaw -- while "z_a and psi_a are directly obtained from the onboard
/// sensors". Integration by the trapezoidal rule between consecutive samples, on the samples' own times, as the
/// log analyser's quadpath.analysis.dead_reckon does for logged flights. This is the position the paper's
/// controller was fed and its RMSE was computed on.
#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"
#include "quadpath/models/navdata.hpp"

namespace quadpath {

/// The estimator: reset() at the known start pose, update() with each navdata sample. Allocates nothing.
class DeadReckoning {
 public:
  DeadReckoning() = default;

  /// Starts at `pose` = [x, y, z, psi] [m, rad] (the starting position the paper's radio control brought the
  /// vehicle to); the next sample is the first one integrated from.
  void reset(const Vector4d& pose) noexcept;
  /// Integrates `sample` if it is newer (by sequence) than the last one; returns whether it was used. A sample
  /// with a non-finite field is skipped (the estimate holds) and returns false.
  bool update(const NavdataSample& sample) noexcept;

  /// Estimated pose [x, y, z, psi] [m, rad]: x, y integrated, z and psi the last sample's.
  [[nodiscard]] const Vector4d& pose() const noexcept { return pose_; }
  /// World-frame horizontal velocity of the last sample, J(psi) [v_ax, v_ay] [m/s].
  [[nodiscard]] const Eigen::Vector2d& velocity_world() const noexcept { return last_velocity_world_; }
  /// Samples integrated since the reset.
  [[nodiscard]] long samples() const noexcept { return samples_; }

 private:
  Vector4d pose_{Vector4d::Zero()};
  Eigen::Vector2d last_velocity_world_{Eigen::Vector2d::Zero()};
  double last_time_{0.0};
  long last_sequence_{-1};
  long samples_{0};
  bool have_previous_{false};
};

}  // namespace quadpath
