// Tests of the node's command policy (cpp/include/quadpath/policy/command_policy.hpp), driven by a fake clock:
// every status transition, the stream and replay rules, the stamp checks, the counters, the request limit.
#include "quadpath/policy/command_policy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "alloc_counter.hpp"

using quadpath::Command;
using quadpath::CommandPolicy;
using quadpath::CommandPolicyConfig;
using quadpath::CommandStatus;
using quadpath::ControllerOutput;
using quadpath::Decision;
using quadpath::PolicyTime;
using quadpath::StaleReason;
using quadpath::StateSample;
using quadpath::StateVerdict;
using quadpath::Status;
using quadpath::Vector4d;

namespace {

constexpr int64_t kMs = 1000000;            // [ns]
constexpr int64_t kEpochUs = 1700000000000000;  // a wall clock reading [us since the Unix epoch]
constexpr double kTimeout = 0.2;            // [s]

/// Both receiver clocks, advanced together (the wall clock offset from the monotonic one, as on a machine).
struct FakeClock {
  int64_t mono_ns{5000 * kMs};
  int64_t wall_offset_us{kEpochUs};
  [[nodiscard]] PolicyTime now() const { return {mono_ns, wall_offset_us + mono_ns / 1000}; }
  void advance_ms(double ms) { mono_ns += static_cast<int64_t>(std::llround(ms * 1e6)); }
  /// The wall clock now [us]: what a sender on the same machine stamps.
  [[nodiscard]] int64_t wall_us() const { return now().wall_us; }
};

StateSample sample(const FakeClock& clock, int64_t seq, double stamp_offset_ms = 0.0) {
  StateSample s;
  s.stamp_us = clock.wall_us() + static_cast<int64_t>(std::llround(stamp_offset_ms * 1e3));
  s.seq = seq;
  s.pose = Vector4d(8.1, 0.0, 1.0, 1.57);
  return s;
}

ControllerOutput output(double vx) {
  ControllerOutput out;
  out.command_body = Vector4d(vx, 0.1, 0.0, 0.2);
  out.desired_speed = 1.0;
  out.progress = 3.0;
  return out;
}

CommandPolicyConfig config(double timeout = kTimeout) {
  CommandPolicyConfig c;
  c.state_timeout = timeout;
  return c;
}

/// One cycle as the node runs it: decide, then the controller's result (given) or a hover.
Command cycle(CommandPolicy& p, const FakeClock& clock, Status controller = Status::Tracking, double vx = 1.0) {
  const Decision d = p.decide(clock.now());
  if (d.status == CommandStatus::Tracking) return p.track(controller, output(vx));
  return p.hover(d);
}

bool is_zero(const Vector4d& v) { return v.isZero(0.0); }

}  // namespace

TEST(CommandPolicy, NoStateYetHoversWithStatusNoState) {
  CommandPolicy p(config());
  FakeClock clock;
  for (int i = 0; i < 5; ++i) {
    const Command c = cycle(p, clock);
    EXPECT_EQ(c.status, CommandStatus::NoState);
    EXPECT_TRUE(is_zero(c.velocity_body));
    clock.advance_ms(20);
  }
  EXPECT_EQ(p.counters().hover_commands, 5);
  EXPECT_EQ(p.counters().by_status[static_cast<int>(CommandStatus::NoState)], 5);
  EXPECT_DOUBLE_EQ(p.state_age(clock.now()), -1.0);
}

TEST(CommandPolicy, NoStateToTrackingOnAFreshState) {
  CommandPolicy p(config());
  FakeClock clock;
  EXPECT_EQ(p.decide(clock.now()).status, CommandStatus::NoState);
  EXPECT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  const Command c = cycle(p, clock, Status::Tracking, 1.5);
  EXPECT_EQ(c.status, CommandStatus::Tracking);
  EXPECT_DOUBLE_EQ(c.velocity_body(0), 1.5);  // the controller's command, passed through
  EXPECT_DOUBLE_EQ(c.velocity_body(3), 0.2);
  EXPECT_EQ(p.counters().streams, 1);
  EXPECT_EQ(p.counters().hover_commands, 0);
}

TEST(CommandPolicy, NoStateToInvalidOnANanStateOrGarbage) {
  FakeClock clock;
  {
    CommandPolicy p(config());
    StateSample s = sample(clock, 0);
    s.pose(1) = std::nan("");
    EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::NonFinite);
    EXPECT_EQ(cycle(p, clock).status, CommandStatus::InvalidState);
    EXPECT_EQ(p.counters().states_invalid, 1);
  }
  {
    CommandPolicy p(config());
    StateSample s = sample(clock, 0);
    s.other_fields_finite = false;  // e.g. an infinite velocity in the message
    EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::NonFinite);
    EXPECT_EQ(cycle(p, clock).status, CommandStatus::InvalidState);
  }
  {
    CommandPolicy p(config());
    p.on_undecodable();
    const Command c = cycle(p, clock);
    EXPECT_EQ(c.status, CommandStatus::InvalidState);
    EXPECT_TRUE(is_zero(c.velocity_body));
    EXPECT_EQ(p.counters().states_undecodable, 1);
    EXPECT_EQ(p.counters().states_received, 1);
  }
}

TEST(CommandPolicy, TrackingToStaleWhenNothingArrivesWithinTheTimeout) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  clock.advance_ms(200);  // exactly the timeout: still fresh (older than, not as old as)
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  clock.advance_ms(0.001);
  const Decision d = p.decide(clock.now());
  EXPECT_EQ(d.status, CommandStatus::StaleState);
  const Command c = p.hover(d);
  EXPECT_EQ(c.status, CommandStatus::StaleState);
  EXPECT_TRUE(is_zero(c.velocity_body));
  EXPECT_EQ(p.counters().stale_by_arrival + p.counters().stale_by_stamp, 1);
  EXPECT_NEAR(p.state_age(clock.now()), 0.200001, 1e-9);
}

TEST(CommandPolicy, StaleByArrivalWhenTheSenderStampsTheFreshestClock) {
  // A state stamped at its arrival (no delivery delay): arrival and stamp age alike; arrival is checked first.
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  clock.advance_ms(250);
  EXPECT_EQ(p.decide(clock.now()).stale, StaleReason::Arrival);
}

TEST(CommandPolicy, TrackingToStaleByTheStateOwnStampBeforeTheArrivalTimeout) {
  // Stamped 150 ms before it arrived (a slow link, or a sender whose clock is behind): stale 50 ms later.
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0, -150.0), clock.now()), StateVerdict::Accepted);
  clock.advance_ms(49);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  clock.advance_ms(2);
  const Decision d = p.decide(clock.now());
  EXPECT_EQ(d.status, CommandStatus::StaleState);
  EXPECT_EQ(d.stale, StaleReason::Stamp);
  (void)p.hover(d);
  EXPECT_EQ(p.counters().stale_by_stamp, 1);
  EXPECT_EQ(p.counters().stale_by_arrival, 0);
}

TEST(CommandPolicy, StaleToTrackingOnANewStateEvenWhenTheSenderRestartedItsSeq) {
  CommandPolicy p(config());
  FakeClock clock;
  for (int64_t k = 100; k < 105; ++k) {
    ASSERT_EQ(p.on_state(sample(clock, k), clock.now()), StateVerdict::Accepted);
    clock.advance_ms(10);
  }
  clock.advance_ms(300);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::StaleState);
  // The stream timed out: a restarted sender counting from 0 begins a new one.
  EXPECT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  EXPECT_EQ(p.counters().streams, 2);
  EXPECT_EQ(p.counters().states_lost, 0);  // no gap counted across streams
}

TEST(CommandPolicy, StaleToInvalidOnANanState) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  clock.advance_ms(300);
  EXPECT_EQ(p.decide(clock.now()).status, CommandStatus::StaleState);
  StateSample bad = sample(clock, 1);
  bad.pose(3) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(p.on_state(bad, clock.now()), StateVerdict::NonFinite);
  EXPECT_EQ(p.decide(clock.now()).status, CommandStatus::InvalidState);
}

TEST(CommandPolicy, TrackingToInvalidOnGarbageAndBackOnTheNextGoodState) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  p.on_undecodable();
  clock.advance_ms(20);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::InvalidState);  // at once, not after the timeout
  clock.advance_ms(500);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::InvalidState);  // invalid wins over stale
  EXPECT_EQ(p.on_state(sample(clock, 1), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
}

TEST(CommandPolicy, TrackingToEndReachedAndBackAsTheControllerSays) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  const Command end = cycle(p, clock, Status::EndReached, 0.05);
  EXPECT_EQ(end.status, CommandStatus::EndReached);
  EXPECT_DOUBLE_EQ(end.velocity_body(0), 0.05);  // holding at the end: the controller's command, not a hover
  EXPECT_EQ(cycle(p, clock, Status::Tracking).status, CommandStatus::Tracking);
  EXPECT_EQ(p.counters().hover_commands, 0);
}

TEST(CommandPolicy, ControllerInvalidStatusGivesAnInvalidHover) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  const Command c = cycle(p, clock, Status::InvalidState, 3.0);
  EXPECT_EQ(c.status, CommandStatus::InvalidState);
  EXPECT_TRUE(is_zero(c.velocity_body));
  EXPECT_EQ(p.counters().hover_commands, 1);
  EXPECT_EQ(p.counters().commands_nonfinite, 0);
}

TEST(CommandPolicy, NonFiniteControllerOutputIsReplacedByAHoverAndCounted) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  for (int field = 0; field < 5; ++field) {
    ControllerOutput out = output(1.0);
    const double nan = std::nan("");
    if (field == 0) out.command_body(2) = nan;
    if (field == 1) out.error(0) = nan;
    if (field == 2) out.reference(3) = std::numeric_limits<double>::infinity();
    if (field == 3) out.desired_speed = nan;
    if (field == 4) out.progress = nan;
    const Command c = p.track(Status::Tracking, out);
    EXPECT_EQ(c.status, CommandStatus::InvalidState) << field;
    EXPECT_TRUE(is_zero(c.velocity_body)) << field;
  }
  EXPECT_EQ(p.counters().commands_nonfinite, 5);
}

TEST(CommandPolicy, StopIsAHoverNotCountedAmongTheHoverCommands) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  (void)cycle(p, clock);
  const Command s = p.stop();
  EXPECT_EQ(s.status, CommandStatus::Stopping);
  EXPECT_TRUE(is_zero(s.velocity_body));
  EXPECT_EQ(p.counters().hover_commands, 0);
  EXPECT_EQ(p.counters().commands, 2);
  EXPECT_EQ(p.counters().by_status[static_cast<int>(CommandStatus::Stopping)], 1);
}

TEST(CommandPolicy, HoverOfATrackingDecisionIsInvalidNeverAMove) {
  CommandPolicy p(config());
  const Command c = p.hover(Decision{CommandStatus::Tracking, StaleReason::None});
  EXPECT_EQ(c.status, CommandStatus::InvalidState);
  EXPECT_TRUE(is_zero(c.velocity_body));
}

TEST(CommandPolicy, ReplayedSeqIsIgnoredAndCountedSoTheWatchdogStillFires) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 7), clock.now()), StateVerdict::Accepted);
  // The same message again and again (seq frozen), freshly stamped: it never refreshes the held state.
  for (int i = 0; i < 30; ++i) {
    clock.advance_ms(10);
    StateSample replay = sample(clock, 7);
    replay.pose(0) = 100.0;
    EXPECT_EQ(p.on_state(replay, clock.now()), StateVerdict::Replayed);
  }
  EXPECT_EQ(p.counters().states_replayed, 30);
  EXPECT_DOUBLE_EQ(p.state().pose(0), 8.1);  // the held state is the accepted one
  const Decision d = p.decide(clock.now());
  EXPECT_EQ(d.status, CommandStatus::StaleState);
  EXPECT_EQ(d.stale, StaleReason::Replay);  // the reason counted: only replays arrive
  (void)p.hover(d);
  EXPECT_EQ(p.counters().stale_by_replay, 1);
  // A lower seq is a replay too.
  EXPECT_EQ(p.on_state(sample(clock, 3), clock.now()), StateVerdict::Accepted);  // the stream had timed out
  EXPECT_EQ(p.on_state(sample(clock, 2), clock.now()), StateVerdict::Replayed);
  EXPECT_EQ(p.on_state(sample(clock, 3), clock.now()), StateVerdict::Replayed);
}

TEST(CommandPolicy, ReplayDoesNotInterruptTrackingWhileTheRealStreamGoesOn) {
  CommandPolicy p(config());
  FakeClock clock;
  for (int64_t k = 0; k < 20; ++k) {
    ASSERT_EQ(p.on_state(sample(clock, k), clock.now()), StateVerdict::Accepted);
    EXPECT_EQ(p.on_state(sample(clock, k / 2), clock.now()), StateVerdict::Replayed);
    EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
    clock.advance_ms(10);
  }
}

TEST(CommandPolicy, OldStampIsRefusedAndDoesNotRefreshTheWatchdog) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  clock.advance_ms(150);
  EXPECT_EQ(p.on_state(sample(clock, 1, -200.001), clock.now()), StateVerdict::TooOld);  // recorded, played back
  EXPECT_EQ(p.on_state(sample(clock, 2, -1e12), clock.now()), StateVerdict::TooOld);      // ancient
  EXPECT_EQ(p.counters().states_too_old, 2);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);  // the held state is still fresh
  clock.advance_ms(60);
  EXPECT_EQ(p.decide(clock.now()).stale, StaleReason::Stamp);  // old states arrived within the timeout
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::StaleState);
  clock.advance_ms(200);
  EXPECT_EQ(p.decide(clock.now()).stale, StaleReason::Arrival);  // and then nothing at all
  EXPECT_EQ(p.on_state(sample(clock, 3, -199.0), clock.now()), StateVerdict::Accepted);  // within the timeout
}

TEST(CommandPolicy, FutureStampBeyondTheToleranceIsRefused) {
  CommandPolicy p(config());
  FakeClock clock;
  EXPECT_EQ(p.on_state(sample(clock, 0, 50.001), clock.now()), StateVerdict::FromFuture);
  EXPECT_EQ(p.on_state(sample(clock, 1, 3.15e13), clock.now()), StateVerdict::FromFuture);  // a year ahead
  EXPECT_EQ(p.counters().states_from_future, 2);
  const Decision d = p.decide(clock.now());  // states keep arriving, none usable: stale, not "no state yet"
  EXPECT_EQ(d.status, CommandStatus::StaleState);
  EXPECT_EQ(d.stale, StaleReason::Stamp);
  (void)p.hover(d);
  EXPECT_EQ(p.counters().stale_by_stamp, 1);
  clock.advance_ms(201);  // and once they stop, nothing was ever accepted: no state yet
  EXPECT_EQ(p.decide(clock.now()).status, CommandStatus::NoState);
  EXPECT_EQ(p.on_state(sample(clock, 2, 49.0), clock.now()), StateVerdict::Accepted);  // within the tolerance
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
}

TEST(CommandPolicy, ExtremeStampsAndSeqsNeitherOverflowNorCrash) {
  CommandPolicy p(config());
  FakeClock clock;
  constexpr int64_t kMin = std::numeric_limits<int64_t>::min();
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  StateSample s = sample(clock, kMin);
  s.stamp_us = kMin;
  EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::TooOld);
  s.stamp_us = kMax;
  EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::FromFuture);
  EXPECT_EQ(p.on_state(sample(clock, kMin), clock.now()), StateVerdict::Accepted);
  // A jump of 2^64 - 1 is no sender's (issue 21): refused, and states_lost stays a count of lost messages.
  EXPECT_EQ(p.on_state(sample(clock, kMax), clock.now()), StateVerdict::SeqJump);
  EXPECT_EQ(p.counters().states_lost, 0);
  EXPECT_EQ(p.counters().states_seq_jump, 1);
  EXPECT_EQ(p.on_state(sample(clock, kMin + 1), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(p.on_state(sample(clock, kMin), clock.now()), StateVerdict::Replayed);
}

TEST(CommandPolicy, ASeqJumpBeyondTwoToThe31GivesHoverAndKeepsStatesLostMeaningful) {
  CommandPolicy p(config());
  FakeClock clock;
  for (int64_t k = 0; k < 5; ++k) {
    ASSERT_EQ(p.on_state(sample(clock, k), clock.now()), StateVerdict::Accepted);
    clock.advance_ms(10);
  }
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  // One forged state with seq 2^63 - 1 (issue 21 set states_lost to 9.2e18 with it).
  EXPECT_EQ(p.on_state(sample(clock, std::numeric_limits<int64_t>::max()), clock.now()), StateVerdict::SeqJump);
  const Command hover = cycle(p, clock);
  EXPECT_EQ(hover.status, CommandStatus::InvalidState);
  EXPECT_TRUE(is_zero(hover.velocity_body));
  // The real stream goes on, behind it: accepted, not replays; the gap of one counted.
  clock.advance_ms(10);
  EXPECT_EQ(p.on_state(sample(clock, 6), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  EXPECT_EQ(p.counters().states_lost, 1);
  EXPECT_EQ(p.counters().states_seq_jump, 1);
  // The largest jump allowed is 2^31 (a gap of 2^31 - 1); one more is refused.
  EXPECT_EQ(p.on_state(sample(clock, 6 + quadpath::kMaxSeqJump + 1), clock.now()), StateVerdict::SeqJump);
  EXPECT_EQ(p.on_state(sample(clock, 6 + quadpath::kMaxSeqJump), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(p.counters().states_lost, 1 + quadpath::kMaxSeqJump - 1);
  EXPECT_EQ(p.counters().states_refused(), 2);
}

TEST(CommandPolicy, AStateBeyondTheBoundsGivesHoverUntilAStateWithinArrives) {
  CommandPolicy p(config());
  FakeClock clock;
  ASSERT_EQ(p.on_state(sample(clock, 0), clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  StateSample far = sample(clock, 1);
  far.pose(0) = 1e30;  // finite, and no vehicle is there
  EXPECT_EQ(p.on_state(far, clock.now()), StateVerdict::Implausible);
  EXPECT_EQ(p.last_implausible(), quadpath::StateImplausible::Position);
  Command c = cycle(p, clock);
  EXPECT_EQ(c.status, CommandStatus::InvalidState);
  EXPECT_TRUE(is_zero(c.velocity_body));
  // Every axis, both signs, the bound itself allowed.
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      StateSample s = sample(clock, 1);
      s.pose(axis) = sign * quadpath::kDefaultMaxPosition * (1.0 + 1e-9);
      EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::Implausible) << axis;
    }
  }
  StateSample fast = sample(clock, 1);
  fast.velocity_body = Vector4d(quadpath::kDefaultMaxSpeed, 1.0, 0.0, 0.0);
  EXPECT_EQ(p.on_state(fast, clock.now()), StateVerdict::Implausible);
  EXPECT_EQ(p.last_implausible(), quadpath::StateImplausible::Speed);
  StateSample spin = sample(clock, 1);
  spin.velocity_body(3) = -quadpath::kDefaultMaxYawRate * 1.01;
  EXPECT_EQ(p.on_state(spin, clock.now()), StateVerdict::Implausible);
  EXPECT_EQ(p.last_implausible(), quadpath::StateImplausible::YawRate);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::InvalidState);
  EXPECT_EQ(p.counters().states_implausible, 9);
  EXPECT_EQ(p.counters().states_refused(), 9);
  // At the bounds: accepted, and tracking again.
  StateSample edge = sample(clock, 1);
  edge.pose(2) = -quadpath::kDefaultMaxPosition;
  edge.velocity_body = Vector4d(0.0, 0.0, quadpath::kDefaultMaxSpeed, quadpath::kDefaultMaxYawRate);
  EXPECT_EQ(p.on_state(edge, clock.now()), StateVerdict::Accepted);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
}

TEST(CommandPolicy, TheBoundsAreConfigurable) {
  CommandPolicyConfig c = config();
  c.bounds.max_position = 100.0;
  c.bounds.max_speed = 5.0;
  c.bounds.max_yaw_rate = 2.0;
  CommandPolicy p(c);
  FakeClock clock;
  StateSample s = sample(clock, 0);
  s.pose(1) = 100.5;
  EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::Implausible);
  s.pose(1) = 99.0;
  s.velocity_body = Vector4d(3.0, 4.0, 0.1, 0.0);  // |v| = 5.001
  EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::Implausible);
  s.velocity_body = Vector4d(3.0, 3.9, 0.0, 1.9);
  EXPECT_EQ(p.on_state(s, clock.now()), StateVerdict::Accepted);
}

TEST(CommandPolicy, CheckStateBoundsNamesTheReasonAndLeavesNanToItsOwnCheck) {
  const quadpath::StateBounds b;
  using quadpath::StateImplausible;
  using quadpath::Vector3d;
  EXPECT_EQ(quadpath::check_state_bounds(b, Vector3d(1, 2, 3), Vector3d(1, 0, 0), 0.5), StateImplausible::None);
  EXPECT_EQ(quadpath::check_state_bounds(b, Vector3d(0, -2e6, 0), Vector3d::Zero(), 0.0), StateImplausible::Position);
  EXPECT_EQ(quadpath::check_state_bounds(b, Vector3d::Zero(), Vector3d(0, 0, -1e3), 0.0), StateImplausible::Speed);
  EXPECT_EQ(quadpath::check_state_bounds(b, Vector3d::Zero(), Vector3d::Zero(), 1e3), StateImplausible::YawRate);
  EXPECT_EQ(quadpath::check_state_bounds(b, Vector3d(std::nan(""), 0, 0), Vector3d::Zero(), 0.0), StateImplausible::None);
  EXPECT_STREQ(quadpath::to_string(StateImplausible::YawRate), "yaw rate");
}

TEST(CommandPolicy, GapsInSeqAreCountedAsLost) {
  CommandPolicy p(config());
  FakeClock clock;
  for (int64_t k : {0, 1, 2, 5, 6, 10}) {
    ASSERT_EQ(p.on_state(sample(clock, k), clock.now()), StateVerdict::Accepted);
    clock.advance_ms(10);
  }
  EXPECT_EQ(p.counters().states_lost, 2 + 3);
  EXPECT_EQ(p.counters().states_accepted, 6);
}

TEST(CommandPolicy, TrustArrivalTimeIgnoresTheStamps) {
  CommandPolicyConfig c = config();
  c.trust_arrival_time = true;
  CommandPolicy p(c);
  FakeClock clock;
  EXPECT_EQ(p.on_state(sample(clock, 0, -1e9), clock.now()), StateVerdict::Accepted);  // stamped 11 days ago
  clock.advance_ms(150);
  EXPECT_EQ(cycle(p, clock).status, CommandStatus::Tracking);
  clock.advance_ms(60);
  EXPECT_EQ(p.decide(clock.now()).stale, StaleReason::Arrival);
  EXPECT_EQ(p.on_state(sample(clock, 1, 1e9), clock.now()), StateVerdict::Accepted);  // and in the future
  EXPECT_EQ(p.on_state(sample(clock, 1), clock.now()), StateVerdict::Replayed);       // seq still judged
  // The same bytes replayed every 10 ms, well past the timeout: never accepted again, so the watchdog fires.
  for (int i = 0; i < 50; ++i) {
    clock.advance_ms(10);
    EXPECT_EQ(p.on_state(sample(clock, 1, 1e9), clock.now()), StateVerdict::Replayed);
  }
  EXPECT_EQ(p.decide(clock.now()).status, CommandStatus::StaleState);
}

TEST(CommandPolicy, CountersAddUp) {
  CommandPolicy p(config());
  FakeClock clock;
  (void)cycle(p, clock);                                  // no state
  (void)p.on_state(sample(clock, 0), clock.now());        // accepted
  (void)cycle(p, clock);                                  // tracking
  p.on_undecodable();
  (void)cycle(p, clock);                                  // invalid
  (void)p.on_state(sample(clock, 1), clock.now());        // accepted
  (void)p.on_state(sample(clock, 1), clock.now());        // replayed
  (void)p.on_state(sample(clock, 2, -500.0), clock.now());  // too old
  clock.advance_ms(300);
  (void)cycle(p, clock);                                  // stale
  (void)p.stop();
  const auto& k = p.counters();
  EXPECT_EQ(k.states_received, 5);
  EXPECT_EQ(k.states_accepted, 2);
  EXPECT_EQ(k.states_refused(), 3);
  EXPECT_EQ(k.states_received, k.states_accepted + k.states_refused());
  EXPECT_EQ(k.commands, 5);
  int64_t sum = 0;
  for (int64_t n : k.by_status) sum += n;
  EXPECT_EQ(sum, k.commands);
  EXPECT_EQ(k.hover_commands, 3);
}

TEST(CommandPolicy, PathRequestsAreAnsweredAtMostOncePerIntervalAndNeverLost) {
  CommandPolicyConfig c = config();
  c.path_request_interval = 1.0;
  CommandPolicy p(c);
  FakeClock clock;
  EXPECT_FALSE(p.path_answer_due(clock.now()));  // nothing asked
  p.on_path_published(clock.now());              // the publication at start
  clock.advance_ms(100);
  for (int i = 0; i < 1000; ++i) p.on_path_request();  // a flood of 1-byte requests
  EXPECT_FALSE(p.path_answer_due(clock.now()));         // within the interval of the start: waits
  clock.advance_ms(899);
  EXPECT_FALSE(p.path_answer_due(clock.now()));
  clock.advance_ms(1);
  EXPECT_TRUE(p.path_answer_due(clock.now()));   // one answer for all of them, once the interval is over
  EXPECT_FALSE(p.path_answer_due(clock.now()));
  p.on_path_request();
  clock.advance_ms(1000);
  EXPECT_TRUE(p.path_answer_due(clock.now()));
  EXPECT_EQ(p.counters().path_requests, 1001);
  EXPECT_EQ(p.counters().path_answers, 3);
}

TEST(CommandPolicy, ZeroRequestIntervalAnswersEveryRequest) {
  CommandPolicyConfig c = config();
  c.path_request_interval = 0.0;
  CommandPolicy p(c);
  FakeClock clock;
  for (int i = 0; i < 3; ++i) {
    p.on_path_request();
    EXPECT_TRUE(p.path_answer_due(clock.now()));
  }
}

TEST(CommandPolicy, ControllerStatusesMapInOnePlace) {
  EXPECT_EQ(quadpath::command_status_of(Status::Tracking), CommandStatus::Tracking);
  EXPECT_EQ(quadpath::command_status_of(Status::EndReached), CommandStatus::EndReached);
  EXPECT_EQ(quadpath::command_status_of(Status::InvalidState), CommandStatus::InvalidState);
  EXPECT_EQ(quadpath::command_status_of(Status::Stalled), CommandStatus::Stalled);
  EXPECT_TRUE(quadpath::is_hover(CommandStatus::NoState));
  EXPECT_TRUE(quadpath::is_hover(CommandStatus::Stopping));
  EXPECT_FALSE(quadpath::is_hover(CommandStatus::Stalled));
  EXPECT_FALSE(quadpath::is_hover(CommandStatus::EndReached));
  EXPECT_STREQ(quadpath::to_string(CommandStatus::StaleState), "stale state");
}

TEST(CommandPolicy, RejectsBadConfigurationNamingTheField) {
  auto message = [](CommandPolicyConfig c) {
    try {
      CommandPolicy p(c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CommandPolicyConfig c;
  c.state_timeout = 1e300;  // would overflow the conversion to nanoseconds
  EXPECT_NE(message(c).find("state_timeout"), std::string::npos);
  c.state_timeout = 0.0;
  EXPECT_NE(message(c).find("state_timeout"), std::string::npos);
  c.state_timeout = std::nan("");
  EXPECT_NE(message(c).find("state_timeout"), std::string::npos);
  c = {};
  c.future_tolerance = -0.1;
  EXPECT_NE(message(c).find("future_tolerance"), std::string::npos);
  c = {};
  c.path_request_interval = 1e20;
  EXPECT_NE(message(c).find("path_request_interval"), std::string::npos);
  c = {};
  c.bounds.max_position = 0.0;
  EXPECT_NE(message(c).find("CommandPolicyConfig.bounds.max_position"), std::string::npos);
  c = {};
  c.bounds.max_speed = std::nan("");
  EXPECT_NE(message(c).find("max_speed"), std::string::npos);
  c = {};
  c.bounds.max_yaw_rate = 1e300;
  EXPECT_NE(message(c).find("max_yaw_rate"), std::string::npos);
  EXPECT_EQ(message(CommandPolicyConfig{}), "");
}

TEST(CommandPolicy, EveryCallAfterConstructionAllocatesNothing) {
  CommandPolicy p(config());
  FakeClock clock;
  const std::size_t before = quadpath::test::allocation_count();
  for (int64_t k = 0; k < 200; ++k) {
    (void)p.on_state(sample(clock, k), clock.now());
    if (k % 7 == 0) p.on_undecodable();
    if (k % 11 == 0) (void)p.on_state(sample(clock, k), clock.now());
    if (k % 17 == 0) {
      StateSample far = sample(clock, k + 1);
      far.pose(0) = 1e30;
      (void)p.on_state(far, clock.now());
      (void)p.on_state(sample(clock, std::numeric_limits<int64_t>::max()), clock.now());
    }
    (void)cycle(p, clock, k % 13 == 0 ? Status::EndReached : Status::Tracking);
    p.on_path_request();
    (void)p.path_answer_due(clock.now());
    (void)p.state_age(clock.now());
    clock.advance_ms(k % 50 == 0 ? 300 : 10);
  }
  (void)p.stop();
  EXPECT_EQ(quadpath::test::allocation_count(), before);
}
