// quadpath-sim-vehicle --mavlink: the simulator's vehicle (quadpath::SimulatedVehicle, its public API) behind the
// autopilot side of MAVLink 2, PX4 style, so quadpath-mavlink, MAVSDK or QGroundControl can be tested against
// it on one machine. What it imitates (PX4 v1.14-v1.16 defaults, cited in cpp/apps/README.md):
//   - HEARTBEAT at 1 Hz with PX4's custom modes (main mode << 16 | sub mode << 24), MAV_AUTOPILOT_PX4;
//   - COMMAND_LONG: arm/disarm (400), set mode (176), take-off (22, param 7 AMSL, NaN: MIS_TAKEOFF_ALT 2.5 m),
//     land (21), request message (512), message interval (511), autopilot capabilities (520), each answered
//     by COMMAND_ACK to its sender; anything else is MAV_RESULT_UNSUPPORTED;
//   - OFFBOARD only while setpoints arrive (the last one younger than COM_OF_LOSS_T, 1.0 s), else refused;
//     in OFFBOARD, no setpoint for COM_OF_LOSS_T -> Hold (AUTO.LOITER), told in a STATUSTEXT;
//   - SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED (velocity taken in the heading frame, FRD, as ArduPilot
//     reads it, and yaw rate) and
//     MAV_FRAME_LOCAL_NED (velocity or position), converted into quadpath's frames (quadpath/core/frames.hpp);
//   - telemetry at PX4's onboard-link rates: ATTITUDE 100 Hz (the tick), LOCAL_POSITION_NED and ODOMETRY 30 Hz,
//     GLOBAL_POSITION_INT 50 Hz, SYS_STATUS and EXTENDED_SYS_STATE 5 Hz, BATTERY_STATUS and HOME_POSITION 0.5 Hz;
//   - Hold, Position and the other manual modes hold the position (sticks centred); AUTO.TAKEOFF climbs at
//     MPC_TKO_SPEED 1.5 m/s (slowing over the last metre) then holds; AUTO.LAND descends at MPC_LAND_SPEED 0.7 m/s and disarms 2 s after
//     touch-down (COM_DISARM_LAND); armed on the ground without a take-off for 10 s disarms (COM_DISARM_PRFLT).
#include "sim_vehicle/sim_mavlink.hpp"

#include <sys/epoll.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <cstring>
#include <memory>

#include <Eigen/Geometry>

#include "common/app_util.hpp"
#include "common/files.hpp"
#include "common/json_writer.hpp"
#include "common/mavlink_link.hpp"
#include "quadpath/core/frames.hpp"
#include "quadpath/policy/bridge_policy.hpp"

namespace quadpath::apps {
namespace {

constexpr uint8_t kComponent = MAV_COMP_ID_AUTOPILOT1;
constexpr double kTakeoffSpeed = 1.5;         // MPC_TKO_SPEED [m/s]
constexpr double kLandSpeed = 0.7;            // MPC_LAND_SPEED [m/s]
constexpr double kDisarmAfterLanding = 2.0;   // COM_DISARM_LAND [s]
constexpr double kDisarmPreflight = 10.0;     // COM_DISARM_PRFLT [s]
constexpr double kHoldGain = 1.0;             // position hold: velocity per metre of error [1/s] (estimate)
constexpr double kHoldSpeed = 1.0;            // position hold: speed limit [m/s] (estimate)
constexpr double kYawGain = 1.0;              // yaw hold [1/s] (estimate)
// PX4 SITL's default home (PX4_HOME_LAT/LON/ALT).
constexpr double kHomeLat = 47.397742, kHomeLon = 8.545594, kHomeAmsl = 488.0;
constexpr double kEarthRadius = 6378137.0;
constexpr double kPi = 3.14159265358979323846;

const uint32_t kModeLoiter = px4::custom_mode(px4::kMainAuto, px4::kAutoLoiter);
const uint32_t kModeTakeoff = px4::custom_mode(px4::kMainAuto, px4::kAutoTakeoff);
const uint32_t kModeLand = px4::custom_mode(px4::kMainAuto, px4::kAutoLand);
const uint32_t kModeOffboard = px4::custom_mode(px4::kMainOffboard);

/// One telemetry stream: a message id at a rate.
struct Stream {
  uint32_t msgid;
  double hz;
  int64_t next_ns{0};
};

enum class SetpointKind : uint8_t { None, VelocityBody, VelocityWorld, Position };

Vector3d clamp_norm(const Vector3d& v, double max) {
  const double n = v.norm();
  return n > max ? Vector3d(v * (max / n)) : v;
}

class SimAutopilot final : public LoopHandler {
 public:
  SimAutopilot(const SimMavlinkOptions& o, const SimulatedVehicleConfig& config, StopSignals& signals)
      : o_(o), sim_(config), signals_(signals),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / o.rate_hz))),
        substeps_(std::max(1, static_cast<int>(std::lround(o.physics_rate_hz / o.rate_hz)))),
        max_ticks_(o.duration_s > 0.0 ? std::llround(o.duration_s * o.rate_hz) : -1),
        loss_ns_(std::llround(o.offboard_loss_timeout_s * 1e9)),
        sysid_(static_cast<uint8_t>(o.system_id)) {
    for (const auto& u : o.urls) links_.push_back(std::make_unique<MavlinkLink>(parse_mavlink_url(u)));
    epoll_ = epoll_create1(EPOLL_CLOEXEC);
    for (std::size_t i = 0; i < links_.size(); ++i) {
      epoll_event ev{};
      ev.events = EPOLLIN;
      ev.data.u64 = i;
      epoll_ctl(epoll_, EPOLL_CTL_ADD, links_[i]->fd(), &ev);
    }
    sim_.reset(o.start);
    airborne_ = o.start.z() > 0.0;
    armed_ = airborne_;  // airborne at start: a pilot took off and switched to Hold
    landed_ = !airborne_;
    mode_ = kModeLoiter;
    hold_ = o.start;
    streams_ = {{MAVLINK_MSG_ID_ATTITUDE, o.rate_hz},         {MAVLINK_MSG_ID_LOCAL_POSITION_NED, 30.0},
                {MAVLINK_MSG_ID_ODOMETRY, 30.0},              {MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 50.0},
                {MAVLINK_MSG_ID_SYS_STATUS, 5.0},             {MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5.0},
                {MAVLINK_MSG_ID_BATTERY_STATUS, 0.5},         {MAVLINK_MSG_ID_HOME_POSITION, 0.5},
                {MAVLINK_MSG_ID_HEARTBEAT, 1.0}};
  }
  ~SimAutopilot() override {
    if (epoll_ >= 0) close(epoll_);
  }

  int run() {
    set_fine_timer_slack();
    start_ns_ = monotonic_ns();
    for (auto& s : streams_) s.next_ns = start_ns_;
    timer_.start(start_ns_ + period_ns_, period_ns_);
    stop_signal_ = run_event_loop(nullptr, timer_, signals_, *this);
    report();
    return 0;
  }

  int io_fd() const noexcept override { return epoll_; }

  void on_io() noexcept override {
    epoll_event ev[8];
    const int n = epoll_wait(epoll_, ev, 8, 0);
    for (int i = 0; i < n; ++i) {
      const std::size_t k = static_cast<std::size_t>(ev[i].data.u64);
      links_[k]->receive([this, k](const mavlink_message_t& m) { on_frame(k, m); });
    }
  }

  bool on_tick(const Tick& t) noexcept override {
    for (int64_t k = 0; k < t.expirations && (max_ticks_ < 0 || ticks_ < max_ticks_); ++k) tick();
    overruns_ += t.expirations - 1;
    send_streams();
    return !(max_ticks_ > 0 && ticks_ >= max_ticks_);
  }

 private:
  // ---- the autopilot's behaviour ----

  Vector4d pose() const {
    const VehicleState& v = sim_.vehicle().state();
    return {v.position_world.x(), v.position_world.y(), v.position_world.z(), v.yaw};
  }

  /// Body (yaw-frame) velocity command that flies to `target` [x, y, z, psi].
  Vector4d hold_command(const Vector4d& target) const {
    const Vector4d p = pose();
    const Vector3d v_world = clamp_norm(kHoldGain * (target.head<3>() - p.head<3>()), kHoldSpeed);
    const Vector3d v = frames::yaw_frame_from_world(v_world, p[3]);
    return {v.x(), v.y(), v.z(), kYawGain * wrap_angle(target[3] - p[3])};
  }

  void set_mode(uint32_t m) {
    if (m == mode_) return;
    const bool hold_type = m == kModeLoiter || px4::main_mode(m) == px4::kMainPosctl ||
                           px4::main_mode(m) == px4::kMainAltctl || px4::main_mode(m) == px4::kMainManual ||
                           px4::main_mode(m) == px4::kMainStabilized || px4::main_mode(m) == px4::kMainAcro;
    if (hold_type) hold_ = pose();
    if (m == kModeOffboard) ++offboard_entries_;
    mode_ = m;
    ++mode_changes_;
  }

  void disarm(const char* why) {
    armed_ = false;
    ++disarms_;
    statustext(MAV_SEVERITY_INFO, why);
  }

  void tick() noexcept {
    const int64_t now = monotonic_ns();
    const double dt_tick = 1.0 / o_.rate_hz;
    if (mode_ == kModeOffboard && now - last_setpoint_ns_ > loss_ns_) {
      ++offboard_losses_;
      set_mode(kModeLoiter);
      statustext(MAV_SEVERITY_WARNING, "Failsafe activated: no offboard signal, Hold");
    }
    if (armed_ && landed_ && !airborne_ && mode_ != kModeTakeoff && now - armed_ns_ > std::llround(kDisarmPreflight * 1e9)) {
      disarm("Disarmed: no take-off within COM_DISARM_PRFLT");
    }
    if (armed_ && landed_ && mode_ == kModeLand) {
      if (landed_ns_ == 0) landed_ns_ = now;
      if (now - landed_ns_ > std::llround(kDisarmAfterLanding * 1e9)) disarm("Landing detected, disarmed");
    } else {
      landed_ns_ = 0;
    }
    Vector4d u = Vector4d::Zero();
    const Vector4d p = pose();
    if (mode_ == kModeOffboard) {
      switch (setpoint_kind_) {
        case SetpointKind::VelocityBody: u = setpoint_; break;
        case SetpointKind::VelocityWorld: {
          const Vector3d v = frames::yaw_frame_from_world(setpoint_.head<3>(), p[3]);
          u << v, setpoint_[3];
          if (std::isfinite(setpoint_yaw_)) u[3] = kYawGain * wrap_angle(setpoint_yaw_ - p[3]);
          break;
        }
        case SetpointKind::Position: u = hold_command(setpoint_); break;
        case SetpointKind::None: u = hold_command(hold_); break;
      }
    } else if (mode_ == kModeTakeoff) {
      u = hold_command(Vector4d(hold_[0], hold_[1], p[2], hold_[3]));
      // MPC_TKO_SPEED, slowing down over the last metre (PX4 ramps its take-off too; the ramp is an estimate)
      u[2] = std::clamp(kHoldGain * (takeoff_target_ - p[2]), 0.1, kTakeoffSpeed);
      if (p[2] >= takeoff_target_ - 0.05) {
        set_mode(kModeLoiter);
        hold_ = Vector4d(p[0], p[1], takeoff_target_, p[3]);
      }
    } else if (mode_ == kModeLand) {
      u = hold_command(Vector4d(hold_[0], hold_[1], p[2], hold_[3]));
      u[2] = -kLandSpeed;
    } else {
      u = hold_command(hold_);
    }
    if (!u.allFinite()) u.setZero();
    // Motors off (disarmed) or idling on the ground: nothing moves, nothing is drawn from the battery.
    const bool idle = !armed_ || (landed_ && u[2] <= 0.0);
    if (!idle) {
      sim_.set_velocity_command(u, dt_tick);
      const double dt = dt_tick / substeps_;
      for (int i = 0; i < substeps_; ++i) (void)sim_.step(dt);
      landed_ = sim_.vehicle().state().on_ground;
      if (!landed_) airborne_ = true;
    }
    if (idle && !armed_) airborne_ = false;
    ++ticks_;
  }

  // ---- MAVLink in ----

  void on_frame(std::size_t link, const mavlink_message_t& m) noexcept {
    ++frames_in_;
    switch (m.msgid) {
      case MAVLINK_MSG_ID_COMMAND_LONG: {
        mavlink_command_long_t c;
        mavlink_msg_command_long_decode(&m, &c);
        if ((c.target_system != 0 && c.target_system != sysid_) || (c.target_component != 0 && c.target_component != kComponent)) return;
        ++commands_in_;
        const uint8_t result = handle_command(link, c);
        mavlink_message_t a;
        mavlink_msg_command_ack_pack(sysid_, kComponent, &a, c.command, result, 0, 0, m.sysid, m.compid);
        links_[link]->send(a);
        if (result == MAV_RESULT_ACCEPTED) after_ack(link, c);
        return;
      }
      case MAVLINK_MSG_ID_COMMAND_INT: {
        mavlink_command_int_t c;
        mavlink_msg_command_int_decode(&m, &c);
        if ((c.target_system != 0 && c.target_system != sysid_)) return;
        mavlink_message_t a;
        mavlink_msg_command_ack_pack(sysid_, kComponent, &a, c.command, MAV_RESULT_UNSUPPORTED, 0, 0, m.sysid, m.compid);
        links_[link]->send(a);
        return;
      }
      case MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: {
        mavlink_set_position_target_local_ned_t s;
        mavlink_msg_set_position_target_local_ned_decode(&m, &s);
        if (s.target_system != 0 && s.target_system != sysid_) return;
        on_setpoint(s);
        return;
      }
      case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t r;
        mavlink_msg_param_request_read_decode(&m, &r);
        if (r.target_system != sysid_) return;
        for (int i = 0; i < kParams; ++i) {
          if (r.param_index == i || (r.param_index < 0 && std::strncmp(r.param_id, param_name(i), 16) == 0)) {
            send_param(link, i);
          }
        }
        return;
      }
      case MAVLINK_MSG_ID_PARAM_REQUEST_LIST: {
        if (mavlink_msg_param_request_list_get_target_system(&m) != sysid_) return;
        for (int i = 0; i < kParams; ++i) send_param(link, i);
        return;
      }
      case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t s;
        mavlink_msg_param_set_decode(&m, &s);
        if (s.target_system != sysid_) return;
        for (int i = 0; i < kParams; ++i) {
          if (std::strncmp(s.param_id, param_name(i), 16) == 0 && std::isfinite(s.param_value)) {
            set_param(i, s.param_value);
            send_param(link, i);
          }
        }
        return;
      }
      case MAVLINK_MSG_ID_TIMESYNC: {
        mavlink_timesync_t t;
        mavlink_msg_timesync_decode(&m, &t);
        if (t.tc1 != 0) return;
        mavlink_timesync_t r{};
        r.tc1 = monotonic_ns() - start_ns_;
        r.ts1 = t.ts1;
        mavlink_message_t out;
        mavlink_msg_timesync_encode(sysid_, kComponent, &out, &r);
        links_[link]->send(out);
        return;
      }
      default: return;
    }
  }

  void on_setpoint(const mavlink_set_position_target_local_ned_t& s) noexcept {
    const uint16_t mask = s.type_mask;
    const bool pos = (mask & 0x7) != 0x7;
    const bool vel = (mask & 0x38) != 0x38;
    const bool yaw_rate = (mask & POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE) == 0;
    const bool yaw = (mask & POSITION_TARGET_TYPEMASK_YAW_IGNORE) == 0;
    const float rate = yaw_rate && std::isfinite(s.yaw_rate) ? s.yaw_rate : 0.0f;
    ++setpoints_in_;
    last_frame_ = s.coordinate_frame;
    last_mask_ = mask;
    if (s.coordinate_frame == MAV_FRAME_BODY_NED && vel && !pos) {
      setpoint_kind_ = SetpointKind::VelocityBody;
      setpoint_ = frames::flu_from_body_ned(Vector4d(s.vx, s.vy, s.vz, rate));  // FRD heading frame -> FLU
      ++setpoints_body_;
    } else if (s.coordinate_frame == MAV_FRAME_LOCAL_NED && vel && !pos) {
      setpoint_kind_ = SetpointKind::VelocityWorld;
      const Vector3d v = frames::enu_from_ned(Vector3d(s.vx, s.vy, s.vz));
      setpoint_ << v, frames::yaw_rate_flip(rate);
      setpoint_yaw_ = yaw && std::isfinite(s.yaw) ? frames::yaw_enu_from_ned(s.yaw) : std::nan("");
      ++setpoints_local_;
    } else if (s.coordinate_frame == MAV_FRAME_LOCAL_NED && pos) {
      setpoint_kind_ = SetpointKind::Position;
      const Vector3d p = frames::enu_from_ned(Vector3d(s.x, s.y, s.z));
      setpoint_ << p, (yaw && std::isfinite(s.yaw) ? frames::yaw_enu_from_ned(s.yaw) : pose()[3]);
      ++setpoints_local_;
    } else {
      ++setpoints_unsupported_;
      return;  // not an offboard signal PX4 would take
    }
    if (!setpoint_.allFinite()) {
      ++setpoints_unsupported_;
      setpoint_kind_ = SetpointKind::None;
      return;
    }
    last_setpoint_ns_ = monotonic_ns();
  }

  uint8_t handle_command(std::size_t, const mavlink_command_long_t& c) noexcept {
    const int64_t now = monotonic_ns();
    switch (c.command) {
      case MAV_CMD_COMPONENT_ARM_DISARM:
        if (c.param1 > 0.5f) {
          if (armed_) return MAV_RESULT_ACCEPTED;
          if (!landed_) return MAV_RESULT_TEMPORARILY_REJECTED;
          armed_ = true;
          armed_ns_ = now;
          ++arms_;
          return MAV_RESULT_ACCEPTED;
        }
        if (!armed_) return MAV_RESULT_ACCEPTED;
        if (!landed_ && std::lround(c.param2) != 21196) return MAV_RESULT_TEMPORARILY_REJECTED;  // not in the air
        disarm("Disarmed by command");
        return MAV_RESULT_ACCEPTED;
      case MAV_CMD_DO_SET_MODE: {
        if ((static_cast<int>(c.param1) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) == 0) return MAV_RESULT_UNSUPPORTED;
        const uint32_t main = static_cast<uint32_t>(std::lround(c.param2));
        const uint32_t sub = static_cast<uint32_t>(std::lround(c.param3));
        const uint32_t m = px4::custom_mode(main, main == px4::kMainAuto ? sub : 0);
        if (main == px4::kMainOffboard) {
          if (last_setpoint_ns_ == 0 || now - last_setpoint_ns_ > loss_ns_) {
            ++offboard_refusals_;
            statustext(MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available");
            return MAV_RESULT_TEMPORARILY_REJECTED;
          }
        } else if (main == px4::kMainAuto) {
          if (sub == px4::kAutoTakeoff) {
            if (!armed_ || !landed_) return MAV_RESULT_TEMPORARILY_REJECTED;
            takeoff_target_ = pose()[2] + params_[0];
            hold_ = pose();
          } else if (sub == px4::kAutoLand) {
            hold_ = pose();
          } else if (sub != px4::kAutoLoiter) {
            return MAV_RESULT_TEMPORARILY_REJECTED;  // no mission, no return here
          }
        } else if (main < px4::kMainManual || main > px4::kMainStabilized) {
          return MAV_RESULT_UNSUPPORTED;
        }
        set_mode(m);
        return MAV_RESULT_ACCEPTED;
      }
      case MAV_CMD_NAV_TAKEOFF: {
        if (!armed_ || !landed_) return MAV_RESULT_TEMPORARILY_REJECTED;
        const double target_amsl = std::isfinite(c.param7) ? c.param7 : kHomeAmsl + params_[0];
        takeoff_target_ = target_amsl - kHomeAmsl;
        if (!(takeoff_target_ > 0.0 && takeoff_target_ < 1000.0)) return MAV_RESULT_DENIED;
        hold_ = pose();
        ++takeoffs_;
        set_mode(kModeTakeoff);
        return MAV_RESULT_ACCEPTED;
      }
      case MAV_CMD_NAV_LAND:
        if (!armed_) return MAV_RESULT_TEMPORARILY_REJECTED;
        hold_ = pose();
        set_mode(kModeLand);
        return MAV_RESULT_ACCEPTED;
      case MAV_CMD_REQUEST_MESSAGE: {
        const uint32_t id = static_cast<uint32_t>(std::lround(c.param1));
        if (id == MAVLINK_MSG_ID_AUTOPILOT_VERSION || id == MAVLINK_MSG_ID_HOME_POSITION || stream(id) != nullptr) {
          return MAV_RESULT_ACCEPTED;  // sent right after the ack
        }
        return MAV_RESULT_UNSUPPORTED;
      }
      case MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: return MAV_RESULT_ACCEPTED;
      case MAV_CMD_SET_MESSAGE_INTERVAL: {
        Stream* s = stream(static_cast<uint32_t>(std::lround(c.param1)));
        if (s == nullptr || s->msgid == MAVLINK_MSG_ID_HEARTBEAT) return MAV_RESULT_UNSUPPORTED;
        if (c.param2 < 0.0f) {
          s->hz = 0.0;
        } else if (c.param2 > 0.0f) {
          s->hz = std::min(o_.rate_hz, 1e6 / c.param2);  // never faster than the tick
        }
        return MAV_RESULT_ACCEPTED;
      }
      default: return MAV_RESULT_UNSUPPORTED;
    }
  }

  void after_ack(std::size_t link, const mavlink_command_long_t& c) noexcept {
    if (c.command == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES) {
      send_message(link, MAVLINK_MSG_ID_AUTOPILOT_VERSION);
    } else if (c.command == MAV_CMD_REQUEST_MESSAGE) {
      send_message(link, static_cast<uint32_t>(std::lround(c.param1)));
    }
  }

  Stream* stream(uint32_t id) noexcept {
    for (auto& s : streams_) {
      if (s.msgid == id) return &s;
    }
    return nullptr;
  }

  // ---- parameters (the two that matter here) ----
  static constexpr int kParams = 2;
  static const char* param_name(int i) { return i == 0 ? "MIS_TAKEOFF_ALT" : "COM_OF_LOSS_T"; }
  void set_param(int i, float v) {
    params_[i] = v;
    if (i == 1 && v > 0.0f) loss_ns_ = std::llround(v * 1e9);
  }
  void send_param(std::size_t link, int i) noexcept {
    mavlink_param_value_t p{};
    p.param_value = params_[i];
    p.param_count = kParams;
    p.param_index = static_cast<uint16_t>(i);
    std::memcpy(p.param_id, param_name(i), std::min(std::strlen(param_name(i)), sizeof(p.param_id)));
    p.param_type = MAV_PARAM_TYPE_REAL32;
    mavlink_message_t m;
    mavlink_msg_param_value_encode(sysid_, kComponent, &m, &p);
    links_[link]->send(m);
  }

  // ---- MAVLink out ----

  void broadcast(const mavlink_message_t& m) noexcept {
    for (auto& l : links_) (void)l->send(m);
  }

  void statustext(uint8_t severity, const char* text) noexcept {
    mavlink_statustext_t s{};
    s.severity = severity;
    std::memcpy(s.text, text, std::min(std::strlen(text), sizeof(s.text)));  // MAVLink: NUL only when shorter
    mavlink_message_t m;
    mavlink_msg_statustext_encode(sysid_, kComponent, &m, &s);
    broadcast(m);
    if (!o_.quiet) std::fprintf(stderr, "quadpath-sim-vehicle: %s\n", text);
  }

  void send_heartbeat() noexcept {
    uint8_t base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if (armed_) base |= MAV_MODE_FLAG_SAFETY_ARMED;
    if (px4::main_mode(mode_) == px4::kMainAuto || mode_ == kModeOffboard) {
      base |= MAV_MODE_FLAG_GUIDED_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED;
      if (mode_ != kModeOffboard) base |= MAV_MODE_FLAG_AUTO_ENABLED;
    } else {
      base |= MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED;
    }
    mavlink_message_t m;
    mavlink_msg_heartbeat_pack(sysid_, kComponent, &m, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, base, mode_,
                               armed_ ? MAV_STATE_ACTIVE : MAV_STATE_STANDBY);
    broadcast(m);
  }

  uint32_t boot_ms() const noexcept { return static_cast<uint32_t>((monotonic_ns() - start_ns_) / 1000000); }

  /// Euler angles of the FRD body in NED, and its body rates from the Euler rates (finite differences).
  void attitude_ned(Vector3d& rpy, Vector3d& pqr) noexcept {
    const VehicleState& v = sim_.vehicle().state();
    rpy = frames::attitude_ned_from_enu(Vector3d(v.roll, v.pitch, v.yaw));
    const double dt = 1.0 / o_.rate_hz;
    const double droll = have_prev_ ? (rpy.x() - prev_rpy_.x()) / dt : 0.0;
    const double dpitch = have_prev_ ? (rpy.y() - prev_rpy_.y()) / dt : 0.0;
    const double dyaw = frames::yaw_rate_flip(v.yaw_rate);  // psi' in NED
    const double sr = std::sin(rpy.x()), cr = std::cos(rpy.x()), sp = std::sin(rpy.y()), cp = std::cos(rpy.y());
    pqr = Vector3d(droll - dyaw * sp, dpitch * cr + dyaw * cp * sr, -dpitch * sr + dyaw * cp * cr);
  }

  void send_message(std::size_t link_or_all, uint32_t id) noexcept {
    const bool all = link_or_all == links_.size();
    mavlink_message_t m;
    const VehicleState& v = sim_.vehicle().state();
    const Vector3d p_ned = frames::ned_from_enu(v.position_world);
    const Vector3d v_ned = frames::ned_from_enu(v.velocity_world);
    switch (id) {
      case MAVLINK_MSG_ID_HEARTBEAT: send_heartbeat(); return;
      case MAVLINK_MSG_ID_ATTITUDE: {
        Vector3d rpy, pqr;
        attitude_ned(rpy, pqr);
        prev_rpy_ = rpy;
        have_prev_ = true;
        mavlink_msg_attitude_pack(sysid_, kComponent, &m, boot_ms(), static_cast<float>(rpy.x()), static_cast<float>(rpy.y()),
                                  static_cast<float>(rpy.z()), static_cast<float>(pqr.x()), static_cast<float>(pqr.y()),
                                  static_cast<float>(pqr.z()));
        break;
      }
      case MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        mavlink_msg_local_position_ned_pack(sysid_, kComponent, &m, boot_ms(), static_cast<float>(p_ned.x()),
                                            static_cast<float>(p_ned.y()), static_cast<float>(p_ned.z()),
                                            static_cast<float>(v_ned.x()), static_cast<float>(v_ned.y()),
                                            static_cast<float>(v_ned.z()));
        break;
      case MAVLINK_MSG_ID_ODOMETRY: {
        const Vector3d rpy = frames::attitude_ned_from_enu(Vector3d(v.roll, v.pitch, v.yaw));
        const Eigen::Quaterniond q = Eigen::AngleAxisd(rpy.z(), Vector3d::UnitZ()) *
                                     Eigen::AngleAxisd(rpy.y(), Vector3d::UnitY()) * Eigen::AngleAxisd(rpy.x(), Vector3d::UnitX());
        const Vector3d v_frd = q.conjugate() * v_ned;
        mavlink_odometry_t od{};
        od.time_usec = static_cast<uint64_t>((monotonic_ns() - start_ns_) / 1000);
        od.frame_id = MAV_FRAME_LOCAL_NED;
        od.child_frame_id = MAV_FRAME_BODY_FRD;
        od.x = static_cast<float>(p_ned.x());
        od.y = static_cast<float>(p_ned.y());
        od.z = static_cast<float>(p_ned.z());
        od.q[0] = static_cast<float>(q.w());
        od.q[1] = static_cast<float>(q.x());
        od.q[2] = static_cast<float>(q.y());
        od.q[3] = static_cast<float>(q.z());
        od.vx = static_cast<float>(v_frd.x());
        od.vy = static_cast<float>(v_frd.y());
        od.vz = static_cast<float>(v_frd.z());
        Vector3d r, pqr;
        attitude_ned(r, pqr);
        od.rollspeed = static_cast<float>(pqr.x());
        od.pitchspeed = static_cast<float>(pqr.y());
        od.yawspeed = static_cast<float>(pqr.z());
        od.pose_covariance[0] = std::nanf("");
        od.velocity_covariance[0] = std::nanf("");
        mavlink_msg_odometry_encode(sysid_, kComponent, &m, &od);
        break;
      }
      case MAVLINK_MSG_ID_GLOBAL_POSITION_INT: {
        mavlink_global_position_int_t g{};
        g.time_boot_ms = boot_ms();
        g.lat = static_cast<int32_t>(std::llround((kHomeLat + p_ned.x() / kEarthRadius * 180.0 / kPi) * 1e7));
        g.lon = static_cast<int32_t>(std::llround(
            (kHomeLon + p_ned.y() / (kEarthRadius * std::cos(kHomeLat * kPi / 180.0)) * 180.0 / kPi) * 1e7));
        g.alt = static_cast<int32_t>(std::llround((kHomeAmsl - p_ned.z()) * 1e3));
        g.relative_alt = static_cast<int32_t>(std::llround(-p_ned.z() * 1e3));
        g.vx = static_cast<int16_t>(std::lround(v_ned.x() * 100));
        g.vy = static_cast<int16_t>(std::lround(v_ned.y() * 100));
        g.vz = static_cast<int16_t>(std::lround(v_ned.z() * 100));
        double hdg = frames::yaw_ned_from_enu(v.yaw) * 180.0 / kPi;
        if (hdg < 0) hdg += 360.0;
        g.hdg = static_cast<uint16_t>(std::lround(hdg * 100) % 36000);
        mavlink_msg_global_position_int_encode(sysid_, kComponent, &m, &g);
        break;
      }
      case MAVLINK_MSG_ID_HOME_POSITION: {
        mavlink_home_position_t h{};
        h.latitude = static_cast<int32_t>(std::llround(kHomeLat * 1e7));
        h.longitude = static_cast<int32_t>(std::llround(kHomeLon * 1e7));
        h.altitude = static_cast<int32_t>(std::llround(kHomeAmsl * 1e3));
        h.q[0] = 1.0f;
        mavlink_msg_home_position_encode(sysid_, kComponent, &m, &h);
        break;
      }
      case MAVLINK_MSG_ID_SYS_STATUS: {
        const BatteryState& b = sim_.battery().state();
        mavlink_sys_status_t s{};
        s.voltage_battery = static_cast<uint16_t>(std::lround(b.voltage * 1e3));
        s.current_battery = static_cast<int16_t>(std::lround(b.current * 1e2));
        s.battery_remaining = static_cast<int8_t>(std::lround(b.soc * 100));
        mavlink_msg_sys_status_encode(sysid_, kComponent, &m, &s);
        break;
      }
      case MAVLINK_MSG_ID_BATTERY_STATUS: {
        const BatteryState& b = sim_.battery().state();
        mavlink_battery_status_t s{};
        for (int i = 0; i < 10; ++i) s.voltages[i] = UINT16_MAX;  // packed struct: by index
        s.voltages[0] = static_cast<uint16_t>(std::lround(b.voltage * 1e3));  // the pack (cells not measured)
        s.current_battery = static_cast<int16_t>(std::lround(b.current * 1e2));
        s.current_consumed = static_cast<int32_t>(std::lround(b.consumed_charge));
        s.energy_consumed = static_cast<int32_t>(std::lround(b.consumed_energy * 36.0));  // Wh -> hJ
        s.battery_remaining = static_cast<int8_t>(std::lround(b.soc * 100));
        s.temperature = INT16_MAX;
        s.battery_function = MAV_BATTERY_FUNCTION_ALL;
        s.type = MAV_BATTERY_TYPE_LIPO;
        s.charge_state = MAV_BATTERY_CHARGE_STATE_OK;
        mavlink_msg_battery_status_encode(sysid_, kComponent, &m, &s);
        break;
      }
      case MAVLINK_MSG_ID_EXTENDED_SYS_STATE: {
        uint8_t landed = MAV_LANDED_STATE_IN_AIR;
        if (landed_) landed = MAV_LANDED_STATE_ON_GROUND;
        else if (mode_ == kModeTakeoff) landed = MAV_LANDED_STATE_TAKEOFF;
        else if (mode_ == kModeLand) landed = MAV_LANDED_STATE_LANDING;
        mavlink_msg_extended_sys_state_pack(sysid_, kComponent, &m, MAV_VTOL_STATE_UNDEFINED, landed);
        break;
      }
      case MAVLINK_MSG_ID_AUTOPILOT_VERSION: {
        mavlink_autopilot_version_t a{};
        a.capabilities = MAV_PROTOCOL_CAPABILITY_MAVLINK2 | MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED |
                         MAV_PROTOCOL_CAPABILITY_COMMAND_INT | MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT;
        a.flight_sw_version = (1u << 24) | (15u << 16) | (0u << 8) | 255u;  // reported as PX4 v1.15.0 (release)
        a.uid = 1;
        mavlink_msg_autopilot_version_encode(sysid_, kComponent, &m, &a);
        break;
      }
      default: return;
    }
    if (all) {
      broadcast(m);
    } else {
      links_[link_or_all]->send(m);
    }
  }

  void send_streams() noexcept {
    const int64_t now = monotonic_ns();
    for (auto& s : streams_) {
      if (s.hz <= 0.0 || now < s.next_ns) continue;
      send_message(links_.size(), s.msgid);
      const int64_t interval = std::llround(1e9 / s.hz);
      s.next_ns += interval;
      if (s.next_ns < now) s.next_ns = now + interval;  // far behind (a stall): no burst
    }
  }

  void report() const {
    const VehicleState& v = sim_.vehicle().state();
    const BatteryState& b = sim_.battery().state();
    int64_t bad = 0, frames_ok = 0;
    for (const auto& l : links_) {
      bad += l->counters().bad_frames;
      frames_ok += l->counters().frames;
    }
    std::printf(
        "quadpath-sim-vehicle (MAVLink, PX4 style): %lld ticks (%.1f s), mode %s, %s; %lld setpoints (%lld body, "
        "%lld local, %lld unsupported), %lld commands, %lld offboard entries, %lld refused, %lld offboard losses; "
        "%lld frames in, %lld bad\n  final position %.3f %.3f %.3f m, battery SOC %.2f %%, %.3f Wh\n",
        static_cast<long long>(ticks_), static_cast<double>(ticks_) / o_.rate_hz, mode_name(Autopilot::Px4, mode_),
        armed_ ? "armed" : "disarmed", static_cast<long long>(setpoints_in_), static_cast<long long>(setpoints_body_),
        static_cast<long long>(setpoints_local_), static_cast<long long>(setpoints_unsupported_),
        static_cast<long long>(commands_in_), static_cast<long long>(offboard_entries_),
        static_cast<long long>(offboard_refusals_), static_cast<long long>(offboard_losses_),
        static_cast<long long>(frames_ok), static_cast<long long>(bad), v.position_world.x(), v.position_world.y(),
        v.position_world.z(), b.soc * 100.0, b.consumed_energy);
    std::fflush(stdout);
    if (o_.stats_json.empty()) return;
    JsonWriter js;
    js.field("ticks", ticks_)
        .field("simulated_s", static_cast<double>(ticks_) / o_.rate_hz)
        .field("mode", mode_name(Autopilot::Px4, mode_))
        .field("armed", armed_)
        .field("landed", landed_)
        .field("setpoints", setpoints_in_)
        .field("setpoints_body_ned", setpoints_body_)
        .field("setpoints_local_ned", setpoints_local_)
        .field("setpoints_unsupported", setpoints_unsupported_)
        .field("last_setpoint_frame", static_cast<int64_t>(last_frame_))
        .field("last_setpoint_type_mask", static_cast<int64_t>(last_mask_))
        .field("commands", commands_in_)
        .field("arms", arms_)
        .field("disarms", disarms_)
        .field("takeoffs", takeoffs_)
        .field("mode_changes", mode_changes_)
        .field("offboard_entries", offboard_entries_)
        .field("offboard_refusals", offboard_refusals_)
        .field("offboard_losses", offboard_losses_)
        .field("frames_in", frames_ok)
        .field("bad_frames", bad)
        .field("overruns", overruns_)
        .field("stopped_by", stop_name(stop_signal_))
        .field("x", v.position_world.x())
        .field("y", v.position_world.y())
        .field("z", v.position_world.z())
        .field("soc_percent", b.soc * 100.0)
        .field("energy_wh", b.consumed_energy);
    const std::string error = write_output_file(o_.stats_json, js.str());
    if (!error.empty()) std::fprintf(stderr, "quadpath-sim-vehicle: warning: cannot write '%s': %s\n", o_.stats_json.c_str(), error.c_str());
  }

  const SimMavlinkOptions& o_;
  SimulatedVehicle sim_;
  StopSignals& signals_;
  std::vector<std::unique_ptr<MavlinkLink>> links_;
  int epoll_{-1};
  DeadlineTimer timer_;
  int64_t period_ns_;
  int substeps_;
  int64_t max_ticks_;
  int64_t loss_ns_;
  uint8_t sysid_;
  int64_t start_ns_{0};
  int stop_signal_{0};
  std::vector<Stream> streams_;

  uint32_t mode_{0};
  bool armed_{false};
  bool landed_{true};
  bool airborne_{false};
  int64_t armed_ns_{0};
  int64_t landed_ns_{0};
  Vector4d hold_{Vector4d::Zero()};
  double takeoff_target_{0.0};
  float params_[kParams]{2.5f, 1.0f};  // MIS_TAKEOFF_ALT [m], COM_OF_LOSS_T [s]
  SetpointKind setpoint_kind_{SetpointKind::None};
  Vector4d setpoint_{Vector4d::Zero()};
  double setpoint_yaw_{std::nan("")};
  int64_t last_setpoint_ns_{0};
  uint8_t last_frame_{0};
  uint16_t last_mask_{0};
  Vector3d prev_rpy_{Vector3d::Zero()};
  bool have_prev_{false};

  int64_t ticks_{0}, overruns_{0}, frames_in_{0}, commands_in_{0}, setpoints_in_{0}, setpoints_body_{0},
      setpoints_local_{0}, setpoints_unsupported_{0}, arms_{0}, disarms_{0}, takeoffs_{0}, mode_changes_{0},
      offboard_entries_{0}, offboard_refusals_{0}, offboard_losses_{0};
};

}  // namespace

int run_sim_mavlink(const SimMavlinkOptions& o, const SimulatedVehicleConfig& config, StopSignals& signals) {
  std::unique_ptr<SimAutopilot> ap;
  try {
    ap = std::make_unique<SimAutopilot>(o, config, signals);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-sim-vehicle: error: %s\n", e.what());
    return 3;
  }
  if (!o.quiet) {
    std::string urls;
    for (const auto& u : o.urls) urls += (urls.empty() ? "" : ", ") + u;
    std::fprintf(stderr, "quadpath-sim-vehicle: MAVLink autopilot (PX4 style, system %d) on %s at (%.2f, %.2f, %.2f) m, %s\n",
                 o.system_id, urls.c_str(), o.start(0), o.start(1), o.start(2),
                 o.start(2) > 0 ? "airborne, armed, in Hold" : "on the ground, disarmed");
  }
  return ap->run();
}

}  // namespace quadpath::apps
