// quadpath-loop-probe: measures an onboard loop from the outside, over LCM. Publishes vehicle_state_t at a
// fixed rate on absolute CLOCK_MONOTONIC deadlines (timerfd) and times every velocity_command_t that comes
// back: round trip = command received - the send time of the state it answers (matched by state_seq), and
// the interval between commands. The benchmark harness of benchmarks/bench_loop.py; useful on a vehicle too.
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
#include <string>
#include <vector>

#include "app_util.hpp"
#include "loop_stats.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace {

using namespace quadpath::apps;

struct Probe {
  double rate_hz{100.0};
  double duration_s{5.0};
  double warmup_s{0.5};
  std::array<double, 4> pose{8.05, 0.0, 1.0, 1.5707963267948966};
  std::string state_channel{"QUADPATH_STATE"};
  std::string command_channel{"QUADPATH_COMMAND"};
  std::string json;
  std::string lcm_url;
  bool realtime{false};

  std::vector<int64_t> sent_ns;  // send time per state seq
  DurationHistogram round_trip;
  DurationHistogram interval;
  int64_t last_command_ns{0};
  int64_t commands{0};
  int64_t matched{0};
  int64_t measure_from_ns{0};
  quadpath_msgs::velocity_command_t cmd{};

  static void on_command(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* p = static_cast<Probe*>(user);
    const int64_t now = monotonic_ns();
    if (p->cmd.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) return;
    if (now < p->measure_from_ns) return;
    ++p->commands;
    if (p->last_command_ns > 0) p->interval.add(static_cast<double>(now - p->last_command_ns) * 1e-3);
    p->last_command_ns = now;
    const int64_t seq = p->cmd.state_seq;
    if (p->cmd.status == 0 && seq >= 0 && seq < static_cast<int64_t>(p->sent_ns.size()) && p->sent_ns[static_cast<std::size_t>(seq)] > 0) {
      p->round_trip.add(static_cast<double>(now - p->sent_ns[static_cast<std::size_t>(seq)]) * 1e-3);
      p->sent_ns[static_cast<std::size_t>(seq)] = 0;  // count each state once (timer mode repeats it)
      ++p->matched;
    }
  }
};

const char* kHelp =
    "usage: quadpath-loop-probe [--rate HZ] [--duration S] [--warmup S] [--json FILE] [--lcm-url URL]\n"
    "                           [--state-channel CH] [--command-channel CH] [--realtime]\n"
    "Publishes vehicle_state_t at HZ on absolute deadlines and times the velocity_command_t answers:\n"
    "round trip (state sent to its command received, matched by state_seq) and command intervals.\n";

}  // namespace

int main(int argc, char** argv) {
  Probe p;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--help") {
        std::fputs(kHelp, stdout);
        return 0;
      }
      if (a == "--realtime") {
        p.realtime = true;
        continue;
      }
      if (i + 1 >= argc) throw UsageError("option " + a + " needs a value (see --help)");
      const std::string v = argv[++i];
      if (a == "--rate") p.rate_hz = parse_double(v, a);
      else if (a == "--duration") p.duration_s = parse_double(v, a);
      else if (a == "--warmup") p.warmup_s = parse_double(v, a);
      else if (a == "--json") p.json = v;
      else if (a == "--lcm-url") p.lcm_url = v;
      else if (a == "--state-channel") p.state_channel = v;
      else if (a == "--command-channel") p.command_channel = v;
      else throw UsageError("unknown option '" + a + "' (see --help)");
    }
    if (!(p.rate_hz > 0.0 && p.rate_hz <= 10000.0)) throw UsageError("--rate must be in (0, 10000] Hz");
    if (!(p.duration_s > 0.0 && p.warmup_s >= 0.0)) throw UsageError("--duration must be > 0 and --warmup >= 0");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-loop-probe: error: %s\n", e.what());
    return 2;
  }
  const std::string url = resolve_lcm_url(p.lcm_url);
  lcm_t* lcm = lcm_create(url.empty() ? nullptr : url.c_str());
  if (lcm == nullptr) {
    std::fprintf(stderr, "quadpath-loop-probe: error: cannot open LCM at '%s'\n", url.c_str());
    return 3;
  }
  if (p.realtime) {  // before the first subscription: liblcm's receive thread inherits the policy
    for (const auto& w : try_realtime(70)) std::fprintf(stderr, "quadpath-loop-probe: warning: %s\n", w.c_str());
  }
  lcm_subscribe(lcm, p.command_channel.c_str(), &Probe::on_command, &p);
  const auto total = static_cast<std::size_t>(std::ceil((p.duration_s + p.warmup_s) * p.rate_hz)) + 1;
  p.sent_ns.assign(total, 0);
  quadpath_msgs::vehicle_state_t s{};
  s.position[0] = p.pose[0];
  s.position[1] = p.pose[1];
  s.position[2] = p.pose[2];
  s.yaw = p.pose[3];
  s.source = "quadpath-loop-probe";
  std::vector<uint8_t> buf(static_cast<std::size_t>(s.getEncodedSize()) + 64);

  const sigset_t mask = block_stop_signals();
  const int sig_fd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
  const int timer_fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
  set_fine_timer_slack();
  const auto period = static_cast<int64_t>(std::llround(1e9 / p.rate_hz));
  const int64_t start = monotonic_ns() + period;
  p.measure_from_ns = start + static_cast<int64_t>(p.warmup_s * 1e9);
  itimerspec spec{};
  spec.it_value.tv_sec = start / 1000000000LL;
  spec.it_value.tv_nsec = start % 1000000000LL;
  spec.it_interval.tv_sec = period / 1000000000LL;
  spec.it_interval.tv_nsec = period % 1000000000LL;
  timerfd_settime(timer_fd, TFD_TIMER_ABSTIME, &spec, nullptr);
  const int lcm_fd = lcm_get_fileno(lcm);
  std::array<pollfd, 3> fds{{{timer_fd, POLLIN, 0}, {lcm_fd, POLLIN, 0}, {sig_fd, POLLIN, 0}}};
  std::size_t seq = 0;
  const int64_t end = p.measure_from_ns + static_cast<int64_t>(p.duration_s * 1e9);
  while (monotonic_ns() < end + 100000000LL) {  // 100 ms after the last state for the last answers
    if (poll(fds.data(), fds.size(), 10) < 0 && errno != EINTR) break;
    if (fds[2].revents & POLLIN) break;
    if (fds[1].revents & POLLIN) drain_lcm(lcm, 64);
    if (fds[0].revents & POLLIN) {
      uint64_t n = 0;
      if (read(timer_fd, &n, sizeof(n)) == sizeof(n) && monotonic_ns() < end && seq < total) {
        s.seq = static_cast<int64_t>(seq);
        s.utime = wall_utime();
        const int len = s.encode(buf.data(), 0, static_cast<int>(buf.size()));
        const int64_t now = monotonic_ns();
        if (now >= p.measure_from_ns) p.sent_ns[seq] = now;
        lcm_publish(lcm, p.state_channel.c_str(), buf.data(), static_cast<unsigned>(len));
        ++seq;
      }
    }
  }
  std::printf("quadpath-loop-probe: %zu states sent, %lld commands, %lld answered states timed\n"
              "  round trip: p50 %.1f us, p99 %.1f us, max %.1f us\n"
              "  command interval: p50 %.1f us, p99 %.1f us, max %.1f us\n",
              seq, static_cast<long long>(p.commands), static_cast<long long>(p.matched), p.round_trip.percentile(0.5),
              p.round_trip.percentile(0.99), p.round_trip.max(), p.interval.percentile(0.5), p.interval.percentile(0.99),
              p.interval.max());
  if (!p.json.empty()) {
    std::ofstream js(p.json);
    js << "{\"states_sent\": " << seq << ", \"commands\": " << p.commands << ", \"matched\": " << p.matched
       << ", \"round_trip_us\": {\"p50\": " << p.round_trip.percentile(0.5) << ", \"p99\": " << p.round_trip.percentile(0.99)
       << ", \"max\": " << p.round_trip.max() << ", \"count\": " << p.round_trip.count() << "}"
       << ", \"command_interval_us\": {\"p50\": " << p.interval.percentile(0.5) << ", \"p99\": " << p.interval.percentile(0.99)
       << ", \"max\": " << p.interval.max() << ", \"count\": " << p.interval.count() << "}}\n";
  }
  close(timer_fd);
  close(sig_fd);
  lcm_destroy(lcm);
  return 0;
}
