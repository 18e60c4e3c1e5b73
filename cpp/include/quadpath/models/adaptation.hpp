#pragma once
/// Adaptation stage of Section V / Fig. 4 (Gandolfo et al. 2017): converts the kinematic controller's body
/// velocity command u_c = [v_axc, v_ayc, v_azc, w_azc] (eq. (2)) into the low-level commands of the vehicle.
/// v_azc and w_azc pass through; v_axc and v_ayc drive two PID loops on the body speed errors e_ax, e_ay that
/// produce the pitch theta_a and roll phi_a commands. Swappable: another vehicle's inner loop implements
/// AdaptationStage and the same controller flies it.
#include "quadpath/core/kinematics.hpp"
#include "quadpath/models/vehicle.hpp"

namespace quadpath {

/// Gains of one PID loop on a body speed error.
struct PidGains {
  double kp{0.30};              ///< Proportional gain [rad/(m/s)]; estimate, tuned for the ardrone2 preset.
  double ki{0.25};              ///< Integral gain [rad/m]; estimate, tuned for the ardrone2 preset.
  double kd{0.02};              ///< Derivative gain (on the measurement) [rad/(m/s^2)]; estimate.
  double integral_limit{0.25};  ///< Anti-windup: |ki * integral| is clamped to this [rad]; estimate (= the 0.25 rad tilt clamp).

  /// Throws std::invalid_argument naming the first bad gain (each finite and >= 0).
  void validate() const;
};

/// Parameters of the PID velocity-to-attitude adaptation (Fig. 4).
struct PidAdaptationParams {
  PidGains x{};                        ///< Loop e_ax -> pitch theta_a.
  PidGains y{};                        ///< Loop e_ay -> roll phi_a (sign flipped: +v_ay needs negative roll).
  double max_tilt{0.25};               ///< Clamp on the pitch / roll outputs [rad]; as VehicleParams::max_tilt (models.md section 2).
  double derivative_time_constant{0.05};  ///< First-order filter on the derivative term [s]; estimate.
  /// Optional drag feed-forward theta_ff = atan(k_d v_c / g) [1/s]; 0 = the paper's plain PID (default).
  double drag_feedforward{0.0};
  double gravity{9.81};                ///< Used by the feed-forward only [m/s^2] (standard value).

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Interface of an adaptation stage: velocity command in, low-level command out, one call per control step.
class AdaptationStage {
 public:
  virtual ~AdaptationStage() = default;
  /// One step: command u_c and measured body velocity u (both [v_ax, v_ay, v_az, w_az]) over dt [s].
  /// Must not allocate or throw; NaN/inf input gives a level (zero tilt) command.
  [[nodiscard]] virtual AttitudeCommand update(const Vector4d& command_body, const Vector4d& measured_body,
                                               double dt) noexcept = 0;
  /// Clears the internal state (integrators, filters).
  virtual void reset() noexcept = 0;
};

/// The paper's adaptation stage: two PID loops with anti-windup (clamped integrator plus conditional
/// integration while the output is saturated) and a tilt clamp; v_azc and w_azc passed through.
class PidVelocityAdaptation final : public AdaptationStage {
 public:
  /// Validates (may throw std::invalid_argument).
  explicit PidVelocityAdaptation(const PidAdaptationParams& params = {});
  [[nodiscard]] AttitudeCommand update(const Vector4d& command_body, const Vector4d& measured_body,
                                       double dt) noexcept override;
  void reset() noexcept override;
  [[nodiscard]] const PidAdaptationParams& params() const noexcept { return params_; }
  /// Current integrator states [m] (x loop, y loop).
  [[nodiscard]] double integral_x() const noexcept { return ix_; }
  [[nodiscard]] double integral_y() const noexcept { return iy_; }

 private:
  double loop(const PidGains& g, double error, double measured, double& integral, double& prev_meas,
              double& d_filtered, double feedforward, double dt) noexcept;

  PidAdaptationParams params_;
  double ix_{0.0}, iy_{0.0};
  double prev_vx_{0.0}, prev_vy_{0.0};
  double dx_{0.0}, dy_{0.0};
  bool first_{true};
};

}  // namespace quadpath
