#pragma once
/// Small helpers shared by quadpath's executables: clocks, strict number parsing, real-time setup.
#include <csignal>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <lcm/lcm.h>

namespace quadpath::apps {

/// A bad command line, config file or path file: main() prints "<prog>: error: <what>" and exits 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// CLOCK_MONOTONIC [ns]: every deadline, age and latency is measured on it.
[[nodiscard]] int64_t monotonic_ns() noexcept;
/// CLOCK_REALTIME [us since the Unix epoch]: the utime LCM users expect in messages and logs.
[[nodiscard]] int64_t wall_utime() noexcept;

/// Parses a finite double or throws UsageError naming `what` and the text.
[[nodiscard]] double parse_double(const std::string& text, const std::string& what);
/// Parses an integer or throws UsageError naming `what` and the text.
[[nodiscard]] long parse_int(const std::string& text, const std::string& what);
/// Parses "a,b,c,d" into exactly `n` finite doubles or throws UsageError.
[[nodiscard]] std::vector<double> parse_list(const std::string& text, std::size_t n, const std::string& what);

/// LCM URL: the flag if given, else $LCM_DEFAULT_URL, else "" (liblcm's own default).
[[nodiscard]] std::string resolve_lcm_url(const std::string& flag_value);

/// Asks for SCHED_FIFO at `priority` and mlockall; returns one warning line per thing that was refused
/// (empty when everything was granted). Never fails the program.
[[nodiscard]] std::vector<std::string> try_realtime(int priority);
/// Pins the calling thread to `cpu`; returns a warning line when refused, "" when done.
[[nodiscard]] std::string pin_to_cpu(int cpu);

/// Blocks SIGINT and SIGTERM in the calling thread (threads created later, liblcm's included, inherit the
/// mask) and returns that set, for a signalfd: a stop signal is then read, never the default kill.
sigset_t block_stop_signals() noexcept;
/// Handles the LCM messages already waiting on `lcm`, at most `max_messages`, without ever blocking.
void drain_lcm(lcm_t* lcm, int max_messages) noexcept;

/// Sets this thread's timer slack to 1 ns so timed wake-ups are not rounded up by the default 50 us.
void set_fine_timer_slack() noexcept;

}  // namespace quadpath::apps
