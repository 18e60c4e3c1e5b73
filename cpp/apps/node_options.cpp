#include "node_options.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "app_util.hpp"
#include "path_spec.hpp"

namespace quadpath::apps {
namespace {

using Setter = std::function<void(const std::string&)>;
struct Option {
  bool takes_value;
  Setter set;
};

bool parse_bool(const std::string& v, const std::string& what) {
  if (v == "1" || v == "true" || v == "yes" || v == "on") return true;
  if (v == "0" || v == "false" || v == "no" || v == "off") return false;
  throw UsageError(what + ": expected true or false, got '" + v + "'");
}

std::map<std::string, Option> option_table(NodeOptions& o) {
  auto num = [](double& field, const std::string& name) {
    return Option{true, [&field, name](const std::string& v) { field = parse_double(v, "--" + name); }};
  };
  auto str = [](std::string& field) { return Option{true, [&field](const std::string& v) { field = v; }}; };
  auto vec4 = [](Vector4d& field, const std::string& name) {
    return Option{true, [&field, name](const std::string& v) {
                    const auto l = parse_list(v, 4, "--" + name);
                    field << l[0], l[1], l[2], l[3];
                  }};
  };
  auto flag = [](bool& field, const std::string& name) {
    return Option{false, [&field, name](const std::string& v) { field = v.empty() ? true : parse_bool(v, "--" + name); }};
  };
  auto& c = o.controller;
  std::map<std::string, Option> t;
  t["lcm-url"] = str(o.lcm_url);
  t["path"] = str(o.path_spec);
  t["path-channel"] = str(o.path_channel);
  t["path-wait"] = num(o.path_wait_s, "path-wait");
  t["spacing"] = num(o.path_options.spacing, "spacing");
  t["corner-radius"] = num(o.path_options.corner_radius, "corner-radius");
  t["corner-tolerance"] = num(o.path_options.corner_tolerance, "corner-tolerance");
  t["stop-angle"] = num(o.path_options.stop_angle, "stop-angle");
  t["max-points"] = Option{true, [&o](const std::string& v) {
                             o.path_options.max_points = static_cast<int>(parse_int(v, "--max-points"));
                           }};
  t["closed"] = Option{false, [&o](const std::string& v) { o.closed_csv = (v.empty() || parse_bool(v, "--closed")) ? 1 : 0; }};
  t["open"] = Option{false, [&o](const std::string& v) { o.closed_csv = (v.empty() || parse_bool(v, "--open")) ? 0 : 1; }};
  t["k"] = vec4(c.gains.k, "k");
  t["ks"] = vec4(c.gains.ks, "ks");
  t["speed-mode"] = Option{true, [&c](const std::string& v) {
                             if (v == "curvature") c.profile.mode = SpeedMode::Curvature;
                             else if (v == "constant") c.profile.mode = SpeedMode::Constant;
                             else throw UsageError("--speed-mode: expected curvature or constant, got '" + v + "'");
                           }};
  t["vmax"] = num(c.profile.vmax, "vmax");
  t["ksc"] = num(c.profile.ksc, "ksc");
  t["kc"] = num(c.profile.kc, "kc");
  t["lookahead"] = Option{true, [&c](const std::string& v) {
                            c.profile.lookahead_points = static_cast<int>(parse_int(v, "--lookahead"));
                          }};
  t["lookahead-window"] = flag(c.profile.lookahead_window, "lookahead-window");
  t["yaw-mode"] = Option{true, [&c](const std::string& v) {
                           if (v == "tangent") c.yaw_mode = YawMode::PathTangent;
                           else if (v == "fixed") c.yaw_mode = YawMode::Fixed;
                           else if (v == "waypoint") c.yaw_mode = YawMode::Waypoint;
                           else throw UsageError("--yaw-mode: expected tangent, fixed or waypoint, got '" + v + "'");
                         }};
  t["fixed-yaw"] = num(c.fixed_yaw, "fixed-yaw");
  t["stop-tolerance"] = num(c.stop_tolerance, "stop-tolerance");
  t["stall-timeout"] = num(c.stall_timeout, "stall-timeout");
  t["stall-distance"] = num(c.stall_distance, "stall-distance");
  t["rate"] = num(o.rate_hz, "rate");
  t["trigger"] = Option{true, [&o](const std::string& v) {
                          if (v == "timer") o.trigger_on_state = false;
                          else if (v == "state") o.trigger_on_state = true;
                          else throw UsageError("--trigger: expected timer or state, got '" + v + "'");
                        }};
  t["state-timeout"] = num(o.state_timeout_s, "state-timeout");
  t["duration"] = num(o.duration_s, "duration");
  t["status-rate"] = num(o.status_rate_hz, "status-rate");
  t["state-channel"] = str(o.state_channel);
  t["command-channel"] = str(o.command_channel);
  t["status-channel"] = str(o.status_channel);
  t["path-out-channel"] = str(o.path_out_channel);
  t["path-request-channel"] = str(o.path_request_channel);
  t["realtime"] = flag(o.realtime, "realtime");
  t["spin-us"] = num(o.spin_us, "spin-us");
  t["rt-priority"] = Option{true, [&o](const std::string& v) { o.rt_priority = static_cast<int>(parse_int(v, "--rt-priority")); }};
  t["cpu"] = Option{true, [&o](const std::string& v) { o.cpu = static_cast<int>(parse_int(v, "--cpu")); }};
  t["stats-json"] = str(o.stats_json);
  t["quiet"] = flag(o.quiet, "quiet");
  return t;
}

void apply(std::map<std::string, Option>& table, const std::string& key, const std::string& value, bool has_value,
           const std::string& where) {
  auto it = table.find(key);
  if (it == table.end()) throw UsageError(where + "unknown option '" + key + "' (see --help)");
  if (it->second.takes_value && !has_value) throw UsageError(where + "option --" + key + " needs a value");
  it->second.set(value);
}

void read_config(std::map<std::string, Option>& table, const std::string& file) {
  std::ifstream in(file);
  if (!in) throw UsageError("cannot read config file '" + file + "': " + std::strerror(errno));
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    const auto eq = line.find('=');
    const std::string where = "config file '" + file + "' line " + std::to_string(line_no) + ": ";
    if (eq == std::string::npos) throw UsageError(where + "expected key = value");
    auto trim = [](std::string s) {
      const auto b = s.find_first_not_of(" \t\r");
      const auto e = s.find_last_not_of(" \t\r");
      return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
    };
    const std::string key = trim(line.substr(0, eq));
    if (key == "config") throw UsageError(where + "a config file cannot include another");
    apply(table, key, trim(line.substr(eq + 1)), true, where);
  }
}

void validate(const NodeOptions& o) {
  if (!(o.rate_hz > 0.0 && o.rate_hz <= 10000.0)) throw UsageError("--rate must be in (0, 10000] Hz, got " + std::to_string(o.rate_hz));
  if (!(o.state_timeout_s > 0.0)) throw UsageError("--state-timeout must be > 0 s, got " + std::to_string(o.state_timeout_s));
  if (!(o.duration_s >= 0.0)) throw UsageError("--duration must be >= 0 s, got " + std::to_string(o.duration_s));
  if (!(o.status_rate_hz > 0.0 && o.status_rate_hz <= o.rate_hz)) {
    throw UsageError("--status-rate must be in (0, rate] Hz, got " + std::to_string(o.status_rate_hz));
  }
  if (!(o.path_wait_s > 0.0)) throw UsageError("--path-wait must be > 0 s, got " + std::to_string(o.path_wait_s));
  if (o.state_channel.empty()) throw UsageError("--state-channel must not be empty");
  if (o.command_channel.empty()) throw UsageError("--command-channel must not be empty");
  if (!(o.spin_us >= 0.0 && o.spin_us * 1e-6 < 0.5 / o.rate_hz)) {
    throw UsageError("--spin-us must be in [0, half the period) us, got " + std::to_string(o.spin_us));
  }
  if (o.rt_priority < 1 || o.rt_priority > 99) throw UsageError("--rt-priority must be in [1, 99], got " + std::to_string(o.rt_priority));
  // The core's own checks, named by field (its defaults and rules live once, in the structs).
  try {
    o.controller.validate();
    o.path_options.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

std::string list(const Vector4d& v) {
  std::ostringstream os;
  os << v[0] << "," << v[1] << "," << v[2] << "," << v[3];
  return os.str();
}

}  // namespace

std::string node_help() {
  const NodeOptions d;
  const ControllerConfig& c = d.controller;
  const PathOptions& po = d.path_options;
  std::ostringstream h;
  h << "usage: quadpath-node [options]\n"
       "Onboard path-following loop (Gandolfo et al. 2017, eqs. (2), (3), (22)): subscribes to vehicle_state_t,\n"
       "publishes velocity_command_t at a fixed rate on absolute monotonic deadlines.\n\n"
       "path:\n"
       "  --path SPEC            the path (default " << d.path_spec << "); SPEC is\n"
    << builtin_path_help()
    << "  --path-channel CH      take the path from a path_t message on CH instead (waits --path-wait s)\n"
       "  --spacing M            resampling spacing Delta_l [m] (default " << po.spacing << ")\n"
       "  --closed, --open       a waypoint file is closed / open (default: closed if a CSV has a '# closed' line)\n"
       "  --corner-radius M      radius rounding each corner of a waypoint path, e.g. V^2 / a_lat; 0 = none\n"
       "                         (default " << po.corner_radius << ")\n"
       "  --corner-tolerance M   largest distance from a waypoint to its rounded corner (default " << po.corner_tolerance << ")\n"
       "  --stop-angle RAD       corners turning by this or more are flown stop-and-turn (default " << po.stop_angle << ")\n"
       "  --max-points N         most points a path may have (default " << po.max_points << ")\n"
       "controller (defaults: the paper's Section VI):\n"
       "  --k KX,KY,KZ,KPSI      K of eq. (2) (default " << list(c.gains.k) << ")\n"
       "  --ks KSX,KSY,KSZ,KSPSI K_s of eq. (2) (default " << list(c.gains.ks) << ")\n"
       "  --speed-mode MODE      curvature (eq. (22)) or constant (default "
    << (c.profile.mode == SpeedMode::Curvature ? "curvature" : "constant") << ")\n"
       "  --vmax V --ksc K --kc K --lookahead N   eq. (22) (default " << c.profile.vmax << ", " << c.profile.ksc << ", "
    << c.profile.kc << ", " << c.profile.lookahead_points << ")\n"
       "  --lookahead-window     V_d from the largest curvature over the N points ahead (slow before a corner and\n"
       "                         until it is passed) instead of the curvature N points ahead (eq. (22))\n"
       "  --yaw-mode MODE        tangent, fixed or waypoint (default tangent); --fixed-yaw RAD\n"
       "  --stop-tolerance M     progress this close to a stop corner reaches it (default " << c.stop_tolerance << ")\n"
       "  --stall-timeout S      progress under --stall-distance M for S seconds is a stall (default " << c.stall_timeout
    << ", " << c.stall_distance << "; 0 disables)\n"
       "loop:\n"
       "  --rate HZ              command rate (default " << d.rate_hz << ")\n"
       "  --trigger MODE         timer: a command every 1/rate on absolute deadlines (default); state: a command\n"
       "                         the moment each valid state arrives, the timer publishing hover while input is missing\n"
       "  --state-timeout S      state older than this -> hover command (default " << d.state_timeout_s << ")\n"
       "  --duration S           stop after S seconds (default 0: until SIGINT/SIGTERM)\n"
       "  --status-rate HZ       controller_status_t rate (default " << d.status_rate_hz << ")\n"
       "  --realtime             SCHED_FIFO (--rt-priority, default " << d.rt_priority << ") and mlockall when permitted\n"
       "  --cpu N                pin to CPU N\n"
       "  --spin-us US           wake US microseconds early and spin to each deadline (hides the kernel's\n"
       "                         wake-up latency; costs CPU; default 0)\n"
       "LCM:\n"
       "  --lcm-url URL          default $LCM_DEFAULT_URL, else liblcm's default\n"
       "  --state-channel CH --command-channel CH --status-channel CH --path-out-channel CH\n"
       "                         (defaults " << d.state_channel << ", " << d.command_channel << ", " << d.status_channel
    << ", " << d.path_out_channel << ")\n"
       "  --path-request-channel CH  any message here makes the node publish its path_t again (default\n"
       "                         " << d.path_request_channel << "; the path is published once at start otherwise)\n"
       "other:\n"
       "  --config FILE          key = value lines with the option names above (flags override)\n"
       "  --stats-json FILE      write the timing statistics as JSON at exit\n"
       "  --quiet                no start-up line\n"
       "  --help, --version\n\n"
       "exit codes: 0 stopped by signal or --duration, 2 bad option/config/path, 3 LCM failure\n";
  return h.str();
}

ParseResult parse_node_options(int argc, const char* const* argv, NodeOptions& options) {
  auto table = option_table(options);
  std::vector<std::string> args(argv + 1, argv + argc);
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") return ParseResult::Help;
    if (a == "--version") return ParseResult::Version;
  }
  // The config file first, so flags override it.
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config") {
      if (i + 1 >= args.size()) throw UsageError("option --config needs a value");
      read_config(table, args[i + 1]);
    } else if (args[i].rfind("--config=", 0) == 0) {
      read_config(table, args[i].substr(9));
    }
  }
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + a + "' (options start with --; see --help)");
    std::string key = a.substr(2);
    if (key == "config") {
      ++i;
      continue;
    }
    if (key.rfind("config=", 0) == 0) continue;
    const auto eq = key.find('=');
    if (eq != std::string::npos) {
      apply(table, key.substr(0, eq), key.substr(eq + 1), true, "");
      continue;
    }
    auto it = table.find(key);
    if (it == table.end()) throw UsageError("unknown option '" + a + "' (see --help)");
    if (it->second.takes_value) {
      if (i + 1 >= args.size()) throw UsageError("option " + a + " needs a value");
      it->second.set(args[++i]);
    } else {
      it->second.set("");
    }
  }
  validate(options);
  return ParseResult::Run;
}

}  // namespace quadpath::apps
