// quadpath-sim-vehicle: the simulator's vehicle in real time over LCM, so quadpath-node can be flown end to
// end on one machine exactly as onboard. Subscribes to velocity_command_t; every tick (--rate) it runs the
// adaptation stage of Section V / Fig. 4 on the newest command, integrates the vehicle dynamics, power model
// and LiPo battery (quadpath::SimulatedVehicle) at --physics-rate, and publishes vehicle_state_t; at
// --battery-rate it publishes battery_state_t. Ticks run on absolute CLOCK_MONOTONIC deadlines (timerfd).
#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <lcm/lcm.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "app_util.hpp"
#include "quadpath/simulator.hpp"
#include "quadpath_msgs/battery_state_t.hpp"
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
  double duration_s{0.0};          // 0 = until SIGINT/SIGTERM [s]
  Vector4d start{0.0, 0.0, 1.0, 0.0};  // x, y, z [m], yaw [rad], hovering
  std::string vehicle{"ardrone2"};
  std::string battery{"ardrone2_3s1050"};
  double noise{0.0};               // velocity-sensor noise std [m/s]
  long seed{1};
  Vector3d wind{Vector3d::Zero()};
  std::string state_channel{"QUADPATH_STATE"};
  std::string command_channel{"QUADPATH_COMMAND"};
  std::string battery_channel{"QUADPATH_BATTERY"};
  std::string stats_json;
  bool quiet{false};
};

const char* kHelp =
    "usage: quadpath-sim-vehicle [options]\n"
    "The simulator's vehicle (dynamics + Fig. 4 adaptation + power + LiPo battery) in real time over LCM.\n\n"
    "  --rate HZ             state publication / adaptation rate (default 100)\n"
    "  --physics-rate HZ     dynamics integration rate, a multiple of --rate (default 1000)\n"
    "  --battery-rate HZ     battery_state_t rate (default 10)\n"
    "  --start X,Y,Z,YAW     initial hover pose [m, m, m, rad] (default 0,0,1,0)\n"
    "  --vehicle NAME        vehicle preset: ardrone2 (default), ardrone2_identified, ardrone2_tum\n"
    "  --battery NAME        battery preset (default ardrone2_3s1050)\n"
    "  --noise STD           velocity-sensor noise [m/s] (default 0); --seed N\n"
    "  --wind WX,WY,WZ       constant wind [m/s] (default 0,0,0)\n"
    "  --command-timeout S   no command for S seconds -> hold a hover (default 0.5)\n"
    "  --duration S          stop after S seconds (default 0: until SIGINT/SIGTERM)\n"
    "  --lcm-url URL         default $LCM_DEFAULT_URL, else liblcm's default\n"
    "  --state-channel CH --command-channel CH --battery-channel CH\n"
    "                        (defaults QUADPATH_STATE, QUADPATH_COMMAND, QUADPATH_BATTERY)\n"
    "  --stats-json FILE     counters and the final battery state as JSON at exit\n"
    "  --quiet, --help, --version\n\n"
    "exit codes: 0 stopped by signal or --duration, 2 bad option, 3 LCM failure\n";

SimOptions parse(int argc, char** argv, bool& help, bool& version) {
  SimOptions o;
  std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string key = args[i];
    std::string value;
    bool has_value = false;
    if (key == "--help" || key == "-h") {
      help = true;
      return o;
    }
    if (key == "--version") {
      version = true;
      return o;
    }
    if (key.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + key + "' (see --help)");
    const auto eq = key.find('=');
    if (eq != std::string::npos) {
      value = key.substr(eq + 1);
      key = key.substr(0, eq);
      has_value = true;
    }
    if (key == "--quiet") {
      o.quiet = true;
      continue;
    }
    static const char* const kValued[] = {"--lcm-url", "--rate", "--physics-rate", "--battery-rate", "--command-timeout",
                                          "--duration", "--start", "--vehicle", "--battery", "--noise", "--seed", "--wind",
                                          "--state-channel", "--command-channel", "--battery-channel", "--stats-json"};
    bool known = false;
    for (const char* k : kValued) known = known || key == k;
    if (!known) throw UsageError("unknown option '" + key + "' (see --help)");
    if (!has_value) {
      if (i + 1 >= args.size()) throw UsageError("option " + key + " needs a value");
      value = args[++i];
    }
    if (key == "--lcm-url") o.lcm_url = value;
    else if (key == "--rate") o.rate_hz = parse_double(value, key);
    else if (key == "--physics-rate") o.physics_rate_hz = parse_double(value, key);
    else if (key == "--battery-rate") o.battery_rate_hz = parse_double(value, key);
    else if (key == "--command-timeout") o.command_timeout_s = parse_double(value, key);
    else if (key == "--duration") o.duration_s = parse_double(value, key);
    else if (key == "--start") {
      const auto v = parse_list(value, 4, key);
      o.start << v[0], v[1], v[2], v[3];
    } else if (key == "--vehicle") o.vehicle = value;
    else if (key == "--battery") o.battery = value;
    else if (key == "--noise") o.noise = parse_double(value, key);
    else if (key == "--seed") o.seed = parse_int(value, key);
    else if (key == "--wind") {
      const auto v = parse_list(value, 3, key);
      o.wind << v[0], v[1], v[2];
    } else if (key == "--state-channel") o.state_channel = value;
    else if (key == "--command-channel") o.command_channel = value;
    else if (key == "--battery-channel") o.battery_channel = value;
    else if (key == "--stats-json") o.stats_json = value;
  }
  if (!(o.rate_hz > 0.0 && o.rate_hz <= 5000.0)) throw UsageError("--rate must be in (0, 5000] Hz, got " + std::to_string(o.rate_hz));
  if (!(o.physics_rate_hz >= o.rate_hz)) throw UsageError("--physics-rate must be >= --rate, got " + std::to_string(o.physics_rate_hz));
  if (!(o.battery_rate_hz > 0.0 && o.battery_rate_hz <= o.rate_hz)) throw UsageError("--battery-rate must be in (0, rate] Hz");
  if (!(o.command_timeout_s > 0.0)) throw UsageError("--command-timeout must be > 0 s");
  if (!(o.duration_s >= 0.0)) throw UsageError("--duration must be >= 0 s");
  if (!(o.noise >= 0.0)) throw UsageError("--noise must be >= 0 m/s");
  return o;
}

class SimVehicleLoop {
 public:
  SimVehicleLoop(const SimOptions& o, const SimulatedVehicleConfig& config, lcm_t* lcm)
      : o_(o), sim_(config), lcm_(lcm),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / o.rate_hz))),
        substeps_(std::max(1, static_cast<int>(std::lround(o.physics_rate_hz / o.rate_hz)))),
        battery_every_(std::max<int64_t>(1, std::llround(o.rate_hz / o.battery_rate_hz))) {
    sim_.reset(o.start);
    state_.source = "quadpath-sim-vehicle";
    state_buf_.resize(static_cast<std::size_t>(state_.getEncodedSize()) + 64);
    battery_buf_.resize(static_cast<std::size_t>(battery_.getEncodedSize()) + 64);
  }

  int run() {
    lcm_subscription_t* sub = lcm_subscribe(lcm_, o_.command_channel.c_str(), &SimVehicleLoop::on_command, this);
    const int lcm_fd = lcm_get_fileno(lcm_);
    const sigset_t mask = block_stop_signals();  // already blocked in main(); the set is for the signalfd
    const int sig_fd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    const int timer_fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (sub == nullptr || sig_fd < 0 || timer_fd < 0) {
      std::fprintf(stderr, "quadpath-sim-vehicle: error: setup failed: %s\n", std::strerror(errno));
      return 3;
    }
    set_fine_timer_slack();
    const int64_t start = monotonic_ns() + period_ns_;
    itimerspec spec{};
    spec.it_value.tv_sec = start / 1000000000LL;
    spec.it_value.tv_nsec = start % 1000000000LL;
    spec.it_interval.tv_sec = period_ns_ / 1000000000LL;
    spec.it_interval.tv_nsec = period_ns_ % 1000000000LL;
    timerfd_settime(timer_fd, TFD_TIMER_ABSTIME, &spec, nullptr);
    const int64_t max_ticks = o_.duration_s > 0.0 ? std::llround(o_.duration_s * o_.rate_hz) : -1;
    publish_state();  // the vehicle exists from the start
    std::array<pollfd, 3> fds{{{timer_fd, POLLIN, 0}, {lcm_fd, POLLIN, 0}, {sig_fd, POLLIN, 0}}};
    bool stop = false;
    while (!stop) {
      if (poll(fds.data(), fds.size(), -1) < 0) {
        if (errno == EINTR) continue;
        break;
      }
      if (fds[1].revents & POLLIN) drain_lcm(lcm_, 64);
      if (fds[2].revents & POLLIN) {
        signalfd_siginfo info{};
        (void)read(sig_fd, &info, sizeof(info));
        stop = true;
      }
      if (!stop && (fds[0].revents & POLLIN)) {
        uint64_t expirations = 0;
        if (read(timer_fd, &expirations, sizeof(expirations)) == sizeof(expirations)) {
          // A late tick integrates every missed period, so simulated time keeps pace with the wall clock.
          for (uint64_t k = 0; k < expirations; ++k) tick();
          overruns_ += static_cast<int64_t>(expirations) - 1;
          publish_state();
          if (ticks_ % battery_every_ == 0) publish_battery();
          if (max_ticks > 0 && ticks_ >= max_ticks) stop = true;
        }
      }
    }
    lcm_unsubscribe(lcm_, sub);
    close(timer_fd);
    close(sig_fd);
    report();
    return 0;
  }

 private:
  static void on_command(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* self = static_cast<SimVehicleLoop*>(user);
    ++self->commands_received_;
    int ok = -1;
    try {
      ok = self->incoming_.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size));
    } catch (...) {
      ok = -1;
    }
    bool finite = ok >= 0;
    for (int i = 0; finite && i < 4; ++i) finite = std::isfinite(self->incoming_.velocity_body[i]);
    if (!finite) {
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
    const bool fresh = have_command_ && monotonic_ns() - last_command_ns_ <= static_cast<int64_t>(o_.command_timeout_s * 1e9);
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
    if (!o_.stats_json.empty()) {
      std::ofstream js(o_.stats_json);
      js << "{\"ticks\": " << ticks_ << ", \"simulated_s\": " << static_cast<double>(ticks_) / o_.rate_hz
         << ", \"commands_received\": " << commands_received_ << ", \"commands_rejected\": " << commands_rejected_
         << ", \"hold_ticks\": " << hold_ticks_ << ", \"overruns\": " << overruns_ << ", \"overload_steps\": " << overload_steps_
         << ", \"soc_percent\": " << b.soc * 100.0 << ", \"energy_wh\": " << b.consumed_energy
         << ", \"charge_mah\": " << b.consumed_charge << "}\n";
    }
  }

  const SimOptions& o_;
  SimulatedVehicle sim_;
  lcm_t* lcm_;
  int64_t period_ns_;
  int substeps_;
  int64_t battery_every_;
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
  // SIGINT/SIGTERM blocked first thing (liblcm's thread inherits the mask); the loop reads them from a
  // signalfd, so a signal during start-up is an orderly stop too, never a kill by the default action.
  (void)block_stop_signals();
  SimOptions o;
  SimulatedVehicleConfig config;
  try {
    bool help = false, version = false;
    o = parse(argc, argv, help, version);
    if (help) {
      std::fputs(kHelp, stdout);
      return 0;
    }
    if (version) {
      std::printf("quadpath-sim-vehicle %s\n", QUADPATH_VERSION);
      return 0;
    }
    config.vehicle = vehicle_preset(o.vehicle);
    config.vehicle.velocity_noise_std = o.noise;
    config.vehicle.seed = static_cast<std::uint64_t>(o.seed);
    config.vehicle.wind_world = o.wind;
    config.battery = battery_preset(o.battery);
    SimulatedVehicle check(config);
    (void)check;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-sim-vehicle: error: %s\n", e.what());
    return 2;
  }
  const std::string url = resolve_lcm_url(o.lcm_url);
  lcm_t* lcm = lcm_create(url.empty() ? nullptr : url.c_str());
  if (lcm == nullptr) {
    std::fprintf(stderr, "quadpath-sim-vehicle: error: cannot open LCM at '%s'\n", url.empty() ? "(liblcm default)" : url.c_str());
    return 3;
  }
  int code = 0;
  {
    SimVehicleLoop loop(o, config, lcm);
    if (!o.quiet) {
      std::fprintf(stderr, "quadpath-sim-vehicle: %s + %s at (%.2f, %.2f, %.2f) m, state %.0f Hz, physics %.0f Hz, LCM %s\n",
                   o.vehicle.c_str(), o.battery.c_str(), o.start(0), o.start(1), o.start(2), o.rate_hz, o.physics_rate_hz,
                   url.empty() ? "(liblcm default)" : url.c_str());
    }
    code = loop.run();
  }
  lcm_destroy(lcm);
  return code;
}
