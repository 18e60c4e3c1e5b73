#include "common/app_util.hpp"

#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "quadpath/core/text_excerpt.hpp"

namespace quadpath::apps {

int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

int64_t wall_utime() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000LL + ts.tv_nsec / 1000;
}

double parse_double(const std::string& text, const std::string& what) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  if (text.empty() || end == begin || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    throw UsageError(what + ": expected a finite number, got '" + excerpt(text) + "'");
  }
  return v;
}

long parse_int(const std::string& text, const std::string& what) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(begin, &end, 10);
  if (text.empty() || end == begin || *end != '\0' || errno == ERANGE) {
    throw UsageError(what + ": expected an integer, got '" + excerpt(text) + "'");
  }
  return v;
}

std::vector<double> parse_list(const std::string& text, std::size_t n, const std::string& what) {
  std::vector<double> values;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) values.push_back(parse_double(item, what));
  if (values.size() != n) {
    throw UsageError(what + ": expected " + std::to_string(n) + " comma-separated numbers, got '" + excerpt(text) + "'");
  }
  return values;
}

std::string resolve_lcm_url(const std::string& flag_value) {
  if (!flag_value.empty()) return flag_value;
  const char* env = std::getenv("LCM_DEFAULT_URL");
  return env != nullptr ? std::string(env) : std::string();
}

std::string pin_to_cpu(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  if (sched_setaffinity(0, sizeof(set), &set) != 0) {
    return "cannot pin to CPU " + std::to_string(cpu) + ": " + std::strerror(errno);
  }
  return {};
}

std::vector<std::string> try_realtime(int priority) {
  std::vector<std::string> warnings;
  sched_param param{};
  param.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
    warnings.push_back("SCHED_FIFO priority " + std::to_string(priority) + " refused (" + std::strerror(errno) +
                       "): running with normal scheduling; grant CAP_SYS_NICE or an rtprio limit for real time");
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    warnings.push_back(std::string("mlockall refused (") + std::strerror(errno) +
                       "): memory may be paged; raise RLIMIT_MEMLOCK or grant CAP_IPC_LOCK");
  }
  return warnings;
}

bool apply_scheduling(const char* program, const SchedulingOptions& o) {
  if (o.cpu >= 0) {
    const std::string w = pin_to_cpu(o.cpu);
    if (!w.empty()) std::fprintf(stderr, "%s: warning: %s\n", program, w.c_str());
  }
  if (!o.realtime) return false;
  for (const auto& w : try_realtime(o.rt_priority)) std::fprintf(stderr, "%s: warning: %s\n", program, w.c_str());
  return sched_getscheduler(0) == SCHED_FIFO;
}

void set_fine_timer_slack() noexcept { prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL); }

}  // namespace quadpath::apps
