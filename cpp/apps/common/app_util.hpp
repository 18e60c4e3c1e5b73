#pragma once
/// Small helpers shared by quadpath's executables: the usage error, clocks, strict number parsing, the LCM URL,
/// real-time setup. The rest of the apps' toolkit: event_loop.hpp (timer, signals, loop), options.hpp (flags and
/// config files), files.hpp (a user's files), json_writer.hpp (--stats-json), msg_guard.hpp (datagram checks).
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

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

/// The SCHED_FIFO priority of --realtime unless --rt-priority says otherwise (every app's one default).
inline constexpr int kDefaultRtPriority = 80;

/// --realtime, --rt-priority and --cpu as every app takes them.
struct SchedulingOptions {
  bool realtime{false};               ///< --realtime: SCHED_FIFO + mlockall when permitted.
  int rt_priority{kDefaultRtPriority};  ///< --rt-priority: in [1, 99].
  int cpu{-1};                        ///< --cpu: pin to this CPU (-1 = no pinning).
};

/// Applies them to the calling thread (call it before liblcm starts its receive thread, which then inherits
/// them): pins to the CPU, then asks for SCHED_FIFO and mlockall. Each refusal is one "<program>: warning: ..."
/// line on stderr; never fails the program. Returns true when the thread runs under SCHED_FIFO.
bool apply_scheduling(const char* program, const SchedulingOptions& o);

/// Asks for SCHED_FIFO at `priority` and mlockall; returns one warning line per thing that was refused
/// (empty when everything was granted). Never fails the program.
[[nodiscard]] std::vector<std::string> try_realtime(int priority);
/// Pins the calling thread to `cpu`; returns a warning line when refused, "" when done.
[[nodiscard]] std::string pin_to_cpu(int cpu);

/// Sets this thread's timer slack to 1 ns so timed wake-ups are not rounded up by the default 50 us.
void set_fine_timer_slack() noexcept;

}  // namespace quadpath::apps
