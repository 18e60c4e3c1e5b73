#pragma once
/// Closed-loop simulation of the paper's setup (Fig. 3 / Fig. 4 of Gandolfo et al. 2017): the path-following
/// controller of eq. (2) at its own rate, the adaptation stage of Section V, the vehicle dynamics at >= 500 Hz,
/// the power model and the LiPo battery, with the paper's stop conditions and a record of every signal.
#include <array>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "quadpath/core/controller.hpp"
#include "quadpath/models/adaptation.hpp"
#include "quadpath/models/battery.hpp"
#include "quadpath/models/dead_reckoning.hpp"
#include "quadpath/models/navdata.hpp"
#include "quadpath/models/power.hpp"
#include "quadpath/models/vehicle.hpp"

namespace quadpath {

/// Everything a SimulatedVehicle is made of (defaults: the ardrone2 preset and the paper's 3S 1050 mAh pack).
struct SimulatedVehicleConfig {
  VehicleParams vehicle{};
  PidAdaptationParams adaptation{};
  PowerParams power{};
  BatteryParams battery{};
  NavdataParams navdata{};  ///< The navdata-like measurement (off by default), navdata.hpp.

  /// Throws std::invalid_argument naming the first bad field of any part.
  void validate() const;
};

/// Outcome of one SimulatedVehicle step.
struct SimulatedVehicleStatus {
  VehicleStatus vehicle{VehicleStatus::Ok};
  BatteryStatus battery{BatteryStatus::Ok};
};

/// A vehicle flown by body velocity commands: adaptation stage -> vehicle dynamics -> power -> battery.
/// The unit the LCM simulated vehicle and the Simulator both step. step() allocates nothing, throws nothing.
class SimulatedVehicle {
 public:
  /// Validates every part (std::invalid_argument naming the field); uses the PID adaptation of Fig. 4.
  explicit SimulatedVehicle(const SimulatedVehicleConfig& config = {});
  /// Same, with another adaptation stage (another vehicle's inner loop, Section V).
  SimulatedVehicle(const SimulatedVehicleConfig& config, std::unique_ptr<AdaptationStage> adaptation);

  /// Runs the adaptation stage once for the body velocity command u_c = [v_axc, v_ayc, v_azc, w_azc]
  /// [m/s, rad/s] over the control period dt [s]; the resulting low-level command is held until the next call.
  void set_velocity_command(const Vector4d& command_body, double dt) noexcept;
  /// Holds a low-level command directly (bypasses the adaptation stage).
  void set_attitude_command(const AttitudeCommand& command) noexcept;
  /// Integrates dynamics, power and battery over dt [s] with the held command.
  [[nodiscard]] SimulatedVehicleStatus step(double dt) noexcept;
  /// set_velocity_command(command_body, dt) then step(dt): one call per step for a real-time loop.
  [[nodiscard]] SimulatedVehicleStatus step(const Vector4d& command_body, double dt) noexcept;

  /// Hover at pose [x, y, z, psi], battery back to its initial SOC, adaptation reset, navdata restarted.
  void reset(const Vector4d& pose) noexcept;
  /// Draws the hover power (thrust m g, still air) from the battery for `duration` [s] in steps of dt [s],
  /// without moving the vehicle: the take-off, positioning and landing around a flight. Returns the last status.
  BatteryStatus drain_hover(double duration, double dt) noexcept;

  [[nodiscard]] const Vehicle& vehicle() const noexcept { return vehicle_; }
  [[nodiscard]] const Battery& battery() const noexcept { return battery_; }
  [[nodiscard]] const PowerModel& power_model() const noexcept { return power_; }
  [[nodiscard]] const AdaptationStage& adaptation() const noexcept { return *adaptation_; }
  [[nodiscard]] const NavdataSensor& navdata() const noexcept { return navdata_; }
  /// The body velocity [v_ax, v_ay, v_az, w_az] the adaptation stage is fed: the latest navdata sample when
  /// navdata is enabled, else Vehicle::measured_velocity_body() [m/s, rad/s].
  [[nodiscard]] Vector4d measured_velocity_body() const noexcept;
  /// The low-level command currently held.
  [[nodiscard]] const AttitudeCommand& attitude_command() const noexcept { return attitude_command_; }
  /// Electrical power drawn in the last step [W].
  [[nodiscard]] double power() const noexcept { return power_w_; }
  [[nodiscard]] const SimulatedVehicleConfig& config() const noexcept { return config_; }

 private:
  SimulatedVehicleConfig config_;
  Vehicle vehicle_;
  PowerModel power_;
  Battery battery_;
  NavdataSensor navdata_;
  std::unique_ptr<AdaptationStage> adaptation_;
  AttitudeCommand attitude_command_{};
  double power_w_{0.0};
  double induced_velocity_{-1.0};  // last v_i: warm start of the power model's solve
};

/// Which pose the controller is fed.
enum class PoseFeedback {
  Truth,         ///< The simulated vehicle's true pose (perfect localisation).
  DeadReckoned,  ///< Section V: the position dead-reckoned from the navdata (dead_reckoning.hpp), z and yaw from
                 ///< the navdata; needs SimulatedVehicleConfig::navdata.enabled.
};

/// Why a simulated flight stopped.
enum class StopReason {
  Duration,        ///< The configured duration elapsed.
  Distance,        ///< The travelled distance (TD) reached the target.
  TrackingError,   ///< Distance to the path above the limit: the paper's "forced landing" (Table III, 3 m/s).
  BatteryEmpty,    ///< SOC 0 or terminal voltage below the cut-off.
  BatteryOverload, ///< The battery could not deliver the demanded power (voltage collapse).
  EndOfPath,       ///< Open path: the controller reached its end and the vehicle stopped there.
  InvalidState,    ///< NaN/inf appeared in the state.
  Stalled,         ///< The controller reported Status::Stalled: no progress along the path for its stall_timeout.
};

/// Settings of a closed-loop run.
struct SimulationConfig {
  double dynamics_rate{1000.0};   ///< Vehicle / power / battery integration rate [Hz] (>= 500; 1 kHz is issue #3's requirement).
  /// Controller + adaptation rate [Hz]; estimate of the paper's WiFi loop (30-100 Hz). The controller runs every
  /// n = round(dynamics_rate / controller_rate) dynamics steps, so the rate flown is dynamics_rate / n (30 Hz at
  /// 1 kHz -> n = 33 -> 30.30 Hz); it is reported in FlightMetrics::controller_rate.
  double controller_rate{50.0};
  /// Dead time between the controller's output and its application by the vehicle [s], rounded to whole
  /// controller periods (the paper's PC -> WiFi -> AR.Drone link, Fig. 3); 0 = none. Estimate when used.
  double command_delay{0.0};
  double duration{60.0};          ///< Maximum simulated time [s]; a default, not the paper's (Tables II/III: 80 s / 180 s).
  double max_distance{std::numeric_limits<double>::infinity()};  ///< Stop at this travelled distance [m] (Tables I/IV: 500 m).
  /// Forced landing when the distance to the path exceeds this [m]; inf disables. Estimate, tuned: the paper gives
  /// no abort threshold, only RMSEs (<= 0.31 m for the flights it completed, 1.25 m for the failed 3 m/s run,
  /// Table III, models.md section 1), and an RMSE is an average over a flight, not a distance at which to stop it,
  /// so those figures do not bound this limit. 0.75 m makes the simulated constant 3 m/s hyperellipse flight stop
  /// and the other Table III flights complete: that verdict depends on this value (quadpath-experiments table3
  /// prints the range of limits for which it holds).
  double max_tracking_error{0.75};
  double error_check_delay{0.0};  ///< The tracking-error stop is armed after this time [s].
  bool stop_when_battery_empty{true};  ///< Stop on BatteryStatus::Empty.
  bool start_on_path{true};       ///< Start hovering at the path's first point, yaw along its tangent.
  Vector4d initial_pose{Vector4d::Zero()};  ///< Start pose [x, y, z, psi] when start_on_path is false [m, rad].
  int record_every{1};            ///< Record every n-th controller step (1 = at the controller rate).
  /// The pose the controller is fed, and so the one FlightMetrics::rmse is computed on (the paper's RMSE is on
  /// its dead-reckoned position); FlightMetrics::true_rmse is always on the true position.
  PoseFeedback pose_feedback{PoseFeedback::Truth};
  /// With start_on_path: start this far to the left of the path's tangent at its first point, horizontally
  /// (inside a counter-clockwise closed path; < 0 = to the right) [m]. The paper's radio control brought the
  /// vehicle to "a desired starting position" from which it converges to the path (Section VI).
  double start_offset{0.0};
  /// The tracking-error stop is armed only once the vehicle has reached the path ("once the quadrotor reaches the
  /// path", Section VI): once its distance, having come within max_tracking_error, rises 5 cm above its closest
  /// approach (usually the first crossing) or leaves the limit again; and after error_check_delay.
  bool error_check_after_reaching_path{false};
  /// Hover time drawn from the battery before the flight [s]: take-off, positioning and landing, which the
  /// paper's consumed-energy figures include but its times, distances and RMSEs do not. Counted in the consumed
  /// SOC / energy / charge (and reported apart in FlightMetrics::overhead_soc), not in time, TD or RMSE.
  double hover_overhead{0.0};

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Columns of the flight record, one row per recorded controller step.
enum class RecordColumn : int {
  Time, X, Y, Z, Yaw,
  VxWorld, VyWorld, VzWorld,
  VaxMeasured, VayMeasured, VazMeasured, WazMeasured,
  VaxCommand, VayCommand, VazCommand, WazCommand,
  DesiredSpeed, ErrorX, ErrorY, ErrorZ, ErrorYaw, PathDistance, Progress,
  XRef, YRef, ZRef, YawRef,
  Roll, Pitch, RollCommand, PitchCommand, Thrust, Airspeed,
  Power, Current, Voltage, Soc, EnergyWh, ChargeMah, Travelled,
  ControllerStatus,
  XEstimate, YEstimate, ZEstimate, YawEstimate,  ///< The pose fed to the controller (= x, y, z, yaw with PoseFeedback::Truth).
  TruePathDistance,                              ///< Distance from the true position to the path [m].
  Count
};
/// Number of record columns.
inline constexpr int kRecordColumns = static_cast<int>(RecordColumn::Count);
/// Column names, snake_case, unit-suffixed where useful (e.g. "time", "x", "v_ax", "power_w", "soc").
[[nodiscard]] const std::array<const char*, kRecordColumns>& record_column_names() noexcept;

/// Metrics of a flight (the paper's table columns plus time and mean speed).
struct FlightMetrics {
  double time{0.0};             ///< Flight time [s].
  double distance{0.0};         ///< Travelled distance TD, integral of |ground velocity| [m].
  double mean_speed{0.0};       ///< TD / time [m/s].
  /// RMS distance to the path [m] over every controller step (all of them, whatever record_every) plus the
  /// final state when a stop condition ends the flight between two controller steps.
  double rmse{0.0};
  double max_error{0.0};        ///< Largest distance to the path over the same samples as rmse [m].
  /// Largest distance to the path once the tracking-error stop was armed [m] (= max_error when armed from the start
  /// except the first sample; 0 when never armed): how close a flight came to a forced landing.
  double max_error_on_path{0.0};
  /// RMS distance from the true position to the path [m], same samples (= rmse with PoseFeedback::Truth).
  double true_rmse{0.0};
  double true_max_error{0.0};   ///< Largest distance from the true position to the path [m].
  double consumed_soc{0.0};     ///< Consumed SOC [0-1] (x100 = the paper's "consumed energy [%]").
  double consumed_energy{0.0};  ///< Delivered energy [Wh].
  double consumed_charge{0.0};  ///< Delivered charge [mAh].
  double final_soc{0.0};        ///< SOC at the end [0-1].
  double overhead_soc{0.0};     ///< Part of consumed_soc drawn by SimulationConfig::hover_overhead [0-1].
  double mean_power{0.0};       ///< Mean electrical power over the flight (overhead excluded) [W].
  double controller_rate{0.0};  ///< Controller rate actually flown, dynamics_rate / n (see SimulationConfig) [Hz].
  StopReason stop_reason{StopReason::Duration};
};

/// A finished run: the record (rows x kRecordColumns, row-major) and its metrics.
struct SimulationResult {
  Eigen::Matrix<double, Eigen::Dynamic, kRecordColumns, Eigen::RowMajor> record;
  FlightMetrics metrics{};
};

/// Flies `controller` with `vehicle` under `config` (validated; may throw std::invalid_argument). The record is
/// allocated once before the loop; the loop itself allocates nothing. The vehicle is reset at the start pose
/// and the controller reset.
[[nodiscard]] SimulationResult simulate(PathFollowingController& controller, SimulatedVehicle& vehicle,
                                        const SimulationConfig& config);

}  // namespace quadpath
