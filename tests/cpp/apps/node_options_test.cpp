// Tests of quadpath-node's option parsing (cpp/apps/node_options.hpp).
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "app_util.hpp"
#include "node_options.hpp"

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
  EXPECT_TRUE(o.realtime);
  std::ofstream(f) << "rate: 20\n";
  EXPECT_NE(error_of({"--config", f}).find("line 1"), std::string::npos);
}

TEST(NodeOptions, HelpAndVersion) {
  NodeOptions o;
  EXPECT_EQ(parse({"--rate", "x", "--help"}, o), ParseResult::Help);
  EXPECT_EQ(parse({"--version"}, o), ParseResult::Version);
  EXPECT_NE(quadpath::apps::node_help().find("--trigger"), std::string::npos);
}
