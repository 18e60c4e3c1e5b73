#pragma once
/// quadpath-node's settings: flags, an optional key = value config file, validation. Every default is the
/// in-class one below or the core struct's (the help text prints them from there).
#include <cstdint>
#include <string>
#include <vector>

#include "common/app_util.hpp"
#include "common/options.hpp"
#include "quadpath/core/controller.hpp"
#include "quadpath/energy/energy_reserve.hpp"
#include "quadpath/models/model_spec.hpp"
#include "quadpath/policy/command_policy.hpp"
#include "quadpath/policy/path_switch_policy.hpp"
#include "quadpath_msgs/channels.hpp"

namespace quadpath::apps {

/// Most points a path may have on the node (the core's PathOptions::max_points is larger): a path_t over it is
/// refused before it is decoded or resampled. --max-path-points raises it.
constexpr int kNodeMaxPathPoints = 100000;

/// The core's path options with the node's bound on the number of points.
[[nodiscard]] inline PathOptions node_path_options() noexcept {
  PathOptions o;
  o.max_points = kNodeMaxPathPoints;
  return o;
}

/// Everything quadpath-node is configured with, validated once before anything is published.
struct NodeOptions {
  std::string lcm_url;                           ///< --lcm-url, else $LCM_DEFAULT_URL.
  std::string path_spec{"ellipse"};              ///< --path: a path spec (quadpath/core/path_spec.hpp) or a waypoint file.
  bool path_given{false};                        ///< --path was given (on the command line or in --config).
  /// --path-channel: new paths as path_t messages, any time in flight; without --path the first one is awaited
  /// at start-up and flown from there.
  std::string path_channel;
  PathSwitchConfig path_switch{};                ///< --path-switch-interval.
  double path_wait_s{10.0};                      ///< --path-wait: how long to wait for that message [s].
  /// --spacing, --corner-radius, --corner-tolerance, --stop-angle, --max-path-points (the node's own default
  /// bound, kNodeMaxPathPoints: a path_t with more points, as sent or once resampled, is refused).
  PathOptions path_options{node_path_options()};
  int closed_csv{-1};                            ///< --closed (1) / --open (0) for a waypoint file; -1: what the file says.
  ControllerConfig controller{};                 ///< gains, profile, yaw mode.
  /// --speed-table FILE: V_d(s) from a CSV `s,v` [m, m/s] (quadpath-plan writes one); implies --speed-mode table.
  std::string speed_table;
  CommandPolicyConfig policy{};                  ///< --state-timeout, --future-tolerance, --trust-arrival-time, --path-request-interval.
  double rate_hz{50.0};                          ///< --rate: command rate [Hz].
  bool trigger_on_state{false};                  ///< --trigger state: a command per received state (lowest latency); the timer only watches.
  double duration_s{0.0};                        ///< --duration: stop after this long (0 = until a signal) [s].
  double status_rate_hz{1.0};                    ///< --status-rate: controller_status_t rate [Hz].
  std::string state_channel{quadpath_msgs::channels::kState};      ///< --state-channel.
  std::string command_channel{quadpath_msgs::channels::kCommand};  ///< --command-channel.
  std::string status_channel{quadpath_msgs::channels::kStatus};    ///< --status-channel ("" disables).
  std::string path_out_channel{quadpath_msgs::channels::kPath};    ///< --path-out-channel: the path in use, once at start and on request ("" disables).
  std::string path_request_channel{quadpath_msgs::channels::kPathRequest};  ///< --path-request-channel: any message here -> path_t again ("" disables).
  /// --battery-channel: battery_state_t messages feed the energy reserve in controller_status_t ("" disables).
  std::string battery_channel{quadpath_msgs::channels::kBattery};
  std::string battery_spec{kDefaultBatterySpec};  ///< --battery SPEC: the pack (quadpath/models/model_spec.hpp).
  EnergyReserveParams reserve{};                 ///< The reserve's estimator; its battery is --battery's, set at validation.
  double spin_us{0.0};                           ///< --spin-us: wake this early and spin to the deadline [us].
  SchedulingOptions scheduling{};                ///< --realtime, --rt-priority, --cpu (app_util.hpp).
  std::string stats_json;                        ///< --stats-json FILE: timing statistics at exit.
  bool quiet{false};                             ///< --quiet: no start-up line.
};

/// Parses argv (config file first, then flags on top) and validates. Throws UsageError naming the flag and value.
[[nodiscard]] ParseResult parse_node_options(int argc, const char* const* argv, NodeOptions& options);

/// The --help text (defaults printed from NodeOptions{}).
[[nodiscard]] std::string node_help();

/// Every option name quadpath-node accepts (without the leading --).
[[nodiscard]] std::vector<std::string> node_option_names();

}  // namespace quadpath::apps
