#include "node/node_options.hpp"

#include <lcm/lcm.h>

#include <sstream>

#include "common/app_util.hpp"
#include "common/files.hpp"
#include "node/path_spec.hpp"

namespace quadpath::apps {
namespace {

// Ranges of the numeric flags. The policy's are those of CommandPolicyConfig::validate(); the controller's and
// the path options' only bound the magnitude (the core checks their sign and range and names the field).
constexpr Range kAnyGain{-1e6, 1e6};
constexpr Range kRate{0.0, 10000.0, true, false, "Hz"};
constexpr std::size_t kMaxText = 4096;

void register_options(OptionParser& p, NodeOptions& o) {
  auto& c = o.controller;
  auto channel = [&p](const std::string& name, std::string& field) { p.add_string(name, field, LCM_MAX_CHANNEL_NAME_LENGTH); };
  auto vec4 = [&p](const std::string& name, Vector4d& field) {
    p.add_list(name, 4, kAnyGain, [&field](const std::vector<double>& v) { field << v[0], v[1], v[2], v[3]; });
  };
  p.add_string("lcm-url", o.lcm_url, kMaxText);
  p.add_value("path", [&o](const std::string& v) {
    if (v.size() > kMaxText) throw UsageError("--path: at most " + std::to_string(kMaxText) + " characters, got " + std::to_string(v.size()));
    o.path_spec = v;
    o.path_given = true;
  });
  channel("path-channel", o.path_channel);
  p.add_number("path-switch-interval", o.path_switch.min_interval, {0.0, 3600.0, false, false, "s"});
  p.add_number("path-wait", o.path_wait_s, {0.0, 3600.0, true, false, "s"});
  auto& po = o.path_options;
  p.add_number("spacing", po.spacing, {0.001, 100.0, false, false, "m"});
  p.add_switch("closed", [&o](bool b) { o.closed_csv = b ? 1 : 0; });
  p.add_switch("open", [&o](bool b) { o.closed_csv = b ? 0 : 1; });
  p.add_int("max-path-points", po.max_points, 2, 10000000);
  p.add_number("corner-radius", po.corner_radius, kAnyGain);
  p.add_number("corner-tolerance", po.corner_tolerance, kAnyGain);
  p.add_number("stop-angle", po.stop_angle, kAnyGain);
  vec4("k", c.gains.k);
  vec4("ks", c.gains.ks);
  p.add_choice("speed-mode", {{"curvature", [&c] { c.profile.mode = SpeedMode::Curvature; }},
                              {"constant", [&c] { c.profile.mode = SpeedMode::Constant; }},
                              {"table", [&c] { c.profile.mode = SpeedMode::Table; }}});
  p.add_string("speed-table", o.speed_table, kMaxText);
  p.add_number("vmax", c.profile.vmax, kAnyGain);
  p.add_number("ksc", c.profile.ksc, kAnyGain);
  p.add_number("kc", c.profile.kc, kAnyGain);
  p.add_int("lookahead", c.profile.lookahead_points, 0, 100000);
  p.add_flag("lookahead-window", c.profile.lookahead_window);
  p.add_choice("yaw-mode", {{"tangent", [&c] { c.yaw_mode = YawMode::PathTangent; }},
                            {"fixed", [&c] { c.yaw_mode = YawMode::Fixed; }},
                            {"waypoint", [&c] { c.yaw_mode = YawMode::Waypoint; }}});
  p.add_number("fixed-yaw", c.fixed_yaw, {-1000.0, 1000.0, false, false, "rad"});
  p.add_number("stop-tolerance", c.stop_tolerance, kAnyGain);
  p.add_number("stall-timeout", c.stall_timeout, kAnyGain);
  p.add_number("stall-distance", c.stall_distance, kAnyGain);
  p.add_number("rate", o.rate_hz, kRate);
  p.add_choice("trigger", {{"timer", [&o] { o.trigger_on_state = false; }}, {"state", [&o] { o.trigger_on_state = true; }}});
  p.add_number("state-timeout", o.policy.state_timeout, {0.0, 60.0, true, false, "s"});
  p.add_number("future-tolerance", o.policy.future_tolerance, {0.0, 60.0, false, false, "s"});
  p.add_flag("trust-arrival-time", o.policy.trust_arrival_time);
  p.add_number("path-request-interval", o.policy.path_request_interval, {0.0, 3600.0, false, false, "s"});
  p.add_number("max-position", o.policy.bounds.max_position, {0.0, 1e12, true, false, "m"});
  p.add_number("max-speed", o.policy.bounds.max_speed, {0.0, 1e6, true, false, "m/s"});
  p.add_number("max-yaw-rate", o.policy.bounds.max_yaw_rate, {0.0, 1e6, true, false, "rad/s"});
  p.add_number("duration", o.duration_s, {0.0, 1e7, false, false, "s"});
  p.add_number("status-rate", o.status_rate_hz, kRate);
  channel("state-channel", o.state_channel);
  channel("command-channel", o.command_channel);
  channel("status-channel", o.status_channel);
  channel("path-out-channel", o.path_out_channel);
  channel("path-request-channel", o.path_request_channel);
  channel("battery-channel", o.battery_channel);
  p.add_string("battery", o.battery_spec, kMaxText);
  p.add_scheduling(o.scheduling);
  p.add_number("spin-us", o.spin_us, {0.0, 1e6, false, true, "us"});
  p.add_string("stats-json", o.stats_json, kMaxText);
  p.add_flag("quiet", o.quiet);
}

/// --speed-table: the CSV read (a regular file, bounded) and parsed by the core's reader; the profile becomes it.
void load_speed_table(NodeOptions& o) {
  SpeedProfileParams& prof = o.controller.profile;
  if (o.speed_table.empty()) {
    if (prof.mode == SpeedMode::Table) throw UsageError("--speed-mode table needs --speed-table FILE");
    return;
  }
  const std::string text = read_user_file(o.speed_table, o.path_options.max_file_bytes, "speed table");
  try {
    SpeedTable t = parse_speed_table_csv(text, o.speed_table, static_cast<std::size_t>(o.path_options.max_points));
    prof.mode = SpeedMode::Table;
    prof.table_s = std::move(t.s);
    prof.table_speed = std::move(t.speed);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--speed-table: ") + e.what());
  }
}

void validate(NodeOptions& o) {
  if (!(o.status_rate_hz <= o.rate_hz)) {
    throw UsageError("--status-rate must be in (0, rate] Hz, got " + format_number(o.status_rate_hz));
  }
  if (o.state_channel.empty()) throw UsageError("--state-channel must not be empty");
  if (o.command_channel.empty()) throw UsageError("--command-channel must not be empty");
  if (!o.path_channel.empty() && o.path_channel == o.path_out_channel) {
    throw UsageError("--path-channel must differ from --path-out-channel (both '" + o.path_channel +
                     "'): the node would take every path it publishes back as a new one");
  }
  if (!o.path_channel.empty() && (o.path_channel == o.state_channel || o.path_channel == o.command_channel)) {
    throw UsageError("--path-channel must differ from --state-channel and --command-channel, got '" + o.path_channel + "'");
  }
  if (!(o.spin_us * 1e-6 < 0.5 / o.rate_hz)) {
    throw UsageError("--spin-us must be in [0, half the period) us, got " + format_number(o.spin_us));
  }
  // The core's own checks, named by field (its defaults and rules live once, in the structs).
  try {
    o.policy.validate();
    o.path_switch.validate();
    o.controller.validate();
    o.path_options.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  try {
    o.reserve.estimator.battery = battery_from_spec(o.battery_spec);
    o.reserve.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--battery: ") + e.what());
  }
  if (!o.stats_json.empty()) check_output_path(o.stats_json, "--stats-json");
}

}  // namespace

std::string node_help() {
  const NodeOptions d;
  const auto& c = d.controller;
  const PathOptions& po = d.path_options;
  auto n = [](double v) { return format_number(v); };
  auto v4 = [&n](const Vector4d& v) { return n(v(0)) + "," + n(v(1)) + "," + n(v(2)) + "," + n(v(3)); };
  std::ostringstream h;
  h << "usage: quadpath-node [options]\n"
       "Onboard path-following loop (Gandolfo et al. 2017, eqs. (2), (3), (22)): subscribes to vehicle_state_t,\n"
       "publishes velocity_command_t at a fixed rate on absolute monotonic deadlines.\n\n"
       "path:\n"
       "  --path SPEC            the path (default "
    << d.path_spec << "); SPEC is\n"
    << builtin_path_help()
    << "  --path-channel CH      new paths as path_t messages on CH, any time in flight: each is built off the\n"
       "                         control thread and swapped in at a cycle boundary, a bad one refused (the old one\n"
       "                         kept); without --path the first is awaited at start (--path-wait S, default "
    << n(d.path_wait_s)
    << ")\n"
       "  --path-switch-interval S  at most one new path built per S s, the newest waiting one winning (default "
    << n(d.path_switch.min_interval)
    << ")\n"
       "  --spacing M            resampling spacing Delta_l [m] (default "
    << n(po.spacing)
    << ")\n"
       "  --closed, --open       a waypoint file is closed / open (default: closed if a CSV has a '# closed' line)\n"
       "  --corner-radius M      radius rounding each corner of a waypoint path, e.g. V^2 / a_lat; 0 = none (default "
    << n(po.corner_radius)
    << ")\n"
       "  --corner-tolerance M   largest distance from a waypoint to its rounded corner (default "
    << n(po.corner_tolerance)
    << ")\n"
       "  --stop-angle RAD       corners turning by this or more are flown stop-and-turn (default "
    << n(po.stop_angle)
    << ")\n"
       "  --max-path-points N    most points a path may have; a path_t with more, as sent or once resampled, is\n"
       "                         refused (default "
    << po.max_points
    << ")\n"
       "controller (defaults: the paper's Section VI):\n"
       "  --k KX,KY,KZ,KPSI      K of eq. (2) (default "
    << v4(c.gains.k)
    << ")\n"
       "  --ks KSX,KSY,KSZ,KSPSI K_s of eq. (2) (default "
    << v4(c.gains.ks)
    << ")\n"
       "  --speed-mode MODE      curvature (eq. (22)), constant or table (default "
    << (c.profile.mode == SpeedMode::Curvature ? "curvature" : "constant")
    << ")\n"
       "  --speed-table FILE     V_d(s) from a CSV s,v [m, m/s], linear in s (quadpath-plan --write-profile writes\n"
       "                         one); implies --speed-mode table; the path's own speed limits still cap it\n"
       "  --vmax V --ksc K --kc K --lookahead N   eq. (22) (default "
    << n(c.profile.vmax) << ", " << n(c.profile.ksc) << ", " << n(c.profile.kc) << ", " << c.profile.lookahead_points
    << ")\n"
       "  --lookahead-window     V_d from the largest curvature over the N points ahead (slow before a corner and\n"
       "                         until it is passed) instead of the curvature N points ahead (eq. (22))\n"
       "  --yaw-mode MODE        tangent, fixed or waypoint (default tangent); --fixed-yaw RAD\n"
       "  --stop-tolerance M     progress this close to a stop corner reaches it (default "
    << n(c.stop_tolerance)
    << ")\n"
       "  --stall-timeout S      progress under --stall-distance M for S seconds is a stall (default "
    << n(c.stall_timeout) << ", " << n(c.stall_distance)
    << "; 0 disables)\n"
       "loop:\n"
       "  --rate HZ              command rate (default "
    << n(d.rate_hz)
    << ")\n"
       "  --trigger MODE         timer: a command every 1/rate on absolute deadlines (default); state: a command\n"
       "                         the moment each valid state arrives, the timer publishing hover while input is missing\n"
       "  --state-timeout S      a state older than this -> hover command, judged by its arrival and by its own\n"
       "                         utime against this machine's wall clock (default "
    << n(d.policy.state_timeout)
    << ")\n"
       "  --future-tolerance S   a state whose utime is ahead of this machine's wall clock by more is refused (default "
    << n(d.policy.future_tolerance)
    << ")\n"
       "  --trust-arrival-time   judge a state's age by its arrival only (the sender's clock is not synchronised)\n"
       "  --max-position M       a state with |x|, |y| or |z| beyond M m is no vehicle's: refused, hover (default "
    << n(d.policy.bounds.max_position)
    << ")\n"
       "  --max-speed V          a state faster than V m/s is refused, hover (default "
    << n(d.policy.bounds.max_speed)
    << ", an estimate above any multirotor)\n"
       "  --max-yaw-rate W       a state turning faster than W rad/s is refused, hover (default "
    << n(d.policy.bounds.max_yaw_rate)
    << ")\n"
       "                         (a state whose seq jumps ahead by more than 2^31 is refused the same way)\n"
       "  --duration S           stop after S seconds (default 0: until a stop signal)\n"
       "  --status-rate HZ       controller_status_t rate (default "
    << n(d.status_rate_hz)
    << ")\n"
       "  --realtime             SCHED_FIFO (--rt-priority, default "
    << d.scheduling.rt_priority
    << ") and mlockall when permitted\n"
       "  --cpu N                pin to CPU N\n"
       "  --spin-us US           wake US microseconds early and spin to each deadline (hides the kernel's\n"
       "                         wake-up latency; costs CPU; default 0)\n"
       "LCM:\n"
       "  --lcm-url URL          default $LCM_DEFAULT_URL, else liblcm's default\n"
       "  --state-channel CH --command-channel CH --status-channel CH --path-out-channel CH\n"
       "                         (defaults "
    << d.state_channel << ", " << d.command_channel << ", " << d.status_channel << ", " << d.path_out_channel
    << ")\n"
       "  --path-request-channel CH  any message here makes the node publish its path_t again (default\n"
       "                         "
    << d.path_request_channel << "; the path is published once at start otherwise)\n"
    << "  --path-request-interval S  at most one such answer per S seconds; requests in between wait (default "
    << n(d.policy.path_request_interval)
    << ")\n"
       "energy reserve (in controller_status_t: SOC, R0, time, distance and landing voltage left):\n"
       "  --battery-channel CH   battery_state_t messages feeding the in-flight battery estimator (default "
    << d.battery_channel
    << "; \"\" disables)\n"
       "  --battery SPEC         the pack: a preset, NsCAPACITY (4s5000) and/or FIELD=VALUE items (default "
    << d.battery_spec
    << ");\n"
       "                         the forecast holds the mean power of the last "
    << n(d.reserve.mean_time_constant) << " s\n"
       "other:\n"
       "  --config FILE          key = value lines with the option names above (flags override)\n"
       "  --stats-json FILE      write the timing statistics as JSON at exit\n"
       "  --quiet                no start-up line\n"
       "  --help, --version\n\n"
       "Every terminating signal it can catch (SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, ...) stops it with a final\n"
       "hover command; SIGPIPE is ignored.\n"
       "exit codes: 0 stopped by signal or --duration, 2 bad option/config/path, 3 LCM failure\n";
  return h.str();
}

std::vector<std::string> node_option_names() {
  NodeOptions o;
  OptionParser p;
  register_options(p, o);
  auto names = p.names();
  names.push_back("config");
  return names;
}

ParseResult parse_node_options(int argc, const char* const* argv, NodeOptions& options) {
  OptionParser p;
  register_options(p, options);
  const ParseResult r = p.parse(argc, argv);
  if (r == ParseResult::Run) {
    load_speed_table(options);
    validate(options);
  }
  return r;
}

}  // namespace quadpath::apps
