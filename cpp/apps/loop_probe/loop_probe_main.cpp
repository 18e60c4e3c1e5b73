// quadpath-loop-probe: measures an onboard loop from the outside, over LCM. Publishes vehicle_state_t at a
// fixed rate on absolute CLOCK_MONOTONIC deadlines (event_loop.hpp), stamped with this machine's wall clock,
// and times every velocity_command_t that comes back: round trip = command received - the send time of the
// state it answers (matched by state_seq), and the interval between commands. The benchmark harness of
// benchmarks/bench_loop.py; useful on a vehicle too.
#include <lcm/lcm.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "common/app_util.hpp"
#include "common/event_loop.hpp"
#include "common/files.hpp"
#include "common/json_writer.hpp"
#include "common/loop_stats.hpp"
#include "common/msg_guard.hpp"
#include "common/options.hpp"
#include "quadpath_msgs/channels.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace {

using namespace quadpath::apps;
using CommandMsg = quadpath_msgs::velocity_command_t;

struct ProbeOptions {
  double rate_hz{100.0};
  double duration_s{5.0};
  double warmup_s{0.5};
  std::array<double, 4> pose{8.05, 0.0, 1.0, 1.5707963267948966};
  std::string state_channel{quadpath_msgs::channels::kState};
  std::string command_channel{quadpath_msgs::channels::kCommand};
  std::string json;
  std::string lcm_url;
  bool realtime{false};
};

class Probe final : public LoopHandler {
 public:
  Probe(const ProbeOptions& o, lcm_t* lcm)
      : o_(o), lcm_(lcm), total_(static_cast<std::size_t>(std::ceil((o.duration_s + o.warmup_s) * o.rate_hz)) + 1) {
    sent_ns_.assign(total_, 0);
    state_.position[0] = o.pose[0];
    state_.position[1] = o.pose[1];
    state_.position[2] = o.pose[2];
    state_.yaw = o.pose[3];
    state_.source = "quadpath-loop-probe";
    buf_.resize(static_cast<std::size_t>(state_.getEncodedSize()) + 64);
  }

  void start(int64_t first_deadline_ns) {
    measure_from_ns_ = first_deadline_ns + static_cast<int64_t>(o_.warmup_s * 1e9);
    end_ns_ = measure_from_ns_ + static_cast<int64_t>(o_.duration_s * 1e9);
  }

  bool on_tick(const Tick&) noexcept override {
    const int64_t now = monotonic_ns();
    if (now >= end_ns_ + 100000000LL) return false;  // 100 ms after the last state for the last answers
    if (now < end_ns_ && seq_ < total_) {
      state_.seq = static_cast<int64_t>(seq_);
      state_.utime = wall_utime();
      const int len = state_.encode(buf_.data(), 0, static_cast<int>(buf_.size()));
      const int64_t sent = monotonic_ns();
      if (sent >= measure_from_ns_) sent_ns_[seq_] = sent;
      if (len > 0) lcm_publish(lcm_, o_.state_channel.c_str(), buf_.data(), static_cast<unsigned>(len));
      ++seq_;
    }
    return true;
  }

  static void on_command(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* p = static_cast<Probe*>(user);
    const int64_t now = monotonic_ns();
    if (check_velocity_command(rbuf->data, rbuf->data_size) != WireCheck::Ok ||
        p->cmd_.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) {
      return;
    }
    if (now < p->measure_from_ns_) return;
    ++p->commands_;
    if (p->last_command_ns_ > 0) p->interval_.add(static_cast<double>(now - p->last_command_ns_) * 1e-3);
    p->last_command_ns_ = now;
    const int64_t seq = p->cmd_.state_seq;
    if (p->cmd_.status == CommandMsg::STATUS_TRACKING && seq >= 0 && seq < static_cast<int64_t>(p->sent_ns_.size()) &&
        p->sent_ns_[static_cast<std::size_t>(seq)] > 0) {
      p->round_trip_.add(static_cast<double>(now - p->sent_ns_[static_cast<std::size_t>(seq)]) * 1e-3);
      p->sent_ns_[static_cast<std::size_t>(seq)] = 0;  // count each state once (timer mode repeats it)
      ++p->matched_;
    }
  }

  void report() const {
    std::printf("quadpath-loop-probe: %zu states sent, %lld commands, %lld answered states timed\n"
                "  round trip: p50 %.1f us, p99 %.1f us, max %.1f us\n"
                "  command interval: p50 %.1f us, p99 %.1f us, max %.1f us\n",
                seq_, static_cast<long long>(commands_), static_cast<long long>(matched_), round_trip_.percentile(0.5),
                round_trip_.percentile(0.99), round_trip_.max(), interval_.percentile(0.5), interval_.percentile(0.99),
                interval_.max());
    std::fflush(stdout);
    if (o_.json.empty()) return;
    JsonWriter js;
    js.field("states_sent", static_cast<int64_t>(seq_)).field("commands", commands_).field("matched", matched_);
    write_summary(js, "round_trip_us", round_trip_);
    write_summary(js, "command_interval_us", interval_);
    const std::string error = write_output_file(o_.json, js.str());
    if (!error.empty()) std::fprintf(stderr, "quadpath-loop-probe: warning: cannot write '%s': %s\n", o_.json.c_str(), error.c_str());
  }

 private:
  const ProbeOptions& o_;
  lcm_t* lcm_;
  std::size_t total_;
  std::vector<int64_t> sent_ns_;  // send time per state seq
  quadpath_msgs::vehicle_state_t state_{};
  std::vector<uint8_t> buf_;
  std::size_t seq_{0};
  DurationHistogram round_trip_;
  DurationHistogram interval_;
  int64_t last_command_ns_{0};
  int64_t commands_{0};
  int64_t matched_{0};
  int64_t measure_from_ns_{0};
  int64_t end_ns_{0};
  CommandMsg cmd_{};
};

const char* kHelp =
    "usage: quadpath-loop-probe [--rate HZ] [--duration S] [--warmup S] [--json FILE] [--lcm-url URL]\n"
    "                           [--state-channel CH] [--command-channel CH] [--realtime] [--config FILE]\n"
    "Publishes vehicle_state_t at HZ (default 100, at most 10000) on absolute deadlines for --warmup (default 0.5,\n"
    "at most 60) plus --duration seconds (default 5, at most 600), and times the velocity_command_t answers:\n"
    "round trip (state sent to its command received, matched by state_seq) and command intervals.\n";

}  // namespace

int main(int argc, char** argv) {
  std::optional<StopSignals> signals = block_stop_signals("quadpath-loop-probe");
  if (!signals) return 3;
  ProbeOptions o;
  try {
    OptionParser p;
    p.add_number("rate", o.rate_hz, {0.0, 10000.0, true, false, "Hz"});
    p.add_number("duration", o.duration_s, {0.0, 600.0, true, false, "s"});  // bounds the send-time table
    p.add_number("warmup", o.warmup_s, {0.0, 60.0, false, false, "s"});
    p.add_string("json", o.json);
    p.add_string("lcm-url", o.lcm_url);
    p.add_string("state-channel", o.state_channel, LCM_MAX_CHANNEL_NAME_LENGTH);
    p.add_string("command-channel", o.command_channel, LCM_MAX_CHANNEL_NAME_LENGTH);
    p.add_flag("realtime", o.realtime);
    const ParseResult r = p.parse(argc, argv);
    if (r != ParseResult::Run) {
      std::fputs(kHelp, stdout);
      return 0;
    }
    if (!o.json.empty()) check_output_path(o.json, "--json");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-loop-probe: error: %s\n", e.what());
    return 2;
  }
  const std::string url = resolve_lcm_url(o.lcm_url);
  lcm_t* lcm = open_lcm(url, "quadpath-loop-probe");
  if (lcm == nullptr) return 3;
  if (o.realtime) {  // before the first subscription: liblcm's receive thread inherits the policy
    for (const auto& w : try_realtime(70)) std::fprintf(stderr, "quadpath-loop-probe: warning: %s\n", w.c_str());
  }
  int code = 0;
  try {
    Probe probe(o, lcm);
    lcm_subscribe(lcm, o.command_channel.c_str(), &Probe::on_command, &probe);
    DeadlineTimer timer;
    set_fine_timer_slack();
    const auto period = static_cast<int64_t>(std::llround(1e9 / o.rate_hz));
    const int64_t first = monotonic_ns() + period;
    probe.start(first);
    timer.start(first, period);
    (void)run_event_loop(lcm, timer, *signals, probe);
    probe.report();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-loop-probe: error: %s\n", e.what());
    code = 3;
  }
  lcm_destroy(lcm);
  return code;
}
