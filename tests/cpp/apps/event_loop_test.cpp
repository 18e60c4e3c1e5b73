// Tests of the apps' loop: stop signals, the absolute-deadline timer, the event loop (cpp/apps/event_loop.hpp).
#include "common/event_loop.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <string>

#include "common/app_util.hpp"

using quadpath::apps::DeadlineTimer;
using quadpath::apps::LoopHandler;
using quadpath::apps::StopSignals;
using quadpath::apps::Tick;

namespace {

void sleep_ms(int ms) {
  timespec ts{0, ms * 1000000L};
  nanosleep(&ts, nullptr);
}

}  // namespace

TEST(StopSignals, EveryCatchableTerminatingSignalIsReadNotFatal) {
  StopSignals signals;  // blocks them in this (the test's) thread
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU, SIGXFSZ, SIGIO,
                SIGPWR, SIGSTKFLT, SIGRTMIN, SIGRTMIN + 3, SIGRTMAX}) {
    ASSERT_EQ(raise(s), 0);
    EXPECT_EQ(signals.take(), s) << quadpath::apps::stop_name(s);
  }
  EXPECT_EQ(signals.take(), 0);  // nothing waiting: never blocks
}

TEST(StopSignals, SigpipeIsIgnored) {
  StopSignals signals;
  ASSERT_EQ(raise(SIGPIPE), 0);  // would end the process with the default action
  EXPECT_EQ(signals.take(), 0);  // not a stop either
}

TEST(StopSignals, NamesAreTheUsualOnes) {
  EXPECT_STREQ(quadpath::apps::stop_name(SIGHUP), "SIGHUP");
  EXPECT_STREQ(quadpath::apps::stop_name(SIGTERM), "SIGTERM");
  EXPECT_STREQ(quadpath::apps::stop_name(SIGUSR1), "SIGUSR1");
  EXPECT_STREQ(quadpath::apps::stop_name(SIGRTMIN), "SIGRTMIN");
  EXPECT_STREQ(quadpath::apps::stop_name(SIGRTMIN + 2), "SIGRTMIN+2");
  EXPECT_STREQ(quadpath::apps::stop_name(0), "duration");
}

TEST(DeadlineTimer, TicksServeAbsoluteDeadlinesAndCountMissedOnes) {
  DeadlineTimer timer;
  const int64_t period = 2000000;  // 2 ms
  const int64_t first = quadpath::apps::monotonic_ns() + period;
  timer.start(first, period);
  EXPECT_EQ(timer.read().expirations, 0);  // not expired yet (a non-blocking read)
  sleep_ms(15);                            // several deadlines pass unserved
  const Tick a = timer.read();
  ASSERT_GE(a.expirations, 2);
  EXPECT_EQ(a.index, 0);
  EXPECT_EQ(a.deadline_ns, first);  // the oldest deadline this wake-up serves
  sleep_ms(5);
  const Tick b = timer.read();
  ASSERT_GE(b.expirations, 1);
  EXPECT_EQ(b.index, a.expirations);
  EXPECT_EQ(b.deadline_ns, first + a.expirations * period);  // on the grid, never re-based on the late wake-up
  EXPECT_EQ(timer.expirations(), a.expirations + b.expirations);
}

namespace {

class CountingHandler final : public LoopHandler {
 public:
  explicit CountingHandler(int stop_after, int raise_at = -1, int signo = 0)
      : stop_after_(stop_after), raise_at_(raise_at), signo_(signo) {}
  void on_wake() noexcept override { ++wakes; }
  bool on_tick(const Tick& t) noexcept override {
    ++ticks;
    last = t;
    if (ticks == raise_at_) raise(signo_);
    return ticks < stop_after_;
  }
  int ticks{0};
  int wakes{0};
  Tick last{};

 private:
  int stop_after_;
  int raise_at_;
  int signo_;
};

}  // namespace

/// An in-process LCM (memq://) and the stop signals, and a 1 ms timer per run.
class EventLoop : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_NE(lcm_, nullptr); }
  void TearDown() override { lcm_destroy(lcm_); }
  int run(LoopHandler& h, int max_messages_per_wake = quadpath::apps::kMaxMessagesPerWake) {
    DeadlineTimer timer;
    timer.start(quadpath::apps::monotonic_ns() + 1000000, 1000000);
    return quadpath::apps::run_event_loop(lcm_, timer, signals_, h, max_messages_per_wake);
  }
  StopSignals signals_;
  lcm_t* lcm_{lcm_create("memq://")};
};

TEST_F(EventLoop, RunsTicksUntilTheHandlerStops) {
  CountingHandler h(5);
  EXPECT_EQ(run(h), 0);
  EXPECT_EQ(h.ticks, 5);
  EXPECT_GE(h.wakes, 5);
}

TEST_F(EventLoop, AStopSignalEndsItAndIsReturned) {
  CountingHandler h(1000, 3, SIGHUP);
  EXPECT_EQ(run(h), SIGHUP);
  EXPECT_EQ(h.ticks, 3);  // the signal is seen at the next wake-up, before any further tick
}

TEST_F(EventLoop, MessagesAreHandledAsTheyArrive) {
  int got = 0;
  lcm_subscribe(lcm_, "X", [](const lcm_recv_buf_t*, const char*, void* u) { ++*static_cast<int*>(u); }, &got);
  const uint8_t byte = 1;
  for (int i = 0; i < 10; ++i) lcm_publish(lcm_, "X", &byte, 1);
  CountingHandler h(3);
  EXPECT_EQ(run(h, 4), 0);
  EXPECT_EQ(got, 10);  // at most 4 a wake-up, all of them by the third tick
}

namespace {
/// Watches the read end of a pipe as its io fd; reads what is there on each on_io().
class IoHandler final : public LoopHandler {
 public:
  explicit IoHandler(int fd) : fd_(fd) {}
  bool on_tick(const Tick&) noexcept override { return ++ticks < 20; }
  int io_fd() const noexcept override { return fd_; }
  void on_io() noexcept override {
    char buf[64];
    const ssize_t n = read(fd_, buf, sizeof(buf));
    if (n > 0) bytes += static_cast<int>(n);
  }
  int ticks{0};
  int bytes{0};

 private:
  int fd_;
};
}  // namespace

TEST(EventLoopIo, AnAppWithoutLcmWatchesItsOwnFileDescriptor) {
  int p[2];
  ASSERT_EQ(pipe(p), 0);
  ASSERT_EQ(write(p[1], "mavlink", 7), 7);
  StopSignals signals;
  DeadlineTimer timer;
  timer.start(quadpath::apps::monotonic_ns() + 1000000, 1000000);
  IoHandler h(p[0]);
  EXPECT_EQ(quadpath::apps::run_event_loop(nullptr, timer, signals, h), 0);  // no LCM at all
  EXPECT_EQ(h.bytes, 7);
  EXPECT_EQ(h.ticks, 20);
  close(p[0]);
  close(p[1]);
}
