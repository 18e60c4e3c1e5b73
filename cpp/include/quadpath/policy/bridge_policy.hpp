#pragma once
/// The MAVLink bridge's state machine, apart from its sockets (as CommandPolicy is apart from quadpath-node's
/// loop): when quadpath's velocity commands may be streamed to the autopilot as setpoints, the mode handshake
/// the user asked for (arm, take off, OFFBOARD / GUIDED), the pilot's override, stale commands, and the stop.
/// It knows no clock and no MAVLink encoding: every time is an argument and every decision a value, so a test
/// drives it with a fake clock. Construct once (validates, may throw std::invalid_argument naming the field);
/// every other call allocates nothing and throws nothing.
///
/// States:
///   Waiting   no autopilot heartbeat yet, or it was lost: nothing is sent.
///   Streaming the autopilot is there and the node's commands flow: each is sent as a setpoint (PX4 needs the
///             stream before it accepts OFFBOARD). The autopilot follows them only once in OFFBOARD / GUIDED.
///   Offboard  the autopilot is in OFFBOARD (PX4) or GUIDED (ArduPilot): the setpoints fly the vehicle.
///   Stale     the node's commands stopped for command_timeout: the stream is stopped (said so), so the
///             autopilot's own failsafe acts (PX4: COM_OF_LOSS_T, then COM_OBL_RC_ACT). Fresh commands resume
///             the stream, unless the autopilot left the mode meanwhile (then Override).
///   Override  the pilot (or the autopilot's failsafe) switched the autopilot to a mode the bridge did not ask
///             for, or disarmed it, while the bridge was commanding it or driving the handshake: nothing is
///             sent or requested again until the bridge is restarted.
///   Aborted   a step the user asked for (arm, take off, OFFBOARD / GUIDED) was refused or timed out, or the
///             autopilot is not the one given: nothing is sent or requested again.
///   Stopping  a stop was asked while the bridge was commanding: zero-velocity setpoints, then (PX4) the Hold
///             mode is requested and awaited; ArduPilot's GUIDED holds position by itself on zero velocity.
///   Stopped   the stop is complete: the process may exit. (A stop in Override or Aborted keeps that state,
///             and done() is true.)
///
/// The lock: which sender is the autopilot. Only a heartbeat of an autopilot component (component id
/// kAutopilotComponent, MAV_COMP_ID_AUTOPILOT1; the app passes only heartbeats whose autopilot type is not
/// MAV_AUTOPILOT_INVALID) is a candidate. With target_system (--target-system) the first candidate of that
/// system is locked on at once. Without it the first candidate is watched for lock_window: a heartbeat of any
/// other autopilot within it (another system id, or the same ids from another address) aborts
/// (SeveralAutopilots: the bridge will not guess which one flies the vehicle); alone, it is locked on at the
/// window's end. Nothing is sent before the lock. After it, frames from any other source (system id,
/// component id, link address) are foreign: ignored and counted, a heartbeat of another autopilot included.
#include <cstdint>

#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"
#include "quadpath/policy/command_policy.hpp"

namespace quadpath {

/// The autopilot firmware on the other end.
enum class Autopilot : uint8_t {
  Unknown,    ///< Not given: detected from the first heartbeat.
  Px4,        ///< MAV_AUTOPILOT_PX4: custom_mode = main_mode << 16 | sub_mode << 24.
  ArduPilot,  ///< MAV_AUTOPILOT_ARDUPILOTMEGA (Copter): custom_mode is the mode number.
  Other,      ///< Any other autopilot: not supported (the bridge aborts).
};

/// "px4", "ardupilot", "unknown", "other".
[[nodiscard]] const char* to_string(Autopilot a) noexcept;

/// PX4 custom modes (px4_custom_mode.h): main modes and the AUTO sub modes used here.
namespace px4 {
inline constexpr uint32_t kMainManual = 1, kMainAltctl = 2, kMainPosctl = 3, kMainAuto = 4, kMainAcro = 5,
                          kMainOffboard = 6, kMainStabilized = 7;
inline constexpr uint32_t kAutoReady = 1, kAutoTakeoff = 2, kAutoLoiter = 3, kAutoMission = 4, kAutoRtl = 5,
                          kAutoLand = 6;
/// HEARTBEAT.custom_mode of a PX4 main mode and sub mode.
[[nodiscard]] constexpr uint32_t custom_mode(uint32_t main_mode, uint32_t sub_mode = 0) noexcept {
  return (main_mode << 16) | (sub_mode << 24);
}
[[nodiscard]] constexpr uint32_t main_mode(uint32_t custom) noexcept { return (custom >> 16) & 0xFFu; }
[[nodiscard]] constexpr uint32_t sub_mode(uint32_t custom) noexcept { return (custom >> 24) & 0xFFu; }
}  // namespace px4

/// ArduPilot Copter mode numbers (ArduCopter/mode.h).
namespace ardupilot {
inline constexpr uint32_t kStabilize = 0, kAltHold = 2, kAuto = 3, kGuided = 4, kLoiter = 5, kRtl = 6, kLand = 9,
                          kPosHold = 16, kBrake = 17;
}  // namespace ardupilot

/// The mode in which the autopilot follows the setpoints: PX4 OFFBOARD, ArduPilot GUIDED (0 for the others).
[[nodiscard]] uint32_t offboard_mode(Autopilot a) noexcept;
/// The mode the bridge leaves the vehicle in at a stop: PX4 AUTO.LOITER (Hold); ArduPilot GUIDED itself (it
/// holds position once the velocity setpoints are zero).
[[nodiscard]] uint32_t hold_mode(Autopilot a) noexcept;
/// True when `custom_mode` is offboard_mode(a).
[[nodiscard]] bool is_offboard_mode(Autopilot a, uint32_t custom_mode) noexcept;
/// "OFFBOARD", "AUTO.LOITER", "POSCTL", "GUIDED", "LOITER", ... ("mode 0x..." is never produced: "unknown" then).
[[nodiscard]] const char* mode_name(Autopilot a, uint32_t custom_mode) noexcept;

/// MAV_COMP_ID_AUTOPILOT1: the component id of a flight controller, the only one the bridge locks on.
inline constexpr uint8_t kAutopilotComponent = 1;

/// Who sent a frame: its MAVLink ids and the link's address of the sender (UDP: the app packs the IPv4 address
/// and port into `address`; serial: 0, the wire being the address).
struct FrameSource {
  uint8_t system_id{0};     ///< MAVLink system id.
  uint8_t component_id{0};  ///< MAVLink component id.
  uint64_t address{0};      ///< The sender on the link (opaque to the policy; equal means the same sender).
  [[nodiscard]] bool operator==(const FrameSource& o) const noexcept {
    return system_id == o.system_id && component_id == o.component_id && address == o.address;
  }
  [[nodiscard]] bool operator!=(const FrameSource& o) const noexcept { return !(*this == o); }
};

/// What the policy made of a heartbeat's (or any frame's) sender.
enum class SourceVerdict : uint8_t {
  Autopilot,  ///< The locked autopilot: its frames are used.
  Candidate,  ///< The first autopilot heard, watched for lock_window: not used yet.
  Foreign,    ///< Any other sender (or every sender once Aborted): ignored.
};
[[nodiscard]] const char* to_string(SourceVerdict v) noexcept;

/// Settings of the bridge's state machine, validated once.
struct BridgePolicyConfig {
  /// The autopilot expected; Unknown detects it from the first heartbeat. A heartbeat of another one aborts.
  Autopilot autopilot{Autopilot::Unknown};
  /// The autopilot's MAVLink system id (--target-system): locked on at its first heartbeat; 0: the one
  /// autopilot heard within lock_window. In [0, 255].
  int target_system{0};
  /// Without target_system: how long the first autopilot heard is watched for others before the lock [s]; more
  /// than the 1 s heartbeat period, so every autopilot on the link is heard once. In [0, 10].
  double lock_window{1.5};
  /// A state beyond these (position, speed, yaw rate), as the autopilot reports it: the node's commands are
  /// sent as zero velocity (hover) until a state within arrives (the node hovers on it too).
  StateBounds bounds{};
  /// Arm the vehicle (--arm). Without it the bridge never arms.
  bool arm{false};
  /// Take off to this height above the take-off point (--takeoff ALT) [m]; 0: never take off. In [0, 100].
  double takeoff_altitude{0.0};
  /// Switch the autopilot to OFFBOARD (PX4) / GUIDED (ArduPilot) (--offboard). Without it the pilot does.
  bool offboard{false};
  /// The node's commands missing for this long stop the stream [s]. In (0, 10].
  double command_timeout{0.5};
  /// A command stamped more than this ahead of the wall clock is refused [s]. In [0, 60].
  double future_tolerance{0.05};
  /// Judge a command's age by its arrival only (node and bridge clocks not synchronised).
  bool trust_arrival_time{false};
  /// No autopilot heartbeat for this long: the link is lost (Waiting) [s]. In (0, 60].
  double heartbeat_timeout{3.0};
  /// Setpoints streamed for this long before OFFBOARD is requested (PX4 needs the stream first) [s]. In [0, 10].
  double offboard_after{1.0};
  /// A request (arm, mode, take-off) not confirmed by the heartbeat within this is sent again [s]. In (0, 60].
  double request_timeout{1.0};
  /// Attempts of one request before the bridge aborts. In [1, 100].
  int request_attempts{3};
  /// The take-off must reach 90 % of takeoff_altitude within this [s]. In (0, 600].
  double takeoff_timeout{30.0};
  /// Zero-velocity setpoints at a stop, before the hold request (PX4) or the end (ArduPilot) [s]. In [0, 10].
  double stop_hover{0.5};
  /// The stop ends after this even if the autopilot did not confirm its hold mode [s]. In (0, 60].
  double stop_timeout{3.0};

  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// The states (see the header comment).
enum class BridgeState : uint8_t { Waiting, Streaming, Offboard, Stale, Override, Aborted, Stopping, Stopped };
/// "waiting", "streaming", "offboard", "stale", "override", "aborted", "stopping", "stopped".
[[nodiscard]] const char* to_string(BridgeState s) noexcept;

/// Why the state last changed (or why a request was sent / a command refused), for the bridge's messages.
enum class BridgeReason : uint8_t {
  None,
  HeartbeatHeard,       ///< The autopilot's heartbeat arrived.
  HeartbeatLost,        ///< No heartbeat for heartbeat_timeout.
  CommandsFlowing,      ///< The node's commands arrive (again).
  CommandsStopped,      ///< No node command for command_timeout: the stream stops.
  EnteredOffboard,      ///< The heartbeat shows OFFBOARD / GUIDED.
  PilotModeChange,      ///< The autopilot went to a mode the bridge did not ask for (the pilot, or its failsafe).
  Disarmed,             ///< The autopilot disarmed while the bridge commanded it.
  WrongAutopilot,       ///< The heartbeat's autopilot is not the one given, or not supported.
  RequestRefused,       ///< A request was refused or unanswered request_attempts times.
  TakeoffTimeout,       ///< The take-off did not reach its altitude within takeoff_timeout.
  StopAsked,            ///< A stop (signal) was asked.
  HoldConfirmed,        ///< The autopilot is in its hold mode (or hovers in GUIDED): the stop is done.
  HoldUnconfirmed,      ///< stop_timeout passed without the hold mode: the autopilot's failsafe will act.
  NothingToStop,        ///< A stop while the bridge was not commanding: nothing to do.
  SeveralAutopilots,    ///< Heartbeats of two autopilots within lock_window and no target_system to choose.
};
[[nodiscard]] const char* to_string(BridgeReason r) noexcept;

/// What the autopilot's heartbeat says.
struct AutopilotHeartbeat {
  Autopilot autopilot{Autopilot::Unknown};  ///< From HEARTBEAT.autopilot.
  uint32_t custom_mode{0};                  ///< HEARTBEAT.custom_mode.
  bool armed{false};                        ///< MAV_MODE_FLAG_SAFETY_ARMED in HEARTBEAT.base_mode.
};

/// A velocity_command_t from the node, as far as the policy judges it.
struct NodeCommand {
  int64_t stamp_us{0};                           ///< Its utime [us since the Unix epoch].
  int64_t seq{0};                                ///< Its seq.
  Vector4d velocity_body{Vector4d::Zero()};      ///< u_c = [v_ax, v_ay, v_az, w_az], quadpath's yaw frame (FLU).
  bool hover{false};                             ///< Its status is a hover (invalid/stale/no state, stopping).
};

/// A request to the autopilot (a COMMAND_LONG the app encodes).
enum class RequestKind : uint8_t { None, SetMode, Arm, Takeoff };
[[nodiscard]] const char* to_string(RequestKind k) noexcept;

/// What the app must send now.
struct BridgeOutput {
  bool send_setpoint{false};                 ///< Send a velocity setpoint with velocity_body.
  Vector4d velocity_body{Vector4d::Zero()};  ///< The setpoint in quadpath's yaw frame (FLU); zero for a hover.
  RequestKind request{RequestKind::None};    ///< A request to send (with its attempt number).
  uint32_t custom_mode{0};                   ///< SetMode: the mode.
  double climb{0.0};                         ///< Takeoff: the height to climb [m].
  int attempt{0};                            ///< 1 for the first transmission of this request, 2, 3, ... for retries.
};

/// Counts since construction.
struct BridgeCounters {
  int64_t heartbeats{0};           ///< Heartbeats of the autopilot (locked on, or the candidate in the window).
  int64_t commands_received{0};    ///< Messages on the command channel, decodable or not.
  int64_t commands_undecodable{0}; ///< Not a velocity_command_t.
  int64_t commands_refused{0};     ///< Too old, from the future, replayed or a seq jump > 2^31 (not used).
  int64_t commands_nonfinite{0};   ///< NaN/inf velocity: sent as zero.
  int64_t commands_hover{0};       ///< Hover commands from the node (sent as zero velocity when streaming).
  int64_t commands_forwarded{0};   ///< Commands sent as setpoints.
  int64_t commands_dropped{0};     ///< Commands not sent: no autopilot, override, aborted, stopping, a take-off.
  int64_t setpoints_sent{0};       ///< Setpoints sent, the zero ones of a stop included.
  int64_t requests_sent{0};        ///< Requests sent, retries included.
  int64_t requests_refused{0};     ///< COMMAND_ACKs refusing a request.
  int64_t stale_episodes{0};       ///< Times the stream stopped for want of commands.
  int64_t link_losses{0};          ///< Times the heartbeat was lost.
  int64_t overrides{0};            ///< Pilot overrides seen (0 or 1: the override is final).
  int64_t heartbeats_foreign{0};   ///< Autopilot heartbeats from a sender that is not the one locked on.
  int64_t frames_foreign{0};       ///< Other frames from a sender that is not the one locked on (from_autopilot()).
  int64_t states_implausible{0};   ///< The autopilot's states beyond the bounds.
  int64_t commands_implausible{0}; ///< Commands sent as zero because the autopilot's state was beyond the bounds.
};

/// A budget of lines per second for an app's messages (stderr), so that a flood of input cannot flood the log:
/// at most `burst` lines at once, refilled at `per_second`. A refused line is counted; the app says how many
/// with the next line it may write. Allocates nothing.
class LineRateLimit {
 public:
  /// Throws std::invalid_argument unless per_second in (0, 1e6] and burst in [1, 1e6].
  explicit LineRateLimit(double per_second = 10.0, int burst = 20);
  /// True when a line may be written at `now_ns` (monotonic [ns]); false counts it as suppressed.
  [[nodiscard]] bool allow(int64_t now_ns) noexcept;
  /// Lines suppressed since the last call, reset to 0 (the app writes "K lines suppressed" when it is > 0).
  [[nodiscard]] int64_t take_suppressed() noexcept;
  /// Lines suppressed since the last take_suppressed().
  [[nodiscard]] int64_t pending() const noexcept { return pending_; }
  /// Lines suppressed since construction.
  [[nodiscard]] int64_t suppressed_total() const noexcept { return total_; }

 private:
  double per_ns_;
  double burst_;
  double tokens_;
  int64_t last_ns_{0};
  bool started_{false};
  int64_t pending_{0};
  int64_t total_{0};
};

/// The bridge's state machine. Feed it what arrives (on_heartbeat, on_command, on_ack, on_altitude) and call
/// tick() periodically (its period bounds how fast a timeout is seen); each returns what to send.
class BridgePolicy {
 public:
  explicit BridgePolicy(const BridgePolicyConfig& config = {});

  /// An autopilot heartbeat (autopilot type not MAV_AUTOPILOT_INVALID) from `from` at `now`: the lock (see the
  /// header), then, from the autopilot locked on, the state machine's heartbeat.
  SourceVerdict on_heartbeat(const AutopilotHeartbeat& hb, const FrameSource& from, const PolicyTime& now) noexcept;
  /// The locked autopilot's heartbeat at `now`, the lock skipped (a link only the autopilot can reach; tests).
  void on_heartbeat(const AutopilotHeartbeat& hb, const PolicyTime& now) noexcept;
  /// True when a frame from `from` is the locked autopilot's; false counts it as foreign (ignore it).
  [[nodiscard]] bool from_autopilot(const FrameSource& from) noexcept;
  /// The autopilot's state at `now` (its position in the world [m], velocity [m/s], yaw rate [rad/s]): beyond
  /// the bounds, the node's commands are sent as zero velocity until a state within arrives. False when beyond.
  bool on_vehicle_state(const Vector3d& position, const Vector3d& velocity, double yaw_rate,
                        const PolicyTime& now) noexcept;
  /// A node command at `now`: the setpoint to send, if any.
  BridgeOutput on_command(const NodeCommand& c, const PolicyTime& now) noexcept;
  /// A message on the command channel did not decode: counted, never sent.
  void on_undecodable_command() noexcept;
  /// COMMAND_ACK for a request of `kind`: accepted, or refused (any other result but "in progress"). True when
  /// it answered the pending request (worth a message); an ack of nothing pending is ignored.
  bool on_ack(RequestKind kind, bool accepted, const PolicyTime& now) noexcept;
  /// The vehicle's height above the local origin (ENU z) [m] at `now`, for the take-off.
  void on_altitude(double z_up, const PolicyTime& now) noexcept;
  /// Timeouts, the handshake's next request, and the stop's setpoints.
  BridgeOutput tick(const PolicyTime& now) noexcept;
  /// A stop was asked (SIGINT, SIGTERM, ...): Stopping when the bridge commands the vehicle, else Stopped.
  void request_stop(const PolicyTime& now) noexcept;

  [[nodiscard]] BridgeState state() const noexcept { return state_; }
  /// Why the state last changed.
  [[nodiscard]] BridgeReason reason() const noexcept { return reason_; }
  /// True once an autopilot is locked on; its sender is autopilot_source().
  [[nodiscard]] bool locked() const noexcept { return lock_ == Lock::Locked; }
  [[nodiscard]] const FrameSource& autopilot_source() const noexcept { return source_; }
  /// SeveralAutopilots: the first autopilot heard and the other one heard within the lock window.
  [[nodiscard]] const FrameSource& first_candidate() const noexcept { return source_; }
  [[nodiscard]] const FrameSource& rival_candidate() const noexcept { return rival_; }
  /// True while the autopilot's last state is beyond the bounds (commands go out as zero velocity).
  [[nodiscard]] bool state_implausible() const noexcept { return implausible_; }
  /// The autopilot in use (given or detected).
  [[nodiscard]] Autopilot autopilot() const noexcept { return autopilot_; }
  /// The last heartbeat's mode and armed state (meaningful once one arrived).
  [[nodiscard]] uint32_t custom_mode() const noexcept { return mode_; }
  [[nodiscard]] bool armed() const noexcept { return armed_; }
  /// The request that failed (Aborted by RequestRefused).
  [[nodiscard]] RequestKind failed_request() const noexcept { return failed_; }
  /// True when the handshake asked for is complete (nothing more to request).
  [[nodiscard]] bool handshake_done() const noexcept { return step_ == Step::Done; }
  [[nodiscard]] const BridgeCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const BridgePolicyConfig& config() const noexcept { return config_; }
  /// True when the bridge is done: Stopped, or asked to stop in Override or Aborted (which it keeps).
  [[nodiscard]] bool done() const noexcept { return state_ == BridgeState::Stopped || finished_; }

 private:
  enum class Step : uint8_t { Guided, Arm, Takeoff, Climb, Offboard, Done };
  enum class Lock : uint8_t { None, Candidate, Locked, Refused };

  void lock_on() noexcept;
  void process_heartbeat(const AutopilotHeartbeat& hb, const PolicyTime& now) noexcept;

  void set(BridgeState s, BridgeReason r) noexcept;
  void plan_steps() noexcept;
  void advance_steps(const PolicyTime& now) noexcept;
  bool mode_expected(uint32_t mode) const noexcept;
  BridgeOutput next_request(const PolicyTime& now) noexcept;
  BridgeOutput stop_tick(const PolicyTime& now) noexcept;
  BridgeOutput request(RequestKind k, const PolicyTime& now) noexcept;
  void abort(BridgeReason r) noexcept;
  void streaming_state(BridgeReason r) noexcept;
  bool terminal() const noexcept;

  BridgePolicyConfig config_;
  int64_t command_timeout_ns_;
  int64_t command_timeout_us_;
  int64_t future_us_;
  int64_t heartbeat_timeout_ns_;
  int64_t offboard_after_ns_;
  int64_t request_timeout_ns_;
  int64_t takeoff_timeout_ns_;
  int64_t stop_hover_ns_;
  int64_t stop_timeout_ns_;
  int64_t lock_window_ns_;

  Lock lock_{Lock::None};
  FrameSource source_{};          // the candidate, then the autopilot locked on
  FrameSource rival_{};           // the other autopilot heard within the lock window
  int64_t candidate_ns_{0};       // the candidate's first heartbeat [ns]
  AutopilotHeartbeat candidate_hb_{};  // its last heartbeat...
  PolicyTime candidate_at_{};     // ...and when it arrived
  bool implausible_{false};
  bool had_mode_{false};          // a heartbeat's mode was taken before

  BridgeState state_{BridgeState::Waiting};
  BridgeReason reason_{BridgeReason::None};
  Autopilot autopilot_;
  uint32_t mode_{0};
  bool armed_{false};
  bool heard_{false};
  int64_t heartbeat_ns_{0};

  bool have_command_{false};
  int64_t command_ns_{0};
  int64_t last_seq_{0};
  bool in_stream_{false};
  int64_t stream_start_ns_{0};

  bool engaged_{false};      // the bridge commands the vehicle or drives the handshake: a foreign mode is an override
  bool was_offboard_{false}; // it was in OFFBOARD / GUIDED under the bridge's setpoints
  Step step_{Step::Done};
  bool steps_planned_{false};
  RequestKind pending_{RequestKind::None};
  int attempts_{0};
  int64_t request_ns_{0};
  bool refused_{false};
  RequestKind failed_{RequestKind::None};
  uint32_t expected_mode_{0};   // the mode the last SetMode asked for
  bool expect_takeoff_modes_{false};  // PX4: AUTO.TAKEOFF then AUTO.LOITER follow our take-off request
  double z_up_{0.0};
  bool have_z_{false};
  double takeoff_from_{0.0};
  int64_t takeoff_ns_{0};

  int64_t stop_ns_{0};
  bool finished_{false};
  BridgeCounters counters_{};
};

}  // namespace quadpath
