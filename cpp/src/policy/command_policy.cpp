#include "quadpath/policy/command_policy.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "common/validation.hpp"

namespace quadpath {
namespace {

/// a - b without overflow (a stamp is whatever the sender wrote): clamped to the int64 range.
int64_t saturating_sub(int64_t a, int64_t b) noexcept {
  int64_t r = 0;
  if (__builtin_sub_overflow(a, b, &r)) {
    return b < 0 ? std::numeric_limits<int64_t>::max() : std::numeric_limits<int64_t>::min();
  }
  return r;
}

bool finite(const ControllerOutput& out) noexcept {
  return out.command_body.allFinite() && out.error.allFinite() && out.reference.allFinite() &&
         std::isfinite(out.desired_speed) && std::isfinite(out.progress);
}

}  // namespace

CommandStatus command_status_of(Status s) noexcept {
  switch (s) {
    case Status::Tracking: return CommandStatus::Tracking;
    case Status::EndReached: return CommandStatus::EndReached;
    case Status::InvalidState: return CommandStatus::InvalidState;
    case Status::Stalled: return CommandStatus::Stalled;
  }
  return CommandStatus::InvalidState;  // not a Status value: the safe answer
}

const char* to_string(CommandStatus s) noexcept {
  switch (s) {
    case CommandStatus::Tracking: return "tracking";
    case CommandStatus::EndReached: return "end reached";
    case CommandStatus::InvalidState: return "invalid state";
    case CommandStatus::StaleState: return "stale state";
    case CommandStatus::NoState: return "no state yet";
    case CommandStatus::Stopping: return "stopping";
    case CommandStatus::Stalled: return "stalled";
  }
  return "unknown";
}

const char* to_string(StateImplausible r) noexcept {
  switch (r) {
    case StateImplausible::None: return "none";
    case StateImplausible::Position: return "position";
    case StateImplausible::Speed: return "speed";
    case StateImplausible::YawRate: return "yaw rate";
  }
  return "unknown";
}

void StateBounds::validate(const char* owner) const {
  const std::string o = owner;
  detail::require(max_position > 0.0 && max_position <= 1e12, o, "max_position", "in (0, 1e12] [m]", max_position);
  detail::require(max_speed > 0.0 && max_speed <= 1e6, o, "max_speed", "in (0, 1e6] [m/s]", max_speed);
  detail::require(max_yaw_rate > 0.0 && max_yaw_rate <= 1e6, o, "max_yaw_rate", "in (0, 1e6] [rad/s]", max_yaw_rate);
}

StateImplausible check_state_bounds(const StateBounds& b, const Vector3d& position, const Vector3d& velocity,
                                    double yaw_rate) noexcept {
  // Written as "beyond" so that NaN is never beyond (NaN has its own reason, checked first by the callers).
  if (position.cwiseAbs().maxCoeff() > b.max_position) return StateImplausible::Position;
  if (velocity.norm() > b.max_speed) return StateImplausible::Speed;
  if (std::abs(yaw_rate) > b.max_yaw_rate) return StateImplausible::YawRate;
  return StateImplausible::None;
}

void CommandPolicyConfig::validate() const {
  constexpr const char* kOwner = "CommandPolicyConfig";
  bounds.validate("CommandPolicyConfig.bounds");
  detail::require(state_timeout > 0.0 && state_timeout <= 60.0, kOwner, "state_timeout", "in (0, 60] [s]", state_timeout);
  detail::require_in(kOwner, "future_tolerance", future_tolerance, 0.0, 60.0, " [s]");
  detail::require_in(kOwner, "path_request_interval", path_request_interval, 0.0, 3600.0, " [s]");
}

CommandPolicy::CommandPolicy(const CommandPolicyConfig& config)
    : config_((config.validate(), config)),
      timeout_ns_(std::llround(config.state_timeout * 1e9)),
      timeout_us_(std::llround(config.state_timeout * 1e6)),
      future_us_(std::llround(config.future_tolerance * 1e6)),
      request_interval_ns_(std::llround(config.path_request_interval * 1e9)) {}

StateVerdict CommandPolicy::on_state(const StateSample& s, const PolicyTime& now) noexcept {
  ++counters_.states_received;
  if (!s.other_fields_finite || !s.pose.allFinite()) {
    ++counters_.states_invalid;
    input_bad_ = true;  // the newest thing on the state channel is not a usable state
    return StateVerdict::NonFinite;
  }
  const StateImplausible why = check_state_bounds(config_.bounds, s.pose.head<3>(), s.velocity_body.head<3>(),
                                                  s.velocity_body(3));
  if (why != StateImplausible::None) {
    ++counters_.states_implausible;
    last_implausible_ = why;
    input_bad_ = true;  // as a NaN: no vehicle is there, so the newest input is not a usable state
    return StateVerdict::Implausible;
  }
  if (!config_.trust_arrival_time) {
    const int64_t age_us = saturating_sub(now.wall_us, s.stamp_us);
    if (age_us > timeout_us_) {
      ++counters_.states_too_old;
      return ignore(StateVerdict::TooOld, now);
    }
    if (age_us < -future_us_) {
      ++counters_.states_from_future;
      return ignore(StateVerdict::FromFuture, now);
    }
  }
  if (in_stream_ && now.monotonic_ns - arrival_ns_ > timeout_ns_) in_stream_ = false;  // timed out: a new stream
  // Within a stream seq must increase; the last accepted seq is never accepted again, in any stream, so a
  // message replayed with a frozen seq never refreshes the held state.
  if ((in_stream_ && s.seq < last_seq_) || (has_state_ && s.seq == last_seq_)) {
    ++counters_.states_replayed;
    return ignore(StateVerdict::Replayed, now);
  }
  // A jump forward by more than 2^31 (a forged or corrupted seq, e.g. 2^63 - 1) is no sender's: refused, so
  // states_lost stays a count of lost messages and the real stream, still behind it, is not taken as replays.
  if (has_state_ && saturating_sub(s.seq, last_seq_) > kMaxSeqJump) {
    ++counters_.states_seq_jump;
    input_bad_ = true;
    return StateVerdict::SeqJump;
  }
  if (in_stream_) {
    const int64_t gap = saturating_sub(s.seq, last_seq_) - 1;
    if (gap > 0) counters_.states_lost = saturating_sub(counters_.states_lost, -gap);  // gap <= kMaxSeqJump
  } else {
    ++counters_.streams;
    in_stream_ = true;
  }
  last_seq_ = s.seq;
  state_ = s;
  arrival_ns_ = now.monotonic_ns;
  has_state_ = true;
  input_bad_ = false;
  ++counters_.states_accepted;
  return StateVerdict::Accepted;
}

StateVerdict CommandPolicy::ignore(StateVerdict verdict, const PolicyTime& now) noexcept {
  ignored_once_ = true;
  ignored_ns_ = now.monotonic_ns;
  ignored_reason_ = verdict == StateVerdict::Replayed ? StaleReason::Replay : StaleReason::Stamp;
  return verdict;
}

void CommandPolicy::on_undecodable() noexcept {
  ++counters_.states_received;
  ++counters_.states_undecodable;
  input_bad_ = true;
}

Decision CommandPolicy::decide(const PolicyTime& now) const noexcept {
  if (input_bad_) return {CommandStatus::InvalidState, StaleReason::None};
  const bool ignoring = ignored_once_ && now.monotonic_ns - ignored_ns_ <= timeout_ns_;
  if (!has_state_) {
    return ignoring ? Decision{CommandStatus::StaleState, ignored_reason_} : Decision{CommandStatus::NoState, StaleReason::None};
  }
  if (now.monotonic_ns - arrival_ns_ > timeout_ns_) {
    return {CommandStatus::StaleState, ignoring ? ignored_reason_ : StaleReason::Arrival};
  }
  if (!config_.trust_arrival_time && saturating_sub(now.wall_us, state_.stamp_us) > timeout_us_) {
    return {CommandStatus::StaleState, StaleReason::Stamp};
  }
  return {CommandStatus::Tracking, StaleReason::None};
}

Command CommandPolicy::track(Status controller_status, const ControllerOutput& out) noexcept {
  const CommandStatus status = command_status_of(controller_status);
  if (is_hover(status)) return yield(status, Vector4d::Zero());
  if (!finite(out)) {  // the last line of defence: never a NaN command
    ++counters_.commands_nonfinite;
    return yield(CommandStatus::InvalidState, Vector4d::Zero());
  }
  return yield(status, out.command_body);
}

Command CommandPolicy::hover(const Decision& d) noexcept {
  if (d.status == CommandStatus::StaleState) {
    if (d.stale == StaleReason::Stamp) {
      ++counters_.stale_by_stamp;
    } else if (d.stale == StaleReason::Replay) {
      ++counters_.stale_by_replay;
    } else {
      ++counters_.stale_by_arrival;
    }
  }
  const CommandStatus status = is_hover(d.status) && d.status != CommandStatus::Stopping ? d.status : CommandStatus::InvalidState;
  return yield(status, Vector4d::Zero());
}

Command CommandPolicy::stop() noexcept { return yield(CommandStatus::Stopping, Vector4d::Zero()); }

Command CommandPolicy::yield(CommandStatus status, const Vector4d& velocity_body) noexcept {
  ++counters_.commands;
  ++counters_.by_status[static_cast<std::size_t>(status)];
  if (is_hover(status) && status != CommandStatus::Stopping) ++counters_.hover_commands;
  return {status, velocity_body};
}

void CommandPolicy::on_path_request() noexcept {
  ++counters_.path_requests;
  request_pending_ = true;
}

bool CommandPolicy::path_answer_due(const PolicyTime& now) noexcept {
  if (!request_pending_) return false;
  if (answered_once_ && now.monotonic_ns - last_answer_ns_ < request_interval_ns_) return false;
  request_pending_ = false;
  on_path_published(now);
  return true;
}

void CommandPolicy::on_path_published(const PolicyTime& now) noexcept {
  answered_once_ = true;
  last_answer_ns_ = now.monotonic_ns;
  ++counters_.path_answers;
}

double CommandPolicy::state_age(const PolicyTime& now) const noexcept {
  return has_state_ ? static_cast<double>(now.monotonic_ns - arrival_ns_) * 1e-9 : -1.0;
}

}  // namespace quadpath
