#include "common/event_loop.hpp"

#include <poll.h>
#include <string.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

namespace quadpath::apps {
namespace {

constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP,  SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM,  SIGVTALRM,
                                SIGPROF, SIGXCPU, SIGXFSZ, SIGIO,   SIGPWR,  SIGSTKFLT};

}  // namespace

sigset_t StopSignals::set() noexcept {
  sigset_t mask;
  sigemptyset(&mask);
  for (int s : kStopSignals) sigaddset(&mask, s);
  for (int s = SIGRTMIN; s <= SIGRTMAX; ++s) sigaddset(&mask, s);
  return mask;
}

StopSignals::StopSignals() {
  const sigset_t mask = set();
  sigprocmask(SIG_BLOCK, &mask, nullptr);
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGPIPE, &ignore, nullptr);
  fd_ = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
  if (fd_ < 0) throw std::runtime_error(std::string("signalfd: ") + std::strerror(errno));
}

StopSignals::~StopSignals() {
  if (fd_ >= 0) close(fd_);
}

int StopSignals::take() noexcept {
  signalfd_siginfo info{};
  if (read(fd_, &info, sizeof(info)) != static_cast<ssize_t>(sizeof(info))) return 0;
  return static_cast<int>(info.ssi_signo);
}

std::optional<StopSignals> block_stop_signals(const char* program) noexcept {
  std::optional<StopSignals> signals;
  try {
    signals.emplace();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", program, e.what());
  }
  return signals;
}

lcm_t* open_lcm(const std::string& url, const char* program) noexcept {
  lcm_t* lcm = lcm_create(url.empty() ? nullptr : url.c_str());
  if (lcm == nullptr) std::fprintf(stderr, "%s: error: cannot open LCM at '%s'\n", program, url_text(url));
  return lcm;
}

const char* url_text(const std::string& url) noexcept { return url.empty() ? "(liblcm default)" : url.c_str(); }

const char* stop_name(int signo) noexcept {
  if (signo == 0) return "duration";
  if (signo < 0) return "poll error";
  if (signo >= SIGRTMIN && signo <= SIGRTMAX) {
    static char rt[32];
    if (signo == SIGRTMIN) return "SIGRTMIN";
    std::snprintf(rt, sizeof(rt), "SIGRTMIN+%d", signo - SIGRTMIN);
    return rt;
  }
  static char name[32];
  const char* abbrev = sigabbrev_np(signo);
  std::snprintf(name, sizeof(name), "SIG%s", abbrev != nullptr ? abbrev : "?");
  return name;
}

DeadlineTimer::DeadlineTimer() : fd_(timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC)) {
  if (fd_ < 0) throw std::runtime_error(std::string("timerfd: ") + std::strerror(errno));
}

DeadlineTimer::~DeadlineTimer() {
  if (fd_ >= 0) close(fd_);
}

void DeadlineTimer::start(int64_t first_ns, int64_t period_ns, int64_t lead_ns) noexcept {
  first_ns_ = first_ns;
  period_ns_ = period_ns;
  expirations_ = 0;
  const int64_t at = first_ns - lead_ns;
  itimerspec spec{};
  spec.it_value.tv_sec = at / 1000000000LL;
  spec.it_value.tv_nsec = at % 1000000000LL;
  spec.it_interval.tv_sec = period_ns / 1000000000LL;
  spec.it_interval.tv_nsec = period_ns % 1000000000LL;
  timerfd_settime(fd_, TFD_TIMER_ABSTIME, &spec, nullptr);
}

Tick DeadlineTimer::read() noexcept {
  uint64_t n = 0;
  Tick t;
  if (::read(fd_, &n, sizeof(n)) != static_cast<ssize_t>(sizeof(n)) || n == 0) return t;
  t.index = expirations_;
  t.deadline_ns = first_ns_ + expirations_ * period_ns_;
  t.expirations = static_cast<int64_t>(n);
  expirations_ += t.expirations;
  return t;
}

void drain_lcm(lcm_t* lcm, int max_messages) noexcept {
  const int fd = lcm_get_fileno(lcm);
  for (int i = 0; i < max_messages; ++i) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 0) <= 0 || !(p.revents & POLLIN)) break;
    lcm_handle(lcm);
  }
}

int run_event_loop(lcm_t* lcm, DeadlineTimer& timer, StopSignals& signals, LoopHandler& handler,
                   int max_messages_per_wake) noexcept {
  // A negative fd is ignored by poll(): no LCM, no io fd.
  std::array<pollfd, 4> fds{{{timer.fd(), POLLIN, 0},
                             {lcm != nullptr ? lcm_get_fileno(lcm) : -1, POLLIN, 0},
                             {signals.fd(), POLLIN, 0},
                             {handler.io_fd(), POLLIN, 0}}};
  for (;;) {
    fds[3].fd = handler.io_fd();  // may change between wake-ups (a serial port closed and reopened)
    if (poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      return -1;
    }
    if (fds[3].revents & (POLLIN | POLLERR | POLLHUP)) handler.on_io();
    if (fds[1].revents & POLLIN) drain_lcm(lcm, max_messages_per_wake);
    handler.on_wake();
    if (fds[2].revents & POLLIN) {
      const int signo = signals.take();
      if (signo != 0) return signo;
    }
    if (fds[0].revents & POLLIN) {
      const Tick t = timer.read();
      if (t.expirations > 0 && !handler.on_tick(t)) return 0;
    }
  }
}

}  // namespace quadpath::apps
