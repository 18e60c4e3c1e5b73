// quadpath-node: the onboard loop, as wiring. LCM sockets, the absolute-deadline timer and the stop signals
// (event_loop.hpp) feed the command policy (quadpath/policy/command_policy.hpp: which state may be used, the
// watchdog, hover, the counters), which runs PathFollowingController and yields the velocity_command_t.
//
// One thread, one poll() over {timerfd, LCM fd, signalfd}: a state is checked (msg_guard.hpp) and decoded the
// moment it arrives, into preallocated messages; the command is computed at each deadline from the newest
// accepted state. Everything the loop touches is allocated before it starts; the loop thread's heap
// allocations (malloc interposed: liblcm's and GLib's count too) are counted and reported.
//
// A new path in flight (--path-channel): the loop checks the datagram (msg_guard.hpp) and copies it into a
// preallocated staging buffer; the path switch policy (quadpath/policy/path_switch_policy.hpp) says when to hand it to
// the builder's worker thread (path_builder.hpp), which decodes, validates and builds the new controller; at the
// next cycle boundary the loop takes the outcome with one atomic exchange, swaps the controller pointer, flies
// the cycle's command on the new path (its tracker searching the whole path once), then republishes the path
// and announces the switch (or the refusal) on the status channel. The old path is destroyed on the worker.
//
// The energy reserve (--battery-channel): each battery_state_t is checked (msg_guard.hpp) and fed, the moment it
// arrives, to the core's EnergyReserve (quadpath/energy/energy_reserve.hpp: the in-flight battery estimator), and each
// accepted state's speed to its mean; at each status message it forecasts, at the mean power, the time and distance
// left to the cut-off and the landing voltage at the path's end (reached after the speed profile's time over the
// rest of the path: SpeedProfile::time_to_end), and controller_status_t carries them.
#include <lcm/lcm.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/app_util.hpp"
#include "common/event_loop.hpp"
#include "common/files.hpp"
#include "common/msg_guard.hpp"
#include "node/node_options.hpp"
#include "node/node_path.hpp"
#include "node/node_report.hpp"
#include "node/path_builder.hpp"
#include "node/path_spec.hpp"
#include "quadpath/core/controller.hpp"
#include "quadpath/energy/energy_reserve.hpp"
#include "quadpath/policy/command_policy.hpp"
#include "quadpath/policy/path_switch_policy.hpp"
#include "quadpath_msgs/battery_state_t.hpp"
#include "quadpath_msgs/controller_status_t.hpp"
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

PolicyTime clocks() noexcept { return {monotonic_ns(), wall_utime()}; }

/// The fields of a state the policy does not see itself (it checks the pose).
bool other_fields_finite(const quadpath_msgs::vehicle_state_t& s) noexcept {
  bool ok = std::isfinite(s.yaw_rate);
  for (int i = 0; i < 3; ++i) ok = ok && std::isfinite(s.velocity_body[i]) && std::isfinite(s.attitude[i]);
  return ok;
}

class Node final : public LoopHandler {
 public:
  /// `paths`: the path switch policy with what the wait for a first path counted; `builder`: the worker that
  /// builds new paths in flight (null without --path-channel).
  Node(const NodeOptions& options, std::unique_ptr<FlightPath> path, lcm_t* lcm, StopSignals& signals,
       const PathSwitchPolicy& paths, std::unique_ptr<PathBuilder> builder)
      : o_(options),
        policy_(options.policy),
        paths_(paths),
        current_(std::move(path)),
        builder_(std::move(builder)),
        lcm_(lcm),
        signals_(signals),
        period_ns_(static_cast<int64_t>(std::llround(1e9 / options.rate_hz))),
        status_every_(std::max<int64_t>(1, std::llround(options.rate_hz / options.status_rate_hz))),
        spin_ns_(static_cast<int64_t>(std::llround(options.spin_us * 1e3))),
        reserve_(options.reserve) {
    timing_.period_ns = period_ns_;
    incoming_.source.reserve(kSourceChars + 1);
    command_buf_.resize(static_cast<std::size_t>(CommandMsg().getEncodedSize()) + 64);
    status_buf_.resize(static_cast<std::size_t>(StatusMsg().getEncodedSize()) + 64);
    // Touch every message once so each lazily initialised piece (type hashes, the guard's sizes) exists
    // before the loop.
    command_.seq = -1;
    fill_reserve(status_, ReserveState{});  // NaN until a battery state is used (or always, without one)
    (void)command_.encode(command_buf_.data(), 0, static_cast<int>(command_buf_.size()));
    (void)status_.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
    std::vector<uint8_t> state_bytes(static_cast<std::size_t>(incoming_.getEncodedSize()));
    (void)incoming_.encode(state_bytes.data(), 0, static_cast<int>(state_bytes.size()));
    (void)check_vehicle_state(state_bytes.data(), state_bytes.size(), kSourceChars);
    std::vector<uint8_t> battery_bytes(static_cast<std::size_t>(battery_in_.getEncodedSize()));
    (void)battery_in_.encode(battery_bytes.data(), 0, static_cast<int>(battery_bytes.size()));
    (void)check_battery_state(battery_bytes.data(), battery_bytes.size());
    int32_t points = 0;
    (void)check_path(current_->message.data(), current_->message.size(), o_.path_options.max_points, kPathNameChars, points);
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
    if (builder_) path_subscription_ = lcm_subscribe(lcm_, o_.path_channel.c_str(), &Node::on_path, this);
    if (!o_.battery_channel.empty()) {
      battery_subscription_ = lcm_subscribe(lcm_, o_.battery_channel.c_str(), &Node::on_battery, this);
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
    if (path_subscription_ != nullptr) lcm_unsubscribe(lcm_, path_subscription_);
    if (battery_subscription_ != nullptr) lcm_unsubscribe(lcm_, battery_subscription_);
    report();
    return 0;
  }

  void on_wake() noexcept override {
    const PolicyTime now = clocks();
    if (builder_ && paths_.build_due(now)) builder_->hand_over();  // the newest staged path, when allowed
    if (policy_.path_answer_due(now)) publish_path();  // a request is answered between deadlines
  }

  bool on_tick(const Tick& tick) noexcept override {
    timing_.overruns += tick.expirations - 1;  // missed deadlines are counted and skipped, never made up in a burst
    timing_.deadlines = timer_.expirations();
    cycle(tick.deadline_ns);
    return !(max_cycles_ > 0 && timing_.cycles >= max_cycles_);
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
    if (o_.path_out_channel.empty()) return;
    const std::vector<uint8_t>& m = current_->message;
    lcm_publish(lcm_, o_.path_out_channel.c_str(), m.data(), static_cast<unsigned>(m.size()));
  }

  static void on_path(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    static_cast<Node*>(user)->handle_path(rbuf->data, rbuf->data_size);
  }

  /// A datagram on --path-channel: its lengths checked (no allocation), then copied for the builder or refused.
  void handle_path(const void* data, std::size_t size) noexcept {
    paths_.on_received();
    int32_t points = 0;
    const WireCheck check = check_path(data, size, o_.path_options.max_points, kPathNameChars, points);
    if (check == WireCheck::TooLarge) return paths_.on_refused(PathRefusal::TooLarge, clocks());
    if (check != WireCheck::Ok) return paths_.on_refused(PathRefusal::Undecodable, clocks());
    if (!builder_->stage(data, size)) return paths_.on_refused(PathRefusal::TooLarge, clocks());
    paths_.on_staged();
  }

  /// At a cycle boundary: takes the builder's outcome, if one is ready, and swaps its path in. True on a switch.
  bool take_new_path(const PolicyTime& now) noexcept {
    if (!builder_) return false;
    BuildOutcome* out = builder_->take();
    if (out == nullptr) return false;
    PathRefusal outcome = out->refusal;
    if (out->path) {
      std::swap(current_, out->path);  // the outcome now holds the old path, destroyed on the worker
      outcome = PathRefusal::None;
    } else if (outcome == PathRefusal::None) {
      outcome = PathRefusal::Invalid;  // no path and no reason: refused all the same
    }
    builder_->retire(out);
    paths_.on_built(outcome, now);
    return outcome == PathRefusal::None;
  }

  static void on_path_request(const lcm_recv_buf_t*, const char*, void* user) {
    static_cast<Node*>(user)->policy_.on_path_request();
  }

  static void on_battery(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    static_cast<Node*>(user)->handle_battery(rbuf->data, rbuf->data_size);
  }

  /// A battery_state_t: checked, decoded into the preallocated message, and fed to the reserve (its own utime the
  /// time: the sample's, not its arrival's).
  void handle_battery(const void* data, std::size_t size) noexcept {
    if (check_battery_state(data, size) != WireCheck::Ok || battery_in_.decode(data, 0, static_cast<int>(size)) < 0) {
      (void)reserve_.on_battery(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 0.0);  // counted as ignored
      return;
    }
    (void)reserve_.on_battery(static_cast<double>(battery_in_.utime) * 1e-6, battery_in_.voltage, battery_in_.current,
                              battery_in_.power);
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
    s.velocity_body = Vector4d(incoming_.velocity_body[0], incoming_.velocity_body[1], incoming_.velocity_body[2],
                               incoming_.yaw_rate);
    s.other_fields_finite = other_fields_finite(incoming_);
    if (policy_.on_state(s, now) != StateVerdict::Accepted) return;
    fresh_ = true;
    reserve_.on_speed(static_cast<double>(s.stamp_us) * 1e-6, s.velocity_body.head<3>().norm());
    if (builder_) builder_->set_pose(s.pose);  // for the re-acquisition of a new path on the worker
    if (o_.trigger_on_state) {
      control_and_publish(now);
      timing_.compute.add(static_cast<double>(monotonic_ns() - now.monotonic_ns) * 1e-3);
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
      // The monotonic time of this cycle: the controller's stall check (Status::Stalled) needs a time that
      // never goes back, which the wall clock does not promise.
      const Status s = current_->controller.update(policy_.state().pose, static_cast<double>(now.monotonic_ns) * 1e-9, out_);
      timing_.update.add(static_cast<double>(monotonic_ns() - t0) * 1e-3);
      c = policy_.track(s, out_);
    } else {
      c = policy_.hover(d);
    }
    publish(c, now.wall_us);
    if (fresh_ && !is_hover(c.status)) {
      timing_.state_to_command.add(static_cast<double>(monotonic_ns() - policy_.state_arrival_ns()) * 1e-3);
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
    if (timing_.cycles == 0) timing_.first_wake_ns = now.monotonic_ns;
    timing_.last_wake_ns = now.monotonic_ns;
    ++timing_.cycles;
    timing_.jitter.add(static_cast<double>(now.monotonic_ns - deadline) * 1e-3);
    const bool switched = take_new_path(now);  // a cycle boundary: this cycle's command is the new path's
    if (!o_.trigger_on_state) {
      control_and_publish(now);
      timing_.compute.add(static_cast<double>(monotonic_ns() - now.monotonic_ns) * 1e-3);
    } else if (policy_.decide(now).status != CommandStatus::Tracking) {
      // Triggered by states: the timer is the watchdog, publishing hover at the rate while input is missing.
      control_and_publish(now);
    }
    if (switched) {
      timing_.path_switch.add(static_cast<double>(monotonic_ns() - now.monotonic_ns) * 1e-3);
      // After the command: recorders and the analyzer see the path now in use, sent by the builder's worker on
      // its own LCM instance (a long path takes milliseconds to send), else here.
      if (o_.path_out_channel.empty() || !builder_->publish(current_.get())) publish_path();
      policy_.on_path_published(now);
    }
    if (paths_.announce_due(now) || timing_.cycles % status_every_ == 0) publish_status(last_status_);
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
    command_.progress = hover ? current_->controller.progress() : out_.progress;
    command_.index = hover ? 0 : out_.index;
    command_.status = wire(c.status);
    ++command_.seq;
    const int len = command_.encode(command_buf_.data(), 0, static_cast<int>(command_buf_.size()));
    if (work_start_ns_ > 0) {
      timing_.work.add(static_cast<double>(monotonic_ns() - work_start_ns_) * 1e-3);
      work_start_ns_ = 0;
    }
    if (len > 0) lcm_publish(lcm_, o_.command_channel.c_str(), command_buf_.data(), static_cast<unsigned>(len));
  }

  [[nodiscard]] NodeReport summary() const noexcept {
    const PathSwitchCounters& p = paths_.counters();
    return NodeReport{o_, timing_, policy_.counters(), p.refused, static_cast<int8_t>(p.last_refusal), stop_signal_,
                      static_cast<double>(stop_ns_ - timer_.first_deadline_ns()) * 1e-9, loop_allocations_, p,
                      current_->utime, builder_ ? builder_->last_publish_us() : -1.0,
                      o_.battery_channel.empty() ? nullptr : &reserve_.state()};
  }

  void publish_status(CommandStatus status) noexcept {
    if (o_.status_channel.empty()) return;
    fill_status(status_, summary(), status, last_state_age_s_, wall_utime());
    if (!o_.battery_channel.empty()) {
      const PathFollowingController& c = current_->controller;
      fill_reserve(status_, reserve_.forecast(remaining_path(), c.profile().time_to_end(c.progress())));
    }
    const int len = status_.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
    if (len > 0) lcm_publish(lcm_, o_.status_channel.c_str(), status_buf_.data(), static_cast<unsigned>(len));
  }

  /// What is left of the path to its end [m]; +inf for a closed path.
  [[nodiscard]] double remaining_path() const noexcept {
    const Path& p = current_->controller.path();
    if (p.closed()) return std::numeric_limits<double>::infinity();
    return std::max(0.0, p.length() - current_->controller.progress());
  }

  void report() const {
    std::fputs(report_text(summary()).c_str(), stdout);
    std::fflush(stdout);
    if (o_.stats_json.empty()) return;
    const std::string error = write_output_file(o_.stats_json, report_json(summary()));
    if (!error.empty()) std::fprintf(stderr, "quadpath-node: warning: cannot write '%s': %s\n", o_.stats_json.c_str(), error.c_str());
  }

  const NodeOptions& o_;
  CommandPolicy policy_;
  PathSwitchPolicy paths_;
  std::unique_ptr<FlightPath> current_;  // the path flown: never null
  std::unique_ptr<PathBuilder> builder_;  // new paths in flight (null without --path-channel)
  lcm_t* lcm_;
  StopSignals& signals_;
  DeadlineTimer timer_;
  lcm_subscription_t* subscription_{nullptr};
  lcm_subscription_t* request_subscription_{nullptr};
  lcm_subscription_t* path_subscription_{nullptr};
  lcm_subscription_t* battery_subscription_{nullptr};
  int64_t period_ns_;
  int64_t status_every_;
  int64_t spin_ns_;
  EnergyReserve reserve_;
  quadpath_msgs::battery_state_t battery_in_{};
  int64_t max_cycles_{-1};
  int64_t stop_ns_{0};
  int stop_signal_{0};

  quadpath_msgs::vehicle_state_t incoming_{};
  bool fresh_{false};  // a state accepted and not yet answered by a command
  ControllerOutput out_{};
  CommandMsg command_{};
  StatusMsg status_{};
  std::vector<uint8_t> command_buf_;
  std::vector<uint8_t> status_buf_;

  NodeTiming timing_{};
  int64_t work_start_ns_{0};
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
  std::optional<StopSignals> signals = block_stop_signals("quadpath-node");
  if (!signals) return 3;
  NodeOptions options;
  try {
    if (print_help_or_version(parse_node_options(argc, argv, options), node_help(), "quadpath-node " QUADPATH_VERSION)) return 0;
  } catch (const std::exception& e) {
    return fail(e.what(), 2);
  }

  // Build the path and the controller before LCM exists, so a bad path never publishes anything.
  std::optional<Path> path;
  if (options.path_given || options.path_channel.empty()) {
    try {
      path = make_path(options.path_spec, options.path_options, options.closed_csv);
      options.controller.validate_for(*path);
    } catch (const std::exception& e) {
      return fail(e.what(), 2);
    }
  }

  // Scheduling before liblcm starts its receive thread, which then inherits it.
  (void)apply_scheduling("quadpath-node", options.scheduling);

  const std::string url = resolve_lcm_url(options.lcm_url);
  lcm_t* lcm = open_lcm(url, "quadpath-node");
  if (lcm == nullptr) return 3;
  int code = 0;
  try {
    PathSwitchPolicy paths(options.path_switch);
    int64_t path_utime = wall_utime();  // a --path spec: the node's start time identifies it
    if (!path) {
      PathIntake intake = receive_path(lcm, options, *signals, paths);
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
      path_utime = intake.utime;
      options.path_spec = "lcm:" + options.path_channel;
    }
    auto flight = std::make_unique<FlightPath>(std::move(*path), options, options.path_spec, path_utime);
    std::unique_ptr<PathBuilder> builder;
    if (!options.path_channel.empty()) {
      builder = std::make_unique<PathBuilder>(options, "lcm:" + options.path_channel, options.scheduling.cpu, url);
    }
    Node node(options, std::move(flight), lcm, *signals, paths, std::move(builder));
    if (!options.quiet) {
      const std::string in_flight = options.path_channel.empty() ? "" : ", new paths on '" + options.path_channel + "'";
      std::fprintf(stderr, "quadpath-node: path %s%s, %.1f Hz, state '%s' -> command '%s', LCM %s\n", options.path_spec.c_str(),
                   in_flight.c_str(), options.rate_hz, options.state_channel.c_str(), options.command_channel.c_str(),
                   url_text(url));
    }
    code = node.run();
  } catch (const std::exception& e) {
    code = fail(e.what(), 2);
  }
  lcm_destroy(lcm);
  return code;
}
