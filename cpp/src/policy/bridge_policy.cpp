#include "quadpath/policy/bridge_policy.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace quadpath {
namespace {

void require(bool ok, const char* field, const char* rule, double value) {
  if (!ok) throw std::invalid_argument(std::string("BridgePolicyConfig.") + field + " " + rule + ", got " + std::to_string(value));
}

int64_t ns(double s) noexcept { return std::llround(s * 1e9); }

/// a - b without overflow (a stamp is whatever the sender wrote).
int64_t saturating_sub(int64_t a, int64_t b) noexcept {
  int64_t r = 0;
  if (__builtin_sub_overflow(a, b, &r)) {
    return b < 0 ? std::numeric_limits<int64_t>::max() : std::numeric_limits<int64_t>::min();
  }
  return r;
}

/// The fraction of the take-off height that counts as reached.
constexpr double kTakeoffReached = 0.9;
/// A climb that shows a take-off request was taken up (without its ack) [m].
constexpr double kTakeoffStarted = 0.2;

}  // namespace

const char* to_string(Autopilot a) noexcept {
  switch (a) {
    case Autopilot::Unknown: return "unknown";
    case Autopilot::Px4: return "px4";
    case Autopilot::ArduPilot: return "ardupilot";
    case Autopilot::Other: return "other";
  }
  return "unknown";
}

uint32_t offboard_mode(Autopilot a) noexcept {
  switch (a) {
    case Autopilot::Px4: return px4::custom_mode(px4::kMainOffboard);
    case Autopilot::ArduPilot: return ardupilot::kGuided;
    default: return 0;
  }
}

uint32_t hold_mode(Autopilot a) noexcept {
  switch (a) {
    case Autopilot::Px4: return px4::custom_mode(px4::kMainAuto, px4::kAutoLoiter);
    case Autopilot::ArduPilot: return ardupilot::kGuided;
    default: return 0;
  }
}

bool is_offboard_mode(Autopilot a, uint32_t custom_mode) noexcept {
  if (a == Autopilot::Px4) return px4::main_mode(custom_mode) == px4::kMainOffboard;
  if (a == Autopilot::ArduPilot) return custom_mode == ardupilot::kGuided;
  return false;
}

const char* mode_name(Autopilot a, uint32_t m) noexcept {
  if (a == Autopilot::Px4) {
    switch (px4::main_mode(m)) {
      case px4::kMainManual: return "MANUAL";
      case px4::kMainAltctl: return "ALTCTL";
      case px4::kMainPosctl: return "POSCTL";
      case px4::kMainAcro: return "ACRO";
      case px4::kMainOffboard: return "OFFBOARD";
      case px4::kMainStabilized: return "STABILIZED";
      case px4::kMainAuto:
        switch (px4::sub_mode(m)) {
          case px4::kAutoReady: return "AUTO.READY";
          case px4::kAutoTakeoff: return "AUTO.TAKEOFF";
          case px4::kAutoLoiter: return "AUTO.LOITER";
          case px4::kAutoMission: return "AUTO.MISSION";
          case px4::kAutoRtl: return "AUTO.RTL";
          case px4::kAutoLand: return "AUTO.LAND";
          default: return "AUTO";
        }
      default: return "unknown";
    }
  }
  if (a == Autopilot::ArduPilot) {
    switch (m) {
      case ardupilot::kStabilize: return "STABILIZE";
      case ardupilot::kAltHold: return "ALT_HOLD";
      case ardupilot::kAuto: return "AUTO";
      case ardupilot::kGuided: return "GUIDED";
      case ardupilot::kLoiter: return "LOITER";
      case ardupilot::kRtl: return "RTL";
      case ardupilot::kLand: return "LAND";
      case ardupilot::kPosHold: return "POSHOLD";
      case ardupilot::kBrake: return "BRAKE";
      default: return "unknown";
    }
  }
  return "unknown";
}

const char* to_string(BridgeState s) noexcept {
  switch (s) {
    case BridgeState::Waiting: return "waiting";
    case BridgeState::Streaming: return "streaming";
    case BridgeState::Offboard: return "offboard";
    case BridgeState::Stale: return "stale";
    case BridgeState::Override: return "override";
    case BridgeState::Aborted: return "aborted";
    case BridgeState::Stopping: return "stopping";
    case BridgeState::Stopped: return "stopped";
  }
  return "unknown";
}

const char* to_string(BridgeReason r) noexcept {
  switch (r) {
    case BridgeReason::None: return "waiting for the autopilot's heartbeat and the node's commands";
    case BridgeReason::HeartbeatHeard: return "autopilot heartbeat heard";
    case BridgeReason::HeartbeatLost: return "autopilot heartbeat lost: nothing sent";
    case BridgeReason::CommandsFlowing: return "node commands arriving: streaming setpoints";
    case BridgeReason::CommandsStopped:
      return "node commands stopped: setpoint stream stopped, the autopilot's own failsafe acts";
    case BridgeReason::EnteredOffboard: return "autopilot in its offboard mode: the setpoints fly the vehicle";
    case BridgeReason::PilotModeChange:
      return "autopilot switched to a mode the bridge did not ask for (pilot or failsafe): commanding stopped for good";
    case BridgeReason::Disarmed: return "autopilot disarmed: commanding stopped for good";
    case BridgeReason::WrongAutopilot: return "the autopilot is not the one given or not supported: nothing sent";
    case BridgeReason::RequestRefused: return "a request was refused or unanswered: nothing more sent";
    case BridgeReason::TakeoffTimeout: return "the take-off did not reach its height in time: nothing more sent";
    case BridgeReason::StopAsked: return "stop asked: zero-velocity setpoints, then the hold mode";
    case BridgeReason::HoldConfirmed: return "the autopilot holds position";
    case BridgeReason::HoldUnconfirmed: return "the autopilot did not confirm its hold mode in time: its failsafe acts";
    case BridgeReason::NothingToStop: return "not commanding the vehicle: nothing to stop";
    case BridgeReason::SeveralAutopilots: return "several autopilots answer: refusing to choose (give --target-system)";
  }
  return "unknown";
}

const char* to_string(RequestKind k) noexcept {
  switch (k) {
    case RequestKind::None: return "none";
    case RequestKind::SetMode: return "set mode";
    case RequestKind::Arm: return "arm";
    case RequestKind::Takeoff: return "take-off";
  }
  return "unknown";
}

const char* to_string(SourceVerdict v) noexcept {
  switch (v) {
    case SourceVerdict::Autopilot: return "autopilot";
    case SourceVerdict::Candidate: return "candidate";
    case SourceVerdict::Foreign: return "foreign";
  }
  return "unknown";
}

LineRateLimit::LineRateLimit(double per_second, int burst)
    : per_ns_(per_second * 1e-9), burst_(static_cast<double>(burst)), tokens_(static_cast<double>(burst)) {
  if (!(per_second > 0.0 && per_second <= 1e6)) {
    throw std::invalid_argument("LineRateLimit.per_second must be in (0, 1e6], got " + std::to_string(per_second));
  }
  if (burst < 1 || burst > 1000000) {
    throw std::invalid_argument("LineRateLimit.burst must be in [1, 1000000], got " + std::to_string(burst));
  }
}

bool LineRateLimit::allow(int64_t now_ns) noexcept {
  if (!started_) {
    started_ = true;
    last_ns_ = now_ns;
  }
  if (now_ns > last_ns_) {
    tokens_ = std::min(burst_, tokens_ + static_cast<double>(now_ns - last_ns_) * per_ns_);
    last_ns_ = now_ns;
  }
  if (tokens_ >= 1.0) {
    tokens_ -= 1.0;
    return true;
  }
  ++pending_;
  ++total_;
  return false;
}

int64_t LineRateLimit::take_suppressed() noexcept {
  const int64_t n = pending_;
  pending_ = 0;
  return n;
}

void BridgePolicyConfig::validate() const {
  require(autopilot != Autopilot::Other, "autopilot", "must be px4, ardupilot or unknown (detect)", 0.0);
  require(target_system >= 0 && target_system <= 255, "target_system", "must be in [0, 255] (0: the one heard)", target_system);
  require(lock_window >= 0.0 && lock_window <= 10.0, "lock_window", "must be in [0, 10] s", lock_window);
  bounds.validate("BridgePolicyConfig.bounds");
  require(takeoff_altitude >= 0.0 && takeoff_altitude <= 100.0, "takeoff_altitude", "must be in [0, 100] m", takeoff_altitude);
  require(command_timeout > 0.0 && command_timeout <= 10.0, "command_timeout", "must be in (0, 10] s", command_timeout);
  require(future_tolerance >= 0.0 && future_tolerance <= 60.0, "future_tolerance", "must be in [0, 60] s", future_tolerance);
  require(heartbeat_timeout > 0.0 && heartbeat_timeout <= 60.0, "heartbeat_timeout", "must be in (0, 60] s", heartbeat_timeout);
  require(offboard_after >= 0.0 && offboard_after <= 10.0, "offboard_after", "must be in [0, 10] s", offboard_after);
  require(request_timeout > 0.0 && request_timeout <= 60.0, "request_timeout", "must be in (0, 60] s", request_timeout);
  require(request_attempts >= 1 && request_attempts <= 100, "request_attempts", "must be in [1, 100]", request_attempts);
  require(takeoff_timeout > 0.0 && takeoff_timeout <= 600.0, "takeoff_timeout", "must be in (0, 600] s", takeoff_timeout);
  require(stop_hover >= 0.0 && stop_hover <= 10.0, "stop_hover", "must be in [0, 10] s", stop_hover);
  require(stop_timeout > 0.0 && stop_timeout <= 60.0, "stop_timeout", "must be in (0, 60] s", stop_timeout);
}

BridgePolicy::BridgePolicy(const BridgePolicyConfig& config)
    : config_((config.validate(), config)),
      command_timeout_ns_(ns(config.command_timeout)),
      command_timeout_us_(std::llround(config.command_timeout * 1e6)),
      future_us_(std::llround(config.future_tolerance * 1e6)),
      heartbeat_timeout_ns_(ns(config.heartbeat_timeout)),
      offboard_after_ns_(ns(config.offboard_after)),
      request_timeout_ns_(ns(config.request_timeout)),
      takeoff_timeout_ns_(ns(config.takeoff_timeout)),
      stop_hover_ns_(ns(config.stop_hover)),
      stop_timeout_ns_(ns(config.stop_timeout)),
      lock_window_ns_(ns(config.lock_window)),
      autopilot_(config.autopilot) {}

void BridgePolicy::set(BridgeState s, BridgeReason r) noexcept {
  state_ = s;
  reason_ = r;
}

bool BridgePolicy::terminal() const noexcept {
  return state_ == BridgeState::Override || state_ == BridgeState::Aborted || state_ == BridgeState::Stopping ||
         state_ == BridgeState::Stopped;
}

void BridgePolicy::abort(BridgeReason r) noexcept {
  set(BridgeState::Aborted, r);
  pending_ = RequestKind::None;
}

void BridgePolicy::plan_steps() noexcept {
  steps_planned_ = true;
  // PX4: arm, take off (AUTO.TAKEOFF, then AUTO.LOITER by itself), then OFFBOARD once the stream runs.
  // ArduPilot: GUIDED first (it arms and takes off only there), then arm, then take off.
  if (autopilot_ == Autopilot::ArduPilot && config_.offboard) {
    step_ = Step::Guided;
  } else if (config_.arm) {
    step_ = Step::Arm;
  } else if (config_.takeoff_altitude > 0.0) {
    step_ = Step::Takeoff;
  } else if (autopilot_ == Autopilot::Px4 && config_.offboard) {
    step_ = Step::Offboard;
  } else {
    step_ = Step::Done;
  }
}

void BridgePolicy::streaming_state(BridgeReason r) noexcept {
  if (is_offboard_mode(autopilot_, mode_)) {
    if (state_ != BridgeState::Offboard) set(BridgeState::Offboard, BridgeReason::EnteredOffboard);
    engaged_ = true;
    was_offboard_ = true;
    expected_mode_ = 0;
    expect_takeoff_modes_ = false;
  } else if (state_ != BridgeState::Streaming) {
    set(BridgeState::Streaming, r);
  }
}

bool BridgePolicy::mode_expected(uint32_t mode) const noexcept {
  if (is_offboard_mode(autopilot_, mode)) return true;  // the mode the bridge commands in
  if (was_offboard_) return false;  // after OFFBOARD / GUIDED every other mode is someone else's
  if (expected_mode_ != 0 && mode == expected_mode_) return true;
  if (expect_takeoff_modes_ && autopilot_ == Autopilot::Px4) {
    return mode == px4::custom_mode(px4::kMainAuto, px4::kAutoTakeoff) ||
           mode == px4::custom_mode(px4::kMainAuto, px4::kAutoLoiter);
  }
  return false;
}

SourceVerdict BridgePolicy::on_heartbeat(const AutopilotHeartbeat& hb, const FrameSource& from,
                                         const PolicyTime& now) noexcept {
  if (lock_ == Lock::Locked) {
    if (from != source_) {
      ++counters_.heartbeats_foreign;
      return SourceVerdict::Foreign;
    }
    on_heartbeat(hb, now);
    return SourceVerdict::Autopilot;
  }
  const bool wanted = from.component_id == kAutopilotComponent &&
                      (config_.target_system == 0 || from.system_id == config_.target_system);
  if (!wanted || lock_ == Lock::Refused || state_ == BridgeState::Aborted || state_ == BridgeState::Stopped) {
    ++counters_.heartbeats_foreign;
    return SourceVerdict::Foreign;
  }
  if (lock_ == Lock::None) {
    lock_ = Lock::Candidate;
    source_ = from;
    candidate_ns_ = now.monotonic_ns;
  } else if (from != source_) {
    // A second autopilot (or the first one's ids from another address) within the window: which one flies the
    // vehicle cannot be known from here, so nothing is chosen.
    ++counters_.heartbeats_foreign;
    rival_ = from;
    lock_ = Lock::Refused;
    abort(BridgeReason::SeveralAutopilots);
    return SourceVerdict::Foreign;
  }
  ++counters_.heartbeats;
  candidate_hb_ = hb;
  candidate_at_ = now;
  if (config_.target_system != 0 || now.monotonic_ns - candidate_ns_ >= lock_window_ns_) {
    lock_on();
    return SourceVerdict::Autopilot;
  }
  return SourceVerdict::Candidate;
}

void BridgePolicy::lock_on() noexcept {
  lock_ = Lock::Locked;
  process_heartbeat(candidate_hb_, candidate_at_);  // the candidate's last heartbeat (counted), at its arrival
}

bool BridgePolicy::from_autopilot(const FrameSource& from) noexcept {
  if (lock_ != Lock::Locked) return false;  // nothing is used before the lock (and nothing counted foreign)
  if (from == source_) return true;
  ++counters_.frames_foreign;
  return false;
}

bool BridgePolicy::on_vehicle_state(const Vector3d& position, const Vector3d& velocity, double yaw_rate,
                                    const PolicyTime& /*now*/) noexcept {
  const bool finite = position.allFinite() && velocity.allFinite() && std::isfinite(yaw_rate);
  const bool within = finite && check_state_bounds(config_.bounds, position, velocity, yaw_rate) == StateImplausible::None;
  if (!within) ++counters_.states_implausible;
  implausible_ = !within;
  return within;
}

void BridgePolicy::on_heartbeat(const AutopilotHeartbeat& hb, const PolicyTime& now) noexcept {
  ++counters_.heartbeats;
  process_heartbeat(hb, now);
}

void BridgePolicy::process_heartbeat(const AutopilotHeartbeat& hb, const PolicyTime& now) noexcept {
  if (state_ == BridgeState::Stopped || state_ == BridgeState::Aborted) return;
  if (autopilot_ == Autopilot::Unknown) {
    autopilot_ = hb.autopilot;
  }
  if (hb.autopilot != autopilot_ || (autopilot_ != Autopilot::Px4 && autopilot_ != Autopilot::ArduPilot)) {
    if (state_ != BridgeState::Override) abort(BridgeReason::WrongAutopilot);
    return;
  }
  if (!steps_planned_) plan_steps();
  const bool had_mode = had_mode_;
  had_mode_ = true;
  const uint32_t previous_mode = mode_;
  const bool previously_armed = armed_;
  mode_ = hb.custom_mode;
  armed_ = hb.armed;
  heartbeat_ns_ = now.monotonic_ns;
  const bool was_heard = heard_;
  heard_ = true;

  if (state_ == BridgeState::Override) return;
  if (state_ == BridgeState::Stopping) {
    if (is_offboard_mode(autopilot_, mode_)) return;  // still ours: zero setpoints go on
    set(BridgeState::Stopped, mode_ == hold_mode(autopilot_) ? BridgeReason::HoldConfirmed : BridgeReason::PilotModeChange);
    return;
  }
  if (engaged_ && had_mode) {
    if (previously_armed && !armed_) {
      ++counters_.overrides;
      set(BridgeState::Override, BridgeReason::Disarmed);
      pending_ = RequestKind::None;
      return;
    }
    if (mode_ != previous_mode && !mode_expected(mode_)) {
      ++counters_.overrides;
      set(BridgeState::Override, BridgeReason::PilotModeChange);
      pending_ = RequestKind::None;
      return;
    }
  }
  const bool fresh = have_command_ && now.monotonic_ns - command_ns_ <= command_timeout_ns_;
  if (state_ == BridgeState::Waiting) {
    if (fresh) {
      stream_start_ns_ = now.monotonic_ns;
      streaming_state(BridgeReason::CommandsFlowing);
    } else if (!was_heard) {
      reason_ = BridgeReason::HeartbeatHeard;
    }
  } else if (state_ == BridgeState::Streaming || state_ == BridgeState::Offboard) {
    if (state_ == BridgeState::Offboard && !is_offboard_mode(autopilot_, mode_)) {
      set(BridgeState::Streaming, BridgeReason::CommandsFlowing);  // not engaged: the pilot left it, none of ours
    } else {
      streaming_state(BridgeReason::CommandsFlowing);
    }
  }
}

BridgeOutput BridgePolicy::on_command(const NodeCommand& c, const PolicyTime& now) noexcept {
  BridgeOutput out;
  ++counters_.commands_received;
  if (!config_.trust_arrival_time) {
    const int64_t age_us = saturating_sub(now.wall_us, c.stamp_us);
    if (age_us > command_timeout_us_ || age_us < -future_us_) {
      ++counters_.commands_refused;
      return out;
    }
  }
  const bool stream_over = !have_command_ || now.monotonic_ns - command_ns_ > command_timeout_ns_;
  if (stream_over) in_stream_ = false;
  if ((in_stream_ && c.seq <= last_seq_) || (!in_stream_ && have_command_ && c.seq == last_seq_)) {
    ++counters_.commands_refused;  // a replay: never refreshes the stream
    return out;
  }
  // A jump ahead by more than 2^31 (a forged seq such as 2^63 - 1) is no node's: refused, so the real stream
  // behind it is not taken as replays (as CommandPolicy does for states).
  if (have_command_ && saturating_sub(c.seq, last_seq_) > kMaxSeqJump) {
    ++counters_.commands_refused;
    return out;
  }
  in_stream_ = true;
  last_seq_ = c.seq;
  have_command_ = true;
  command_ns_ = now.monotonic_ns;

  Vector4d v = c.velocity_body;
  if (c.hover) {
    ++counters_.commands_hover;
    v.setZero();
  }
  if (!v.allFinite()) {
    ++counters_.commands_nonfinite;
    v.setZero();
  }
  // A vehicle where none can be (or a command no vehicle can fly): hover, not the command.
  if (implausible_ || v.head<3>().norm() > config_.bounds.max_speed || std::abs(v(3)) > config_.bounds.max_yaw_rate) {
    ++counters_.commands_implausible;
    v.setZero();
  }
  if (terminal() || !heard_) {
    ++counters_.commands_dropped;
    return out;
  }
  if (state_ == BridgeState::Waiting || state_ == BridgeState::Stale) {
    stream_start_ns_ = now.monotonic_ns;
    streaming_state(BridgeReason::CommandsFlowing);
  }
  // ArduPilot flies GUIDED velocity setpoints at once: none until the arm / take-off asked for is complete.
  if (autopilot_ == Autopilot::ArduPilot && step_ != Step::Done && step_ != Step::Guided) {
    ++counters_.commands_dropped;
    return out;
  }
  ++counters_.commands_forwarded;
  ++counters_.setpoints_sent;
  out.send_setpoint = true;
  out.velocity_body = v;
  return out;
}

void BridgePolicy::on_undecodable_command() noexcept {
  ++counters_.commands_received;
  ++counters_.commands_undecodable;
}

bool BridgePolicy::on_ack(RequestKind kind, bool accepted, const PolicyTime& now) noexcept {
  if (kind != pending_ || kind == RequestKind::None) return false;
  if (!accepted) {
    ++counters_.requests_refused;
    const bool first = !refused_;  // worth a message once per attempt, however many acks say it
    refused_ = true;
    return first;
  }
  // Accepted: the heartbeat (1 Hz) confirms it; a full request_timeout from here before it is sent again.
  request_ns_ = now.monotonic_ns;
  if (kind == RequestKind::Takeoff && step_ == Step::Takeoff) step_ = Step::Climb;
  return true;
}

void BridgePolicy::on_altitude(double z_up, const PolicyTime& /*now*/) noexcept {
  if (!std::isfinite(z_up)) return;
  z_up_ = z_up;
  have_z_ = true;
}

BridgeOutput BridgePolicy::request(RequestKind k, const PolicyTime& now) noexcept {
  BridgeOutput out;
  if (pending_ == k) {
    if (!refused_ && now.monotonic_ns - request_ns_ < request_timeout_ns_) return out;  // awaiting confirmation
    if (attempts_ >= config_.request_attempts) {
      failed_ = k;
      abort(BridgeReason::RequestRefused);
      return out;
    }
    ++attempts_;
  } else {
    pending_ = k;
    attempts_ = 1;
  }
  refused_ = false;
  request_ns_ = now.monotonic_ns;
  engaged_ = true;
  ++counters_.requests_sent;
  out.request = k;
  out.attempt = attempts_;
  return out;
}

void BridgePolicy::advance_steps(const PolicyTime& now) noexcept {
  for (;;) {
    const Step before = step_;
    switch (step_) {
      case Step::Guided:
        if (is_offboard_mode(autopilot_, mode_)) step_ = config_.arm ? Step::Arm : (config_.takeoff_altitude > 0 ? Step::Takeoff : Step::Done);
        break;
      case Step::Arm:
        if (armed_) {
          step_ = config_.takeoff_altitude > 0.0 ? Step::Takeoff
                  : (autopilot_ == Autopilot::Px4 && config_.offboard) ? Step::Offboard : Step::Done;
        }
        break;
      case Step::Takeoff:
        if (pending_ == RequestKind::Takeoff &&
            ((have_z_ && z_up_ - takeoff_from_ >= kTakeoffStarted) ||
             (autopilot_ == Autopilot::Px4 && mode_ == px4::custom_mode(px4::kMainAuto, px4::kAutoTakeoff)))) {
          step_ = Step::Climb;
        }
        break;
      case Step::Climb: {
        const bool high = have_z_ && z_up_ - takeoff_from_ >= kTakeoffReached * config_.takeoff_altitude;
        const bool px4_climbing = autopilot_ == Autopilot::Px4 && mode_ == px4::custom_mode(px4::kMainAuto, px4::kAutoTakeoff);
        if (high && !px4_climbing) {
          step_ = (autopilot_ == Autopilot::Px4 && config_.offboard) ? Step::Offboard : Step::Done;
          pending_ = RequestKind::None;
        } else if (now.monotonic_ns - takeoff_ns_ > takeoff_timeout_ns_) {
          abort(BridgeReason::TakeoffTimeout);
          return;
        }
        break;
      }
      case Step::Offboard:
        if (is_offboard_mode(autopilot_, mode_)) step_ = Step::Done;
        break;
      case Step::Done: return;
    }
    if (step_ == before) return;
    pending_ = RequestKind::None;
  }
}

BridgeOutput BridgePolicy::next_request(const PolicyTime& now) noexcept {
  BridgeOutput out;
  switch (step_) {
    case Step::Guided:
      out = request(RequestKind::SetMode, now);
      if (out.request == RequestKind::SetMode) out.custom_mode = expected_mode_ = offboard_mode(autopilot_);
      break;
    case Step::Arm:
      out = request(RequestKind::Arm, now);
      break;
    case Step::Takeoff:
      if (!armed_) break;  // waits for the pilot to arm (without --arm the bridge never does)
      if (pending_ != RequestKind::Takeoff) {
        takeoff_from_ = have_z_ ? z_up_ : 0.0;
        takeoff_ns_ = now.monotonic_ns;
      }
      out = request(RequestKind::Takeoff, now);
      if (out.request == RequestKind::Takeoff) {
        out.climb = config_.takeoff_altitude;
        expect_takeoff_modes_ = true;
      }
      break;
    case Step::Offboard:
      if (now.monotonic_ns - stream_start_ns_ < offboard_after_ns_) break;  // the stream must run first (PX4)
      out = request(RequestKind::SetMode, now);
      if (out.request == RequestKind::SetMode) out.custom_mode = expected_mode_ = offboard_mode(autopilot_);
      break;
    case Step::Climb:
    case Step::Done: break;
  }
  return out;
}

BridgeOutput BridgePolicy::tick(const PolicyTime& now) noexcept {
  if (lock_ == Lock::Candidate && state_ == BridgeState::Waiting && now.monotonic_ns - candidate_ns_ >= lock_window_ns_) {
    lock_on();  // alone through the window: the autopilot
  }
  if (state_ == BridgeState::Stopping) return stop_tick(now);
  if (terminal()) return {};
  if (heard_ && now.monotonic_ns - heartbeat_ns_ > heartbeat_timeout_ns_) {
    heard_ = false;
    ++counters_.link_losses;
    set(BridgeState::Waiting, BridgeReason::HeartbeatLost);
    return {};
  }
  if ((state_ == BridgeState::Streaming || state_ == BridgeState::Offboard) &&
      now.monotonic_ns - command_ns_ > command_timeout_ns_) {
    ++counters_.stale_episodes;
    set(BridgeState::Stale, BridgeReason::CommandsStopped);
    return {};
  }
  if (state_ != BridgeState::Streaming && state_ != BridgeState::Offboard) return {};
  advance_steps(now);
  if (terminal()) return {};
  return next_request(now);
}

void BridgePolicy::request_stop(const PolicyTime& now) noexcept {
  if (state_ == BridgeState::Stopping || state_ == BridgeState::Stopped) return;
  if (state_ == BridgeState::Override || state_ == BridgeState::Aborted) {
    finished_ = true;  // nothing to stop, and the state says why the bridge stood aside
    return;
  }
  const bool ours = state_ == BridgeState::Offboard ||
                    (state_ == BridgeState::Stale && was_offboard_ && is_offboard_mode(autopilot_, mode_));
  if (!ours) {
    set(BridgeState::Stopped, BridgeReason::NothingToStop);
    return;
  }
  set(BridgeState::Stopping, BridgeReason::StopAsked);
  stop_ns_ = now.monotonic_ns;
  pending_ = RequestKind::None;
  attempts_ = 0;
}

BridgeOutput BridgePolicy::stop_tick(const PolicyTime& now) noexcept {
  BridgeOutput out;
  const int64_t elapsed = now.monotonic_ns - stop_ns_;
  if (elapsed > stop_timeout_ns_) {
    set(BridgeState::Stopped, BridgeReason::HoldUnconfirmed);
    return out;
  }
  out.send_setpoint = true;  // zero velocity: hover while the hold is asked for
  ++counters_.setpoints_sent;
  if (elapsed < stop_hover_ns_) return out;
  if (autopilot_ == Autopilot::ArduPilot) {
    set(BridgeState::Stopped, BridgeReason::HoldConfirmed);  // GUIDED on zero velocity holds position
    return out;
  }
  if (pending_ == RequestKind::SetMode && !refused_ && now.monotonic_ns - request_ns_ < request_timeout_ns_) return out;
  if (pending_ == RequestKind::SetMode && attempts_ >= config_.request_attempts) return out;  // zero setpoints until the timeout
  attempts_ = pending_ == RequestKind::SetMode ? attempts_ + 1 : 1;
  pending_ = RequestKind::SetMode;
  refused_ = false;
  request_ns_ = now.monotonic_ns;
  ++counters_.requests_sent;
  out.request = RequestKind::SetMode;
  out.custom_mode = hold_mode(autopilot_);
  out.attempt = attempts_;
  return out;
}

}  // namespace quadpath
