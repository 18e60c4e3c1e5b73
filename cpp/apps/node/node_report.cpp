#include "node/node_report.hpp"

#include <cstdarg>
#include <cstdio>

#include "common/event_loop.hpp"
#include "common/json_writer.hpp"

namespace quadpath::apps {
namespace {

std::string printf_string(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string printf_string(const char* format, ...) {
  va_list args;
  va_start(args, format);
  va_list copy;
  va_copy(copy, args);
  const int n = std::vsnprintf(nullptr, 0, format, copy);
  va_end(copy);
  std::string s(n > 0 ? static_cast<std::size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(&s[0], s.size() + 1, format, args);
  va_end(args);
  return s;
}

long long ll(int64_t v) { return static_cast<long long>(v); }

}  // namespace

double NodeTiming::wake_rate() const noexcept {
  const double span = static_cast<double>(last_wake_ns - first_wake_ns) * 1e-9;
  return span > 0.0 && cycles > 1 ? static_cast<double>(cycles - 1) / span : 0.0;
}

double NodeTiming::deadline_rate() const noexcept {
  const double span = static_cast<double>((deadlines - 1) * period_ns) * 1e-9;
  return span > 0.0 && cycles > 1 ? static_cast<double>(cycles - 1) / span : 0.0;
}

void fill_status(quadpath_msgs::controller_status_t& m, const NodeReport& r, CommandStatus status, double state_age_s,
                 int64_t wall_us) noexcept {
  const NodeTiming& t = r.timing;
  const CommandPolicyCounters& k = r.counters;
  m.utime = wall_us;
  m.target_rate_hz = r.options.rate_hz;
  m.rate_hz = t.wake_rate();
  m.jitter_p50_us = t.jitter.percentile(0.50);
  m.jitter_p99_us = t.jitter.percentile(0.99);
  m.jitter_max_us = t.jitter.max();
  m.compute_p99_us = t.compute.percentile(0.99);
  m.cycles = t.cycles;
  m.overruns = t.overruns;
  m.state_age_s = state_age_s;
  m.states_received = k.states_received;
  m.states_rejected = k.states_refused();
  m.states_lost = k.states_lost;
  m.hover_cycles = k.hover_commands;
  m.status = static_cast<int8_t>(status);
  m.states_replayed = k.states_replayed;
  m.states_untimely = k.states_too_old + k.states_from_future;
  m.path_requests = k.path_requests;
  m.path_answers = k.path_answers;
  m.paths_refused = r.paths_refused;
  m.path_refusal = r.path_refusal;
  m.paths_received = r.paths.received;
  m.path_switches = r.paths.switches;
  m.path_utime = r.path_utime;
}

void fill_reserve(quadpath_msgs::controller_status_t& m, const ReserveState& r) noexcept {
  m.battery_states = r.states_used;
  m.battery_states_invalid = r.states_invalid;
  m.reserve_soc = 100.0 * r.soc;
  m.reserve_soc_std = 100.0 * r.soc_std;
  m.reserve_r0_ohm = r.r0;
  m.reserve_power_w = r.power;
  m.reserve_speed_mps = r.speed;
  m.reserve_time_s = r.remaining_time;
  m.reserve_distance_m = r.remaining_distance;
  m.reserve_time_to_end_s = r.time_to_end;
  m.reserve_landing_voltage = r.landing_voltage;
  m.reserve_empty = r.empty ? 1 : 0;
}

std::string report_text(const NodeReport& r) {
  const NodeTiming& t = r.timing;
  const CommandPolicyCounters& k = r.counters;
  const auto& o = r.options;
  std::string s = printf_string(
      "quadpath-node: stopped (%s) after %.3f s\n"
      "  loop: %lld cycles at %.3f Hz (target %.3f Hz; measured by wake-up times, %.3f Hz by deadlines served), overruns %lld\n"
      "  jitter (wake-up after deadline): p50 %.1f us, p99 %.1f us, max %.1f us\n"
      "  compute (wake-up to command sent): p50 %.1f us, p99 %.1f us, max %.1f us; controller update p50 %.1f us, p99 %.1f us\n"
      "  state-to-command (state received to command sent): p50 %.1f us, p99 %.1f us, max %.1f us\n",
      stop_name(r.stop_signal), r.elapsed_s, ll(t.cycles), t.wake_rate(), o.rate_hz, t.deadline_rate(), ll(t.overruns),
      t.jitter.percentile(0.5), t.jitter.percentile(0.99), t.jitter.max(), t.compute.percentile(0.5),
      t.compute.percentile(0.99), t.compute.max(), t.update.percentile(0.5), t.update.percentile(0.99),
      t.state_to_command.percentile(0.5), t.state_to_command.percentile(0.99), t.state_to_command.max());
  s += printf_string(
      "  states: %lld received, %lld invalid (NaN/inf), %lld beyond the bounds (no vehicle's), %lld seq jumps beyond"
      " 2^31, %lld undecodable, %lld dropped (gaps in seq)\n"
      "  states ignored: %lld replayed (seq not advancing), %lld too old and %lld from the future by their utime%s\n"
      "  stale hovers: %lld for want of an arrival, %lld by the states' utime, %lld while only replays came; %lld state streams\n"
      "  commands: %lld sent, %lld hover (besides the final stopping one), %lld non-finite replaced by hover\n"
      "  path: %lld requests, %lld answers (at most one per %.3g s), %lld path_t refused\n"
      "  heap allocations inside the loop (malloc/new of the loop thread, liblcm included): %lld\n",
      ll(k.states_received), ll(k.states_invalid), ll(k.states_implausible), ll(k.states_seq_jump),
      ll(k.states_undecodable), ll(k.states_lost), ll(k.states_replayed),
      ll(k.states_too_old), ll(k.states_from_future), o.policy.trust_arrival_time ? " (not judged: --trust-arrival-time)" : "",
      ll(k.stale_by_arrival), ll(k.stale_by_stamp), ll(k.stale_by_replay), ll(k.streams), ll(k.commands), ll(k.hover_commands),
      ll(k.commands_nonfinite), ll(k.path_requests), ll(k.path_answers), o.policy.path_request_interval,
      ll(r.paths_refused), ll(r.loop_allocations));
  if (r.reserve != nullptr) {
    const ReserveState& e = *r.reserve;
    if (e.states_used == 0) {
      s += printf_string("  energy reserve: no battery_state_t used on %s (%lld ignored)\n", o.battery_channel.c_str(),
                         ll(e.states_invalid));
    } else {
      s += printf_string(
          "  energy reserve (%s, %lld battery states, %lld ignored): SOC %.1f +- %.1f %%, R0 %.4f Ohm per cell, %.1f W "
          "mean; %.0f s and %.0f m left to the cut-off%s\n",
          o.battery_spec.c_str(), ll(e.states_used), ll(e.states_invalid), 100.0 * e.soc, 100.0 * e.soc_std, e.r0, e.power,
          e.remaining_time, e.remaining_distance, e.empty ? " (EMPTY: the cut-off comes first)" : "");
    }
  }
  if (!o.path_channel.empty()) {
    const PathSwitchCounters& p = r.paths;
    s += printf_string(
        "  new paths on %s: %lld received, %lld switched in, %lld refused (%lld undecodable, %lld too large, %lld "
        "invalid), %lld superseded while waiting; switch cycle p50 %.1f us, max %.1f us\n",
        o.path_channel.c_str(), ll(p.received), ll(p.switches), ll(p.refused), ll(p.refused_by[1]),
        ll(p.refused_by[2]), ll(p.refused_by[3]), ll(p.superseded), t.path_switch.percentile(0.5), t.path_switch.max());
  }
  return s;
}

std::string report_json(const NodeReport& r) {
  const NodeTiming& t = r.timing;
  const CommandPolicyCounters& k = r.counters;
  JsonWriter js;
  js.field("stopped_by", stop_name(r.stop_signal))
      .field("elapsed_s", r.elapsed_s)
      .field("target_rate_hz", r.options.rate_hz)
      .field("rate_hz", t.wake_rate())
      .field("deadline_rate_hz", t.deadline_rate())
      .field("cycles", t.cycles)
      .field("overruns", t.overruns);
  write_summary(js, "jitter_us", t.jitter);
  write_summary(js, "compute_us", t.compute);
  write_summary(js, "work_us", t.work);
  write_summary(js, "update_us", t.update);
  write_summary(js, "state_to_command_us", t.state_to_command);
  write_summary(js, "path_switch_us", t.path_switch);
  js.field("states_received", k.states_received)
      .field("states_accepted", k.states_accepted)
      .field("states_invalid", k.states_invalid)
      .field("states_implausible", k.states_implausible)
      .field("states_seq_jump", k.states_seq_jump)
      .field("states_undecodable", k.states_undecodable)
      .field("states_replayed", k.states_replayed)
      .field("states_too_old", k.states_too_old)
      .field("states_from_future", k.states_from_future)
      .field("states_lost", k.states_lost)
      .field("state_streams", k.streams)
      .field("stale_by_arrival", k.stale_by_arrival)
      .field("stale_by_stamp", k.stale_by_stamp)
      .field("stale_by_replay", k.stale_by_replay)
      .field("trust_arrival_time", r.options.policy.trust_arrival_time)
      .field("max_position", r.options.policy.bounds.max_position)
      .field("commands_sent", k.commands)
      .field("hover_commands", k.hover_commands)
      .field("commands_nonfinite", k.commands_nonfinite);
  js.begin("commands_by_status");
  for (int s = 0; s < kCommandStatusCount; ++s) {
    js.field(to_string(static_cast<CommandStatus>(s)), k.by_status[static_cast<std::size_t>(s)]);
  }
  js.end()
      .field("path_requests", k.path_requests)
      .field("path_answers", k.path_answers)
      .field("paths_refused", r.paths_refused)
      .field("path_refusal", static_cast<int64_t>(r.path_refusal))
      .field("paths_received", r.paths.received)
      .field("path_switches", r.paths.switches)
      .field("path_builds", r.paths.builds)
      .field("paths_superseded", r.paths.superseded)
      .field("path_utime", r.path_utime)
      .field("path_publish_last_us", r.path_publish_us);
  js.begin("paths_refused_by");
  for (int k = 1; k < kPathRefusalCount; ++k) {
    js.field(to_string(static_cast<PathRefusal>(k)), r.paths.refused_by[static_cast<std::size_t>(k)]);
  }
  js.end()
      .field("loop_heap_allocations", r.loop_allocations);
  if (r.reserve != nullptr) {
    const ReserveState& e = *r.reserve;
    js.begin("energy_reserve")
        .field("battery", r.options.battery_spec)
        .field("battery_states", e.states_used)
        .field("battery_states_invalid", e.states_invalid)
        .field("soc_pct", 100.0 * e.soc)
        .field("soc_std_pct", 100.0 * e.soc_std)
        .field("r0_ohm", e.r0)
        .field("power_w", e.power)
        .field("speed_mps", e.speed)
        .field("time_s", e.remaining_time)
        .field("distance_m", e.remaining_distance)
        .field("time_to_end_s", e.time_to_end)
        .field("landing_voltage", e.landing_voltage)
        .field("empty", e.empty)
        .end();
  }
  return js.str();
}

}  // namespace quadpath::apps
