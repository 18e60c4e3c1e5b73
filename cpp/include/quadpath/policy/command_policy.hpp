#pragma once
/// The onboard node's command policy, apart from its loop (as PX4 keeps a module's logic apart from its uORB
/// glue): which received state the controller may use, the watchdog, the hover decision, the command's status
/// and the counters. It knows no clock: every time is an argument, so a test drives it with a fake clock.
/// Construct once (validates, may throw std::invalid_argument); every other call allocates nothing and
/// throws nothing.
#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "quadpath/core/controller.hpp"

namespace quadpath {

/// What a published command is. The values are velocity_command_t's STATUS_* codes
/// (lcm_types/velocity_command_t.lcm; quadpath-node static_asserts that they match).
enum class CommandStatus : int8_t {
  Tracking = 0,      ///< The controller's command.
  EndReached = 1,    ///< Open path at its end: the controller's command (V_d = 0).
  InvalidState = 2,  ///< Hover: the newest state is NaN/inf or undecodable, or the command was not finite.
  StaleState = 3,    ///< Hover: no state accepted within the timeout, by arrival or by its own stamp.
  NoState = 4,       ///< Hover: no state accepted yet.
  Stopping = 5,      ///< Hover: the last command, at a stop.
  Stalled = 6,       ///< The controller's Status::Stalled (no progress for stall_timeout): its command, flagged.
};
/// Number of CommandStatus values (the size of the per-status counters).
inline constexpr int kCommandStatusCount = 7;

/// True when the status comes with a zero-velocity (hover) command.
[[nodiscard]] constexpr bool is_hover(CommandStatus s) noexcept {
  return s == CommandStatus::InvalidState || s == CommandStatus::StaleState || s == CommandStatus::NoState ||
         s == CommandStatus::Stopping;
}

/// The command status of a controller status: the one place the controller's statuses are mapped (a new
/// Status is one more line here; -Wswitch names the missing one).
[[nodiscard]] CommandStatus command_status_of(Status s) noexcept;

/// A short name of the status ("tracking", "stale state", ...), for logs.
[[nodiscard]] const char* to_string(CommandStatus s) noexcept;

/// The largest |x|, |y| or |z| of a state a vehicle can be in [m] (--max-position): one default, used by the
/// node's CommandPolicy and the bridge's BridgePolicy. Far beyond any flight (the world frame's origin is the
/// take-off point, or a local origin near it), far below where a double's 1 cm resolution is lost (~4e13 m).
inline constexpr double kDefaultMaxPosition = 1e6;
/// The largest speed of a state [m/s] (--max-speed). An estimate [E]: above the fastest multirotors flown
/// (racing and record quadrotors, about 100 m/s); the AR.Drone of the paper tops at about 5 m/s
/// (/work/shared/reference/models.md, section 2, [E]). A user may lower it to the vehicle's own limit.
inline constexpr double kDefaultMaxSpeed = 150.0;
/// The largest |yaw rate| of a state [rad/s] (--max-yaw-rate). An estimate [E]: racing quadrotors' rate modes
/// end near 2000 deg/s (35 rad/s); the AR.Drone's yaw command is far slower (models.md section 2).
inline constexpr double kDefaultMaxYawRate = 60.0;
/// A forward seq jump larger than this within a stream is no vehicle's: refused (2^31).
inline constexpr int64_t kMaxSeqJump = int64_t{1} << 31;

/// What a state no vehicle can be in is: beyond these it is refused and the node (or bridge) hovers.
struct StateBounds {
  /// Largest |x|, |y|, |z| of the position, world frame [m]. In (0, 1e12].
  double max_position{kDefaultMaxPosition};
  /// Largest norm of the velocity [m/s]. In (0, 1e6].
  double max_speed{kDefaultMaxSpeed};
  /// Largest |yaw rate| [rad/s]. In (0, 1e6].
  double max_yaw_rate{kDefaultMaxYawRate};

  /// Throws std::invalid_argument naming the field (as `owner.field`) and its value.
  void validate(const char* owner = "StateBounds") const;
};

/// Why a finite state is not one a vehicle can be in.
enum class StateImplausible : uint8_t {
  None,      ///< Within the bounds.
  Position,  ///< A position coordinate beyond max_position.
  Speed,     ///< The velocity's norm beyond max_speed.
  YawRate,   ///< |yaw rate| beyond max_yaw_rate.
};
/// "none", "position", "speed", "yaw rate".
[[nodiscard]] const char* to_string(StateImplausible r) noexcept;

/// Checks a finite state against the bounds: position world [m], velocity [m/s] (any frame: its norm),
/// yaw rate [rad/s]. NaN counts as within (the caller refuses NaN first, as its own reason).
[[nodiscard]] StateImplausible check_state_bounds(const StateBounds& b, const Vector3d& position,
                                                  const Vector3d& velocity, double yaw_rate) noexcept;

/// Settings of the policy, validated once.
struct CommandPolicyConfig {
  /// A state older than this gives a stale hover [s]: by its arrival, and by its own stamp unless
  /// trust_arrival_time. In (0, 60].
  double state_timeout{0.2};
  /// A state stamped more than this ahead of the receiver's wall clock is refused [s]. In [0, 60].
  double future_tolerance{0.05};
  /// Judge a state's age by its arrival only (sender and receiver clocks not synchronised).
  bool trust_arrival_time{false};
  /// At most one path answer per this interval; requests in between wait for the next one [s]. In [0, 3600].
  double path_request_interval{1.0};
  /// A state beyond these (position, speed, yaw rate) is refused: hover (InvalidState) until one within.
  StateBounds bounds{};

  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// The receiver's clocks at one instant.
struct PolicyTime {
  int64_t monotonic_ns{0};  ///< Monotonic clock [ns]: arrivals and the watchdog.
  int64_t wall_us{0};       ///< Wall clock [us since the Unix epoch]: compared with a state's stamp (utime).
};

/// One received vehicle state, as far as the policy judges it.
struct StateSample {
  int64_t stamp_us{0};                  ///< The sender's time of the measurement (utime) [us since the Unix epoch].
  int64_t seq{0};                       ///< The sender's sequence number, +1 per message.
  Vector4d pose{Vector4d::Zero()};      ///< x = [x, y, z, psi], world frame [m, m, m, rad].
  /// [v_ax, v_ay, v_az, w_az]: velocity in the body (yaw) frame [m/s] and yaw rate [rad/s], for the bounds.
  Vector4d velocity_body{Vector4d::Zero()};
  bool other_fields_finite{true};       ///< Every other number of the message is finite (the decoder checks them).
};

/// Why a received state was not accepted.
enum class StateVerdict : uint8_t {
  Accepted,    ///< The state the next decision uses.
  NonFinite,   ///< NaN/inf: hover (InvalidState) until a state is accepted.
  TooOld,      ///< Stamped more than state_timeout before the receiver's wall clock: ignored.
  FromFuture,  ///< Stamped more than future_tolerance after the receiver's wall clock: ignored.
  Replayed,    ///< Its seq does not advance on the stream's last accepted one: ignored.
  Implausible, ///< Finite but no vehicle's (StateBounds): hover (InvalidState) until a state is accepted.
  SeqJump,     ///< Its seq jumps ahead of the last accepted one by more than kMaxSeqJump: hover, as Implausible.
};

/// Why a decision is a stale hover.
enum class StaleReason : uint8_t {
  None,     ///< Not stale.
  Arrival,  ///< Nothing arrived within state_timeout (or nothing usable, for no reason below).
  Stamp,    ///< The held state's stamp is older than state_timeout, or the states arriving are stamped too old
            ///< or in the future.
  Replay,   ///< The states arriving within state_timeout are replays (seq not advancing).
};

/// What the cycle at one instant may do.
struct Decision {
  CommandStatus status{CommandStatus::NoState};  ///< Tracking: run the controller on state(); else hover.
  StaleReason stale{StaleReason::None};          ///< Why, when status is StaleState.
};

/// The command the policy yields.
struct Command {
  CommandStatus status{CommandStatus::NoState};
  Vector4d velocity_body{Vector4d::Zero()};  ///< u_c = [v_axc, v_ayc, v_azc, w_azc] [m/s, rad/s]; zero for a hover.
};

/// Counts since construction.
struct CommandPolicyCounters {
  int64_t states_received{0};     ///< Messages on the state channel, decodable or not.
  int64_t states_accepted{0};     ///< States the controller may use.
  int64_t states_undecodable{0};  ///< Not a vehicle state (or a length that does not fit).
  int64_t states_invalid{0};      ///< NaN/inf.
  int64_t states_too_old{0};      ///< Stamp older than state_timeout at arrival.
  int64_t states_from_future{0};  ///< Stamp ahead of the wall clock by more than future_tolerance.
  int64_t states_replayed{0};     ///< seq not advancing within a stream.
  int64_t states_lost{0};         ///< Gaps in seq within a stream (each gap at most kMaxSeqJump).
  int64_t states_implausible{0};  ///< Beyond StateBounds: position, speed or yaw rate no vehicle has.
  int64_t states_seq_jump{0};     ///< seq ahead of the last accepted one by more than kMaxSeqJump.
  int64_t streams{0};             ///< State streams begun: the first accepted state, and the first after each timeout.
  int64_t stale_by_arrival{0};    ///< Stale hovers for want of an arrival within state_timeout.
  int64_t stale_by_stamp{0};      ///< Stale hovers for stamps too old (held or arriving) or in the future.
  int64_t stale_by_replay{0};     ///< Stale hovers while only replays arrive.
  int64_t commands{0};            ///< Commands yielded (the stopping one included).
  int64_t hover_commands{0};      ///< Hover commands, the final stopping one excepted.
  int64_t commands_nonfinite{0};  ///< Controller outputs that were not finite, replaced by a hover.
  std::array<int64_t, kCommandStatusCount> by_status{};  ///< Commands yielded per CommandStatus value.
  int64_t path_requests{0};       ///< Requests for the path.
  int64_t path_answers{0};        ///< Path publications, the one at start included.

  /// States refused for any reason (undecodable, NaN/inf, beyond the bounds, a seq jump, too old, from the
  /// future, replayed).
  [[nodiscard]] int64_t states_refused() const noexcept {
    return states_undecodable + states_invalid + states_implausible + states_seq_jump + states_too_old +
           states_from_future + states_replayed;
  }
};

/// The node's command policy. Per cycle: decide(now); on Tracking run the controller on state().pose and
/// pass its result to track(); otherwise hover(decision). Between cycles: on_state() / on_undecodable() for
/// what arrives on the state channel, on_path_request() / path_answer_due() for the path channel.
///
/// A stream of states: the first accepted state begins one; within it seq must increase (a repeated or
/// lower seq is a replay and is ignored); after state_timeout without an accepted state the stream is over,
/// and the next valid state begins a new one (a restarted sender counts from 0 again), except that the last
/// accepted seq is never accepted twice: a message replayed with a frozen seq never refreshes the state.
/// A state no vehicle can be in (beyond CommandPolicyConfig::bounds, or a seq more than kMaxSeqJump ahead of
/// the last accepted one) is refused and gives hover, as a NaN state does.
class CommandPolicy {
 public:
  explicit CommandPolicy(const CommandPolicyConfig& config = {});

  /// A state arrived at `now`: judged, counted, and held for the next decision when accepted.
  StateVerdict on_state(const StateSample& state, const PolicyTime& now) noexcept;
  /// A message on the state channel did not decode: hover (InvalidState) until a state is accepted.
  void on_undecodable() noexcept;

  /// What the cycle at `now` may do. Pure: counts nothing. A stale hover says why: no arrival, stamps, or
  /// replays (states that keep arriving but are ignored make it stale, not NoState, even before the first
  /// accepted one).
  [[nodiscard]] Decision decide(const PolicyTime& now) const noexcept;
  /// The command for the controller's result on state() (after decide() said Tracking): the controller's
  /// command under the status its Status maps to, or a hover (InvalidState) when anything is not finite.
  [[nodiscard]] Command track(Status controller_status, const ControllerOutput& out) noexcept;
  /// The hover command of a decision that is not Tracking (a Tracking decision yields InvalidState).
  [[nodiscard]] Command hover(const Decision& decision) noexcept;
  /// The final hover command (Stopping), not counted among the hover commands.
  [[nodiscard]] Command stop() noexcept;

  /// A request for the path arrived: it is answered at the first path_answer_due() allowed by the interval.
  void on_path_request() noexcept;
  /// True when the path should be published at `now` (a request waits, never more than one interval);
  /// counts the answer.
  [[nodiscard]] bool path_answer_due(const PolicyTime& now) noexcept;
  /// The path was published at `now` without a request (at start): the interval counts from here.
  void on_path_published(const PolicyTime& now) noexcept;

  /// Why the last implausible state was refused (None before any).
  [[nodiscard]] StateImplausible last_implausible() const noexcept { return last_implausible_; }
  /// The held state (the last accepted one); meaningful when has_state().
  [[nodiscard]] const StateSample& state() const noexcept { return state_; }
  [[nodiscard]] bool has_state() const noexcept { return has_state_; }
  /// Seconds since the held state arrived at `now`, -1 when there is none [s].
  [[nodiscard]] double state_age(const PolicyTime& now) const noexcept;
  /// Monotonic arrival time of the held state [ns].
  [[nodiscard]] int64_t state_arrival_ns() const noexcept { return arrival_ns_; }
  [[nodiscard]] const CommandPolicyCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const CommandPolicyConfig& config() const noexcept { return config_; }

 private:
  Command yield(CommandStatus status, const Vector4d& velocity_body) noexcept;
  StateVerdict ignore(StateVerdict verdict, const PolicyTime& now) noexcept;

  CommandPolicyConfig config_;
  int64_t timeout_ns_;
  int64_t timeout_us_;
  int64_t future_us_;
  int64_t request_interval_ns_;
  StateSample state_{};
  int64_t arrival_ns_{0};
  bool has_state_{false};
  bool input_bad_{false};
  bool in_stream_{false};
  int64_t last_seq_{0};
  StateImplausible last_implausible_{StateImplausible::None};
  bool ignored_once_{false};   // a state was ignored (too old, from the future, replayed)...
  int64_t ignored_ns_{0};      // ...last at this arrival time...
  StaleReason ignored_reason_{StaleReason::None};  // ...for this reason
  bool request_pending_{false};
  bool answered_once_{false};
  int64_t last_answer_ns_{0};
  CommandPolicyCounters counters_{};
};

}  // namespace quadpath
