#pragma once
/// quadpath-node's settings: flags, an optional key = value config file, validation.
#include <string>
#include <vector>

#include "quadpath/controller.hpp"

namespace quadpath::apps {

/// Everything quadpath-node is configured with, validated once before anything is published.
struct NodeOptions {
  std::string lcm_url;                           ///< --lcm-url, else $LCM_DEFAULT_URL.
  std::string path_spec{"ellipse"};              ///< --path: a path spec (quadpath/path_spec.hpp) or a waypoint file.
  std::string path_channel;                      ///< --path-channel: take the path from a path_t message instead.
  double path_wait_s{10.0};                      ///< --path-wait: how long to wait for that message [s].
  PathOptions path_options{};                    ///< --spacing, --corner-radius, --corner-tolerance, --stop-angle, --max-points.
  int closed_csv{-1};                            ///< --closed (1) / --open (0) for a waypoint file; -1: what the file says.
  ControllerConfig controller{};                 ///< gains, profile, yaw mode.
  double rate_hz{50.0};                          ///< --rate: command rate [Hz].
  bool trigger_on_state{false};                  ///< --trigger state: a command per received state (lowest latency); the timer only watches.
  double state_timeout_s{0.2};                   ///< --state-timeout: older state -> hover [s].
  double duration_s{0.0};                        ///< --duration: stop after this long (0 = until a signal) [s].
  double status_rate_hz{1.0};                    ///< --status-rate: controller_status_t rate [Hz].
  std::string state_channel{"QUADPATH_STATE"};   ///< --state-channel.
  std::string command_channel{"QUADPATH_COMMAND"};  ///< --command-channel.
  std::string status_channel{"QUADPATH_STATUS"};    ///< --status-channel ("" disables).
  std::string path_out_channel{"QUADPATH_PATH"};    ///< --path-out-channel: the path in use, once at start and on request ("" disables).
  std::string path_request_channel{"QUADPATH_PATH_REQUEST"};  ///< --path-request-channel: any message here -> path_t again ("" disables).
  double spin_us{0.0};                           ///< --spin-us: wake this early and spin to the deadline [us].
  bool realtime{false};                          ///< --realtime: SCHED_FIFO + mlockall when permitted.
  int rt_priority{80};                           ///< --rt-priority.
  int cpu{-1};                                   ///< --cpu: pin to this CPU (-1 = no pinning).
  std::string stats_json;                        ///< --stats-json FILE: timing statistics at exit.
  bool quiet{false};                             ///< --quiet: no start-up line.
};

/// What the command line asked for.
enum class ParseResult { Run, Help, Version };

/// Parses argv (config file first, then flags on top). Throws UsageError naming the flag and value.
[[nodiscard]] ParseResult parse_node_options(int argc, const char* const* argv, NodeOptions& options);

/// The --help text.
[[nodiscard]] std::string node_help();

}  // namespace quadpath::apps
