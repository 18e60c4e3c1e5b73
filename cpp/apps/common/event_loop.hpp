#pragma once
/// The loop every quadpath app runs: one thread, one poll() over an absolute-deadline timerfd, the LCM file
/// descriptor and a signalfd. LCM messages are handled the moment they are readable (so an arrival time is
/// exact and the loop never blocks on a receive), a tick runs when the timer expires, and every terminating
/// signal that can be caught arrives as an event: an orderly stop, never the default kill.
#include <signal.h>

#include <cstdint>
#include <optional>
#include <string>

#include <lcm/lcm.h>

namespace quadpath::apps {

/// The stop signals, read from a signalfd: SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM,
/// SIGVTALRM, SIGPROF, SIGXCPU, SIGXFSZ, SIGIO, SIGPWR, SIGSTKFLT and SIGRTMIN..SIGRTMAX: every asynchronous
/// signal whose default action ends the process. SIGPIPE is ignored (a closed pipe is a write error, never
/// a stop); SIGKILL and SIGSTOP cannot be caught; the synchronous ones (SIGSEGV, SIGBUS, SIGFPE, SIGILL,
/// SIGABRT, SIGTRAP, SIGSYS) report a fault of the process itself and keep their default action.
class StopSignals {
 public:
  /// Blocks the stop signals in the calling thread (call it first thing in main(): threads created later,
  /// liblcm's included, inherit the mask), ignores SIGPIPE and opens the signalfd. Throws std::runtime_error.
  StopSignals();
  ~StopSignals();
  StopSignals(StopSignals&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  StopSignals& operator=(StopSignals&&) = delete;

  [[nodiscard]] int fd() const noexcept { return fd_; }
  /// The signal waiting on the signalfd, 0 when none (never blocks).
  [[nodiscard]] int take() noexcept;
  /// The set of stop signals.
  [[nodiscard]] static sigset_t set() noexcept;

 private:
  int fd_{-1};
};

/// StopSignals for `program`'s main(), first thing: on failure prints "<program>: error: ..." and returns none.
[[nodiscard]] std::optional<StopSignals> block_stop_signals(const char* program) noexcept;

/// The LCM instance at `url` ("" for liblcm's default); on failure prints "<program>: error: cannot open LCM
/// at ..." and returns nullptr.
[[nodiscard]] lcm_t* open_lcm(const std::string& url, const char* program) noexcept;

/// `url` as the apps print it: "(liblcm default)" when empty.
[[nodiscard]] const char* url_text(const std::string& url) noexcept;

/// "SIGHUP" for SIGHUP, "SIGRTMIN+3", ...; "duration" for 0 (the loop ended by itself), "poll error" for -1.
[[nodiscard]] const char* stop_name(int signo) noexcept;

/// One timer wake-up.
struct Tick {
  int64_t deadline_ns{0};  ///< The oldest deadline this wake-up serves (CLOCK_MONOTONIC) [ns].
  int64_t expirations{0};  ///< Deadlines elapsed since the last read (> 1: deadlines were missed).
  int64_t index{0};        ///< Number of deadlines served before this one.
};

/// A timerfd on absolute CLOCK_MONOTONIC deadlines first + k * period, set to fire `lead` before each (the
/// caller may spin the rest of the way). Missed deadlines are reported in Tick::expirations, never made up.
class DeadlineTimer {
 public:
  /// Creates the timerfd (not armed). Throws std::runtime_error.
  DeadlineTimer();
  ~DeadlineTimer();
  DeadlineTimer(const DeadlineTimer&) = delete;
  DeadlineTimer& operator=(const DeadlineTimer&) = delete;

  /// Arms it: deadlines at first_ns + k * period_ns [ns], the timer lead_ns before each.
  void start(int64_t first_ns, int64_t period_ns, int64_t lead_ns = 0) noexcept;
  /// Reads the expirations; Tick::expirations is 0 when the timer had not expired.
  [[nodiscard]] Tick read() noexcept;
  [[nodiscard]] int fd() const noexcept { return fd_; }
  [[nodiscard]] int64_t first_deadline_ns() const noexcept { return first_ns_; }
  [[nodiscard]] int64_t period_ns() const noexcept { return period_ns_; }
  /// Deadlines elapsed since start, served or missed.
  [[nodiscard]] int64_t expirations() const noexcept { return expirations_; }

 private:
  int fd_{-1};
  int64_t first_ns_{0};
  int64_t period_ns_{0};
  int64_t expirations_{0};
};

/// What an app does on the loop's events. Every call runs on the loop thread and must not throw.
class LoopHandler {
 public:
  virtual ~LoopHandler() = default;
  /// After the LCM messages waiting were handled (also when none were, at every wake-up).
  virtual void on_wake() noexcept {}
  /// A timer wake-up; returns false to end the loop.
  virtual bool on_tick(const Tick& tick) noexcept = 0;
  /// One more file descriptor to watch (a MAVLink socket or serial port), -1 for none.
  [[nodiscard]] virtual int io_fd() const noexcept { return -1; }
  /// io_fd() is readable (handled before the LCM messages of the same wake-up).
  virtual void on_io() noexcept {}
};

/// Bounds the LCM messages handled per wake-up, so a flood cannot starve the timer.
inline constexpr int kMaxMessagesPerWake = 64;

/// Runs the loop until a stop signal or until on_tick() returns false; returns the signal (0 when the
/// handler ended it, -1 when poll() failed). `lcm` may be null (an app without LCM). Allocates nothing itself.
int run_event_loop(lcm_t* lcm, DeadlineTimer& timer, StopSignals& signals, LoopHandler& handler,
                   int max_messages_per_wake = kMaxMessagesPerWake) noexcept;

/// Handles the LCM messages already waiting on `lcm`, at most `max_messages`, without ever blocking.
void drain_lcm(lcm_t* lcm, int max_messages) noexcept;

}  // namespace quadpath::apps
