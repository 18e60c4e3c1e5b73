#pragma once
/// What quadpath-node reports: its timing figures and the policy's counters, in controller_status_t while it
/// runs, and as text (stdout) and JSON (--stats-json) at exit.
#include <cstdint>
#include <string>

#include "common/loop_stats.hpp"
#include "node/node_options.hpp"
#include "quadpath/energy/energy_reserve.hpp"
#include "quadpath/policy/command_policy.hpp"
#include "quadpath/policy/path_switch_policy.hpp"
#include "quadpath_msgs/controller_status_t.hpp"

namespace quadpath::apps {

/// The loop's timing figures, filled without allocating.
struct NodeTiming {
  DurationHistogram jitter;            ///< Wake-up after the deadline [us].
  DurationHistogram compute;           ///< Wake-up (or state arrival) to command sent [us].
  DurationHistogram update;            ///< The controller's update() [us].
  DurationHistogram work;              ///< Wake-up to command encoded: everything but lcm_publish [us].
  DurationHistogram state_to_command;  ///< A state received to its command sent [us].
  /// A cycle that swapped a new path in: its wake-up (or the swap) to its command sent, the first update on the
  /// new path (a search of the whole path) included [us].
  DurationHistogram path_switch;
  int64_t cycles{0};                   ///< Cycles run.
  int64_t overruns{0};                 ///< Deadlines missed.
  int64_t deadlines{0};                ///< Deadlines elapsed, served or missed.
  int64_t period_ns{0};                ///< [ns].
  int64_t first_wake_ns{0};            ///< [ns].
  int64_t last_wake_ns{0};             ///< [ns].

  /// Cycles per second between the first and the latest wake-up, on the monotonic clock: rate_hz [Hz].
  [[nodiscard]] double wake_rate() const noexcept;
  /// Cycles run per second of deadlines elapsed: below the target exactly when deadlines were missed [Hz].
  [[nodiscard]] double deadline_rate() const noexcept;
};

/// Everything one report reads.
struct NodeReport {
  const NodeOptions& options;
  const NodeTiming& timing;
  const CommandPolicyCounters& counters;
  int64_t paths_refused{0};
  int8_t path_refusal{0};    ///< controller_status_t.PATH_* of the last refusal.
  int stop_signal{0};        ///< 0: --duration.
  double elapsed_s{0.0};     ///< First deadline to stop [s].
  int64_t loop_allocations{0};
  PathSwitchCounters paths{};  ///< Paths received, refused, switched in (the two fields above are its refusals).
  int64_t path_utime{0};       ///< path_t.utime of the path in use [us].
  double path_publish_us{-1.0};  ///< The builder's send of the last new path it republished [us] (-1: none).
  const ReserveState* reserve{nullptr};  ///< The energy reserve at its last forecast (null: --battery-channel "").
};

/// Fills the status message (allocates nothing).
void fill_status(quadpath_msgs::controller_status_t& m, const NodeReport& r, CommandStatus status, double state_age_s,
                 int64_t wall_us) noexcept;

/// Fills the energy reserve fields of the status message (NaN until a battery state was used; allocates nothing).
void fill_reserve(quadpath_msgs::controller_status_t& m, const ReserveState& r) noexcept;

/// The lines printed at exit.
[[nodiscard]] std::string report_text(const NodeReport& r);

/// The --stats-json document.
[[nodiscard]] std::string report_json(const NodeReport& r);

}  // namespace quadpath::apps
