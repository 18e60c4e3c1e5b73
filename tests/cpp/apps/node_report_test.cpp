// Tests of quadpath-node's report (cpp/apps/node_report.hpp): the status message, the text and the JSON carry
// the policy's counters and the loop's timing.
#include "node/node_report.hpp"

#include <gtest/gtest.h>
#include <signal.h>

#include <string>

using quadpath::CommandStatus;
using quadpath::apps::NodeOptions;
using quadpath::apps::NodeReport;
using quadpath::apps::NodeTiming;

namespace {

constexpr int8_t kTooLarge = quadpath_msgs::controller_status_t::PATH_TOO_LARGE;

struct Fixture {
  NodeOptions options;
  NodeTiming timing;
  quadpath::CommandPolicyCounters counters;
  Fixture() {
    timing.period_ns = 20000000;  // 50 Hz
    timing.cycles = 101;
    timing.deadlines = 101;
    timing.first_wake_ns = 1000000000;
    timing.last_wake_ns = 3000000000;  // 100 intervals in 2 s
    timing.overruns = 2;
    for (int i = 1; i <= 10; ++i) timing.jitter.add(i);
    counters.states_received = 40;
    counters.states_accepted = 30;
    counters.states_undecodable = 3;
    counters.states_invalid = 2;
    counters.states_too_old = 1;
    counters.states_from_future = 1;
    counters.states_replayed = 3;
    counters.commands = 102;
    counters.hover_commands = 7;
    counters.path_requests = 9;
    counters.path_answers = 2;
  }
  NodeReport report(int signo = SIGHUP) const { return NodeReport{options, timing, counters, 4, kTooLarge, signo, 2.5, 0}; }
};

}  // namespace

TEST(NodeReport, RatesAreMeasuredFromWakeUpsAndDeadlines) {
  Fixture f;
  EXPECT_DOUBLE_EQ(f.timing.wake_rate(), 50.0);
  EXPECT_DOUBLE_EQ(f.timing.deadline_rate(), 50.0);
  f.timing.deadlines = 201;  // half the deadlines missed
  EXPECT_DOUBLE_EQ(f.timing.deadline_rate(), 25.0);
  EXPECT_DOUBLE_EQ(NodeTiming{}.wake_rate(), 0.0);
}

TEST(NodeReport, StatusMessageCarriesTheCounters) {
  Fixture f;
  quadpath_msgs::controller_status_t m{};
  quadpath::apps::fill_status(m, f.report(), CommandStatus::StaleState, 0.3, 1700000000000000);
  EXPECT_EQ(m.utime, 1700000000000000);
  EXPECT_DOUBLE_EQ(m.rate_hz, 50.0);
  EXPECT_EQ(m.cycles, 101);
  EXPECT_EQ(m.overruns, 2);
  EXPECT_EQ(m.states_received, 40);
  EXPECT_EQ(m.states_rejected, 10);  // undecodable, NaN, too old, future, replayed
  EXPECT_EQ(m.states_replayed, 3);
  EXPECT_EQ(m.states_untimely, 2);
  EXPECT_EQ(m.hover_cycles, 7);
  EXPECT_EQ(m.status, static_cast<int8_t>(CommandStatus::StaleState));
  EXPECT_EQ(m.path_requests, 9);
  EXPECT_EQ(m.path_answers, 2);
  EXPECT_EQ(m.paths_refused, 4);
  EXPECT_EQ(m.path_refusal, kTooLarge);
  EXPECT_DOUBLE_EQ(m.state_age_s, 0.3);
}

TEST(NodeReport, TextAndJsonNameTheStopAndEveryCounter) {
  Fixture f;
  const std::string text = quadpath::apps::report_text(f.report());
  EXPECT_NE(text.find("stopped (SIGHUP) after 2.500 s"), std::string::npos) << text;
  EXPECT_NE(text.find("3 replayed (seq not advancing), 1 too old and 1 from the future"), std::string::npos) << text;
  EXPECT_NE(text.find("9 requests, 2 answers"), std::string::npos) << text;
  EXPECT_NE(text.find("liblcm included): 0"), std::string::npos);
  const std::string js = quadpath::apps::report_json(f.report(0));
  for (const char* key : {"\"stopped_by\": \"duration\"", "\"states_replayed\": 3", "\"states_too_old\": 1",
                          "\"states_from_future\": 1", "\"paths_refused\": 4", "\"path_refusal\": 2",  // PATH_TOO_LARGE
                          "\"commands_sent\": 102", "\"hover_commands\": 7", "\"loop_heap_allocations\": 0",
                          "\"jitter_us\": {", "\"commands_by_status\": {", "\"stale state\": 0"}) {
    EXPECT_NE(js.find(key), std::string::npos) << key << " in " << js;
  }
}

TEST(NodeReport, NewPathsInFlightAreCountedInTheStatusTextAndJson) {
  Fixture f;
  f.options.path_channel = "QUADPATH_PATH_IN";
  NodeReport r = f.report();
  r.paths.received = 6;
  r.paths.switches = 3;
  r.paths.builds = 4;
  r.paths.refused = 2;
  r.paths.refused_by = {0, 1, 0, 1};
  r.paths.superseded = 1;
  r.path_utime = 1700000000123456;
  f.timing.path_switch.add(150.0);
  quadpath_msgs::controller_status_t m{};
  quadpath::apps::fill_status(m, r, CommandStatus::Tracking, 0.01, 1700000000000000);
  EXPECT_EQ(m.paths_received, 6);
  EXPECT_EQ(m.path_switches, 3);
  EXPECT_EQ(m.path_utime, 1700000000123456);
  const std::string text = quadpath::apps::report_text(r);
  EXPECT_NE(text.find("new paths on QUADPATH_PATH_IN: 6 received, 3 switched in, 2 refused (1 undecodable, 0 too "
                      "large, 1 invalid), 1 superseded"),
            std::string::npos)
      << text;
  const std::string js = quadpath::apps::report_json(r);
  for (const char* key : {"\"paths_received\": 6", "\"path_switches\": 3", "\"path_builds\": 4", "\"paths_superseded\": 1",
                          "\"path_utime\": 1700000000123456", "\"paths_refused_by\": {", "\"invalid\": 1",
                          "\"path_switch_us\": {"}) {
    EXPECT_NE(js.find(key), std::string::npos) << key << " in " << js;
  }
  // Without --path-channel the text has no line about new paths.
  f.options.path_channel.clear();
  EXPECT_EQ(quadpath::apps::report_text(f.report()).find("new paths on"), std::string::npos);
}
