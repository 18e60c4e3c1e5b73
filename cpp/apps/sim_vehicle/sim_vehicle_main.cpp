// quadpath-sim-vehicle: the simulator's vehicle in real time over LCM, so quadpath-node can be flown end to
// end on one machine exactly as onboard. Subscribes to velocity_command_t; every tick (--rate) it runs the
// adaptation stage of Section V / Fig. 4 on the newest command, integrates the vehicle dynamics, power model
// and LiPo battery (quadpath::SimulatedVehicle) at --physics-rate, and publishes vehicle_state_t, stamped with
// this machine's wall clock (utime), as quadpath-node expects; at --battery-rate it publishes battery_state_t.
// Ticks run on absolute CLOCK_MONOTONIC deadlines (event_loop.hpp).
#include <lcm/lcm.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "common/app_util.hpp"
#include "common/event_loop.hpp"
#include "common/files.hpp"
#include "common/json_writer.hpp"
#include "common/mavlink_link.hpp"
#include "common/msg_guard.hpp"
#include "common/options.hpp"
#include "quadpath/models/model_spec.hpp"
#include "quadpath/sim/simulator.hpp"
#include "sim_vehicle/sim_mavlink.hpp"
#include "quadpath_msgs/battery_state_t.hpp"
#include "quadpath_msgs/channels.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace {

using namespace quadpath;
using namespace quadpath::apps;

struct SimOptions {
  std::string lcm_url;
  double rate_hz{100.0};           // state publication and adaptation-stage rate [Hz]
  double physics_rate_hz{1000.0};  // dynamics, power and battery integration rate [Hz]
  double battery_rate_hz{10.0};    // battery_state_t rate [Hz]
  double command_timeout_s{0.5};   // no command for this long -> the vehicle holds a hover on its own [s]
  double duration_s{0.0};          // 0 = until a stop signal [s]
  Vector4d start{0.0, 0.0, 1.0, 0.0};  // x, y, z [m], yaw [rad], hovering
  std::string vehicle{"ardrone2"};
  std::string battery{kDefaultBatterySpec};
  double noise{0.0};               // velocity-sensor noise std [m/s]
  int seed{1};
  Vector3d wind{Vector3d::Zero()};
  std::string state_channel{quadpath_msgs::channels::kState};
  std::string command_channel{quadpath_msgs::channels::kCommand};
  std::string battery_channel{quadpath_msgs::channels::kBattery};
  std::string stats_json;
  bool quiet{false};
  std::vector<std::string> mavlink_urls;  // --mavlink URL (repeatable): the PX4-style MAVLink autopilot instead of LCM
  int system_id{1};
  double offboard_loss_timeout_s{1.0};
};

const char* kHelp =
    "usage: quadpath-sim-vehicle [options]\n"
    "The simulator's vehicle (dynamics + Fig. 4 adaptation + power + LiPo battery) in real time over LCM.\n\n"
    "  --rate HZ             state publication / adaptation rate (default 100)\n"
    "  --physics-rate HZ     dynamics integration rate, a multiple of --rate (default 1000)\n"
    "  --battery-rate HZ     battery_state_t rate (default 10)\n"
    "  --start X,Y,Z,YAW     initial hover pose [m, m, m, rad] (default 0,0,1,0)\n"
    "  --vehicle SPEC        vehicle: a preset and/or FIELD=VALUE items, e.g. mass=1.5,max_thrust=30\n"
    "                        (default ardrone2; presets ardrone2, ardrone2_identified, ardrone2_tum; fields of\n"
    "                        VehicleParams; see quadpath/models/model_spec.hpp),\n"
    "                        or @FILE with one item per line\n"
    "  --battery SPEC        battery: a preset, NsCAPACITY (4s5000) and/or FIELD=VALUE items\n"
    "                        (default ardrone2_3s1050), or @FILE\n"
    "  --noise STD           velocity-sensor noise [m/s] (default 0); --seed N\n"
    "  --wind WX,WY,WZ       constant wind [m/s] (default 0,0,0)\n"
    "  --command-timeout S   no command for S seconds -> hold a hover (default 0.5)\n"
    "  --duration S          stop after S seconds (default 0: until a stop signal)\n"
    "  --lcm-url URL         default $LCM_DEFAULT_URL, else liblcm's default\n"
    "  --state-channel CH --command-channel CH --battery-channel CH\n"
    "                        (defaults QUADPATH_STATE, QUADPATH_COMMAND, QUADPATH_BATTERY)\n"
    "  --config FILE         key = value lines with the option names above (flags override)\n"
    "  --stats-json FILE     counters and the final battery state as JSON at exit\n"
    "  --mavlink URL         speak MAVLink 2 as a PX4-style autopilot on this link instead of LCM (repeatable:\n"
    "                        telemetry on every link, commands from any): udpout:HOST:PORT, udp:HOST:PORT,\n"
    "                        serial:DEVICE:BAUD. --start with z > 0 starts airborne, armed, in Hold; z = 0 landed.\n"
    "  --system-id N         its MAVLink system id (default 1)\n"
    "  --offboard-loss-timeout S  OFFBOARD without setpoints for S s -> Hold (PX4 COM_OF_LOSS_T, default 1)\n"
    "  --quiet, --help, --version\n\n"
    "A command datagram whose size is not velocity_command_t's, or with NaN/inf, is rejected (counted).\n"
    "exit codes: 0 stopped by a signal or --duration, 2 bad option, 3 LCM failure\n";

ParseResult parse(int argc, char** argv, SimOptions& o) {
  OptionParser p;
  constexpr Range kRate{0.0, 5000.0, true, false, "Hz"};
  auto channel = [&p](const char* name, std::string& field) { p.add_string(name, field, LCM_MAX_CHANNEL_NAME_LENGTH); };
  p.add_string("lcm-url", o.lcm_url);
  p.add_number("rate", o.rate_hz, kRate);
  p.add_number("physics-rate", o.physics_rate_hz, {0.0, 1e6, true, false, "Hz"});
  p.add_number("battery-rate", o.battery_rate_hz, kRate);
  p.add_number("command-timeout", o.command_timeout_s, {0.0, 60.0, true, false, "s"});
  p.add_number("duration", o.duration_s, {0.0, 1e7, false, false, "s"});
  p.add_list("start", 4, {-1e6, 1e6}, [&o](const std::vector<double>& v) { o.start << v[0], v[1], v[2], v[3]; });
  p.add_string("vehicle", o.vehicle, 1024);
  p.add_string("battery", o.battery, 1024);
  p.add_number("noise", o.noise, {0.0, 100.0, false, false, "m/s"});
  p.add_int("seed", o.seed, 0, 2147483647L);
  p.add_list("wind", 3, {-100.0, 100.0, false, false, "m/s"}, [&o](const std::vector<double>& v) { o.wind << v[0], v[1], v[2]; });
  channel("state-channel", o.state_channel);
  channel("command-channel", o.command_channel);
  channel("battery-channel", o.battery_channel);
  p.add_string("stats-json", o.stats_json);
  p.add_flag("quiet", o.quiet);
  p.add_value("mavlink", [&o](const std::string& v) {
    (void)parse_mavlink_url(v);
    if (o.mavlink_urls.size() >= 8) throw UsageError("--mavlink: at most 8 links");
    o.mavlink_urls.push_back(v);
  });
  p.add_int("system-id", o.system_id, 1, 255);
  p.add_number("offboard-loss-timeout", o.offboard_loss_timeout_s, {0.0, 60.0, true, false, "s"});
  const ParseResult r = p.parse(argc, argv);
  if (r != ParseResult::Run) return r;
  if (!(o.physics_rate_hz >= o.rate_hz)) throw UsageError("--physics-rate must be >= --rate, got " + format_number(o.physics_rate_hz));
  if (!(o.battery_rate_hz <= o.rate_hz)) throw UsageError("--battery-rate must be in (0, rate] Hz");
  if (!o.stats_json.empty()) check_output_path(o.stats_json, "--stats-json");
  return r;
}

class SimVehicleLoop final : public LoopHandler {
 public:
  SimVehicleLoop(const SimOptions& o, const SimulatedVehicleConfig& config, lcm_t* lcm, StopSignals& signals)
      : o_(o), sim_(config), lcm_(lcm), signals_(signals),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / o.rate_hz))),
        substeps_(std::max(1, static_cast<int>(std::lround(o.physics_rate_hz / o.rate_hz)))),
        battery_every_(std::max<int64_t>(1, std::llround(o.rate_hz / o.battery_rate_hz))),
        command_timeout_ns_(std::llround(o.command_timeout_s * 1e9)),
        max_ticks_(o.duration_s > 0.0 ? std::llround(o.duration_s * o.rate_hz) : -1) {
    sim_.reset(o.start);
    state_.source = "quadpath-sim-vehicle";
    state_buf_.resize(static_cast<std::size_t>(state_.getEncodedSize()) + 64);
    battery_buf_.resize(static_cast<std::size_t>(battery_.getEncodedSize()) + 64);
  }

  int run() {
    lcm_subscription_t* sub = lcm_subscribe(lcm_, o_.command_channel.c_str(), &SimVehicleLoop::on_command, this);
    if (sub == nullptr) {
      std::fprintf(stderr, "quadpath-sim-vehicle: error: cannot subscribe to '%s'\n", o_.command_channel.c_str());
      return 3;
    }
    set_fine_timer_slack();
    timer_.start(monotonic_ns() + period_ns_, period_ns_);
    publish_state();  // the vehicle exists from the start
    (void)run_event_loop(lcm_, timer_, signals_, *this);
    lcm_unsubscribe(lcm_, sub);
    report();
    return 0;
  }

  bool on_tick(const Tick& t) noexcept override {
    // A late tick integrates every missed period, so simulated time keeps pace with the wall clock (never
    // past --duration: a late last wake-up does not add ticks beyond it).
    for (int64_t k = 0; k < t.expirations && (max_ticks_ < 0 || ticks_ < max_ticks_); ++k) tick();
    overruns_ += t.expirations - 1;
    publish_state();
    if (ticks_ % battery_every_ == 0) publish_battery();
    return !(max_ticks_ > 0 && ticks_ >= max_ticks_);
  }

 private:
  static void on_command(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* self = static_cast<SimVehicleLoop*>(user);
    ++self->commands_received_;
    bool ok = check_velocity_command(rbuf->data, rbuf->data_size) == WireCheck::Ok &&
              self->incoming_.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) >= 0;
    for (int i = 0; ok && i < 4; ++i) ok = std::isfinite(self->incoming_.velocity_body[i]);
    if (!ok) {
      ++self->commands_rejected_;
      return;
    }
    for (int i = 0; i < 4; ++i) self->command_(i) = self->incoming_.velocity_body[i];
    self->last_command_ns_ = monotonic_ns();
    self->have_command_ = true;
  }

  void tick() noexcept {
    const double dt_tick = 1.0 / o_.rate_hz;
    const double dt = dt_tick / substeps_;
    const bool fresh = have_command_ && monotonic_ns() - last_command_ns_ <= command_timeout_ns_;
    if (!fresh) ++hold_ticks_;
    sim_.set_velocity_command(fresh ? command_ : Vector4d::Zero(), dt_tick);
    for (int i = 0; i < substeps_; ++i) {
      const SimulatedVehicleStatus s = sim_.step(dt);
      if (s.battery == BatteryStatus::Overload) ++overload_steps_;
    }
    ++ticks_;
  }

  void publish_state() noexcept {
    const VehicleState& v = sim_.vehicle().state();
    const Vector4d& u = sim_.vehicle().measured_velocity_body();
    state_.utime = wall_utime();
    state_.seq = seq_++;
    for (int i = 0; i < 3; ++i) {
      state_.position[i] = v.position_world(i);
      state_.velocity_body[i] = u(i);
    }
    state_.yaw = v.yaw;
    state_.yaw_rate = u(3);
    state_.attitude[0] = v.roll;
    state_.attitude[1] = v.pitch;
    state_.attitude[2] = v.yaw;
    const int len = state_.encode(state_buf_.data(), 0, static_cast<int>(state_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.state_channel.c_str(), state_buf_.data(), static_cast<unsigned>(len));
  }

  void publish_battery() noexcept {
    const BatteryState& b = sim_.battery().state();
    battery_.utime = wall_utime();
    battery_.voltage = b.voltage;
    battery_.current = b.current;
    battery_.soc = b.soc * 100.0;
    battery_.power = sim_.power();
    battery_.energy_wh = b.consumed_energy;
    battery_.charge_mah = b.consumed_charge;
    const int len = battery_.encode(battery_buf_.data(), 0, static_cast<int>(battery_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.battery_channel.c_str(), battery_buf_.data(), static_cast<unsigned>(len));
  }

  void report() const {
    const BatteryState& b = sim_.battery().state();
    const VehicleState& v = sim_.vehicle().state();
    std::printf(
        "quadpath-sim-vehicle: %lld ticks (%.1f s simulated), %lld commands received (%lld rejected), %lld ticks holding "
        "hover without a fresh command, %lld overruns\n"
        "  final position %.3f %.3f %.3f m, battery SOC %.2f %%, %.3f Wh, %.1f mAh drawn\n",
        static_cast<long long>(ticks_), static_cast<double>(ticks_) / o_.rate_hz, static_cast<long long>(commands_received_),
        static_cast<long long>(commands_rejected_), static_cast<long long>(hold_ticks_), static_cast<long long>(overruns_),
        v.position_world.x(), v.position_world.y(), v.position_world.z(), b.soc * 100.0, b.consumed_energy, b.consumed_charge);
    std::fflush(stdout);
    if (o_.stats_json.empty()) return;
    JsonWriter js;
    js.field("ticks", ticks_)
        .field("simulated_s", static_cast<double>(ticks_) / o_.rate_hz)
        .field("commands_received", commands_received_)
        .field("commands_rejected", commands_rejected_)
        .field("hold_ticks", hold_ticks_)
        .field("overruns", overruns_)
        .field("overload_steps", overload_steps_)
        .field("soc_percent", b.soc * 100.0)
        .field("energy_wh", b.consumed_energy)
        .field("charge_mah", b.consumed_charge);
    const std::string error = write_output_file(o_.stats_json, js.str());
    if (!error.empty()) std::fprintf(stderr, "quadpath-sim-vehicle: warning: cannot write '%s': %s\n", o_.stats_json.c_str(), error.c_str());
  }

  const SimOptions& o_;
  SimulatedVehicle sim_;
  lcm_t* lcm_;
  StopSignals& signals_;
  DeadlineTimer timer_;
  int64_t period_ns_;
  int substeps_;
  int64_t battery_every_;
  int64_t command_timeout_ns_;
  int64_t max_ticks_;
  quadpath_msgs::velocity_command_t incoming_{};
  quadpath_msgs::vehicle_state_t state_{};
  quadpath_msgs::battery_state_t battery_{};
  std::vector<uint8_t> state_buf_;
  std::vector<uint8_t> battery_buf_;
  Vector4d command_{Vector4d::Zero()};
  int64_t last_command_ns_{0};
  bool have_command_{false};
  int64_t seq_{0};
  int64_t ticks_{0};
  int64_t overruns_{0};
  int64_t commands_received_{0};
  int64_t commands_rejected_{0};
  int64_t hold_ticks_{0};
  int64_t overload_steps_{0};
};

}  // namespace

int main(int argc, char** argv) {
  // The stop signals blocked first thing (liblcm's thread inherits the mask); the loop reads them from a
  // signalfd, so a signal during start-up is an orderly stop too, never a kill by the default action.
  std::optional<StopSignals> signals = block_stop_signals("quadpath-sim-vehicle");
  if (!signals) return 3;
  SimOptions o;
  SimulatedVehicleConfig config;
  try {
    if (print_help_or_version(parse(argc, argv, o), kHelp, "quadpath-sim-vehicle " QUADPATH_VERSION)) return 0;
    // a spec or @FILE (one item per line): the core's one parser of specs, shared with quadpath-analyze
    const auto spec = [](const std::string& text, const char* what) {
      return text.rfind('@', 0) == 0 ? spec_from_text(read_user_file(text.substr(1), 64 * 1024, what)) : text;
    };
    config.vehicle = vehicle_from_spec(spec(o.vehicle, "vehicle spec"));
    config.vehicle.velocity_noise_std = o.noise;
    config.vehicle.seed = static_cast<std::uint64_t>(o.seed);
    config.vehicle.wind_world = o.wind;
    config.battery = battery_from_spec(spec(o.battery, "battery spec"));
    SimulatedVehicle check(config);
    (void)check;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-sim-vehicle: error: %s\n", e.what());
    return 2;
  }
  if (!o.mavlink_urls.empty()) {
    SimMavlinkOptions m;
    m.urls = o.mavlink_urls;
    m.rate_hz = o.rate_hz;
    m.physics_rate_hz = o.physics_rate_hz;
    m.start = o.start;
    m.duration_s = o.duration_s;
    m.system_id = o.system_id;
    m.offboard_loss_timeout_s = o.offboard_loss_timeout_s;
    m.stats_json = o.stats_json;
    m.quiet = o.quiet;
    return run_sim_mavlink(m, config, *signals);
  }
  const std::string url = resolve_lcm_url(o.lcm_url);
  lcm_t* lcm = open_lcm(url, "quadpath-sim-vehicle");
  if (lcm == nullptr) return 3;
  int code = 0;
  try {
    SimVehicleLoop loop(o, config, lcm, *signals);
    if (!o.quiet) {
      std::fprintf(stderr, "quadpath-sim-vehicle: %s + %s at (%.2f, %.2f, %.2f) m, state %.0f Hz, physics %.0f Hz, LCM %s\n",
                   o.vehicle.c_str(), o.battery.c_str(), o.start(0), o.start(1), o.start(2), o.rate_hz, o.physics_rate_hz,
                   url_text(url));
    }
    code = loop.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-sim-vehicle: error: %s\n", e.what());
    code = 3;
  }
  lcm_destroy(lcm);
  return code;
}
