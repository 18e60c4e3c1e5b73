// Tests of quadpath-node's path builder (cpp/apps/path_builder.hpp): a staged path_t is built on the worker into
// a controller and its path message, or refused with its reason; the loop side's calls allocate nothing on the
// calling thread; what is retired is destroyed on the worker; nothing is lost at destruction.
#include "node/path_builder.hpp"

#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "common/msg_guard.hpp"
#include "node/node_path.hpp"
#include "quadpath_msgs/path_t.hpp"

using quadpath::PathRefusal;
using quadpath::apps::BuildOutcome;
using quadpath::apps::NodeOptions;
using quadpath::apps::PathBuilder;

namespace {

/// liblcm's in-process provider: the worker's instance sends to no network.
const std::string kUrl = "memq://";

std::vector<uint8_t> encode(const std::vector<std::array<double, 3>>& pts, int64_t utime = 42, bool closed = false) {
  quadpath_msgs::path_t p{};
  p.utime = utime;
  p.num_points = static_cast<int32_t>(pts.size());
  for (const auto& q : pts) {
    p.x.push_back(q[0]);
    p.y.push_back(q[1]);
    p.z.push_back(q[2]);
    p.yaw.push_back(0.0);
  }
  p.closed = closed;
  p.name = "test";
  std::vector<uint8_t> b(static_cast<std::size_t>(p.getEncodedSize()));
  (void)p.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

/// Polls take() as the loop does, for up to 10 s.
BuildOutcome* wait_for(PathBuilder& b) {
  for (int i = 0; i < 10000; ++i) {
    if (BuildOutcome* o = b.take()) return o;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return nullptr;
}

bool wait_retired(const PathBuilder& b, int64_t n) {
  for (int i = 0; i < 10000 && b.retired_done() < n; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return b.retired_done() >= n;
}

}  // namespace

TEST(PathBuilder, AStagedPathIsBuiltIntoAControllerAndItsMessage) {
  const NodeOptions o;
  PathBuilder b(o, "lcm:TEST", -1, kUrl);
  EXPECT_EQ(b.take(), nullptr);
  const auto bytes = encode({{0.0, 0.0, 1.5}, {0.0, 20.0, 1.5}}, 1234567);
  ASSERT_TRUE(b.stage(bytes.data(), bytes.size()));
  b.hand_over();
  BuildOutcome* out = wait_for(b);
  ASSERT_NE(out, nullptr);
  ASSERT_NE(out->path, nullptr) << out->reason;
  EXPECT_EQ(out->refusal, PathRefusal::None);
  EXPECT_NEAR(out->path->controller.path().length(), 20.0, 1e-9);
  EXPECT_EQ(out->path->utime, 1234567);
  quadpath_msgs::path_t m;
  ASSERT_EQ(m.decode(out->path->message.data(), 0, static_cast<int>(out->path->message.size())),
            static_cast<int>(out->path->message.size()));
  EXPECT_EQ(m.num_points, out->path->controller.path().size());  // the resampled path, as published
  EXPECT_EQ(m.utime, 1234567);
  EXPECT_EQ(m.name, "lcm:TEST");
  b.retire(out);
  EXPECT_TRUE(wait_retired(b, 1));
}

TEST(PathBuilder, ABadPathIsRefusedWithItsReason) {
  const NodeOptions o;
  PathBuilder b(o, "x", -1, kUrl);
  const auto nan = encode({{0.0, 0.0, 1.0}, {std::nan(""), 1.0, 1.0}});
  ASSERT_TRUE(b.stage(nan.data(), nan.size()));
  b.hand_over();
  BuildOutcome* out = wait_for(b);
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(out->path, nullptr);
  EXPECT_EQ(out->refusal, PathRefusal::Invalid);
  EXPECT_NE(out->reason.find("NaN"), std::string::npos) << out->reason;
  b.retire(out);
  // 1000 km long: refused as too large before anything is resampled.
  const auto far = encode({{0.0, 0.0, 1.0}, {1e6, 0.0, 1.0}});
  ASSERT_TRUE(b.stage(far.data(), far.size()));
  b.hand_over();
  out = wait_for(b);
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(out->refusal, PathRefusal::TooLarge);
  b.retire(out);
  EXPECT_TRUE(wait_retired(b, 2));
}

TEST(PathBuilder, AControllerConfigThatRefusesThePathIsARefusal) {
  NodeOptions o;
  o.controller.yaw_mode = quadpath::YawMode::Waypoint;  // needs a per-point yaw, which this path lacks
  PathBuilder b(o, "x", -1, kUrl);
  const auto bytes = encode({{0.0, 0.0, 1.0}, {5.0, 0.0, 1.0}});
  ASSERT_TRUE(b.stage(bytes.data(), bytes.size()));
  b.hand_over();
  BuildOutcome* out = wait_for(b);
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(out->refusal, PathRefusal::Invalid);
  b.retire(out);
}

TEST(PathBuilder, TheStagingBuffersHoldTheLargestPathTheCheckAccepts) {
  NodeOptions o;
  o.path_options.max_points = 50;
  PathBuilder b(o, "x", -1, kUrl);
  EXPECT_EQ(b.capacity(), quadpath::apps::max_path_bytes(50, quadpath::apps::kPathNameChars));
  std::vector<uint8_t> too_big(b.capacity() + 1, 0);
  EXPECT_FALSE(b.stage(too_big.data(), too_big.size()));
}

TEST(PathBuilder, TheNewestStagedPathIsTheOneBuiltAndStagingWhileBuildingIsSafe) {
  const NodeOptions o;
  PathBuilder b(o, "x", -1, kUrl);
  const auto first = encode({{0.0, 0.0, 1.0}, {10.0, 0.0, 1.0}}, 1);
  const auto second = encode({{0.0, 0.0, 1.0}, {0.0, 30.0, 1.0}}, 2);
  const auto third = encode({{0.0, 0.0, 1.0}, {0.0, 0.0, 7.0}}, 3);
  ASSERT_TRUE(b.stage(first.data(), first.size()));
  ASSERT_TRUE(b.stage(second.data(), second.size()));  // replaces the first before any hand-over
  b.hand_over();
  ASSERT_TRUE(b.stage(third.data(), third.size()));  // while the second is being built: the other buffer
  BuildOutcome* out = wait_for(b);
  ASSERT_NE(out, nullptr);
  ASSERT_NE(out->path, nullptr);
  EXPECT_EQ(out->path->utime, 2);
  EXPECT_NEAR(out->path->controller.path().length(), 30.0, 1e-9);
  b.retire(out);
  b.hand_over();
  out = wait_for(b);
  ASSERT_NE(out, nullptr);
  ASSERT_NE(out->path, nullptr);
  EXPECT_EQ(out->path->utime, 3);
  EXPECT_NEAR(out->path->controller.path().length(), 6.0, 1e-9);
  b.retire(out);
}

TEST(PathBuilder, TheLoopSideAllocatesNothingAndTheOldPathIsFreedOnTheWorker) {
  const NodeOptions o;
  PathBuilder b(o, "x", -1, kUrl);
  std::vector<std::vector<uint8_t>> paths;
  for (int k = 0; k < 5; ++k) paths.push_back(encode({{0.0, 0.0, 1.0}, {5.0 + k, 0.0, 1.0}}, k));
  // The loop's part of a switch: stage, hand over, poll, swap the current path out, give the old one back.
  std::unique_ptr<quadpath::apps::FlightPath> current;
  const std::size_t before = quadpath::test::thread_allocation_count();
  int64_t switched = 0;
  for (const auto& p : paths) {
    ASSERT_TRUE(b.stage(p.data(), p.size()));
    b.hand_over();
    BuildOutcome* out = nullptr;
    while ((out = b.take()) == nullptr) std::this_thread::yield();
    ASSERT_NE(out->path, nullptr);
    std::swap(current, out->path);  // the outcome now holds the old path (null the first time)
    b.retire(out);
    ++switched;
  }
  EXPECT_EQ(quadpath::test::thread_allocation_count(), before);  // the worker's allocations are its own
  ASSERT_NE(current, nullptr);
  EXPECT_EQ(current->utime, 4);
  EXPECT_TRUE(wait_retired(b, switched));
}

TEST(PathBuilder, WhatIsOutstandingAtDestructionIsFreed) {
  const NodeOptions o;
  auto b = std::make_unique<PathBuilder>(o, "x", -1, kUrl);
  const auto bytes = encode({{0.0, 0.0, 1.0}, {5.0, 0.0, 1.0}});
  ASSERT_TRUE(b->stage(bytes.data(), bytes.size()));
  b->hand_over();
  b.reset();  // joins the worker; an outcome it made (or not yet) is deleted, never leaked (ASan would say)
  SUCCEED();
}

TEST(PathBuilder, TheNewPathIsReacquiredOnTheWorkerFromTheNewestPose) {
  const NodeOptions o;
  PathBuilder b(o, "x", -1, kUrl);
  const auto bytes = encode({{0.0, 0.0, 1.0}, {50.0, 0.0, 1.0}});
  // Without a pose: nothing searched on the worker (the loop's first update searches the whole path).
  ASSERT_TRUE(b.stage(bytes.data(), bytes.size()));
  b.hand_over();
  BuildOutcome* out = wait_for(b);
  ASSERT_NE(out, nullptr);
  ASSERT_NE(out->path, nullptr);
  EXPECT_FALSE(out->path->prelocated);
  EXPECT_DOUBLE_EQ(out->path->controller.progress(), 0.0);
  b.retire(out);
  b.set_pose(quadpath::Vector4d(12.0, 5.0, 1.0, 0.0));  // an older pose, then the newest
  b.set_pose(quadpath::Vector4d(37.5, 0.4, 1.0, 0.0));
  ASSERT_TRUE(b.stage(bytes.data(), bytes.size()));
  b.hand_over();
  out = wait_for(b);
  ASSERT_NE(out, nullptr);
  ASSERT_NE(out->path, nullptr);
  EXPECT_TRUE(out->path->prelocated);
  EXPECT_NEAR(out->path->controller.progress(), 37.5, 1e-9);  // the closest point to the newest pose
  // The loop's first (timed) update goes on from there, without a stall carried over.
  quadpath::ControllerOutput c;
  EXPECT_EQ(out->path->controller.update(quadpath::Vector4d(37.6, 0.4, 1.0, 0.0), 100.0, c), quadpath::Status::Tracking);
  EXPECT_FALSE(c.reacquired);  // the window around the worker's point, not the whole path again
  EXPECT_NEAR(c.progress, 37.6, 1e-9);
  b.retire(out);
}

TEST(PathBuilder, SettingThePoseAllocatesNothing) {
  const NodeOptions o;
  PathBuilder b(o, "x", -1, kUrl);
  const std::size_t before = quadpath::test::thread_allocation_count();
  for (int i = 0; i < 1000; ++i) b.set_pose(quadpath::Vector4d(i, 0.0, 1.0, 0.0));
  EXPECT_EQ(quadpath::test::thread_allocation_count(), before);
}

TEST(PathBuilder, ThePathInUseIsPublishedByTheWorker) {
  const NodeOptions o;
  PathBuilder b(o, "x", -1, kUrl);
  const auto bytes = encode({{0.0, 0.0, 1.0}, {5.0, 0.0, 1.0}});
  ASSERT_TRUE(b.stage(bytes.data(), bytes.size()));
  b.hand_over();
  BuildOutcome* out = wait_for(b);
  ASSERT_NE(out, nullptr);
  ASSERT_NE(out->path, nullptr);
  std::unique_ptr<quadpath::apps::FlightPath> current;
  std::swap(current, out->path);
  const std::size_t before = quadpath::test::thread_allocation_count();
  EXPECT_TRUE(b.publish(current.get()));
  b.retire(out);
  EXPECT_EQ(quadpath::test::thread_allocation_count(), before);
  for (int i = 0; i < 10000 && b.published() < 1; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_EQ(b.published(), 1);
  EXPECT_GE(b.last_publish_us(), 0.0);
  // Without a --path-out-channel the worker publishes nothing: the caller is told so.
  NodeOptions quiet;
  quiet.path_out_channel.clear();
  PathBuilder silent(quiet, "x", -1, kUrl);
  EXPECT_FALSE(silent.publish(current.get()));
}
