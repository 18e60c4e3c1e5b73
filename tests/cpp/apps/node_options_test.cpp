// Tests of quadpath-node's option parsing (cpp/apps/node_options.hpp).
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "common/app_util.hpp"
#include "node/node_options.hpp"
#include "quadpath_msgs/channels.hpp"

using quadpath::apps::NodeOptions;
using quadpath::apps::ParseResult;
using quadpath::apps::UsageError;

namespace {
ParseResult parse(std::vector<std::string> args, NodeOptions& o) {
  args.insert(args.begin(), "quadpath-node");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return quadpath::apps::parse_node_options(static_cast<int>(argv.size()), argv.data(), o);
}

std::string error_of(std::vector<std::string> args) {
  NodeOptions o;
  try {
    (void)parse(std::move(args), o);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(NodeOptions, DefaultsAreThePapersAnd50Hz) {
  NodeOptions o;
  EXPECT_EQ(parse({}, o), ParseResult::Run);
  EXPECT_DOUBLE_EQ(o.rate_hz, 50.0);
  EXPECT_DOUBLE_EQ(o.controller.gains.k(1), 1.4);
  EXPECT_DOUBLE_EQ(o.controller.profile.vmax, 2.0);
  EXPECT_EQ(o.path_spec, "ellipse");
  EXPECT_FALSE(o.trigger_on_state);
}

TEST(NodeOptions, FlagsInBothSpellings) {
  NodeOptions o;
  ASSERT_EQ(parse({"--rate", "1000", "--k=1,2,3,4", "--speed-mode", "constant", "--trigger", "state", "--closed"}, o),
            ParseResult::Run);
  EXPECT_DOUBLE_EQ(o.rate_hz, 1000.0);
  EXPECT_DOUBLE_EQ(o.controller.gains.k(3), 4.0);
  EXPECT_EQ(o.controller.profile.mode, quadpath::SpeedMode::Constant);
  EXPECT_TRUE(o.trigger_on_state);
  EXPECT_EQ(o.closed_csv, 1);
}

TEST(NodeOptions, ErrorsNameTheOption) {
  EXPECT_NE(error_of({"--rate", "fast"}).find("--rate"), std::string::npos);
  EXPECT_NE(error_of({"--rate", "20000"}).find("--rate"), std::string::npos);
  EXPECT_NE(error_of({"--ks", "1,2,3"}).find("--ks"), std::string::npos);
  EXPECT_NE(error_of({"--frobnicate"}).find("--frobnicate"), std::string::npos);
  EXPECT_NE(error_of({"--state-timeout"}).find("needs a value"), std::string::npos);
  EXPECT_NE(error_of({"--spin-us", "900", "--rate", "1000"}).find("--spin-us"), std::string::npos);
  EXPECT_NE(error_of({"--yaw-mode", "north"}).find("--yaw-mode"), std::string::npos);
}

TEST(NodeOptions, ConfigFileThenFlagsOnTop) {
  const std::string f = ::testing::TempDir() + "node.conf";
  std::ofstream(f) << "# comment\nrate = 20\nvmax = 1.5 # trailing\nrealtime = true\n";
  NodeOptions o;
  ASSERT_EQ(parse({"--rate", "30", "--config", f}, o), ParseResult::Run);
  EXPECT_DOUBLE_EQ(o.rate_hz, 30.0);  // the flag wins wherever it stands
  EXPECT_DOUBLE_EQ(o.controller.profile.vmax, 1.5);
  EXPECT_TRUE(o.scheduling.realtime);
  std::ofstream(f) << "rate: 20\n";
  EXPECT_NE(error_of({"--config", f}).find("line 1"), std::string::npos);
}

TEST(NodeOptions, HelpAndVersion) {
  NodeOptions o;
  EXPECT_EQ(parse({"--rate", "x", "--help"}, o), ParseResult::Help);
  EXPECT_EQ(parse({"--version"}, o), ParseResult::Version);
  EXPECT_NE(quadpath::apps::node_help().find("--trigger"), std::string::npos);
}

TEST(NodeOptions, HelpNamesEveryOptionAndPrintsTheStructDefaults) {
  const std::string h = quadpath::apps::node_help();
  for (const auto& name : quadpath::apps::node_option_names()) EXPECT_NE(h.find("--" + name), std::string::npos) << name;
  const quadpath::CommandPolicyConfig policy;
  EXPECT_NE(h.find("(default " + quadpath::apps::format_number(policy.state_timeout) + ")"), std::string::npos);
  EXPECT_NE(h.find("(default " + quadpath::apps::format_number(policy.future_tolerance) + ")"), std::string::npos);
  EXPECT_NE(h.find("(default 1.6,1.4,1.6,1.8)"), std::string::npos);  // ControllerGains{}.k
}

TEST(NodeOptions, EveryNumericFlagIsBoundedBeforeUse) {
  // --state-timeout 1e300 used to overflow its conversion to nanoseconds.
  const std::vector<std::vector<std::string>> cases = {
      {"--state-timeout", "1e300"}, {"--duration", "1e300"},       {"--path-wait", "1e300"},
      {"--spacing", "1e-9"},        {"--max-path-points", "1e9"},  {"--max-path-points", "1000000000"},
      {"--lookahead", "99999999999"}, {"--cpu", "100000"},         {"--status-rate", "1e300"},
      {"--future-tolerance", "-1"}, {"--path-request-interval", "1e300"}, {"--vmax", "1e300"},
      {"--k", "1e300,1,1,1"},       {"--fixed-yaw", "1e300"},      {"--spin-us", "1e300"},
      {"--rt-priority", "100"}};
  for (const auto& args : cases) EXPECT_NE(error_of(args).find(args[0]), std::string::npos) << args[0] << " " << args[1];
}

TEST(NodeOptions, ClockLimitAndRequestFlags) {
  NodeOptions o;
  EXPECT_FALSE(o.policy.trust_arrival_time);
  ASSERT_EQ(parse({"--trust-arrival-time", "--future-tolerance", "0.5", "--max-path-points", "500",
                   "--path-request-interval", "0", "--state-timeout", "0.05"}, o),
            ParseResult::Run);
  EXPECT_TRUE(o.policy.trust_arrival_time);
  EXPECT_DOUBLE_EQ(o.policy.future_tolerance, 0.5);
  EXPECT_DOUBLE_EQ(o.policy.path_request_interval, 0.0);
  EXPECT_DOUBLE_EQ(o.policy.state_timeout, 0.05);
  EXPECT_EQ(o.path_options.max_points, 500);
}

TEST(NodeOptions, DefaultChannelsAreThoseOfTheLcmFiles) {
  const NodeOptions o;
  EXPECT_EQ(o.state_channel, quadpath_msgs::channels::kState);
  EXPECT_EQ(o.state_channel, "QUADPATH_STATE");
  EXPECT_EQ(o.command_channel, quadpath_msgs::channels::kCommand);
  EXPECT_EQ(o.status_channel, quadpath_msgs::channels::kStatus);
  EXPECT_EQ(o.path_out_channel, quadpath_msgs::channels::kPath);
  EXPECT_EQ(o.path_request_channel, quadpath_msgs::channels::kPathRequest);
  EXPECT_NE(error_of({"--state-channel", std::string(64, 'C')}).find("at most 63 characters"), std::string::npos);
}

TEST(NodeOptions, OutputFileIsCheckedBeforeTheRun) {
  EXPECT_NE(error_of({"--stats-json", "/nonexistent/dir/stats.json"}).find("/nonexistent/dir"), std::string::npos);
  EXPECT_NE(error_of({"--stats-json", "/dev/null"}).find("character device"), std::string::npos);
  EXPECT_NE(error_of({"--config", "/dev/zero"}).find("character device"), std::string::npos);
}

TEST(NodeOptions, PathAndStallFlagsReachTheCoreStructsAndTheirChecks) {
  NodeOptions o;
  ASSERT_EQ(parse({"--corner-radius", "0.5", "--corner-tolerance", "0.2", "--stop-angle", "2", "--max-path-points", "5000",
                   "--spacing", "0.1", "--stall-timeout", "0", "--stop-tolerance", "0.02", "--lookahead", "10",
                   "--lookahead-window"},
                  o),
            ParseResult::Run);
  EXPECT_DOUBLE_EQ(o.path_options.corner_radius, 0.5);
  EXPECT_DOUBLE_EQ(o.path_options.corner_tolerance, 0.2);
  EXPECT_DOUBLE_EQ(o.path_options.stop_angle, 2.0);
  EXPECT_EQ(o.path_options.max_points, 5000);
  EXPECT_DOUBLE_EQ(o.path_options.spacing, 0.1);
  EXPECT_DOUBLE_EQ(o.controller.stall_timeout, 0.0);
  EXPECT_DOUBLE_EQ(o.controller.stop_tolerance, 0.02);
  EXPECT_TRUE(o.controller.profile.lookahead_window);
  // The core's validate() names the field: no throwaway controller, no second copy of the rules.
  EXPECT_NE(error_of({"--corner-radius", "-1"}).find("PathOptions.corner_radius"), std::string::npos);
  EXPECT_NE(error_of({"--stop-angle", "4"}).find("PathOptions.stop_angle"), std::string::npos);
  EXPECT_NE(error_of({"--stall-distance", "100"}).find("ControllerConfig.stall_distance"), std::string::npos);
  EXPECT_NE(error_of({"--vmax", "0"}).find("SpeedProfileParams.vmax"), std::string::npos);
  // The help text prints the structs' own defaults.
  EXPECT_NE(quadpath::apps::node_help().find("--stop-angle RAD"), std::string::npos);
  EXPECT_NE(quadpath::apps::node_help().find("polyline"), std::string::npos);
}

TEST(NodeOptions, PathChannelAndSwitchInterval) {
  NodeOptions o;
  ASSERT_EQ(parse({"--path-channel", "QUADPATH_PATH_IN", "--path-switch-interval", "0.5"}, o), ParseResult::Run);
  EXPECT_EQ(o.path_channel, "QUADPATH_PATH_IN");
  EXPECT_DOUBLE_EQ(o.path_switch.min_interval, 0.5);
  EXPECT_FALSE(o.path_given);  // the first path is awaited on the channel
  NodeOptions with_spec;
  ASSERT_EQ(parse({"--path", "line", "--path-channel", "QUADPATH_PATH_IN"}, with_spec), ParseResult::Run);
  EXPECT_TRUE(with_spec.path_given);  // flown at once; new ones come on the channel
  EXPECT_EQ(with_spec.path_spec, "line");
  const NodeOptions defaults;
  EXPECT_DOUBLE_EQ(defaults.path_switch.min_interval, quadpath::PathSwitchConfig{}.min_interval);
  EXPECT_NE(error_of({"--path-switch-interval", "-1"}).find("--path-switch-interval"), std::string::npos);
  // Its own published path taken back as a new one would be a switch loop.
  const std::string same = error_of({"--path-channel", "QUADPATH_PATH"});
  EXPECT_NE(same.find("--path-channel must differ from --path-out-channel"), std::string::npos) << same;
  EXPECT_NE(error_of({"--path-channel", "QUADPATH_STATE"}).find("--state-channel"), std::string::npos);
  EXPECT_NE(error_of({"--path", std::string(5000, 'p')}).find("--path: at most"), std::string::npos);
}

TEST(NodeOptions, ASpeedTableFileBecomesTheProfile) {
  const std::string f = ::testing::TempDir() + "profile.csv";
  std::ofstream(f) << "# from a test\ns,v\n0,0.5\n10,1.5\n";
  NodeOptions o;
  ASSERT_EQ(parse({"--speed-table", f}, o), ParseResult::Run);
  EXPECT_EQ(o.controller.profile.mode, quadpath::SpeedMode::Table);
  EXPECT_EQ(o.controller.profile.table_s, (std::vector<double>{0.0, 10.0}));
  EXPECT_EQ(o.controller.profile.table_speed, (std::vector<double>{0.5, 1.5}));
  // A bad row names the file and line; a table mode without a table, a missing file and a FIFO are refused.
  std::ofstream(f) << "s,v\n0,0.5\n0,1\n";
  const std::string bad = error_of({"--speed-table", f});
  EXPECT_NE(bad.find("--speed-table"), std::string::npos);
  EXPECT_NE(bad.find(f + ":3"), std::string::npos) << bad;
  EXPECT_NE(error_of({"--speed-mode", "table"}).find("--speed-table"), std::string::npos);
  EXPECT_NE(error_of({"--speed-table", f + ".missing"}).find("speed table"), std::string::npos);
  EXPECT_NE(error_of({"--speed-table", "/dev/null"}).find("speed table"), std::string::npos);
}
