// quadpath-node: the onboard loop. Subscribes to vehicle_state_t, runs PathFollowingController at a fixed
// rate on absolute CLOCK_MONOTONIC deadlines (an interval timerfd), publishes velocity_command_t.
//
// One thread, one poll() over {timerfd, LCM fd, signalfd}: LCM messages are handled the moment they are
// readable (so a state's arrival time is exact and the loop never blocks on a receive), the cycle runs when
// the timer expires, SIGINT/SIGTERM arrive as events. Everything the loop touches is allocated before it
// starts; the loop thread's heap allocations (malloc interposed: liblcm's and GLib's count too) are counted
// and reported.
#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <lcm/lcm.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "app_util.hpp"
#include "loop_stats.hpp"
#include "node_options.hpp"
#include "path_spec.hpp"
#include "quadpath/controller.hpp"
#include "quadpath_msgs/controller_status_t.hpp"
#include "quadpath_msgs/path_t.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace quadpath::apps {
extern std::atomic<int64_t> g_heap_allocations;
extern thread_local bool g_count_allocations;
}

namespace {

using namespace quadpath;
using namespace quadpath::apps;

/// velocity_command_t.status codes (see lcm_types/velocity_command_t.lcm).
enum CommandStatus : int8_t {
  kTracking = 0,
  kEndReached = 1,
  kInvalidState = 2,
  kStaleState = 3,
  kNoState = 4,
  kStopping = 5,
};

constexpr int kMaxHandlesPerWake = 64;  // bounds the work a message flood can put between two cycles
constexpr std::size_t kSourceCapacity = 256;

bool all_finite(const quadpath_msgs::velocity_command_t& c) noexcept {
  bool ok = std::isfinite(c.desired_speed) && std::isfinite(c.progress);
  for (int i = 0; i < 4; ++i) {
    ok = ok && std::isfinite(c.velocity_body[i]) && std::isfinite(c.error[i]) && std::isfinite(c.reference[i]);
  }
  return ok;
}

bool all_finite(const quadpath_msgs::vehicle_state_t& s) noexcept {
  bool ok = std::isfinite(s.yaw) && std::isfinite(s.yaw_rate);
  for (int i = 0; i < 3; ++i) {
    ok = ok && std::isfinite(s.position[i]) && std::isfinite(s.velocity_body[i]) && std::isfinite(s.attitude[i]);
  }
  return ok;
}

quadpath_msgs::path_t path_message(const Path& path, const std::string& name) {
  quadpath_msgs::path_t m;
  m.utime = 0;
  m.num_points = path.size();
  const auto n = static_cast<std::size_t>(path.size());
  m.x.resize(n);
  m.y.resize(n);
  m.z.resize(n);
  m.yaw.resize(n);
  for (int i = 0; i < path.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    m.x[k] = path.points()(0, i);
    m.y[k] = path.points()(1, i);
    m.z[k] = path.points()(2, i);
    m.yaw[k] = path.yaw()(i);
  }
  m.has_yaw = path.has_yaw();
  m.closed = path.closed();
  m.name = name;
  return m;
}

class Node {
 public:
  Node(const NodeOptions& options, Path path, lcm_t* lcm, int sig_fd)
      : o_(options),
        controller_(std::move(path), options.controller),
        lcm_(lcm),
        sig_fd_(sig_fd),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / options.rate_hz))),
        timeout_ns_(static_cast<int64_t>(std::llround(options.state_timeout_s * 1e9))),
        status_every_(std::max<int64_t>(1, std::llround(options.rate_hz / options.status_rate_hz))),
        spin_ns_(static_cast<int64_t>(std::llround(options.spin_us * 1e3))) {
    latest_.source.reserve(kSourceCapacity);
    source_length_offset_ = quadpath_msgs::vehicle_state_t().getEncodedSize() - 5;
    incoming_.source.reserve(kSourceCapacity);
    command_buf_.resize(static_cast<std::size_t>(quadpath_msgs::velocity_command_t().getEncodedSize()) + 64);
    status_buf_.resize(static_cast<std::size_t>(quadpath_msgs::controller_status_t().getEncodedSize()) + 64);
    path_msg_ = path_message(controller_.path(), options.path_spec);
    path_buf_.resize(static_cast<std::size_t>(path_msg_.getEncodedSize()));
    path_len_ = path_msg_.encode(path_buf_.data(), 0, static_cast<int>(path_buf_.size()));
    // Touch the command once so every lazily initialised piece (type hashes) exists before the loop.
    command_.seq = -1;
    (void)command_.encode(command_buf_.data(), 0, static_cast<int>(command_buf_.size()));
    (void)status_.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
    (void)quadpath_msgs::vehicle_state_t::getHash();
  }

  /// Runs until a signal or --duration; returns the process exit code.
  int run() {
    subscription_ = lcm_subscribe(lcm_, o_.state_channel.c_str(), &Node::on_state, this);
    if (subscription_ == nullptr) {
      std::fprintf(stderr, "quadpath-node: error: cannot subscribe to '%s'\n", o_.state_channel.c_str());
      return 3;
    }
    if (!o_.path_request_channel.empty()) {
      request_subscription_ = lcm_subscribe(lcm_, o_.path_request_channel.c_str(), &Node::on_path_request, this);
    }
    const int lcm_fd = lcm_get_fileno(lcm_);
    const int sig_fd = sig_fd_;  // SIGINT/SIGTERM were blocked first thing in main()
    const int timer_fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (timer_fd < 0) {
      std::fprintf(stderr, "quadpath-node: error: timerfd: %s\n", std::strerror(errno));
      return 3;
    }
    set_fine_timer_slack();
    // Warm up (and publish the path once) before the first deadline is set: the warm-up may take up to
    // 500 ms, which must not count as missed deadlines or jitter.
    warm_up_lcm();
    path_requested_ = false;

    start_ns_ = monotonic_ns() + period_ns_;  // first deadline one period from now
    // With --spin-us the timer fires that much before each deadline and the loop spins the rest of the
    // way: the kernel's wake-up latency is hidden at the cost of CPU time.
    const int64_t timer_start = start_ns_ - spin_ns_;
    itimerspec spec{};
    spec.it_value.tv_sec = timer_start / 1000000000LL;
    spec.it_value.tv_nsec = timer_start % 1000000000LL;
    spec.it_interval.tv_sec = period_ns_ / 1000000000LL;
    spec.it_interval.tv_nsec = period_ns_ % 1000000000LL;
    timerfd_settime(timer_fd, TFD_TIMER_ABSTIME, &spec, nullptr);
    const int64_t max_cycles = o_.duration_s > 0.0 ? std::llround(o_.duration_s * o_.rate_hz) : -1;

    std::array<pollfd, 3> fds{{{timer_fd, POLLIN, 0}, {lcm_fd, POLLIN, 0}, {sig_fd, POLLIN, 0}}};
    const int64_t allocations_before = g_heap_allocations.load();
    g_count_allocations = true;  // from here on every malloc of this thread (liblcm's too) is counted
    bool stop = false;
    while (!stop) {
      const int n = poll(fds.data(), fds.size(), -1);
      if (n < 0) {
        if (errno == EINTR) continue;
        break;
      }
      if (fds[1].revents & POLLIN) drain_lcm(lcm_, kMaxHandlesPerWake);
      if (path_requested_) {  // out of the cycle: a request is answered between deadlines
        publish_path();
        path_requested_ = false;
      }
      if (fds[2].revents & POLLIN) {
        signalfd_siginfo info{};
        if (read(sig_fd, &info, sizeof(info)) > 0) stop_signal_ = static_cast<int>(info.ssi_signo);
        stop = true;
      }
      if (!stop && (fds[0].revents & POLLIN)) {
        uint64_t expirations = 0;
        if (read(timer_fd, &expirations, sizeof(expirations)) == sizeof(expirations) && expirations > 0) {
          // Lateness is measured from the oldest deadline this wake-up serves: after a missed deadline it
          // exceeds the period. Missed deadlines are counted and skipped, never made up in a burst.
          const int64_t deadline = start_ns_ + expirations_ * period_ns_;
          expirations_ += static_cast<int64_t>(expirations);
          overruns_ += static_cast<int64_t>(expirations) - 1;
          cycle(deadline);
          if (max_cycles > 0 && cycles_ >= max_cycles) stop = true;
        }
      }
    }
    g_count_allocations = false;
    loop_allocations_ = g_heap_allocations.load() - allocations_before;
    stop_ns_ = monotonic_ns();
    publish_hover(kStopping);
    publish_status(kStopping);
    lcm_unsubscribe(lcm_, subscription_);
    if (request_subscription_ != nullptr) lcm_unsubscribe(lcm_, request_subscription_);
    close(timer_fd);
    report();
    return 0;
  }

 private:
  /// liblcm 1.3's lcm_handle() takes a GLib GStaticRecMutex that allocates itself on first use, so one
  /// message must be handled before the loop. The node hears its own first message back instead of
  /// inventing a channel: the path it publishes once at start (else its first status message, else, with
  /// both disabled, the request channel): nothing appears on the bus that would not be there anyway.
  void warm_up_lcm() {
    bool got = false;
    auto handler = [](const lcm_recv_buf_t*, const char*, void* user) { *static_cast<bool*>(user) = true; };
    std::string channel;
    if (!o_.path_out_channel.empty()) {
      channel = o_.path_out_channel;
    } else if (!o_.status_channel.empty()) {
      channel = o_.status_channel;
    } else if (!o_.path_request_channel.empty()) {
      channel = o_.path_request_channel;
    }
    if (channel.empty()) {
      std::fprintf(stderr, "quadpath-node: warning: no path, status or request channel to warm liblcm up with: "
                           "the loop's first lcm_handle() will allocate once\n");
      return;
    }
    lcm_subscription_t* sub = lcm_subscribe(lcm_, channel.c_str(), handler, &got);
    if (channel == o_.path_out_channel) {
      publish_path();
    } else if (channel == o_.status_channel) {
      publish_status(kNoState);
    } else {
      const uint8_t byte = 0;  // a request for our own path: harmless to anyone listening
      lcm_publish(lcm_, channel.c_str(), &byte, 1);
    }
    const int64_t until = monotonic_ns() + 500000000LL;
    while (!got && monotonic_ns() < until) lcm_handle_timeout(lcm_, 50);
    lcm_unsubscribe(lcm_, sub);
    if (!got) {
      std::fprintf(stderr, "quadpath-node: warning: did not hear its own '%s' message within 0.5 s: the loop's "
                           "first lcm_handle() may allocate once\n", channel.c_str());
    }
  }

  void publish_path() noexcept {
    if (!o_.path_out_channel.empty()) lcm_publish(lcm_, o_.path_out_channel.c_str(), path_buf_.data(), path_len_);
  }

  static void on_path_request(const lcm_recv_buf_t*, const char*, void* user) {
    static_cast<Node*>(user)->path_requested_ = true;
  }

  static void on_state(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    static_cast<Node*>(user)->handle_state(rbuf->data, static_cast<int>(rbuf->data_size));
  }

  void handle_state(const void* data, int size) noexcept {
    const int64_t now = monotonic_ns();
    ++states_received_;
    int decoded = -1;
    if (source_length_ok(data, size)) {
      try {
        decoded = incoming_.decode(data, 0, size);
      } catch (...) {  // not expected after the check above; never let a bad message end the loop
        decoded = -1;
      }
    }
    if (decoded < 0) {
      ++states_undecodable_;
      input_bad_ = true;  // the newest thing on the state channel is not a state: hover until one arrives
      return;
    }
    if (!all_finite(incoming_)) {
      ++states_invalid_;
      input_bad_ = true;
      return;
    }
    if (have_seq_ && incoming_.seq > last_seq_ + 1) states_lost_ += incoming_.seq - last_seq_ - 1;
    have_seq_ = true;
    last_seq_ = incoming_.seq;
    std::swap(latest_, incoming_);
    latest_rx_ns_ = now;
    have_state_ = true;
    input_bad_ = false;
    fresh_ = true;
    if (o_.trigger_on_state) {
      (void)control_and_publish(now);
      compute_.add(static_cast<double>(monotonic_ns() - now) * 1e-3);
    }
  }

  /// A `source` longer than kSourceCapacity - 1 characters is refused too (undecodable: hover, counted), so
  /// the decoder never grows the preallocated string.
  /// The generated decoder throws std::length_error (allocating its message) on a string length <= 0 instead
  /// of returning -1; check it first. `source` is the last field of vehicle_state_t, so its int32 length
  /// sits at a fixed offset: the encoded size of an empty-source state minus 5 (length + NUL).
  [[nodiscard]] bool source_length_ok(const void* data, int size) const noexcept {
    if (size < source_length_offset_ + 5) return false;
    const auto* b = static_cast<const uint8_t*>(data) + source_length_offset_;
    const int32_t len = static_cast<int32_t>((uint32_t{b[0]} << 24) | (uint32_t{b[1]} << 16) | (uint32_t{b[2]} << 8) | uint32_t{b[3]});
    // Longer than the preallocated capacity: decoding would allocate in the loop, so it is refused.
    return len >= 1 && len <= size - source_length_offset_ - 4 && len <= static_cast<int32_t>(kSourceCapacity);
  }

  /// What the newest input allows at time `now`: tracking, or one of the hover statuses.
  [[nodiscard]] int8_t input_status(int64_t now) const noexcept {
    if (input_bad_) return kInvalidState;
    if (!have_state_) return kNoState;
    if (now - latest_rx_ns_ > timeout_ns_) return kStaleState;
    return kTracking;
  }

  /// Runs the controller on the newest state (or hovers) and publishes the command; returns the status.
  int8_t control_and_publish(int64_t now) noexcept {
    work_start_ns_ = now;
    int8_t status = input_status(now);
    last_state_age_s_ = have_state_ ? static_cast<double>(now - latest_rx_ns_) * 1e-9 : -1.0;
    if (status == kTracking) {
      const Vector4d x(latest_.position[0], latest_.position[1], latest_.position[2], latest_.yaw);
      const int64_t t0 = monotonic_ns();
      const Status s = controller_.update(x, out_);
      update_.add(static_cast<double>(monotonic_ns() - t0) * 1e-3);
      status = s == Status::Tracking ? kTracking : s == Status::EndReached ? kEndReached : kInvalidState;
      if (status != kInvalidState) fill_command(status);
      if (status != kInvalidState && !all_finite(command_)) {  // last line of defence: never a NaN command
        ++commands_nonfinite_;
        status = kInvalidState;
      }
      if (status == kInvalidState) {
        publish_hover(status);
      } else {
        publish_command();
      }
    } else {
      publish_hover(status);
    }
    if (fresh_ && status <= kEndReached) {
      state_to_command_.add(static_cast<double>(monotonic_ns() - latest_rx_ns_) * 1e-3);
      fresh_ = false;
    }
    last_status_ = status;
    return status;
  }

  void cycle(int64_t deadline) noexcept {
    if (spin_ns_ > 0) {
      while (monotonic_ns() < deadline) {
      }
    }
    const int64_t wake = monotonic_ns();
    if (cycles_ == 0) first_wake_ns_ = wake;
    last_wake_ns_ = wake;
    ++cycles_;
    jitter_.add(static_cast<double>(wake - deadline) * 1e-3);
    int8_t status = last_status_;
    if (!o_.trigger_on_state) {
      status = control_and_publish(wake);
      compute_.add(static_cast<double>(monotonic_ns() - wake) * 1e-3);
    } else if (input_status(wake) != kTracking) {
      // Triggered by states: the timer is the watchdog, publishing hover at the rate while input is missing.
      status = control_and_publish(wake);
    }
    if (cycles_ % status_every_ == 0) publish_status(status);
  }

  void fill_command(int8_t status) noexcept {
    command_.utime = wall_utime();
    command_.state_utime = latest_.utime;
    command_.state_seq = latest_.seq;
    for (int i = 0; i < 4; ++i) {
      command_.velocity_body[i] = out_.command_body(i);
      command_.error[i] = out_.error(i);
      command_.reference[i] = out_.reference(i);
    }
    command_.desired_speed = out_.desired_speed;
    command_.progress = out_.progress;
    command_.index = out_.index;
    command_.status = status;
  }

  void publish_hover(int8_t status) noexcept {
    command_.utime = wall_utime();
    command_.state_utime = have_state_ ? latest_.utime : 0;
    command_.state_seq = have_state_ ? latest_.seq : -1;
    for (int i = 0; i < 4; ++i) {
      command_.velocity_body[i] = 0.0;
      command_.error[i] = 0.0;
      command_.reference[i] = 0.0;
    }
    command_.desired_speed = 0.0;
    command_.progress = controller_.progress();
    command_.index = 0;
    command_.status = status;
    if (status != kStopping) ++hover_cycles_;  // the final stopping hover is not a cycle
    publish_command();
  }

  void publish_command() noexcept {
    ++command_.seq;
    const int len = command_.encode(command_buf_.data(), 0, static_cast<int>(command_buf_.size()));
    if (work_start_ns_ > 0) {
      work_.add(static_cast<double>(monotonic_ns() - work_start_ns_) * 1e-3);
      work_start_ns_ = 0;
    }
    if (len > 0) lcm_publish(lcm_, o_.command_channel.c_str(), command_buf_.data(), static_cast<unsigned>(len));
    ++commands_sent_;
  }

  /// Cycles run per second of deadlines elapsed [Hz]: below the target exactly when deadlines were missed
  /// (nominal: counts deadlines, not clock time).
  [[nodiscard]] double deadline_rate() const noexcept {
    const double span = static_cast<double>((expirations_ - 1) * period_ns_) * 1e-9;
    return span > 0.0 && cycles_ > 1 ? static_cast<double>(cycles_ - 1) / span : 0.0;
  }
  /// Cycles per second between the first and the latest wake-up, measured on the monotonic clock [Hz]:
  /// the achieved rate reported as rate_hz.
  [[nodiscard]] double wake_rate() const noexcept {
    const double span = static_cast<double>(last_wake_ns_ - first_wake_ns_) * 1e-9;
    return span > 0.0 && cycles_ > 1 ? static_cast<double>(cycles_ - 1) / span : 0.0;
  }

  void publish_status(int8_t status) noexcept {
    if (o_.status_channel.empty()) return;
    status_.utime = wall_utime();
    status_.target_rate_hz = o_.rate_hz;
    status_.rate_hz = wake_rate();
    status_.jitter_p50_us = jitter_.percentile(0.50);
    status_.jitter_p99_us = jitter_.percentile(0.99);
    status_.jitter_max_us = jitter_.max();
    status_.compute_p99_us = compute_.percentile(0.99);
    status_.cycles = cycles_;
    status_.overruns = overruns_;
    status_.state_age_s = last_state_age_s_;
    status_.states_received = states_received_;
    status_.states_rejected = states_invalid_ + states_undecodable_;
    status_.states_lost = states_lost_;
    status_.hover_cycles = hover_cycles_;
    status_.status = status;
    const int len = status_.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.status_channel.c_str(), status_buf_.data(), static_cast<unsigned>(len));
  }

  void report() const {
    const double elapsed = static_cast<double>(stop_ns_ - start_ns_) * 1e-9;
    const double rate = wake_rate();
    std::printf(
        "quadpath-node: stopped (%s) after %.3f s\n"
        "  loop: %lld cycles at %.3f Hz (target %.3f Hz; measured by wake-up times, %.3f Hz by deadlines served), overruns %lld\n"
        "  jitter (wake-up after deadline): p50 %.1f us, p99 %.1f us, max %.1f us\n"
        "  compute (wake-up to command sent): p50 %.1f us, p99 %.1f us, max %.1f us; controller update p50 %.1f us, p99 %.1f us\n"
        "  state-to-command (state received to command sent): p50 %.1f us, p99 %.1f us, max %.1f us\n"
        "  states: %lld received, %lld invalid (NaN/inf), %lld undecodable, %lld dropped (gaps in seq)\n"
        "  commands: %lld sent, %lld hover (besides the final stopping one), %lld non-finite replaced by hover\n"
        "  heap allocations inside the loop (malloc/new of the loop thread, liblcm included): %lld\n",
        stop_signal_ == SIGINT ? "SIGINT" : stop_signal_ == SIGTERM ? "SIGTERM" : "duration", elapsed,
        static_cast<long long>(cycles_), rate, o_.rate_hz, deadline_rate(), static_cast<long long>(overruns_), jitter_.percentile(0.5),
        jitter_.percentile(0.99), jitter_.max(), compute_.percentile(0.5), compute_.percentile(0.99), compute_.max(),
        update_.percentile(0.5), update_.percentile(0.99),
        state_to_command_.percentile(0.5), state_to_command_.percentile(0.99), state_to_command_.max(),
        static_cast<long long>(states_received_), static_cast<long long>(states_invalid_),
        static_cast<long long>(states_undecodable_), static_cast<long long>(states_lost_),
        static_cast<long long>(commands_sent_), static_cast<long long>(hover_cycles_),
        static_cast<long long>(commands_nonfinite_),
        static_cast<long long>(loop_allocations_));
    std::fflush(stdout);
    if (!o_.stats_json.empty()) {
      std::ofstream js(o_.stats_json);
      js << "{\n"
         << "  \"stopped_by\": \"" << (stop_signal_ == SIGINT ? "SIGINT" : stop_signal_ == SIGTERM ? "SIGTERM" : "duration") << "\",\n"
         << "  \"elapsed_s\": " << elapsed << ",\n"
         << "  \"target_rate_hz\": " << o_.rate_hz << ",\n"
         << "  \"rate_hz\": " << rate << ",\n"
         << "  \"deadline_rate_hz\": " << deadline_rate() << ",\n"
         << "  \"cycles\": " << cycles_ << ",\n"
         << "  \"overruns\": " << overruns_ << ",\n"
         << "  \"jitter_us\": {\"p50\": " << jitter_.percentile(0.5) << ", \"p99\": " << jitter_.percentile(0.99)
         << ", \"max\": " << jitter_.max() << ", \"mean\": " << jitter_.mean() << "},\n"
         << "  \"compute_us\": {\"p50\": " << compute_.percentile(0.5) << ", \"p99\": " << compute_.percentile(0.99)
         << ", \"max\": " << compute_.max() << ", \"mean\": " << compute_.mean() << "},\n"
         << "  \"work_us\": {\"p50\": " << work_.percentile(0.5) << ", \"p99\": " << work_.percentile(0.99)
         << ", \"max\": " << work_.max() << "},\n"
         << "  \"update_us\": {\"p50\": " << update_.percentile(0.5) << ", \"p99\": " << update_.percentile(0.99)
         << ", \"max\": " << update_.max() << ", \"mean\": " << update_.mean() << "},\n"
         << "  \"state_to_command_us\": {\"p50\": " << state_to_command_.percentile(0.5)
         << ", \"p99\": " << state_to_command_.percentile(0.99) << ", \"max\": " << state_to_command_.max()
         << ", \"count\": " << state_to_command_.count() << "},\n"
         << "  \"states_received\": " << states_received_ << ",\n"
         << "  \"states_invalid\": " << states_invalid_ << ",\n"
         << "  \"states_undecodable\": " << states_undecodable_ << ",\n"
         << "  \"states_lost\": " << states_lost_ << ",\n"
         << "  \"commands_sent\": " << commands_sent_ << ",\n"
         << "  \"hover_commands\": " << hover_cycles_ << ",\n"
         << "  \"commands_nonfinite\": " << commands_nonfinite_ << ",\n"
         << "  \"loop_heap_allocations\": " << loop_allocations_ << "\n"
         << "}\n";
      if (!js) std::fprintf(stderr, "quadpath-node: warning: cannot write '%s'\n", o_.stats_json.c_str());
    }
  }

  const NodeOptions& o_;
  PathFollowingController controller_;
  lcm_t* lcm_;
  int sig_fd_;
  lcm_subscription_t* subscription_{nullptr};
  lcm_subscription_t* request_subscription_{nullptr};
  bool path_requested_{false};
  int64_t period_ns_;
  int64_t timeout_ns_;
  int64_t status_every_;
  int64_t spin_ns_;
  int64_t start_ns_{0};
  int64_t stop_ns_{0};
  int64_t first_wake_ns_{0};
  int64_t last_wake_ns_{0};
  int stop_signal_{0};

  quadpath_msgs::vehicle_state_t latest_{};
  quadpath_msgs::vehicle_state_t incoming_{};
  int source_length_offset_{0};
  int64_t latest_rx_ns_{0};
  bool have_state_{false};
  bool input_bad_{false};
  bool fresh_{false};
  bool have_seq_{false};
  int64_t last_seq_{0};
  ControllerOutput out_{};
  quadpath_msgs::velocity_command_t command_{};
  quadpath_msgs::controller_status_t status_{};
  quadpath_msgs::path_t path_msg_{};
  std::vector<uint8_t> command_buf_;
  std::vector<uint8_t> status_buf_;
  std::vector<uint8_t> path_buf_;
  unsigned path_len_{0};

  DurationHistogram jitter_{};
  DurationHistogram compute_{};
  DurationHistogram update_{};
  DurationHistogram work_{};  // wake-up (or state arrival) to command encoded: everything but lcm_publish
  int64_t work_start_ns_{0};
  DurationHistogram state_to_command_{};
  int64_t cycles_{0};
  int64_t expirations_{0};
  int64_t overruns_{0};
  int64_t states_received_{0};
  int64_t states_invalid_{0};
  int64_t states_undecodable_{0};
  int64_t states_lost_{0};
  int64_t hover_cycles_{0};
  int64_t commands_nonfinite_{0};
  int64_t commands_sent_{0};
  int64_t loop_allocations_{0};
  double last_state_age_s_{-1.0};
  int8_t last_status_{kNoState};
};

// Waits for one path_t on `channel` (before the loop: allocation is fine here). Watches the signalfd too:
// SIGINT/SIGTERM while waiting returns nullopt with the signal in `signal_out`.
std::optional<Path> receive_path(lcm_t* lcm, const NodeOptions& o, int sig_fd, int& signal_out) {
  struct Ctx {
    std::optional<Waypoints> waypoints;
    bool closed{false};
    std::string error;
  } ctx;
  auto handler = [](const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* c = static_cast<Ctx*>(user);
    quadpath_msgs::path_t m;
    int ok = -1;
    try {
      ok = m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size));
    } catch (...) {
      ok = -1;
    }
    if (ok < 0) {
      c->error = "a message on the path channel does not decode as quadpath_msgs.path_t";
      return;
    }
    Waypoints w;
    w.xyz.resize(m.num_points, 3);
    for (int i = 0; i < m.num_points; ++i) {
      const auto k = static_cast<std::size_t>(i);
      w.xyz.row(i) << m.x[k], m.y[k], m.z[k];
      if (m.has_yaw) w.yaw.push_back(m.yaw[k]);
    }
    c->waypoints = std::move(w);
    c->closed = m.closed;
  };
  lcm_subscription_t* sub = lcm_subscribe(lcm, o.path_channel.c_str(), handler, &ctx);
  const int64_t until = monotonic_ns() + static_cast<int64_t>(o.path_wait_s * 1e9);
  std::array<pollfd, 2> fds{{{lcm_get_fileno(lcm), POLLIN, 0}, {sig_fd, POLLIN, 0}}};
  while (!ctx.waypoints && monotonic_ns() < until) {
    const int left_ms = static_cast<int>(std::max<int64_t>(1, (until - monotonic_ns()) / 1000000));
    const int n = poll(fds.data(), fds.size(), std::min(left_ms, 100));
    if (n < 0 && errno != EINTR) break;
    if (n <= 0) continue;
    if (fds[1].revents & POLLIN) {
      signalfd_siginfo info{};
      if (read(sig_fd, &info, sizeof(info)) > 0) signal_out = static_cast<int>(info.ssi_signo);
      if (signal_out == 0) signal_out = SIGTERM;
      lcm_unsubscribe(lcm, sub);
      return std::nullopt;
    }
    if (fds[0].revents & POLLIN) lcm_handle(lcm);
  }
  lcm_unsubscribe(lcm, sub);
  if (!ctx.waypoints) {
    throw UsageError("no path_t received on channel '" + o.path_channel + "' within " + std::to_string(o.path_wait_s) + " s" +
                     (ctx.error.empty() ? "" : " (" + ctx.error + ")"));
  }
  PathOptions po = o.path_options;
  po.closed = ctx.closed;
  return Path(ctx.waypoints->xyz, po, ctx.waypoints->yaw);
}

}  // namespace

int main(int argc, char** argv) {
  // SIGINT/SIGTERM are blocked first thing (every thread, liblcm's included, inherits the mask) and read
  // from a signalfd: while the path loads or is awaited, and in the loop, a signal is an orderly stop.
  const sigset_t stop_mask = block_stop_signals();
  const int sig_fd = signalfd(-1, &stop_mask, SFD_NONBLOCK | SFD_CLOEXEC);
  if (sig_fd < 0) {
    std::fprintf(stderr, "quadpath-node: error: signalfd: %s\n", std::strerror(errno));
    return 3;
  }
  NodeOptions options;
  try {
    const ParseResult r = parse_node_options(argc, argv, options);
    if (r == ParseResult::Help) {
      std::fputs(node_help().c_str(), stdout);
      return 0;
    }
    if (r == ParseResult::Version) {
      std::printf("quadpath-node %s\n", QUADPATH_VERSION);
      return 0;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-node: error: %s\n", e.what());
    return 2;
  }

  // Build the path and the controller before LCM exists, so a bad path never publishes anything.
  std::optional<Path> path;
  if (options.path_channel.empty()) {
    try {
      path = make_path(options.path_spec, options.path_options, options.closed_csv);
      options.controller.validate_for(*path);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "quadpath-node: error: %s\n", e.what());
      return 2;
    }
  }

  // Scheduling before liblcm starts its receive thread, which then inherits it.
  if (options.cpu >= 0) {
    const std::string w = pin_to_cpu(options.cpu);
    if (!w.empty()) std::fprintf(stderr, "quadpath-node: warning: %s\n", w.c_str());
  }
  if (options.realtime) {
    for (const auto& w : try_realtime(options.rt_priority)) std::fprintf(stderr, "quadpath-node: warning: %s\n", w.c_str());
  }

  const std::string url = resolve_lcm_url(options.lcm_url);
  lcm_t* lcm = lcm_create(url.empty() ? nullptr : url.c_str());
  if (lcm == nullptr) {
    std::fprintf(stderr, "quadpath-node: error: cannot open LCM at '%s'\n", url.empty() ? "(liblcm default)" : url.c_str());
    return 3;
  }
  int code = 0;
  try {
    if (!path) {
      int signo = 0;
      path = receive_path(lcm, options, sig_fd, signo);
      if (!path) {
        std::fprintf(stderr, "quadpath-node: stopped (%s) while waiting for the path on '%s': nothing published\n",
                     signo == SIGINT ? "SIGINT" : "SIGTERM", options.path_channel.c_str());
        lcm_destroy(lcm);
        close(sig_fd);
        return 0;
      }
      options.path_spec = "lcm:" + options.path_channel;
    }
    Node node(options, std::move(*path), lcm, sig_fd);
    if (!options.quiet) {
      std::fprintf(stderr, "quadpath-node: path %s, %.1f Hz, state '%s' -> command '%s', LCM %s\n", options.path_spec.c_str(),
                   options.rate_hz, options.state_channel.c_str(), options.command_channel.c_str(),
                   url.empty() ? "(liblcm default)" : url.c_str());
    }
    code = node.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quadpath-node: error: %s\n", e.what());
    code = 2;
  }
  lcm_destroy(lcm);
  close(sig_fd);
  return code;
}
