// Tests of the node's path switch policy (cpp/include/quadpath/policy/path_switch_policy.hpp), driven by a fake clock:
// one build at a time, the rate limit, the newest waiting path winning, the counters, the announcements.
#include "quadpath/policy/path_switch_policy.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include "alloc_counter.hpp"

using quadpath::PathRefusal;
using quadpath::PathSwitchConfig;
using quadpath::PathSwitchPolicy;
using quadpath::PolicyTime;

namespace {

constexpr int64_t kMs = 1000000;  // [ns]

struct FakeClock {
  int64_t mono_ns{7000 * kMs};
  [[nodiscard]] PolicyTime now() const { return {mono_ns, 1700000000000000 + mono_ns / 1000}; }
  void advance_ms(int64_t ms) { mono_ns += ms * kMs; }
};

PathSwitchPolicy policy(double interval = 0.25) {
  PathSwitchConfig c;
  c.min_interval = interval;
  return PathSwitchPolicy(c);
}

/// A message that passes the wire check.
void stage(PathSwitchPolicy& p) {
  p.on_received();
  p.on_staged();
}

}  // namespace

TEST(PathSwitchPolicy, NothingIsBuiltOrAnnouncedBeforeAPathArrives) {
  auto p = policy();
  FakeClock clock;
  EXPECT_FALSE(p.build_due(clock.now()));
  EXPECT_FALSE(p.announce_due(clock.now()));
  EXPECT_FALSE(p.waiting());
  EXPECT_FALSE(p.building());
  EXPECT_EQ(p.counters().received, 0);
}

TEST(PathSwitchPolicy, AStagedPathIsBuiltAtOnceThenSwitchedAndAnnouncedAtOnce) {
  auto p = policy();
  FakeClock clock;
  stage(p);
  EXPECT_TRUE(p.waiting());
  ASSERT_TRUE(p.build_due(clock.now()));
  EXPECT_FALSE(p.waiting());
  EXPECT_TRUE(p.building());
  EXPECT_FALSE(p.build_due(clock.now()));  // handed over once
  clock.advance_ms(3);
  p.on_built(PathRefusal::None, clock.now());
  EXPECT_FALSE(p.building());
  EXPECT_EQ(p.counters().switches, 1);
  EXPECT_EQ(p.counters().builds, 1);
  EXPECT_EQ(p.last_switch_ns(), clock.mono_ns);
  EXPECT_TRUE(p.announce_due(clock.now()));
  EXPECT_FALSE(p.announce_due(clock.now()));  // once
}

TEST(PathSwitchPolicy, OneBuildAtATimeAndTheNewestWaitingPathWins) {
  auto p = policy(0.0);
  FakeClock clock;
  stage(p);
  ASSERT_TRUE(p.build_due(clock.now()));
  stage(p);  // arrives while the first is being built: waits
  stage(p);  // and is replaced by a newer one
  stage(p);
  EXPECT_FALSE(p.build_due(clock.now()));  // the builder is busy, however long it takes
  clock.advance_ms(500);
  EXPECT_FALSE(p.build_due(clock.now()));
  p.on_built(PathRefusal::None, clock.now());
  ASSERT_TRUE(p.build_due(clock.now()));  // then the newest one
  EXPECT_FALSE(p.waiting());
  EXPECT_EQ(p.counters().received, 4);
  EXPECT_EQ(p.counters().superseded, 2);
  EXPECT_EQ(p.counters().builds, 2);
}

TEST(PathSwitchPolicy, AtMostOneBuildPerInterval) {
  auto p = policy(0.25);
  FakeClock clock;
  int builds = 0;
  // A path every 10 ms for 2 s, each build taking 1 ms: at most one per 250 ms starts.
  for (int k = 0; k < 200; ++k) {
    stage(p);
    if (p.build_due(clock.now())) {
      ++builds;
      clock.advance_ms(1);
      p.on_built(PathRefusal::None, clock.now());
      clock.advance_ms(9);
    } else {
      clock.advance_ms(10);
    }
  }
  EXPECT_EQ(builds, 8);  // at t = 0, 250, ..., 1750 ms
  EXPECT_EQ(p.counters().builds, 8);
  EXPECT_EQ(p.counters().superseded, 200 - 8 - 1);  // every other one replaced; the last one still waits
  EXPECT_TRUE(p.waiting());
}

TEST(PathSwitchPolicy, AWaitingPathIsBuiltWhenTheIntervalEndsWithoutAnotherMessage) {
  auto p = policy(0.25);
  FakeClock clock;
  stage(p);
  ASSERT_TRUE(p.build_due(clock.now()));
  p.on_built(PathRefusal::None, clock.now());
  clock.advance_ms(10);
  stage(p);
  EXPECT_FALSE(p.build_due(clock.now()));
  clock.advance_ms(239);
  EXPECT_FALSE(p.build_due(clock.now()));
  clock.advance_ms(1);
  EXPECT_TRUE(p.build_due(clock.now()));  // 250 ms after the last hand-over
}

TEST(PathSwitchPolicy, RefusalsAreCountedByReasonAndKeepTheLastOne) {
  auto p = policy();
  FakeClock clock;
  p.on_received();
  p.on_refused(PathRefusal::Undecodable, clock.now());
  p.on_received();
  p.on_refused(PathRefusal::TooLarge, clock.now());
  stage(p);
  ASSERT_TRUE(p.build_due(clock.now()));
  p.on_built(PathRefusal::Invalid, clock.now());  // refused by the builder: no switch
  const auto& k = p.counters();
  EXPECT_EQ(k.received, 3);
  EXPECT_EQ(k.refused, 3);
  EXPECT_EQ(k.refused_by[1], 1);
  EXPECT_EQ(k.refused_by[2], 1);
  EXPECT_EQ(k.refused_by[3], 1);
  EXPECT_EQ(k.refused_by[0], 0);
  EXPECT_EQ(k.last_refusal, PathRefusal::Invalid);
  EXPECT_EQ(k.switches, 0);
  EXPECT_FALSE(p.building());
  p.on_refused(PathRefusal::None, clock.now());  // not a refusal
  EXPECT_EQ(p.counters().refused, 3);
}

TEST(PathSwitchPolicy, RefusalsAreAnnouncedAtMostOncePerIntervalAndASwitchAtOnce) {
  auto p = policy(0.25);
  FakeClock clock;
  p.on_refused(PathRefusal::Undecodable, clock.now());
  EXPECT_TRUE(p.announce_due(clock.now()));  // the first at once
  int announcements = 0;
  for (int k = 0; k < 100; ++k) {  // a refusal every 10 ms for 1 s
    clock.advance_ms(10);
    p.on_refused(PathRefusal::Undecodable, clock.now());
    announcements += p.announce_due(clock.now()) ? 1 : 0;
  }
  EXPECT_EQ(announcements, 4);  // at 250, 500, 750, 1000 ms
  // A switch is announced at once, whenever the last announcement was.
  clock.advance_ms(10);
  stage(p);
  ASSERT_TRUE(p.build_due(clock.now()));
  p.on_built(PathRefusal::None, clock.now());
  EXPECT_TRUE(p.announce_due(clock.now()));
  EXPECT_FALSE(p.announce_due(clock.now()));
}

TEST(PathSwitchPolicy, AnOutcomeWithoutABuildIsIgnored) {
  auto p = policy();
  FakeClock clock;
  p.on_built(PathRefusal::None, clock.now());
  EXPECT_EQ(p.counters().switches, 0);
  EXPECT_FALSE(p.announce_due(clock.now()));
}

TEST(PathSwitchPolicy, AZeroIntervalBuildsEachPathAsSoonAsTheLastIsDone) {
  auto p = policy(0.0);
  FakeClock clock;
  for (int k = 0; k < 5; ++k) {
    stage(p);
    ASSERT_TRUE(p.build_due(clock.now())) << k;
    p.on_built(PathRefusal::None, clock.now());
  }
  EXPECT_EQ(p.counters().switches, 5);
  EXPECT_EQ(p.counters().superseded, 0);
}

TEST(PathSwitchPolicy, TheConfigIsValidatedNamingTheField) {
  for (double bad : {-0.1, 3601.0, std::nan("")}) {
    PathSwitchConfig c;
    c.min_interval = bad;
    try {
      PathSwitchPolicy p(c);
      FAIL() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("PathSwitchConfig.min_interval"), std::string::npos) << e.what();
    }
  }
  EXPECT_STREQ(quadpath::to_string(PathRefusal::TooLarge), "too large");
}

TEST(PathSwitchPolicy, EveryCallAfterConstructionAllocatesNothing) {
  auto p = policy(0.05);
  FakeClock clock;
  const std::size_t before = quadpath::test::allocation_count();
  for (int k = 0; k < 300; ++k) {
    p.on_received();
    if (k % 5 == 0) {
      p.on_refused(PathRefusal::Undecodable, clock.now());
    } else {
      p.on_staged();
    }
    if (p.build_due(clock.now())) p.on_built(k % 3 == 0 ? PathRefusal::Invalid : PathRefusal::None, clock.now());
    (void)p.announce_due(clock.now());
    clock.advance_ms(7);
  }
  EXPECT_EQ(quadpath::test::allocation_count(), before);
  EXPECT_GT(p.counters().switches, 0);
}
