// Tests of quadpath-node's path intake (cpp/apps/node_path.hpp): a path_t is taken, or refused with its
// controller_status_t PATH_* code and a reason, before anything large is allocated.
#include "node/node_path.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "quadpath_msgs/controller_status_t.hpp"

using quadpath::apps::NodeOptions;
using quadpath::apps::PathIntake;
using StatusMsg = quadpath_msgs::controller_status_t;

// lcm-gen declares its constants `static const` without a definition: copies, so that EXPECT_EQ may bind them.
constexpr int8_t kOk = StatusMsg::PATH_OK;
constexpr int8_t kUndecodable = StatusMsg::PATH_UNDECODABLE;
constexpr int8_t kTooLarge = StatusMsg::PATH_TOO_LARGE;
constexpr int8_t kInvalid = StatusMsg::PATH_INVALID;

namespace {

std::vector<uint8_t> encode(const std::vector<std::array<double, 3>>& pts, bool closed = false, bool with_yaw = false) {
  quadpath_msgs::path_t p{};
  p.num_points = static_cast<int32_t>(pts.size());
  for (const auto& q : pts) {
    p.x.push_back(q[0]);
    p.y.push_back(q[1]);
    p.z.push_back(q[2]);
    p.yaw.push_back(0.25);
  }
  p.has_yaw = with_yaw;
  p.closed = closed;
  p.name = "test";
  std::vector<uint8_t> b(static_cast<std::size_t>(p.getEncodedSize()));
  (void)p.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

const NodeOptions& default_options() {
  static const NodeOptions o;
  return o;
}

PathIntake take(const std::vector<uint8_t>& b, const NodeOptions& o = default_options()) {
  PathIntake in;
  quadpath::apps::take_path(b.data(), b.size(), o, in);
  return in;
}

}  // namespace

TEST(NodePath, AValidPathIsTakenAndResampled) {
  const auto in = take(encode({{0.0, 0.0, 1.5}, {0.0, 20.0, 1.5}}));
  ASSERT_TRUE(in.path.has_value()) << in.last_reason;
  EXPECT_EQ(in.refused, 0);
  EXPECT_EQ(in.last_refusal, kOk);
  EXPECT_NEAR(in.path->length(), 20.0, 1e-9);
  EXPECT_FALSE(in.path->closed());
}

TEST(NodePath, TooManyPointsAreRefusedAsSent) {
  NodeOptions o;
  o.path_options.max_points = 10;
  std::vector<std::array<double, 3>> pts;
  for (int i = 0; i < 11; ++i) pts.push_back({0.01 * i, 0.0, 1.0});
  const auto in = take(encode(pts), o);
  EXPECT_FALSE(in.path.has_value());
  EXPECT_EQ(in.refused, 1);
  EXPECT_EQ(in.last_refusal, kTooLarge);
  EXPECT_NE(in.last_reason.find("11 points"), std::string::npos);
  EXPECT_NE(in.last_reason.find("--max-path-points 10"), std::string::npos);
}

TEST(NodePath, APathThatWouldResampleTooLargeIsRefusedBeforeResampling) {
  // Two waypoints 1000 km apart: 2e7 points at 5 cm, refused before Path allocates them.
  const auto in = take(encode({{0.0, 0.0, 1.0}, {1e6, 0.0, 1.0}}));
  EXPECT_FALSE(in.path.has_value());
  EXPECT_EQ(in.last_refusal, kTooLarge);
  EXPECT_NE(in.last_reason.find("--spacing"), std::string::npos);
}

TEST(NodePath, NanOrDegeneratePathsAreInvalid) {
  const auto nan = take(encode({{0.0, 0.0, 1.0}, {std::nan(""), 1.0, 1.0}}));
  EXPECT_FALSE(nan.path.has_value());
  EXPECT_EQ(nan.last_refusal, kInvalid);
  const auto huge = take(encode({{-1e308, 0.0, 1.0}, {1e308, 0.0, 1.0}}));  // a length that overflows to inf
  EXPECT_EQ(huge.last_refusal, kInvalid);
  const auto one = take(encode({{0.0, 0.0, 1.0}}));
  EXPECT_FALSE(one.path.has_value());
  EXPECT_EQ(one.last_refusal, kInvalid);
  NodeOptions waypoint_yaw;
  waypoint_yaw.controller.yaw_mode = quadpath::YawMode::Waypoint;
  EXPECT_EQ(take(encode({{0.0, 0.0, 1.0}, {5.0, 0.0, 1.0}}), waypoint_yaw).last_refusal, kInvalid);
  EXPECT_TRUE(take(encode({{0.0, 0.0, 1.0}, {5.0, 0.0, 1.0}}, false, true), waypoint_yaw).path.has_value());
}

TEST(NodePath, GarbageIsUndecodableAndTheCountGoesOn) {
  PathIntake in;
  const NodeOptions o;
  const std::vector<uint8_t> junk(40, 0xAB);
  quadpath::apps::take_path(junk.data(), junk.size(), o, in);
  auto crafted = encode({{0.0, 0.0, 1.0}, {1.0, 0.0, 1.0}});
  crafted[16] = 0x10;  // num_points = 2^28 + 2: the crash of issue 8
  quadpath::apps::take_path(crafted.data(), crafted.size(), o, in);
  EXPECT_EQ(in.refused, 2);
  EXPECT_EQ(in.last_refusal, kTooLarge);
  quadpath::apps::take_path(junk.data(), 3, o, in);
  EXPECT_EQ(in.refused, 3);
  EXPECT_EQ(in.last_refusal, kUndecodable);
  EXPECT_FALSE(in.path.has_value());
}

TEST(NodePath, ThePublishedMessageIsThePathAndNamed) {
  const auto in = take(encode({{0.0, 0.0, 1.0}, {1.0, 0.0, 1.0}}, false));
  ASSERT_TRUE(in.path.has_value());
  const auto m = quadpath::apps::path_message(*in.path, std::string(300, 'n'));
  EXPECT_EQ(m.num_points, in.path->size());
  EXPECT_DOUBLE_EQ(m.x.back(), 1.0);
  EXPECT_EQ(m.name.size(), quadpath::apps::kPathNameChars);  // cut to what the intake accepts
}
