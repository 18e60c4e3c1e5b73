#include "quadpath/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/validation.hpp"

namespace quadpath {
namespace {

/// Rise above the closest approach to the path that counts as having reached it [m]: far above the millimetre
/// noise of a dead-reckoned distance, far below any forced-landing limit.
constexpr double kReachHysteresis = 0.05;

[[noreturn]] void bad_field(const char* field, const char* requirement, double value) {
  detail::invalid_field("SimulationConfig", field, requirement, value);
}

/// Root mean square and maximum of a series of distances [m].
struct ErrorStats {
  double sum_sq{0.0};
  double max{0.0};
  long count{0};

  void add(double d) noexcept {
    sum_sq += d * d;
    max = std::max(max, d);
    ++count;
  }
  [[nodiscard]] double rms() const noexcept { return count > 0 ? std::sqrt(sum_sq / static_cast<double>(count)) : 0.0; }
};

std::unique_ptr<AdaptationStage> default_adaptation(const SimulatedVehicleConfig& config) {
  return std::make_unique<PidVelocityAdaptation>(config.adaptation);
}

// In the build tree's test build (EIGEN_RUNTIME_NO_MALLOC with asserts on, see CMakeLists.txt) Eigen asserts on
// any dynamic allocation while this guard lives: the flight loop proves itself allocation-free. Elsewhere (the
// Release wheel: NDEBUG) it does nothing, so concurrent flights never share the flag.
class NoEigenMallocScope {
 public:
#if defined(EIGEN_RUNTIME_NO_MALLOC) && !defined(NDEBUG)
  NoEigenMallocScope() noexcept : previous_(Eigen::internal::is_malloc_allowed()) {
    Eigen::internal::set_is_malloc_allowed(false);
  }
  ~NoEigenMallocScope() { Eigen::internal::set_is_malloc_allowed(previous_); }

 private:
  bool previous_;
#else
  NoEigenMallocScope() noexcept = default;
#endif
  NoEigenMallocScope(const NoEigenMallocScope&) = delete;
  NoEigenMallocScope& operator=(const NoEigenMallocScope&) = delete;
};

}  // namespace

// ---- SimulatedVehicle ----

SimulatedVehicle::SimulatedVehicle(const SimulatedVehicleConfig& config)
    : SimulatedVehicle(config, default_adaptation(config)) {}

SimulatedVehicle::SimulatedVehicle(const SimulatedVehicleConfig& config, std::unique_ptr<AdaptationStage> adaptation)
    : config_(config), vehicle_(config.vehicle), power_(config.power), battery_(config.battery),
      navdata_(config.navdata), adaptation_(std::move(adaptation)) {
  if (!adaptation_) throw std::invalid_argument("SimulatedVehicle: adaptation stage must not be null");
  const double mg = config_.vehicle.mass * config_.vehicle.gravity;
  power_w_ = power_.evaluate(mg, 0.0, 0.0).electrical;
}

Vector4d SimulatedVehicle::measured_velocity_body() const noexcept {
  if (!config_.navdata.enabled) return vehicle_.measured_velocity_body();
  const NavdataSample& s = navdata_.latest();
  return Vector4d(s.velocity_body.x(), s.velocity_body.y(), s.velocity_body.z(), s.yaw_rate);
}

void SimulatedVehicle::set_velocity_command(const Vector4d& command_body, double dt) noexcept {
  attitude_command_ = adaptation_->update(command_body, measured_velocity_body(), dt);
}

void SimulatedVehicle::set_attitude_command(const AttitudeCommand& command) noexcept { attitude_command_ = command; }

SimulatedVehicleStatus SimulatedVehicle::step(double dt) noexcept {
  SimulatedVehicleStatus s;
  s.vehicle = vehicle_.step(attitude_command_, dt);
  if (s.vehicle == VehicleStatus::InvalidCommand) {
    s.battery = BatteryStatus::InvalidInput;
    return s;
  }
  const VehicleState& vs = vehicle_.motion_state();  // no roll / pitch needed here
  // Resting on the ground with the motors idle draws the avionics load only.
  double p = config_.power.avionics_power;
  if (!(vs.on_ground && vs.thrust <= 0.0)) {
    const PowerBreakdown b = power_.evaluate(vs.thrust, vs.thrust_direction_world, vs.airspeed_world, induced_velocity_);
    p = b.electrical;
    induced_velocity_ = b.induced_velocity;
  }
  power_w_ = p;
  s.battery = battery_.step_power(p, dt);
  if (config_.navdata.enabled) (void)navdata_.update(vs);
  return s;
}

BatteryStatus SimulatedVehicle::drain_hover(double duration, double dt) noexcept {
  BatteryStatus status = battery_.state().status;
  if (!std::isfinite(duration) || !std::isfinite(dt) || duration <= 0.0 || dt <= 0.0) return status;
  const double p = power_.evaluate(config_.vehicle.mass * config_.vehicle.gravity, 0.0, 0.0).electrical;
  const long steps = std::lround(duration / dt);
  for (long i = 0; i < steps; ++i) {
    status = battery_.step_power(p, dt);
    if (status == BatteryStatus::Overload || status == BatteryStatus::InvalidInput) break;
  }
  return status;
}

SimulatedVehicleStatus SimulatedVehicle::step(const Vector4d& command_body, double dt) noexcept {
  set_velocity_command(command_body, dt);
  return step(dt);
}

void SimulatedVehicle::reset(const Vector4d& pose) noexcept {
  vehicle_.reset_hover(pose);
  battery_.reset();
  adaptation_->reset();
  attitude_command_ = AttitudeCommand{};
  induced_velocity_ = -1.0;
  const VehicleState& vs = vehicle_.state();
  power_w_ = power_.electrical_power(vs.thrust, vs.thrust_direction_world, vs.airspeed_world);
  navdata_.reset(vs);
}

void SimulatedVehicleConfig::validate() const {
  vehicle.validate();
  adaptation.validate();
  power.validate();
  battery.validate();
  navdata.validate();
}

// ---- Simulation ----

void SimulationConfig::validate() const {
  if (!std::isfinite(dynamics_rate) || dynamics_rate < 500.0) bad_field("dynamics_rate", "finite and >= 500 [Hz]", dynamics_rate);
  if (!std::isfinite(controller_rate) || controller_rate <= 0.0) bad_field("controller_rate", "finite and > 0 [Hz]", controller_rate);
  if (controller_rate > dynamics_rate) bad_field("controller_rate", "<= dynamics_rate", controller_rate);
  if (!std::isfinite(duration) || duration <= 0.0) bad_field("duration", "finite and > 0 [s]", duration);
  if (std::isnan(max_distance) || max_distance <= 0.0) bad_field("max_distance", "> 0 [m] (inf = no limit)", max_distance);
  if (std::isnan(max_tracking_error) || max_tracking_error <= 0.0) {
    bad_field("max_tracking_error", "> 0 [m] (inf = no limit)", max_tracking_error);
  }
  if (!std::isfinite(error_check_delay) || error_check_delay < 0.0) bad_field("error_check_delay", "finite and >= 0 [s]", error_check_delay);
  if (!std::isfinite(command_delay) || command_delay < 0.0 || command_delay > 10.0) {
    bad_field("command_delay", "finite and in [0, 10] [s]", command_delay);
  }
  if (!initial_pose.allFinite()) bad_field("initial_pose", "finite", initial_pose.sum());
  if (record_every < 1) bad_field("record_every", ">= 1", record_every);
  if (!std::isfinite(start_offset)) bad_field("start_offset", "finite [m]", start_offset);
  if (!std::isfinite(hover_overhead) || hover_overhead < 0.0) bad_field("hover_overhead", "finite and >= 0 [s]", hover_overhead);
  if (pose_feedback != PoseFeedback::Truth && pose_feedback != PoseFeedback::DeadReckoned) {
    bad_field("pose_feedback", "Truth or DeadReckoned", static_cast<double>(static_cast<int>(pose_feedback)));
  }
}

const std::array<const char*, kRecordColumns>& record_column_names() noexcept {
  static const std::array<const char*, kRecordColumns> names{
      "time", "x", "y", "z", "yaw",
      "vx_world", "vy_world", "vz_world",
      "v_ax", "v_ay", "v_az", "w_az",
      "v_axc", "v_ayc", "v_azc", "w_azc",
      "desired_speed", "error_x", "error_y", "error_z", "error_yaw", "path_distance", "progress",
      "x_ref", "y_ref", "z_ref", "yaw_ref",
      "roll", "pitch", "roll_command", "pitch_command", "thrust", "airspeed",
      "power_w", "current_a", "voltage_v", "soc", "energy_wh", "charge_mah", "travelled",
      "controller_status",
      "x_est", "y_est", "z_est", "yaw_est", "true_path_distance"};
  return names;
}

SimulationResult simulate(PathFollowingController& controller, SimulatedVehicle& vehicle,
                          const SimulationConfig& config) {
  config.validate();
  const bool dead_reckoned = config.pose_feedback == PoseFeedback::DeadReckoned;
  if (dead_reckoned && !vehicle.config().navdata.enabled) {
    throw std::invalid_argument(
        "SimulationConfig.pose_feedback is DeadReckoned but the vehicle's navdata is off "
        "(SimulatedVehicleConfig.navdata.enabled = false): there is nothing to dead-reckon from");
  }
  const double dt = 1.0 / config.dynamics_rate;
  const int substeps = std::max(1, static_cast<int>(std::lround(config.dynamics_rate / config.controller_rate)));
  const double dt_control = substeps * dt;
  const long control_steps = static_cast<long>(std::ceil(config.duration / dt_control - 1e-9));
  const long max_rows = control_steps / config.record_every + 2;

  Vector4d start = config.initial_pose;
  if (config.start_on_path) {
    const PathPoint p0 = controller.path().point_at(0.0);
    start.head<3>() = p0.point;
    // Left of the horizontal tangent: (-t_y, t_x) / |t_xy|.
    const Vector3d& t = p0.tangent;
    const double txy = std::hypot(t.x(), t.y());
    if (config.start_offset != 0.0 && txy > 0.0) {
      start.x() += config.start_offset * (-t.y() / txy);
      start.y() += config.start_offset * (t.x() / txy);
    }
    start[3] = controller.config().yaw_mode == YawMode::Fixed ? controller.config().fixed_yaw : p0.psi_r;
  }
  vehicle.reset(start);
  controller.reset();
  DeadReckoning estimator;
  estimator.reset(start);
  // The true position's own progress along the path, for the true error (the controller's tracker follows the
  // pose it is fed); constructed before the loop.
  const ControllerConfig& cc = controller.config();
  ProgressTracker true_tracker(controller.path(), cc.window_back, cc.window_forward, cc.reacquire_distance);
  const BatteryStatus overhead_status = vehicle.drain_hover(config.hover_overhead, dt);
  const double overhead_soc = vehicle.battery().state().consumed_soc;
  const double overhead_energy = vehicle.battery().state().consumed_energy;

  SimulationResult result;
  auto& rec = result.record;
  rec.resize(max_rows, kRecordColumns);
  long rows = 0;
  double travelled = 0.0;
  ErrorStats fed_error;   // of the distance the controller sees (its fed-back pose)
  ErrorStats true_error;  // of the true position's distance
  double true_distance = 0.0;
  // The tracking-error stop is armed from the start, or (error_check_after_reaching_path) once the distance, having
  // come within the limit, stops decreasing: the vehicle has reached the path (its closest approach).
  bool armed = !config.error_check_after_reaching_path;
  bool entered = armed;
  double closest = std::numeric_limits<double>::infinity();
  double max_error_on_path = 0.0;
  StopReason reason = StopReason::Duration;
  if (overhead_status == BatteryStatus::Overload) reason = StopReason::BatteryOverload;
  if (overhead_status == BatteryStatus::Empty && config.stop_when_battery_empty) reason = StopReason::BatteryEmpty;
  auto feedback_pose = [&]() -> Vector4d { return dead_reckoned ? estimator.pose() : vehicle.vehicle().pose(); };
  auto measure_true = [&](const ControllerOutput& o) {
    if (dead_reckoned) {
      bool reacquired = false;
      true_distance = true_tracker.locate(controller.path(), vehicle.vehicle().state().position_world, reacquired).distance;
    } else {
      true_distance = o.distance;
    }
  };
  auto accumulate = [&](const ControllerOutput& o) {
    if (!armed) {
      if (!entered && o.distance <= config.max_tracking_error) entered = true;
      if (entered) {
        closest = std::min(closest, o.distance);
        // Rising kReachHysteresis above the closest approach (not merely the noise of a dead-reckoned pose), or
        // leaving the limit again, means the vehicle has reached the path and is moving away from it.
        if (o.distance > closest + kReachHysteresis || o.distance > config.max_tracking_error) armed = true;
      }
    }
    if (armed) max_error_on_path = std::max(max_error_on_path, o.distance);
    fed_error.add(o.distance);
    true_error.add(true_distance);
  };
  ControllerOutput out;
  // Ring buffer of the commands in flight (the link's dead time), allocated before the loop; hover at start.
  const int delay_steps = static_cast<int>(std::lround(config.command_delay / dt_control));
  std::vector<Vector4d> in_flight(static_cast<size_t>(delay_steps) + 1, Vector4d::Zero());

  auto record_row = [&](const ControllerOutput& o) {
    if (rows >= max_rows) return;
    const VehicleState& s = vehicle.vehicle().state();
    const Vector4d& um = vehicle.vehicle().measured_velocity_body();
    const BatteryState& b = vehicle.battery().state();
    const AttitudeCommand& ac = vehicle.attitude_command();
    auto r = rec.row(rows++);
    using C = RecordColumn;
    auto set = [&r](C c, double v) { r[static_cast<int>(c)] = v; };
    // Runs of adjacent columns (RecordColumn's order) from one vector each.
    auto set4 = [&r](C first, const Vector4d& v) { r.segment<4>(static_cast<int>(first)) = v.transpose(); };
    set(C::Time, s.time);
    r.segment<3>(static_cast<int>(C::X)) = s.position_world.transpose();
    set(C::Yaw, s.yaw);
    r.segment<3>(static_cast<int>(C::VxWorld)) = s.velocity_world.transpose();
    set4(C::VaxMeasured, um);
    set4(C::VaxCommand, o.command_body);
    set(C::DesiredSpeed, o.desired_speed);
    set4(C::ErrorX, o.error);
    set(C::PathDistance, o.distance);
    set(C::Progress, o.progress);
    set4(C::XRef, o.reference);
    set(C::Roll, s.roll);
    set(C::Pitch, s.pitch);
    set(C::RollCommand, ac.roll);
    set(C::PitchCommand, ac.pitch);
    set(C::Thrust, s.thrust);
    set(C::Airspeed, s.airspeed_world.norm());
    set(C::Power, vehicle.power());
    set(C::Current, b.current);
    set(C::Voltage, b.voltage);
    set(C::Soc, b.soc);
    set(C::EnergyWh, b.consumed_energy);
    set(C::ChargeMah, b.consumed_charge);
    set(C::Travelled, travelled);
    set(C::ControllerStatus, static_cast<double>(static_cast<int>(o.status)));
    set4(C::XEstimate, feedback_pose());
    set(C::TruePathDistance, true_distance);
  };

  bool stop = reason != StopReason::Duration;  // the overhead already emptied / overloaded the battery
  {
    const NoEigenMallocScope no_malloc;  // the loop allocates nothing (checked in the test build)
    for (long k = 0; !stop; ++k) {
      const Status st = controller.update(feedback_pose(), vehicle.vehicle().state().time, out);
      if (st == Status::InvalidState) {
        reason = StopReason::InvalidState;
        record_row(out);
        break;
      }
      measure_true(out);
      in_flight[static_cast<size_t>(k % (delay_steps + 1))] = out.command_body;
      vehicle.set_velocity_command(in_flight[static_cast<size_t>((k + 1) % (delay_steps + 1))], dt_control);
      if (k % config.record_every == 0) record_row(out);
      accumulate(out);
      const double t = vehicle.vehicle().state().time;
      if (armed && t >= config.error_check_delay && out.distance > config.max_tracking_error) {
        reason = StopReason::TrackingError;
        break;
      }
      if (st == Status::Stalled) {
        reason = StopReason::Stalled;
        break;
      }
      if (st == Status::EndReached && vehicle.vehicle().state().velocity_world.norm() < 0.05) {
        reason = StopReason::EndOfPath;
        break;
      }
      if (k >= control_steps) {
        reason = StopReason::Duration;
        break;
      }
      for (int i = 0; i < substeps; ++i) {
        const SimulatedVehicleStatus s = vehicle.step(dt);
        if (dead_reckoned) (void)estimator.update(vehicle.navdata().latest());
        const VehicleState& vs = vehicle.vehicle().motion_state();  // roll / pitch are read only when recorded
        travelled += vs.velocity_world.norm() * dt;
        if (!vs.position_world.allFinite()) {
          reason = StopReason::InvalidState;
          stop = true;
        } else if (s.battery == BatteryStatus::Overload) {
          reason = StopReason::BatteryOverload;
          stop = true;
        } else if (s.battery == BatteryStatus::Empty && config.stop_when_battery_empty) {
          reason = StopReason::BatteryEmpty;
          stop = true;
        } else if (travelled >= config.max_distance) {
          reason = StopReason::Distance;
          stop = true;
        }
        if (stop) break;
      }
      if (stop) {
        // Final row: the state where the flight ended, with the last command.
        (void)controller.update(feedback_pose(), vehicle.vehicle().state().time, out);
        measure_true(out);
        record_row(out);
        accumulate(out);
      }
    }
  }
  rec.conservativeResize(rows, kRecordColumns);

  FlightMetrics& m = result.metrics;
  const BatteryState& b = vehicle.battery().state();
  m.time = vehicle.vehicle().state().time;
  m.distance = travelled;
  m.mean_speed = m.time > 0.0 ? travelled / m.time : 0.0;
  m.rmse = fed_error.rms();
  m.max_error = fed_error.max;
  m.max_error_on_path = max_error_on_path;
  m.true_rmse = true_error.rms();
  m.true_max_error = true_error.max;
  m.consumed_soc = b.consumed_soc;
  m.consumed_energy = b.consumed_energy;
  m.consumed_charge = b.consumed_charge;
  m.final_soc = b.soc;
  m.mean_power = m.time > 0.0 ? (b.consumed_energy - overhead_energy) * 3600.0 / m.time : 0.0;
  m.overhead_soc = overhead_soc;
  m.controller_rate = 1.0 / dt_control;
  m.stop_reason = reason;
  return result;
}

}  // namespace quadpath
