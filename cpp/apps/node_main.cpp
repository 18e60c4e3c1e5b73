// quadpath-node: the onboard loop, as wiring. LCM sockets, the absolute-deadline timer and the stop signals
// (event_loop.hpp) feed the command policy (quadpath/command_policy.hpp: which state may be used, the
// watchdog, hover, the counters), which runs PathFollowingController and yields the velocity_command_t.
//
// One thread, one poll() over {timerfd, LCM fd, signalfd}: a state is checked (msg_guard.hpp) and decoded the
// moment it arrives, into preallocated messages; the command is computed at each deadline from the newest
// accepted state. Everything the loop touches is allocated before it starts; the loop thread's heap
// allocations (malloc interposed: liblcm's and GLib's count too) are counted and reported.
#include <lcm/lcm.h>
#include <poll.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "app_util.hpp"
#include "event_loop.hpp"
#include "files.hpp"
#include "json_writer.hpp"
#include "loop_stats.hpp"
#include "msg_guard.hpp"
#include "node_options.hpp"
#include "path_spec.hpp"
#include "quadpath/command_policy.hpp"
#include "quadpath/controller.hpp"
#include "quadpath_msgs/controller_status_t.hpp"
#include "quadpath_msgs/path_t.hpp"
#include "quadpath_msgs/vehicle_state_t.hpp"
#include "quadpath_msgs/velocity_command_t.hpp"

namespace quadpath::apps {
extern std::atomic<int64_t> g_heap_allocations;
extern thread_local bool g_count_allocations;
}  // namespace quadpath::apps

namespace {

using namespace quadpath;
using namespace quadpath::apps;
using CommandMsg = quadpath_msgs::velocity_command_t;
using StatusMsg = quadpath_msgs::controller_status_t;

// The core's CommandStatus is the wire's velocity_command_t.status (lcm_types/velocity_command_t.lcm).
constexpr int8_t wire(CommandStatus s) noexcept { return static_cast<int8_t>(s); }
static_assert(wire(CommandStatus::Tracking) == CommandMsg::STATUS_TRACKING, "status codes differ");
static_assert(wire(CommandStatus::EndReached) == CommandMsg::STATUS_END_REACHED, "status codes differ");
static_assert(wire(CommandStatus::InvalidState) == CommandMsg::STATUS_INVALID_STATE, "status codes differ");
static_assert(wire(CommandStatus::StaleState) == CommandMsg::STATUS_STALE_STATE, "status codes differ");
static_assert(wire(CommandStatus::NoState) == CommandMsg::STATUS_NO_STATE, "status codes differ");
static_assert(wire(CommandStatus::Stopping) == CommandMsg::STATUS_STOPPING, "status codes differ");
static_assert(wire(CommandStatus::Stalled) == CommandMsg::STATUS_STALLED, "status codes differ");
static_assert(kCommandStatusCount == 7, "a new CommandStatus needs its STATUS_* code and assertion above");

/// vehicle_state_t.source: the characters reserved for it; a longer one is refused (decoding would allocate).
constexpr std::size_t kSourceChars = 255;
/// path_t.name: a longer one is refused.
constexpr std::size_t kPathNameChars = 255;

PolicyTime clocks() noexcept { return {monotonic_ns(), wall_utime()}; }

/// The fields of a state the policy does not see itself (it checks the pose).
bool other_fields_finite(const quadpath_msgs::vehicle_state_t& s) noexcept {
  bool ok = std::isfinite(s.yaw_rate);
  for (int i = 0; i < 3; ++i) ok = ok && std::isfinite(s.velocity_body[i]) && std::isfinite(s.attitude[i]);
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
  m.name = name.substr(0, kPathNameChars);
  return m;
}

/// The path from a path_t message (--path-channel), and what was refused on the way.
struct PathIntake {
  std::optional<Path> path;
  int64_t refused{0};
  int8_t last_refusal{StatusMsg::PATH_OK};
  std::string last_reason;  ///< Why the last refused message was refused, for the error line.
  int signal{0};            ///< The stop signal that ended the wait (0: none).
};

/// One path_t datagram checked, decoded and built; refusals are recorded in `in`.
void take_path(const lcm_recv_buf_t* rbuf, const NodeOptions& o, PathIntake& in) {
  auto refuse = [&in](int8_t code, const std::string& why) {
    ++in.refused;
    in.last_refusal = code;
    in.last_reason = why;
  };
  int32_t n = 0;
  const WireCheck check = check_path(rbuf->data, rbuf->data_size, o.max_path_points, kPathNameChars, n);
  if (check == WireCheck::TooLarge) {
    return refuse(StatusMsg::PATH_TOO_LARGE, "a path_t of " + std::to_string(n) + " points (or a name over " +
                                                 std::to_string(kPathNameChars) + " characters) was refused: more than --max-path-points " +
                                                 std::to_string(o.max_path_points));
  }
  if (check != WireCheck::Ok) {
    return refuse(StatusMsg::PATH_UNDECODABLE, std::string("a message on the path channel is not a path_t (") + to_string(check) + ")");
  }
  quadpath_msgs::path_t m;
  if (m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) {
    return refuse(StatusMsg::PATH_UNDECODABLE, "a message on the path channel does not decode as path_t");
  }
  Waypoints w;
  w.xyz.resize(m.num_points, 3);
  double length = 0.0;
  for (int i = 0; i < m.num_points; ++i) {
    const auto k = static_cast<std::size_t>(i);
    w.xyz.row(i) << m.x[k], m.y[k], m.z[k];
    if (m.has_yaw) w.yaw.push_back(m.yaw[k]);
    if (i > 0) length += (w.xyz.row(i) - w.xyz.row(i - 1)).norm();
  }
  if (!w.xyz.allFinite() || (m.has_yaw && !std::all_of(w.yaw.begin(), w.yaw.end(), [](double y) { return std::isfinite(y); }))) {
    return refuse(StatusMsg::PATH_INVALID, "a path_t with NaN/inf coordinates was refused");
  }
  if (m.closed && m.num_points > 1) length += (w.xyz.row(0) - w.xyz.row(m.num_points - 1)).norm();
  // Bounded before the resampling allocates: about length / spacing points.
  if (length / o.spacing + 2.0 > static_cast<double>(o.max_path_points)) {
    return refuse(StatusMsg::PATH_TOO_LARGE, "a path_t " + format_number(length) + " m long was refused: at --spacing " +
                                                 format_number(o.spacing) + " m it would have more than --max-path-points " +
                                                 std::to_string(o.max_path_points));
  }
  try {
    PathOptions po;
    po.spacing = o.spacing;
    po.closed = m.closed;
    Path path(w.xyz, po, w.yaw);
    PathFollowingController check_config(path, o.controller);  // e.g. --yaw-mode waypoint needs its yaw
    (void)check_config;
    in.path.emplace(std::move(path));
  } catch (const std::exception& e) {
    refuse(StatusMsg::PATH_INVALID, std::string("a path_t was refused: ") + e.what());
  }
}

/// Waits for one acceptable path_t on --path-channel (before the loop: allocation is fine here), watching the
/// stop signals. Refused messages are counted and the wait goes on until --path-wait.
PathIntake receive_path(lcm_t* lcm, const NodeOptions& o, StopSignals& signals) {
  struct Ctx {
    const NodeOptions* o;
    PathIntake in;
  } ctx{&o, {}};
  auto handler = [](const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* c = static_cast<Ctx*>(user);
    if (!c->in.path) take_path(rbuf, *c->o, c->in);
  };
  lcm_subscription_t* sub = lcm_subscribe(lcm, o.path_channel.c_str(), handler, &ctx);
  const int64_t until = monotonic_ns() + static_cast<int64_t>(o.path_wait_s * 1e9);
  std::array<pollfd, 2> fds{{{lcm_get_fileno(lcm), POLLIN, 0}, {signals.fd(), POLLIN, 0}}};
  while (!ctx.in.path && monotonic_ns() < until) {
    const int left_ms = static_cast<int>(std::max<int64_t>(1, (until - monotonic_ns()) / 1000000));
    const int n = poll(fds.data(), fds.size(), std::min(left_ms, 100));
    if (n < 0 && errno != EINTR) break;
    if (n <= 0) continue;
    if (fds[1].revents & POLLIN) {
      ctx.in.signal = signals.take();
      if (ctx.in.signal != 0) break;
    }
    if (fds[0].revents & POLLIN) drain_lcm(lcm, kMaxMessagesPerWake);
  }
  lcm_unsubscribe(lcm, sub);
  return std::move(ctx.in);
}

class Node final : public LoopHandler {
 public:
  Node(const NodeOptions& options, Path path, lcm_t* lcm, StopSignals& signals, const PathIntake& intake)
      : o_(options),
        policy_(options.policy),
        controller_(std::move(path), options.controller),
        lcm_(lcm),
        signals_(signals),
        paths_refused_(intake.refused),
        path_refusal_(intake.last_refusal),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / options.rate_hz))),
        status_every_(std::max<int64_t>(1, std::llround(options.rate_hz / options.status_rate_hz))),
        spin_ns_(static_cast<int64_t>(std::llround(options.spin_us * 1e3))) {
    incoming_.source.reserve(kSourceChars + 1);
    command_buf_.resize(static_cast<std::size_t>(CommandMsg().getEncodedSize()) + 64);
    status_buf_.resize(static_cast<std::size_t>(StatusMsg().getEncodedSize()) + 64);
    const auto path_msg = path_message(controller_.path(), options.path_spec);
    path_buf_.resize(static_cast<std::size_t>(path_msg.getEncodedSize()));
    path_len_ = path_msg.encode(path_buf_.data(), 0, static_cast<int>(path_buf_.size()));
    // Touch every message once so each lazily initialised piece (type hashes, the guard's sizes) exists
    // before the loop.
    command_.seq = -1;
    (void)command_.encode(command_buf_.data(), 0, static_cast<int>(command_buf_.size()));
    (void)status_.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
    std::vector<uint8_t> state_bytes(static_cast<std::size_t>(incoming_.getEncodedSize()));
    (void)incoming_.encode(state_bytes.data(), 0, static_cast<int>(state_bytes.size()));
    (void)check_vehicle_state(state_bytes.data(), state_bytes.size(), kSourceChars);
  }

  /// Runs until a stop signal or --duration; returns the process exit code.
  int run() {
    subscription_ = lcm_subscribe(lcm_, o_.state_channel.c_str(), &Node::on_state, this);
    if (subscription_ == nullptr) {
      std::fprintf(stderr, "quadpath-node: error: cannot subscribe to '%s'\n", o_.state_channel.c_str());
      return 3;
    }
    if (!o_.path_request_channel.empty()) {
      request_subscription_ = lcm_subscribe(lcm_, o_.path_request_channel.c_str(), &Node::on_path_request, this);
    }
    set_fine_timer_slack();
    // Warm up (and publish the path once) before the first deadline is set: the warm-up may take up to
    // 500 ms, which must not count as missed deadlines or jitter.
    warm_up_lcm();
    // The first deadline one period from now; with --spin-us the timer fires that much earlier and cycle()
    // spins the rest of the way (the kernel's wake-up latency hidden at the cost of CPU time).
    timer_.start(monotonic_ns() + period_ns_, period_ns_, spin_ns_);
    max_cycles_ = o_.duration_s > 0.0 ? std::llround(o_.duration_s * o_.rate_hz) : -1;

    const int64_t allocations_before = g_heap_allocations.load();
    g_count_allocations = true;  // from here on every malloc of this thread (liblcm's too) is counted
    stop_signal_ = run_event_loop(lcm_, timer_, signals_, *this);
    g_count_allocations = false;
    loop_allocations_ = g_heap_allocations.load() - allocations_before;
    stop_ns_ = monotonic_ns();
    const PolicyTime now = clocks();
    publish(policy_.stop(), now.wall_us);
    publish_status(CommandStatus::Stopping);
    lcm_unsubscribe(lcm_, subscription_);
    if (request_subscription_ != nullptr) lcm_unsubscribe(lcm_, request_subscription_);
    report();
    return 0;
  }

  void on_wake() noexcept override {
    if (policy_.path_answer_due(clocks())) publish_path();  // a request is answered between deadlines
  }

  bool on_tick(const Tick& tick) noexcept override {
    overruns_ += tick.expirations - 1;  // missed deadlines are counted and skipped, never made up in a burst
    cycle(tick.deadline_ns);
    return !(max_cycles_ > 0 && cycles_ >= max_cycles_);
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
      policy_.on_path_published(clocks());
    } else if (channel == o_.status_channel) {
      publish_status(CommandStatus::NoState);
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
    static_cast<Node*>(user)->policy_.on_path_request();
  }

  static void on_state(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    static_cast<Node*>(user)->handle_state(rbuf->data, rbuf->data_size);
  }

  void handle_state(const void* data, std::size_t size) noexcept {
    const PolicyTime now = clocks();
    // Every length checked against the datagram first: the generated decoder then neither throws nor grows
    // the preallocated `source`.
    if (check_vehicle_state(data, size, kSourceChars) != WireCheck::Ok ||
        incoming_.decode(data, 0, static_cast<int>(size)) < 0) {
      policy_.on_undecodable();
      return;
    }
    StateSample s;
    s.stamp_us = incoming_.utime;
    s.seq = incoming_.seq;
    s.pose = Vector4d(incoming_.position[0], incoming_.position[1], incoming_.position[2], incoming_.yaw);
    s.other_fields_finite = other_fields_finite(incoming_);
    if (policy_.on_state(s, now) != StateVerdict::Accepted) return;
    fresh_ = true;
    if (o_.trigger_on_state) {
      control_and_publish(now);
      compute_.add(static_cast<double>(monotonic_ns() - now.monotonic_ns) * 1e-3);
    }
  }

  /// Runs the controller on the held state (or hovers) as the policy decides, and publishes the command.
  void control_and_publish(const PolicyTime& now) noexcept {
    work_start_ns_ = now.monotonic_ns;
    const Decision d = policy_.decide(now);
    last_state_age_s_ = policy_.state_age(now);
    Command c;
    if (d.status == CommandStatus::Tracking) {
      const int64_t t0 = monotonic_ns();
      const Status s = controller_.update(policy_.state().pose, out_);
      update_.add(static_cast<double>(monotonic_ns() - t0) * 1e-3);
      c = policy_.track(s, out_);
    } else {
      c = policy_.hover(d);
    }
    publish(c, now.wall_us);
    if (fresh_ && !is_hover(c.status)) {
      state_to_command_.add(static_cast<double>(monotonic_ns() - policy_.state_arrival_ns()) * 1e-3);
      fresh_ = false;
    }
    last_status_ = c.status;
  }

  void cycle(int64_t deadline) noexcept {
    if (spin_ns_ > 0) {
      while (monotonic_ns() < deadline) {
      }
    }
    const PolicyTime now = clocks();
    if (cycles_ == 0) first_wake_ns_ = now.monotonic_ns;
    last_wake_ns_ = now.monotonic_ns;
    ++cycles_;
    jitter_.add(static_cast<double>(now.monotonic_ns - deadline) * 1e-3);
    if (!o_.trigger_on_state) {
      control_and_publish(now);
      compute_.add(static_cast<double>(monotonic_ns() - now.monotonic_ns) * 1e-3);
    } else if (policy_.decide(now).status != CommandStatus::Tracking) {
      // Triggered by states: the timer is the watchdog, publishing hover at the rate while input is missing.
      control_and_publish(now);
    }
    if (cycles_ % status_every_ == 0) publish_status(last_status_);
  }

  /// Fills velocity_command_t from the policy's command (and the controller's diagnostics unless a hover).
  void publish(const Command& c, int64_t wall_us) noexcept {
    const bool hover = is_hover(c.status);
    command_.utime = wall_us;
    command_.state_utime = policy_.has_state() ? policy_.state().stamp_us : 0;
    command_.state_seq = policy_.has_state() ? policy_.state().seq : -1;
    for (int i = 0; i < 4; ++i) {
      command_.velocity_body[i] = c.velocity_body(i);
      command_.error[i] = hover ? 0.0 : out_.error(i);
      command_.reference[i] = hover ? 0.0 : out_.reference(i);
    }
    command_.desired_speed = hover ? 0.0 : out_.desired_speed;
    command_.progress = hover ? controller_.progress() : out_.progress;
    command_.index = hover ? 0 : out_.index;
    command_.status = wire(c.status);
    ++command_.seq;
    const int len = command_.encode(command_buf_.data(), 0, static_cast<int>(command_buf_.size()));
    if (work_start_ns_ > 0) {
      work_.add(static_cast<double>(monotonic_ns() - work_start_ns_) * 1e-3);
      work_start_ns_ = 0;
    }
    if (len > 0) lcm_publish(lcm_, o_.command_channel.c_str(), command_buf_.data(), static_cast<unsigned>(len));
  }

  /// Cycles run per second of deadlines elapsed [Hz]: below the target exactly when deadlines were missed
  /// (nominal: counts deadlines, not clock time).
  [[nodiscard]] double deadline_rate() const noexcept {
    const double span = static_cast<double>((timer_.expirations() - 1) * period_ns_) * 1e-9;
    return span > 0.0 && cycles_ > 1 ? static_cast<double>(cycles_ - 1) / span : 0.0;
  }
  /// Cycles per second between the first and the latest wake-up, measured on the monotonic clock [Hz]:
  /// the achieved rate reported as rate_hz.
  [[nodiscard]] double wake_rate() const noexcept {
    const double span = static_cast<double>(last_wake_ns_ - first_wake_ns_) * 1e-9;
    return span > 0.0 && cycles_ > 1 ? static_cast<double>(cycles_ - 1) / span : 0.0;
  }

  void publish_status(CommandStatus status) noexcept {
    if (o_.status_channel.empty()) return;
    const CommandPolicyCounters& k = policy_.counters();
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
    status_.states_received = k.states_received;
    status_.states_rejected = k.states_refused();
    status_.states_lost = k.states_lost;
    status_.hover_cycles = k.hover_commands;
    status_.status = wire(status);
    status_.states_replayed = k.states_replayed;
    status_.states_untimely = k.states_too_old + k.states_from_future;
    status_.path_requests = k.path_requests;
    status_.path_answers = k.path_answers;
    status_.paths_refused = paths_refused_;
    status_.path_refusal = path_refusal_;
    const int len = status_.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.status_channel.c_str(), status_buf_.data(), static_cast<unsigned>(len));
  }

  void report() const {
    const CommandPolicyCounters& k = policy_.counters();
    const double elapsed = static_cast<double>(stop_ns_ - timer_.first_deadline_ns()) * 1e-9;
    const double rate = wake_rate();
    const char* stopped_by = stop_name(stop_signal_ > 0 ? stop_signal_ : 0);
    std::printf(
        "quadpath-node: stopped (%s) after %.3f s\n"
        "  loop: %lld cycles at %.3f Hz (target %.3f Hz; measured by wake-up times, %.3f Hz by deadlines served), overruns %lld\n"
        "  jitter (wake-up after deadline): p50 %.1f us, p99 %.1f us, max %.1f us\n"
        "  compute (wake-up to command sent): p50 %.1f us, p99 %.1f us, max %.1f us; controller update p50 %.1f us, p99 %.1f us\n"
        "  state-to-command (state received to command sent): p50 %.1f us, p99 %.1f us, max %.1f us\n"
        "  states: %lld received, %lld invalid (NaN/inf), %lld undecodable, %lld dropped (gaps in seq)\n"
        "  states ignored: %lld replayed (seq not advancing), %lld too old and %lld from the future by their utime%s\n"
        "  stale hovers: %lld for want of an arrival, %lld by the state's utime; %lld state streams\n"
        "  commands: %lld sent, %lld hover (besides the final stopping one), %lld non-finite replaced by hover\n"
        "  path: %lld requests, %lld answers (at most one per %.3g s), %lld path_t refused\n"
        "  heap allocations inside the loop (malloc/new of the loop thread, liblcm included): %lld\n",
        stopped_by, elapsed, static_cast<long long>(cycles_), rate, o_.rate_hz, deadline_rate(),
        static_cast<long long>(overruns_), jitter_.percentile(0.5), jitter_.percentile(0.99), jitter_.max(),
        compute_.percentile(0.5), compute_.percentile(0.99), compute_.max(), update_.percentile(0.5),
        update_.percentile(0.99), state_to_command_.percentile(0.5), state_to_command_.percentile(0.99),
        state_to_command_.max(), static_cast<long long>(k.states_received), static_cast<long long>(k.states_invalid),
        static_cast<long long>(k.states_undecodable), static_cast<long long>(k.states_lost),
        static_cast<long long>(k.states_replayed), static_cast<long long>(k.states_too_old),
        static_cast<long long>(k.states_from_future), o_.policy.trust_arrival_time ? " (not judged: --trust-arrival-time)" : "",
        static_cast<long long>(k.stale_by_arrival), static_cast<long long>(k.stale_by_stamp),
        static_cast<long long>(k.streams), static_cast<long long>(k.commands), static_cast<long long>(k.hover_commands),
        static_cast<long long>(k.commands_nonfinite), static_cast<long long>(k.path_requests),
        static_cast<long long>(k.path_answers), o_.policy.path_request_interval, static_cast<long long>(paths_refused_),
        static_cast<long long>(loop_allocations_));
    std::fflush(stdout);
    if (o_.stats_json.empty()) return;
    JsonWriter js;
    js.field("stopped_by", stopped_by)
        .field("elapsed_s", elapsed)
        .field("target_rate_hz", o_.rate_hz)
        .field("rate_hz", rate)
        .field("deadline_rate_hz", deadline_rate())
        .field("cycles", cycles_)
        .field("overruns", overruns_);
    write_summary(js, "jitter_us", jitter_);
    write_summary(js, "compute_us", compute_);
    write_summary(js, "work_us", work_);
    write_summary(js, "update_us", update_);
    write_summary(js, "state_to_command_us", state_to_command_);
    js.field("states_received", k.states_received)
        .field("states_accepted", k.states_accepted)
        .field("states_invalid", k.states_invalid)
        .field("states_undecodable", k.states_undecodable)
        .field("states_replayed", k.states_replayed)
        .field("states_too_old", k.states_too_old)
        .field("states_from_future", k.states_from_future)
        .field("states_lost", k.states_lost)
        .field("state_streams", k.streams)
        .field("stale_by_arrival", k.stale_by_arrival)
        .field("stale_by_stamp", k.stale_by_stamp)
        .field("trust_arrival_time", o_.policy.trust_arrival_time)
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
        .field("paths_refused", paths_refused_)
        .field("path_refusal", static_cast<int64_t>(path_refusal_))
        .field("loop_heap_allocations", loop_allocations_);
    const std::string error = write_output_file(o_.stats_json, js.str());
    if (!error.empty()) std::fprintf(stderr, "quadpath-node: warning: cannot write '%s': %s\n", o_.stats_json.c_str(), error.c_str());
  }

  const NodeOptions& o_;
  CommandPolicy policy_;
  PathFollowingController controller_;
  lcm_t* lcm_;
  StopSignals& signals_;
  DeadlineTimer timer_;
  lcm_subscription_t* subscription_{nullptr};
  lcm_subscription_t* request_subscription_{nullptr};
  int64_t paths_refused_;
  int8_t path_refusal_;
  int64_t period_ns_;
  int64_t status_every_;
  int64_t spin_ns_;
  int64_t max_cycles_{-1};
  int64_t stop_ns_{0};
  int64_t first_wake_ns_{0};
  int64_t last_wake_ns_{0};
  int stop_signal_{0};

  quadpath_msgs::vehicle_state_t incoming_{};
  bool fresh_{false};  // a state accepted and not yet answered by a command
  ControllerOutput out_{};
  CommandMsg command_{};
  StatusMsg status_{};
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
  int64_t overruns_{0};
  int64_t loop_allocations_{0};
  double last_state_age_s_{-1.0};
  CommandStatus last_status_{CommandStatus::NoState};
};

int fail(const char* what, int code) {
  std::fprintf(stderr, "quadpath-node: error: %s\n", what);
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  // The stop signals are blocked first thing (every thread, liblcm's included, inherits the mask) and read
  // from a signalfd: while the path loads or is awaited, and in the loop, a signal is an orderly stop.
  std::optional<StopSignals> signals;
  try {
    signals.emplace();
  } catch (const std::exception& e) {
    return fail(e.what(), 3);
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
    return fail(e.what(), 2);
  }

  // Build the path and the controller before LCM exists, so a bad path never publishes anything.
  std::optional<Path> path;
  if (options.path_channel.empty()) {
    try {
      path = make_path(options.path_spec, options.spacing, options.closed_csv);
      if (path->size() > options.max_path_points) {
        throw UsageError("path '" + options.path_spec + "' has " + std::to_string(path->size()) +
                         " points at --spacing " + format_number(options.spacing) + ", more than --max-path-points " +
                         std::to_string(options.max_path_points));
      }
      PathFollowingController check(*path, options.controller);
      (void)check;
    } catch (const std::exception& e) {
      return fail(e.what(), 2);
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
    PathIntake intake;
    if (!path) {
      intake = receive_path(lcm, options, *signals);
      if (intake.signal != 0) {
        std::fprintf(stderr, "quadpath-node: stopped (%s) while waiting for the path on '%s': nothing published\n",
                     stop_name(intake.signal), options.path_channel.c_str());
        lcm_destroy(lcm);
        return 0;
      }
      if (!intake.path) {
        throw UsageError("no path_t received on channel '" + options.path_channel + "' within " +
                         format_number(options.path_wait_s) + " s" +
                         (intake.last_reason.empty() ? "" : " (" + intake.last_reason + ")"));
      }
      path = std::move(intake.path);
      options.path_spec = "lcm:" + options.path_channel;
    }
    Node node(options, std::move(*path), lcm, *signals, intake);
    if (!options.quiet) {
      std::fprintf(stderr, "quadpath-node: path %s, %.1f Hz, state '%s' -> command '%s', LCM %s\n", options.path_spec.c_str(),
                   options.rate_hz, options.state_channel.c_str(), options.command_channel.c_str(),
                   url.empty() ? "(liblcm default)" : url.c_str());
    }
    code = node.run();
  } catch (const std::exception& e) {
    code = fail(e.what(), 2);
  }
  lcm_destroy(lcm);
  return code;
}
