// quadpath-mavlink: the bridge between quadpath's LCM messages and a PX4 or ArduPilot autopilot, as wiring.
// MAVLink in (HEARTBEAT, LOCAL_POSITION_NED + ATTITUDE or ODOMETRY, BATTERY_STATUS / SYS_STATUS, COMMAND_ACK)
// -> vehicle_state_t / battery_state_t on LCM, converted from NED/FRD to quadpath's ENU/FLU (quadpath/core/frames.hpp)
// where they enter; velocity_command_t from LCM -> SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED (velocity
// and yaw rate; position, acceleration and yaw ignored by the type mask), FLU -> FRD. What may be sent, and
// when the mode handshake asks for what, is the core's BridgePolicy (quadpath/policy/bridge_policy.hpp); this file only
// wires the MAVLink link, LCM, the timer and the stop signals to it (event_loop.hpp).
//
// One thread, one poll() over {timerfd, LCM fd, signalfd, MAVLink fd}. A command is sent the moment it arrives
// (the setpoint latency is the loop's, not a period's); the timer (--tick-rate) runs the timeouts, the
// handshake's requests, the stop's setpoints and the 1 Hz heartbeat.
#include <lcm/lcm.h>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "common/app_util.hpp"
#include "common/event_loop.hpp"
#include "common/files.hpp"
#include "common/json_writer.hpp"
#include "common/loop_stats.hpp"
#include "common/mavlink_link.hpp"
#include "common/msg_guard.hpp"
#include "common/options.hpp"
#include "quadpath/core/frames.hpp"
#include "quadpath/policy/bridge_policy.hpp"
#include "quadpath_msgs/battery_state_t.hpp"
#include "quadpath_msgs/channels.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace {

using namespace quadpath;
using namespace quadpath::apps;
using CommandMsg = quadpath_msgs::velocity_command_t;

/// SET_POSITION_TARGET_LOCAL_NED.type_mask: velocity and yaw rate used; position, acceleration and yaw ignored.
constexpr uint16_t kVelocityYawRateMask =
    POSITION_TARGET_TYPEMASK_X_IGNORE | POSITION_TARGET_TYPEMASK_Y_IGNORE | POSITION_TARGET_TYPEMASK_Z_IGNORE |
    POSITION_TARGET_TYPEMASK_AX_IGNORE | POSITION_TARGET_TYPEMASK_AY_IGNORE | POSITION_TARGET_TYPEMASK_AZ_IGNORE |
    POSITION_TARGET_TYPEMASK_YAW_IGNORE;
static_assert(kVelocityYawRateMask == 0x05C7, "velocity + yaw rate type mask");

struct BridgeOptions {
  std::string mavlink_url{"udp:0.0.0.0:14540"};
  std::string lcm_url;
  BridgePolicyConfig policy;
  std::string state_source{"local"};  // local: LOCAL_POSITION_NED + ATTITUDE; odometry: ODOMETRY
  int system_id{0};                   // 0: the autopilot's own
  int component_id{MAV_COMP_ID_ONBOARD_COMPUTER};
  double tick_rate_hz{50.0};
  double duration_s{0.0};
  std::string state_channel{quadpath_msgs::channels::kState};
  std::string command_channel{quadpath_msgs::channels::kCommand};
  std::string battery_channel{quadpath_msgs::channels::kBattery};
  std::string stats_json;
  SchedulingOptions scheduling{};     // --realtime, --rt-priority, --cpu (as the node's)
  bool quiet{false};
};

/// At most this many stderr lines per second (after a burst of kLogBurst): a flood of acks or frames cannot
/// flood the log; the lines left out are counted and said.
constexpr double kLogLinesPerSecond = 10.0;
constexpr int kLogBurst = 20;

const char* kHelpHead =
    "usage: quadpath-mavlink [options]\n"
    "Bridges quadpath's LCM messages and a PX4 or ArduPilot autopilot over MAVLink 2.\n\n"
    "  --mavlink URL          udp:HOST:PORT (listen; default udp:0.0.0.0:14540, PX4's offboard port),\n"
    "                         udpout:HOST:PORT (send to), serial:DEVICE:BAUD (e.g. serial:/dev/ttyACM0:921600)\n"
    "  --autopilot NAME       px4, ardupilot, or auto (default: detected from the heartbeat)\n"
    "  --arm                  arm the vehicle (never done without this flag)\n"
    "  --takeoff ALT          take off to ALT m above the take-off point (never done without this flag)\n"
    "  --offboard             switch the autopilot to OFFBOARD (PX4) / GUIDED (ArduPilot) once the setpoint\n"
    "                         stream runs (never done without this flag: else the pilot switches)\n"
    "  --command-timeout S    node commands missing for S s stop the setpoint stream (default 0.5)\n"
    "  --future-tolerance S   a command stamped more than S s ahead is refused (default 0.05)\n"
    "  --trust-arrival-time   judge commands by their arrival only (node on another, unsynchronised clock)\n"
    "  --heartbeat-timeout S  autopilot heartbeat missing for S s: link lost, nothing sent (default 3)\n"
    "  --offboard-after S     setpoints streamed S s before OFFBOARD is requested (default 1)\n"
    "  --request-timeout S    a request unconfirmed for S s is sent again (default 1)\n"
    "  --request-attempts N   attempts before giving up (default 3)\n"
    "  --takeoff-timeout S    the take-off must reach 90 % of ALT within S s (default 30)\n"
    "  --stop-hover S         zero-velocity setpoints at a stop before the hold mode (default 0.5)\n"
    "  --stop-timeout S       the stop ends after S s even unconfirmed (default 3)\n"
    "  --state-source NAME    local (LOCAL_POSITION_NED + ATTITUDE, default) or odometry (ODOMETRY)\n"
    "  --system-id N          own MAVLink system id (default: the autopilot's); --component-id N (default 191)\n"
    "  --target-system N      the autopilot's system id (default 0: the one autopilot heard within --lock-window)\n";

const char* kHelpTail =
    "  --tick-rate HZ         timeouts and requests checked at this rate (default 50)\n"
    "  --duration S           stop after S s (default 0: until a stop signal)\n"
    "  --lcm-url URL          default $LCM_DEFAULT_URL, else liblcm's default\n"
    "  --state-channel CH --command-channel CH --battery-channel CH\n"
    "                         (defaults QUADPATH_STATE, QUADPATH_COMMAND, QUADPATH_BATTERY)\n"
    "  --config FILE          key = value lines with the option names above (flags override)\n"
    "  --stats-json FILE      counters, states and the command-to-setpoint latency as JSON at exit\n"
    "  --quiet, --help, --version\n\n"
    "A stop signal (SIGINT, SIGTERM, ...) while the autopilot flies the setpoints sends zero velocity, then asks\n"
    "PX4 for Hold (AUTO.LOITER); ArduPilot's GUIDED holds position on zero velocity. A second signal exits at once.\n"
    "exit codes: 0 stopped (signal or --duration), 2 bad option, 3 LCM or MAVLink link failure,\n"
    "            4 aborted (a requested step refused, another autopilot, or several answering), 5 ended by a pilot\n"
    "            override\n"
    "stderr carries at most 10 lines a second (after a burst of 20); the lines left out are counted and said.\n";

/// The help text, the defaults of the lock, the bounds and the scheduling printed from their one definition.
std::string help() {
  const BridgePolicyConfig d;
  const SchedulingOptions sd;
  auto n = [](double v) { return format_number(v); };
  std::string h = kHelpHead;
  h += "  --lock-window S        without --target-system: the first autopilot heartbeat (component 1, autopilot type\n"
       "                         not INVALID) is watched S s for others before the bridge locks on it; another one\n"
       "                         within S s aborts (exit 4) (default " + n(d.lock_window) + ")\n"
       "                         After the lock, frames from any other system, component or address are ignored.\n";
  h += "  --max-position M       the autopilot reports |x|, |y| or |z| beyond M m: commands sent as zero (default " +
       n(d.bounds.max_position) + ")\n";
  h += "  --max-speed V          ... a speed beyond V m/s, or a command faster (default " + n(d.bounds.max_speed) + ")\n";
  h += "  --max-yaw-rate W       ... a yaw rate beyond W rad/s, or a command turning faster (default " +
       n(d.bounds.max_yaw_rate) + ")\n";
  h += "  --realtime             SCHED_FIFO (--rt-priority N, default " + std::to_string(sd.rt_priority) +
       ") and mlockall when permitted; --cpu N pins to CPU N\n";
  h += kHelpTail;
  return h;
}

ParseResult parse(int argc, char** argv, BridgeOptions& o) {
  OptionParser p;
  BridgePolicyConfig& c = o.policy;
  auto channel = [&p](const char* name, std::string& field) { p.add_string(name, field, LCM_MAX_CHANNEL_NAME_LENGTH); };
  p.add_string("mavlink", o.mavlink_url, 512);
  p.add_string("lcm-url", o.lcm_url);
  p.add_choice("autopilot", {{"px4", [&c] { c.autopilot = Autopilot::Px4; }},
                             {"ardupilot", [&c] { c.autopilot = Autopilot::ArduPilot; }},
                             {"auto", [&c] { c.autopilot = Autopilot::Unknown; }}});
  p.add_flag("arm", c.arm);
  p.add_number("takeoff", c.takeoff_altitude, {0.0, 100.0, true, false, "m"});
  p.add_flag("offboard", c.offboard);
  p.add_number("command-timeout", c.command_timeout, {0.0, 10.0, true, false, "s"});
  p.add_number("future-tolerance", c.future_tolerance, {0.0, 60.0, false, false, "s"});
  p.add_flag("trust-arrival-time", c.trust_arrival_time);
  p.add_number("heartbeat-timeout", c.heartbeat_timeout, {0.0, 60.0, true, false, "s"});
  p.add_number("offboard-after", c.offboard_after, {0.0, 10.0, false, false, "s"});
  p.add_number("request-timeout", c.request_timeout, {0.0, 60.0, true, false, "s"});
  p.add_int("request-attempts", c.request_attempts, 1, 100);
  p.add_number("takeoff-timeout", c.takeoff_timeout, {0.0, 600.0, true, false, "s"});
  p.add_number("stop-hover", c.stop_hover, {0.0, 10.0, false, false, "s"});
  p.add_number("stop-timeout", c.stop_timeout, {0.0, 60.0, true, false, "s"});
  p.add_choice("state-source", {{"local", [&o] { o.state_source = "local"; }},
                                {"odometry", [&o] { o.state_source = "odometry"; }}});
  p.add_int("system-id", o.system_id, 0, 255);
  p.add_int("component-id", o.component_id, 1, 255);
  p.add_int("target-system", c.target_system, 0, 255);
  p.add_number("lock-window", c.lock_window, {0.0, 10.0, false, false, "s"});
  p.add_number("max-position", c.bounds.max_position, {0.0, 1e12, true, false, "m"});
  p.add_number("max-speed", c.bounds.max_speed, {0.0, 1e6, true, false, "m/s"});
  p.add_number("max-yaw-rate", c.bounds.max_yaw_rate, {0.0, 1e6, true, false, "rad/s"});
  p.add_scheduling(o.scheduling);
  p.add_number("tick-rate", o.tick_rate_hz, {0.0, 1000.0, true, false, "Hz"});
  p.add_number("duration", o.duration_s, {0.0, 1e7, false, false, "s"});
  channel("state-channel", o.state_channel);
  channel("command-channel", o.command_channel);
  channel("battery-channel", o.battery_channel);
  p.add_string("stats-json", o.stats_json);
  p.add_flag("quiet", o.quiet);
  const ParseResult r = p.parse(argc, argv);
  if (r != ParseResult::Run) return r;
  (void)parse_mavlink_url(o.mavlink_url);  // a bad URL is a usage error before anything opens
  if (!o.stats_json.empty()) check_output_path(o.stats_json, "--stats-json");
  BridgePolicy check(o.policy);
  (void)check;
  return r;
}

Autopilot autopilot_of(uint8_t mav_autopilot) noexcept {
  if (mav_autopilot == MAV_AUTOPILOT_PX4) return Autopilot::Px4;
  if (mav_autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA) return Autopilot::ArduPilot;
  return Autopilot::Other;
}

/// A heartbeat from a flight controller (not a GCS, an onboard computer, a camera, ...).
bool is_autopilot_heartbeat(const mavlink_heartbeat_t& hb) noexcept {
  return hb.autopilot != MAV_AUTOPILOT_INVALID && hb.type != MAV_TYPE_GCS && hb.type != MAV_TYPE_ONBOARD_CONTROLLER;
}

RequestKind request_of(uint16_t command) noexcept {
  switch (command) {
    case MAV_CMD_DO_SET_MODE: return RequestKind::SetMode;
    case MAV_CMD_COMPONENT_ARM_DISARM: return RequestKind::Arm;
    case MAV_CMD_NAV_TAKEOFF: return RequestKind::Takeoff;
    default: return RequestKind::None;
  }
}

float nan_f() noexcept { return std::nanf(""); }

class Bridge final : public LoopHandler {
 public:
  Bridge(const BridgeOptions& o, lcm_t* lcm, StopSignals& signals, MavlinkLink& link, bool sched_fifo)
      : o_(o), policy_(o.policy), lcm_(lcm), signals_(signals), link_(link), sched_fifo_(sched_fifo),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / o.tick_rate_hz))),
        heartbeat_every_(std::max<int64_t>(1, std::llround(o.tick_rate_hz))),
        max_ticks_(o.duration_s > 0.0 ? std::llround(o.duration_s * o.tick_rate_hz) : -1),
        target_system_(o.policy.target_system), system_id_(o.system_id), odometry_(o.state_source == "odometry") {
    state_.source = "mavlink";
    state_.source.reserve(64);
    state_buf_.resize(static_cast<std::size_t>(state_.getEncodedSize()) + 128);
    battery_buf_.resize(static_cast<std::size_t>(battery_.getEncodedSize()) + 64);
    std::vector<uint8_t> bytes(static_cast<std::size_t>(incoming_.getEncodedSize()));
    (void)incoming_.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
    (void)check_velocity_command(bytes.data(), bytes.size());  // the guard's sizes exist before the loop
  }

  int run() {
    sub_ = lcm_subscribe(lcm_, o_.command_channel.c_str(), &Bridge::on_command_msg, this);
    if (sub_ == nullptr) {
      std::fprintf(stderr, "quadpath-mavlink: error: cannot subscribe to '%s'\n", o_.command_channel.c_str());
      return 3;
    }
    set_fine_timer_slack();
    start_ns_ = monotonic_ns();
    timer_.start(start_ns_ + period_ns_, period_ns_);
    say();
    stop_signal_ = run_event_loop(lcm_, timer_, signals_, *this);
    if (!policy_.done()) {
      // A stop (signal or --duration): hover, then the hold mode, while the loop goes on; a second signal ends it.
      policy_.request_stop(clocks());
      say();
      stopping_ = true;
      if (!policy_.done()) {
        const int second = run_event_loop(lcm_, timer_, signals_, *this);
        if (second > 0) {
          std::fprintf(stderr, "quadpath-mavlink: second stop signal (%s): exiting at once, state %s\n",
                       stop_name(second), to_string(policy_.state()));
        }
      }
    }
    lcm_unsubscribe(lcm_, sub_);
    report();
    if (policy_.counters().overrides > 0) return 5;
    if (aborted_) return 4;
    return 0;
  }

  int io_fd() const noexcept override { return link_.fd(); }

  void on_io() noexcept override {
    link_.receive([this](const mavlink_message_t& m) { on_frame(m); });
  }

  bool on_tick(const Tick& t) noexcept override {
    ++ticks_;
    overruns_ += t.expirations - 1;
    if (ticks_ % heartbeat_every_ == 1 || heartbeat_every_ == 1) send_heartbeat();
    const BridgeOutput out = policy_.tick(clocks());
    check_lock();  // a lock at the window's end: the ids and the address before anything is sent
    act(out);
    say();
    if (log_limit_.pending() > 0 && log_limit_.allow(monotonic_ns())) {
      std::fprintf(stderr, "quadpath-mavlink: (%lld lines suppressed)\n", static_cast<long long>(log_limit_.take_suppressed()));
    }
    if (policy_.done()) return false;
    // Several autopilots and none chosen: nothing the bridge can do until the user gives --target-system.
    if (policy_.state() == BridgeState::Aborted && policy_.reason() == BridgeReason::SeveralAutopilots) return false;
    if (!stopping_ && max_ticks_ > 0 && ticks_ >= max_ticks_) return false;
    return true;
  }

 private:
  static PolicyTime clocks() noexcept { return {monotonic_ns(), wall_utime()}; }

  /// One stderr line "quadpath-mavlink: ...", within the budget (kLogLinesPerSecond); `always` for the few
  /// lines that end the bridge (they must be seen), which spend the budget all the same.
  __attribute__((format(printf, 3, 4))) void log(bool always, const char* format, ...) noexcept {
    if (!log_limit_.allow(monotonic_ns()) && !always) return;
    const int64_t suppressed = log_limit_.take_suppressed();
    if (suppressed > 0) std::fprintf(stderr, "quadpath-mavlink: (%lld lines suppressed)\n", static_cast<long long>(suppressed));
    std::va_list args;
    va_start(args, format);
    std::fputs("quadpath-mavlink: ", stderr);
    std::vfprintf(stderr, format, args);
    va_end(args);
  }

  /// Prints each change of state, with its reason (and the mode, for a mode change).
  void say() noexcept {
    const BridgeState s = policy_.state();
    const BridgeReason r = policy_.reason();
    if (s == last_state_ && r == last_reason_) return;
    last_state_ = s;
    last_reason_ = r;
    if (s == BridgeState::Aborted) aborted_ = true;
    if (o_.quiet && s != BridgeState::Override && s != BridgeState::Aborted && s != BridgeState::Stale) return;
    const bool final = s == BridgeState::Override || s == BridgeState::Aborted || s == BridgeState::Stopped;
    const double t = static_cast<double>(monotonic_ns() - start_ns_) * 1e-9;
    if (r == BridgeReason::RequestRefused) {
      log(final, "[%.3f s] %s: %s (%s)\n", t, to_string(s), to_string(r), to_string(policy_.failed_request()));
    } else if (r == BridgeReason::SeveralAutopilots) {
      const FrameSource& a = policy_.first_candidate();
      const FrameSource& b = policy_.rival_candidate();
      log(final, "[%.3f s] %s: %s: system %d component %d at %s, then system %d component %d at %s within %s s\n", t,
          to_string(s), to_string(r), a.system_id, a.component_id, link_.address_text(a.address).c_str(), b.system_id,
          b.component_id, link_.address_text(b.address).c_str(), format_number(o_.policy.lock_window).c_str());
    } else if (r == BridgeReason::PilotModeChange || r == BridgeReason::EnteredOffboard || r == BridgeReason::HeartbeatHeard ||
               r == BridgeReason::HoldConfirmed) {
      log(final, "[%.3f s] %s: %s (%s %s, %s)\n", t, to_string(s), to_string(r), to_string(policy_.autopilot()),
          mode_name(policy_.autopilot(), policy_.custom_mode()), policy_.armed() ? "armed" : "disarmed");
    } else {
      log(final, "[%.3f s] %s: %s\n", t, to_string(s), to_string(r));
    }
  }

  /// The link's sender of the frame being received, as the policy knows senders.
  FrameSource source_of(const mavlink_message_t& m) const noexcept { return {m.sysid, m.compid, link_.source_address()}; }

  /// Once the policy locked on the autopilot: its ids are the target of everything sent, its address the peer.
  void check_lock() noexcept {
    if (locked_said_ || !policy_.locked()) return;
    locked_said_ = true;
    const FrameSource& a = policy_.autopilot_source();
    target_system_ = a.system_id;
    target_component_ = a.component_id;
    link_.adopt(a.address);
    const Autopilot kind = policy_.autopilot();
    std::snprintf(source_buf_, sizeof(source_buf_), "mavlink:%s:%d",
                  kind == Autopilot::Px4 ? "px4" : kind == Autopilot::ArduPilot ? "ardupilot" : "other", target_system_);
    state_.source.assign(source_buf_);  // reserved: no allocation
    if (!o_.quiet) {
      log(false, "locked on the autopilot: system %d component %d at %s (frames from any other source ignored)\n",
          a.system_id, a.component_id, link_.address_text(a.address).c_str());
    }
    send_heartbeat();  // the autopilot learns its peer now, not at the next 1 Hz tick
  }

  uint8_t own_system() const noexcept {
    return static_cast<uint8_t>(system_id_ > 0 ? system_id_ : (target_system_ > 0 ? target_system_ : 1));
  }
  uint8_t own_component() const noexcept { return static_cast<uint8_t>(o_.component_id); }

  void send_heartbeat() noexcept {
    // Its system id is the autopilot's: not known before the autopilot's heartbeat, unless given. Only a udpout
    // link speaks first (an autopilot listening on UDP learns its peer from the first packet), as system 1.
    if (target_component_ == 0 && system_id_ == 0 && link_.url().kind != MavlinkUrl::Kind::UdpOut) return;
    mavlink_message_t m;
    mavlink_msg_heartbeat_pack(own_system(), own_component(), &m, MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                               MAV_STATE_ACTIVE);
    (void)link_.send(m);
  }

  void act(const BridgeOutput& out) noexcept {
    if (out.send_setpoint) send_setpoint(out.velocity_body);
    if (out.request != RequestKind::None) send_request(out);
  }

  void send_setpoint(const Vector4d& velocity_flu) noexcept {
    const Vector4d v = frames::body_ned_from_flu(velocity_flu);  // FLU -> FRD (MAV_FRAME_BODY_NED)
    mavlink_message_t m;
    const float n = nan_f();
    mavlink_msg_set_position_target_local_ned_pack(
        own_system(), own_component(), &m, boot_ms(), static_cast<uint8_t>(target_system_),
        static_cast<uint8_t>(target_component_), MAV_FRAME_BODY_NED, kVelocityYawRateMask, n, n, n,
        static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]), n, n, n, n,
        static_cast<float>(v[3]));
    (void)link_.send(m);
  }

  void send_request(const BridgeOutput& out) noexcept {
    mavlink_message_t m;
    const float n = nan_f();
    float p[7] = {0, 0, 0, 0, 0, 0, 0};
    uint16_t command = 0;
    switch (out.request) {
      case RequestKind::SetMode:
        command = MAV_CMD_DO_SET_MODE;
        p[0] = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if (policy_.autopilot() == Autopilot::Px4) {
          p[1] = static_cast<float>(px4::main_mode(out.custom_mode));
          p[2] = static_cast<float>(px4::sub_mode(out.custom_mode));
        } else {
          p[1] = static_cast<float>(out.custom_mode);
        }
        break;
      case RequestKind::Arm:
        command = MAV_CMD_COMPONENT_ARM_DISARM;
        p[0] = 1.0f;
        break;
      case RequestKind::Takeoff:
        command = MAV_CMD_NAV_TAKEOFF;
        p[3] = n;  // yaw: keep
        p[4] = n;  // latitude, longitude: here
        p[5] = n;
        // PX4: param 7 is the altitude above mean sea level; ArduPilot (GUIDED): above home.
        if (policy_.autopilot() == Autopilot::Px4) {
          p[6] = have_amsl_ ? static_cast<float>(amsl_m_ + out.climb) : n;
          if (!have_amsl_) {
            log(false, "warning: no GLOBAL_POSITION_INT yet: PX4 takes off to its MIS_TAKEOFF_ALT, not %.2f m\n", out.climb);
          }
        } else {
          p[6] = static_cast<float>(out.climb);
        }
        break;
      case RequestKind::None: return;
    }
    mavlink_msg_command_long_pack(own_system(), own_component(), &m, static_cast<uint8_t>(target_system_),
                                  static_cast<uint8_t>(target_component_), command,
                                  static_cast<uint8_t>(out.attempt > 0 ? out.attempt - 1 : 0), p[0], p[1], p[2], p[3],
                                  p[4], p[5], p[6]);
    (void)link_.send(m);
    if (!o_.quiet) {
      const double t = static_cast<double>(monotonic_ns() - start_ns_) * 1e-9;
      if (out.request == RequestKind::SetMode) {
        log(false, "[%.3f s] requesting %s (attempt %d)\n", t, mode_name(policy_.autopilot(), out.custom_mode), out.attempt);
      } else {
        log(false, "[%.3f s] requesting %s (attempt %d)\n", t, to_string(out.request), out.attempt);
      }
    }
  }

  uint32_t boot_ms() const noexcept { return static_cast<uint32_t>((monotonic_ns() - start_ns_) / 1000000); }

  /// True for a frame of the autopilot locked on (its system, component and address); else ignored, counted.
  bool from_target(const mavlink_message_t& m) noexcept { return policy_.from_autopilot(source_of(m)); }

  void on_frame(const mavlink_message_t& m) noexcept {
    const PolicyTime now = clocks();
    switch (m.msgid) {
      case MAVLINK_MSG_ID_HEARTBEAT: {
        mavlink_heartbeat_t hb;
        mavlink_msg_heartbeat_decode(&m, &hb);
        if (!is_autopilot_heartbeat(hb)) return;
        const FrameSource from = source_of(m);
        const SourceVerdict v = policy_.on_heartbeat(
            {autopilot_of(hb.autopilot), hb.custom_mode, (hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED) != 0}, from, now);
        check_lock();
        if (v == SourceVerdict::Foreign && policy_.locked() && !foreign_said_ && !o_.quiet) {
          foreign_said_ = true;  // the first one said; all counted (heartbeats_foreign)
          log(false, "ignoring the heartbeat of system %d component %d at %s: not the autopilot locked on\n",
              from.system_id, from.component_id, link_.address_text(from.address).c_str());
        }
        say();
        return;
      }
      case MAVLINK_MSG_ID_COMMAND_ACK: {
        if (!from_target(m)) return;
        mavlink_command_ack_t a;
        mavlink_msg_command_ack_decode(&m, &a);
        // Acks for another sender (a GCS) are not ours; target 0 (an old autopilot) is taken as ours.
        if ((a.target_system != 0 && a.target_system != own_system()) ||
            (a.target_component != 0 && a.target_component != own_component())) {
          return;
        }
        if (a.result == MAV_RESULT_IN_PROGRESS) return;
        const RequestKind k = request_of(a.command);
        if (k == RequestKind::None) return;
        // Said once per refused attempt: acks of nothing pending, or repeated, write nothing.
        if (policy_.on_ack(k, a.result == MAV_RESULT_ACCEPTED, now) && a.result != MAV_RESULT_ACCEPTED && !o_.quiet) {
          log(false, "the autopilot refused %s (MAV_RESULT %d)\n", to_string(k), a.result);
        }
        return;
      }
      case MAVLINK_MSG_ID_ATTITUDE:
        if (!from_target(m)) return;
        mavlink_msg_attitude_decode(&m, &attitude_);
        have_attitude_ = true;
        return;
      case MAVLINK_MSG_ID_LOCAL_POSITION_NED: {
        if (!from_target(m) || odometry_) return;
        if (!have_attitude_) {
          ++states_skipped_;  // no yaw yet: no state
          return;
        }
        mavlink_local_position_ned_t p;
        mavlink_msg_local_position_ned_decode(&m, &p);
        const Vector3d rpy_ned(attitude_.roll, attitude_.pitch, attitude_.yaw);
        publish_state(Vector3d(p.x, p.y, p.z), Vector3d(p.vx, p.vy, p.vz), rpy_ned,
                      Vector3d(attitude_.rollspeed, attitude_.pitchspeed, attitude_.yawspeed), now);
        return;
      }
      case MAVLINK_MSG_ID_ODOMETRY: {
        if (!from_target(m) || !odometry_) return;
        mavlink_odometry_t od;
        mavlink_msg_odometry_decode(&m, &od);
        if (od.frame_id != MAV_FRAME_LOCAL_NED && od.frame_id != MAV_FRAME_LOCAL_FRD) {
          ++states_skipped_;
          return;
        }
        const Vector3d rpy_ned = frames::euler_from_quaternion(od.q[0], od.q[1], od.q[2], od.q[3]);
        Vector3d v(od.vx, od.vy, od.vz);
        if (od.child_frame_id == MAV_FRAME_BODY_FRD) {
          // Velocity in the body (FRD): into NED by the attitude's rotation.
          const Eigen::Quaterniond q(od.q[0], od.q[1], od.q[2], od.q[3]);
          v = q.normalized() * v;
        }
        publish_state(Vector3d(od.x, od.y, od.z), v, rpy_ned, Vector3d(od.rollspeed, od.pitchspeed, od.yawspeed), now);
        return;
      }
      case MAVLINK_MSG_ID_GLOBAL_POSITION_INT: {
        if (!from_target(m)) return;
        amsl_m_ = static_cast<double>(mavlink_msg_global_position_int_get_alt(&m)) * 1e-3;
        have_amsl_ = true;
        return;
      }
      case MAVLINK_MSG_ID_BATTERY_STATUS: {
        if (!from_target(m)) return;
        mavlink_battery_status_t b;
        mavlink_msg_battery_status_decode(&m, &b);
        if (b.id != 0) return;  // the first battery
        double mv = 0.0;
        bool any = false;
        for (int i = 0; i < 10; ++i) {
          const uint16_t cell = b.voltages[i];  // packed struct: by value
          if (cell != UINT16_MAX) {
            mv += cell;
            any = true;
          }
        }
        for (int i = 0; i < 4; ++i) mv += b.voltages_ext[i];  // 0: not supported
        battery_status_ns_ = now.monotonic_ns;
        publish_battery(any ? mv * 1e-3 : std::nan(""), b.current_battery >= 0 ? b.current_battery * 1e-2 : std::nan(""),
                        b.battery_remaining >= 0 ? b.battery_remaining : std::nan(""),
                        b.energy_consumed >= 0 ? b.energy_consumed * 100.0 / 3600.0 : std::nan(""),
                        b.current_consumed >= 0 ? static_cast<double>(b.current_consumed) : std::nan(""));
        return;
      }
      case MAVLINK_MSG_ID_SYS_STATUS: {
        if (!from_target(m)) return;
        // Only without BATTERY_STATUS (the richer one) in the last 5 s.
        if (battery_status_ns_ != 0 && now.monotonic_ns - battery_status_ns_ < 5000000000LL) return;
        mavlink_sys_status_t s;
        mavlink_msg_sys_status_decode(&m, &s);
        publish_battery(s.voltage_battery != UINT16_MAX ? s.voltage_battery * 1e-3 : std::nan(""),
                        s.current_battery >= 0 ? s.current_battery * 1e-2 : std::nan(""),
                        s.battery_remaining >= 0 ? s.battery_remaining : std::nan(""), std::nan(""), std::nan(""));
        return;
      }
      default: return;
    }
  }

  /// vehicle_state_t in quadpath's frames from NED position and velocity, the FRD body's Euler angles in NED
  /// and its body rates (rad/s about its own x, y, z).
  void publish_state(const Vector3d& p_ned, const Vector3d& v_ned, const Vector3d& rpy_ned, const Vector3d& rates_frd,
                     const PolicyTime& now) noexcept {
    const Vector3d p = frames::enu_from_ned(p_ned);
    const Vector3d rpy = frames::attitude_enu_from_ned(rpy_ned);
    const Vector3d v_body = frames::yaw_frame_from_world(frames::enu_from_ned(v_ned), rpy.z());
    const double yaw_rate = frames::yaw_rate_flip(frames::euler_yaw_rate(rpy_ned.x(), rpy_ned.y(), rates_frd.y(), rates_frd.z()));
    const bool finite = p.allFinite() && rpy.allFinite() && v_body.allFinite() && std::isfinite(yaw_rate);
    if (!finite) {
      ++states_nonfinite_;  // published as it is: the node hovers on a NaN state and counts it
    }
    // Beyond the bounds (or not finite): published as it is (the node refuses it and hovers), and the bridge
    // itself sends the node's commands as zero velocity until a state within arrives.
    const bool within = policy_.on_vehicle_state(p, v_body, yaw_rate, now);
    if (within == implausible_said_ && !o_.quiet) {
      log(false, within ? "the autopilot's state is within the bounds again: commands flow\n"
                        : "the autopilot's state is beyond the bounds (--max-position, --max-speed, --max-yaw-rate) or "
                          "not finite: commands sent as zero velocity\n");
    }
    implausible_said_ = !within;
    state_.utime = now.wall_us;  // the arrival on this machine's wall clock (see cpp/apps/README.md)
    state_.seq = state_seq_++;
    for (int i = 0; i < 3; ++i) {
      state_.position[i] = p(i);
      state_.velocity_body[i] = v_body(i);
      state_.attitude[i] = rpy(i);
    }
    state_.yaw = rpy.z();
    state_.yaw_rate = yaw_rate;
    const int len = state_.encode(state_buf_.data(), 0, static_cast<int>(state_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.state_channel.c_str(), state_buf_.data(), static_cast<unsigned>(len));
    if (std::isfinite(p.z())) policy_.on_altitude(p.z(), now);
  }

  void publish_battery(double voltage, double current, double soc, double energy_wh, double charge_mah) noexcept {
    battery_.utime = wall_utime();
    battery_.voltage = voltage;
    battery_.current = current;
    battery_.soc = soc;
    battery_.power = voltage * current;
    battery_.energy_wh = energy_wh;
    battery_.charge_mah = charge_mah;
    const int len = battery_.encode(battery_buf_.data(), 0, static_cast<int>(battery_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.battery_channel.c_str(), battery_buf_.data(), static_cast<unsigned>(len));
    ++batteries_published_;
  }

  static void on_command_msg(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    static_cast<Bridge*>(user)->handle_command(rbuf->data, rbuf->data_size);
  }

  void handle_command(const void* data, std::size_t size) noexcept {
    const PolicyTime now = clocks();
    if (check_velocity_command(data, size) != WireCheck::Ok || incoming_.decode(data, 0, static_cast<int>(size)) < 0) {
      policy_.on_undecodable_command();
      return;
    }
    NodeCommand c;
    c.stamp_us = incoming_.utime;
    c.seq = incoming_.seq;
    c.velocity_body = Vector4d(incoming_.velocity_body[0], incoming_.velocity_body[1], incoming_.velocity_body[2],
                               incoming_.velocity_body[3]);
    c.hover = incoming_.status == CommandMsg::STATUS_INVALID_STATE || incoming_.status == CommandMsg::STATUS_STALE_STATE ||
              incoming_.status == CommandMsg::STATUS_NO_STATE || incoming_.status == CommandMsg::STATUS_STOPPING;
    const BridgeOutput out = policy_.on_command(c, now);
    act(out);
    if (out.send_setpoint) latency_.add(static_cast<double>(monotonic_ns() - now.monotonic_ns) * 1e-3);
    say();
  }

  void report() const {
    const BridgeCounters& c = policy_.counters();
    const MavlinkLinkCounters& l = link_.counters();
    std::printf(
        "quadpath-mavlink: %s (%s), autopilot %s in %s (%s)\n"
        "  commands: %lld received, %lld sent as setpoints (%lld hover as zero, %lld non-finite as zero), %lld not sent,"
        " %lld refused (old, future or replayed), %lld undecodable\n"
        "  setpoints sent %lld, requests %lld (%lld refused), stale episodes %lld, heartbeat losses %lld, overrides %lld\n"
        "  command to setpoint: p50 %.1f us, p99 %.1f us, max %.1f us\n"
        "  MAVLink: %lld frames in (%lld bad), %lld sent (%lld failed); %lld states, %lld battery messages published\n"
        "  foreign: %lld heartbeats, %lld frames ignored (not the autopilot locked on); %lld states beyond the bounds,"
        " %lld commands sent as zero for them; %lld stderr lines suppressed; scheduling %s\n",
        to_string(policy_.state()), to_string(policy_.reason()), to_string(policy_.autopilot()),
        mode_name(policy_.autopilot(), policy_.custom_mode()), policy_.armed() ? "armed" : "disarmed",
        static_cast<long long>(c.commands_received), static_cast<long long>(c.commands_forwarded),
        static_cast<long long>(c.commands_hover), static_cast<long long>(c.commands_nonfinite),
        static_cast<long long>(c.commands_dropped), static_cast<long long>(c.commands_refused),
        static_cast<long long>(c.commands_undecodable), static_cast<long long>(c.setpoints_sent),
        static_cast<long long>(c.requests_sent), static_cast<long long>(c.requests_refused),
        static_cast<long long>(c.stale_episodes), static_cast<long long>(c.link_losses), static_cast<long long>(c.overrides),
        latency_.percentile(0.5), latency_.percentile(0.99), latency_.max(), static_cast<long long>(l.frames),
        static_cast<long long>(l.bad_frames), static_cast<long long>(l.sent), static_cast<long long>(l.send_errors),
        static_cast<long long>(state_seq_), static_cast<long long>(batteries_published_),
        static_cast<long long>(c.heartbeats_foreign), static_cast<long long>(c.frames_foreign),
        static_cast<long long>(c.states_implausible), static_cast<long long>(c.commands_implausible),
        static_cast<long long>(log_limit_.suppressed_total()), sched_fifo_ ? "SCHED_FIFO" : "normal");
    std::fflush(stdout);
    if (o_.stats_json.empty()) return;
    JsonWriter js;
    js.field("state", to_string(policy_.state()))
        .field("reason", to_string(policy_.reason()))
        .field("autopilot", to_string(policy_.autopilot()))
        .field("mode", mode_name(policy_.autopilot(), policy_.custom_mode()))
        .field("armed", policy_.armed())
        .field("handshake_done", policy_.handshake_done())
        .field("stopped_by", stop_name(stop_signal_))
        .field("mavlink_url", link_.url().text())
        .field("target_system", target_system_)
        .field("target_component", target_component_)
        .field("locked", policy_.locked())
        .field("autopilot_address", policy_.locked() ? link_.address_text(policy_.autopilot_source().address) : std::string())
        .field("sched_fifo", sched_fifo_);
    js.begin("counters")
        .field("heartbeats", c.heartbeats)
        .field("commands_received", c.commands_received)
        .field("commands_undecodable", c.commands_undecodable)
        .field("commands_refused", c.commands_refused)
        .field("commands_nonfinite", c.commands_nonfinite)
        .field("commands_hover", c.commands_hover)
        .field("commands_forwarded", c.commands_forwarded)
        .field("commands_dropped", c.commands_dropped)
        .field("setpoints_sent", c.setpoints_sent)
        .field("requests_sent", c.requests_sent)
        .field("requests_refused", c.requests_refused)
        .field("stale_episodes", c.stale_episodes)
        .field("link_losses", c.link_losses)
        .field("overrides", c.overrides)
        .field("states_published", state_seq_)
        .field("states_skipped", states_skipped_)
        .field("states_nonfinite", states_nonfinite_)
        .field("batteries_published", batteries_published_)
        .field("overruns", overruns_)
        .field("heartbeats_foreign", c.heartbeats_foreign)
        .field("frames_foreign", c.frames_foreign)
        .field("states_implausible", c.states_implausible)
        .field("commands_implausible", c.commands_implausible)
        .field("stderr_lines_suppressed", log_limit_.suppressed_total())
        .end();
    js.begin("mavlink")
        .field("reads", l.reads)
        .field("bytes", l.bytes)
        .field("frames", l.frames)
        .field("bad_frames", l.bad_frames)
        .field("sent", l.sent)
        .field("send_errors", l.send_errors)
        .end();
    write_summary(js, "command_to_setpoint_us", latency_);
    const std::string error = write_output_file(o_.stats_json, js.str());
    if (!error.empty()) std::fprintf(stderr, "quadpath-mavlink: warning: cannot write '%s': %s\n", o_.stats_json.c_str(), error.c_str());
  }

  const BridgeOptions& o_;
  BridgePolicy policy_;
  lcm_t* lcm_;
  StopSignals& signals_;
  MavlinkLink& link_;
  bool sched_fifo_;
  LineRateLimit log_limit_{kLogLinesPerSecond, kLogBurst};
  bool locked_said_{false};
  bool foreign_said_{false};
  bool implausible_said_{false};
  DeadlineTimer timer_;
  lcm_subscription_t* sub_{nullptr};
  int64_t period_ns_;
  int64_t heartbeat_every_;
  int64_t max_ticks_;
  int64_t ticks_{0};
  int64_t overruns_{0};
  int64_t start_ns_{0};
  int target_system_;
  int target_component_{0};
  int system_id_;
  bool odometry_;
  bool stopping_{false};
  bool aborted_{false};
  int stop_signal_{0};
  BridgeState last_state_{BridgeState::Stopped};
  BridgeReason last_reason_{BridgeReason::None};

  mavlink_attitude_t attitude_{};
  bool have_attitude_{false};
  double amsl_m_{0.0};
  bool have_amsl_{false};
  int64_t battery_status_ns_{0};
  char source_buf_[48]{};

  CommandMsg incoming_{};
  quadpath_msgs::vehicle_state_t state_{};
  quadpath_msgs::battery_state_t battery_{};
  std::vector<uint8_t> state_buf_;
  std::vector<uint8_t> battery_buf_;
  int64_t state_seq_{0};
  int64_t states_skipped_{0};
  int64_t states_nonfinite_{0};
  int64_t batteries_published_{0};
  DurationHistogram latency_;
};

}  // namespace

int main(int argc, char** argv) {
  std::optional<StopSignals> signals = block_stop_signals("quadpath-mavlink");
  if (!signals) return 3;
  BridgeOptions o;
  try {
    if (print_help_or_version(parse(argc, argv, o), help(), "quadpath-mavlink " QUADPATH_VERSION)) return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-mavlink: error: %s\n", e.what());
    return 2;
  }
  std::optional<MavlinkLink> link;
  try {
    link.emplace(parse_mavlink_url(o.mavlink_url));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-mavlink: error: %s\n", e.what());
    return 3;
  }
  // Scheduling before liblcm starts its receive thread, which then inherits it (as quadpath-node does).
  const bool sched_fifo = apply_scheduling("quadpath-mavlink", o.scheduling);
  const std::string url = resolve_lcm_url(o.lcm_url);
  lcm_t* lcm = open_lcm(url, "quadpath-mavlink");
  if (lcm == nullptr) return 3;
  int code = 0;
  try {
    Bridge bridge(o, lcm, *signals, *link, sched_fifo);
    if (!o.quiet) {
      std::fprintf(stderr, "quadpath-mavlink: MAVLink %s, autopilot %s%s%s%s; LCM %s ('%s' -> setpoints, states -> '%s')\n",
                   link->url().text().c_str(), to_string(o.policy.autopilot), o.policy.arm ? ", --arm" : "",
                   o.policy.takeoff_altitude > 0 ? ", --takeoff" : "", o.policy.offboard ? ", --offboard" : "",
                   url_text(url), o.command_channel.c_str(), o.state_channel.c_str());
    }
    code = bridge.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-mavlink: error: %s\n", e.what());
    code = 3;
  }
  lcm_destroy(lcm);
  return code;
}
