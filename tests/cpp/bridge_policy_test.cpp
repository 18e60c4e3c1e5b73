#include "quadpath/policy/bridge_policy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_counter.hpp"

using namespace quadpath;

namespace {

const uint32_t kPosctl = px4::custom_mode(px4::kMainPosctl);
const uint32_t kLoiter = px4::custom_mode(px4::kMainAuto, px4::kAutoLoiter);
const uint32_t kTakeoff = px4::custom_mode(px4::kMainAuto, px4::kAutoTakeoff);
const uint32_t kOffboard = px4::custom_mode(px4::kMainOffboard);

/// A fake clock: monotonic and wall time advance together.
struct Clock {
  int64_t mono_ns{5'000'000'000};
  int64_t wall_us{1'700'000'000'000'000};
  PolicyTime now() const { return {mono_ns, wall_us}; }
  void advance(double s) {
    mono_ns += std::llround(s * 1e9);
    wall_us += std::llround(s * 1e6);
  }
};

/// Drives a policy: the node's commands at 50 Hz, ticks at 20 Hz, the autopilot's heartbeat at 1 Hz.
struct Rig {
  explicit Rig(BridgePolicyConfig c = {}) : policy(c) {}
  BridgePolicy policy;
  Clock clock;
  int64_t seq{0};
  AutopilotHeartbeat hb{Autopilot::Px4, kPosctl, false};
  Vector4d velocity{0.5, 0.3, 0.2, 0.1};
  bool hover{false};
  bool commands{true};
  bool heartbeats{true};
  int setpoints{0};
  int zero_setpoints{0};
  int requests{0};
  BridgeOutput last_request{};
  std::vector<BridgeOutput> all_requests;

  void heartbeat() { policy.on_heartbeat(hb, clock.now()); }
  BridgeOutput command(int64_t s, Vector4d v, bool h = false, int64_t stamp_offset_us = 0) {
    NodeCommand c;
    c.seq = s;
    c.velocity_body = v;
    c.hover = h;
    c.stamp_us = clock.now().wall_us + stamp_offset_us;
    return note(policy.on_command(c, clock.now()));
  }
  BridgeOutput note(const BridgeOutput& o) {
    if (o.send_setpoint) {
      ++setpoints;
      if (o.velocity_body.isZero(0.0)) ++zero_setpoints;
    }
    if (o.request != RequestKind::None) {
      ++requests;
      last_request = o;
      all_requests.push_back(o);
    }
    return o;
  }
  /// Runs `seconds` of traffic in 10 ms steps.
  void run(double seconds) {
    const int steps = static_cast<int>(std::lround(seconds * 100));
    for (int i = 0; i < steps; ++i) {
      clock.advance(0.01);
      ++t_;
      if (heartbeats && t_ % 100 == 0) heartbeat();
      if (commands && t_ % 2 == 0) command(++seq, velocity, hover);
      if (t_ % 5 == 0) note(policy.tick(clock.now()));
    }
  }
  int64_t t_{0};
};

BridgePolicyConfig px4_config() {
  BridgePolicyConfig c;
  c.autopilot = Autopilot::Px4;
  return c;
}

}  // namespace

TEST(BridgePolicy, SendsNothingBeforeTheAutopilotsHeartbeat) {
  Rig r;
  r.heartbeats = false;
  r.run(2.0);
  EXPECT_EQ(r.policy.state(), BridgeState::Waiting);
  EXPECT_EQ(r.setpoints, 0);
  EXPECT_EQ(r.requests, 0);
  EXPECT_GT(r.policy.counters().commands_dropped, 90);
}

TEST(BridgePolicy, StreamsEachCommandOnceTheAutopilotIsThere) {
  Rig r;
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Waiting);
  EXPECT_EQ(r.policy.reason(), BridgeReason::HeartbeatHeard);
  EXPECT_EQ(r.policy.autopilot(), Autopilot::Px4);  // detected
  const BridgeOutput o = r.command(1, Vector4d(0.5, 0.3, 0.2, 0.1));
  ASSERT_TRUE(o.send_setpoint);
  EXPECT_TRUE(o.velocity_body.isApprox(Vector4d(0.5, 0.3, 0.2, 0.1)));  // quadpath's frame: the app converts
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  r.seq = 1;
  r.run(2.0);
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  EXPECT_EQ(r.policy.counters().commands_forwarded, r.policy.counters().commands_received);
}

TEST(BridgePolicy, HoverAndNonFiniteCommandsAreSentAsZeroVelocity) {
  Rig r;
  r.heartbeat();
  const BridgeOutput h = r.command(1, Vector4d(0.5, 0.3, 0.2, 0.1), true);
  ASSERT_TRUE(h.send_setpoint);
  EXPECT_TRUE(h.velocity_body.isZero(0.0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const BridgeOutput n = r.command(2, Vector4d(nan, 0.0, 0.0, 0.0));
  ASSERT_TRUE(n.send_setpoint);
  EXPECT_TRUE(n.velocity_body.isZero(0.0));
  EXPECT_EQ(r.policy.counters().commands_hover, 1);
  EXPECT_EQ(r.policy.counters().commands_nonfinite, 1);
}

TEST(BridgePolicy, NeverArmsTakesOffOrSwitchesModeWithoutItsFlag) {
  Rig r;  // no --arm, --takeoff, --offboard
  r.run(30.0);
  EXPECT_EQ(r.requests, 0);
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  EXPECT_TRUE(r.policy.handshake_done());
}

TEST(BridgePolicy, FollowsThePilotsSwitchToOffboardAndStopsForGoodWhenThePilotSwitchesAway) {
  Rig r;
  r.run(2.0);
  r.hb.custom_mode = kOffboard;
  r.hb.armed = true;
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Offboard);
  r.run(2.0);
  const int before = r.setpoints;
  r.hb.custom_mode = kPosctl;  // the pilot's switch
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Override);
  EXPECT_EQ(r.policy.reason(), BridgeReason::PilotModeChange);
  EXPECT_FALSE(r.command(++r.seq, r.velocity).send_setpoint);  // at once
  r.run(5.0);
  EXPECT_EQ(r.setpoints, before);
  r.hb.custom_mode = kOffboard;  // even back in OFFBOARD: final until restarted
  r.run(3.0);
  EXPECT_EQ(r.policy.state(), BridgeState::Override);
  EXPECT_EQ(r.setpoints, before);
  EXPECT_EQ(r.requests, 0);
  EXPECT_EQ(r.policy.counters().overrides, 1);
  r.policy.request_stop(r.clock.now());  // a stop keeps the override visible, and nothing is sent
  EXPECT_TRUE(r.policy.done());
  EXPECT_EQ(r.policy.state(), BridgeState::Override);
  EXPECT_FALSE(r.policy.tick(r.clock.now()).send_setpoint);
}

TEST(BridgePolicy, DisarmWhileInOffboardIsAnOverride) {
  Rig r;
  r.hb = {Autopilot::Px4, kOffboard, true};
  r.run(2.0);
  ASSERT_EQ(r.policy.state(), BridgeState::Offboard);
  r.hb.armed = false;
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Override);
  EXPECT_EQ(r.policy.reason(), BridgeReason::Disarmed);
}

TEST(BridgePolicy, Px4HandshakeArmTakeoffThenOffboardAfterTheStream) {
  BridgePolicyConfig c = px4_config();
  c.arm = true;
  c.takeoff_altitude = 1.0;
  c.offboard = true;
  Rig r(c);
  r.hb = {Autopilot::Px4, kLoiter, false};
  r.policy.on_altitude(0.0, r.clock.now());
  r.run(1.0);
  ASSERT_EQ(r.requests, 1);
  EXPECT_EQ(r.last_request.request, RequestKind::Arm);
  EXPECT_EQ(r.last_request.attempt, 1);
  r.run(1.0);  // not confirmed within request_timeout: sent again
  ASSERT_EQ(r.requests, 2);
  EXPECT_EQ(r.last_request.request, RequestKind::Arm);
  EXPECT_EQ(r.last_request.attempt, 2);
  r.hb.armed = true;
  r.heartbeat();
  r.run(0.1);
  ASSERT_EQ(r.last_request.request, RequestKind::Takeoff);
  EXPECT_DOUBLE_EQ(r.last_request.climb, 1.0);
  r.policy.on_ack(RequestKind::Takeoff, true, r.clock.now());
  r.hb.custom_mode = kTakeoff;  // PX4 climbs in AUTO.TAKEOFF: expected, not an override
  r.heartbeat();
  for (double z = 0.1; z <= 1.0; z += 0.1) {
    r.policy.on_altitude(z, r.clock.now());
    r.run(0.1);
  }
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  EXPECT_EQ(r.last_request.request, RequestKind::Takeoff);  // no OFFBOARD while AUTO.TAKEOFF
  r.hb.custom_mode = kLoiter;  // ... then AUTO.LOITER by itself
  r.heartbeat();
  r.run(0.1);
  ASSERT_EQ(r.last_request.request, RequestKind::SetMode);
  EXPECT_EQ(r.last_request.custom_mode, kOffboard);
  r.hb.custom_mode = kOffboard;
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Offboard);
  r.run(3.0);
  EXPECT_TRUE(r.policy.handshake_done());
  EXPECT_EQ(r.requests, 4);  // arm twice, take-off, offboard: nothing after
}

TEST(BridgePolicy, OffboardIsRequestedOnlyAfterTheStreamRanOffboardAfter) {
  BridgePolicyConfig c = px4_config();
  c.offboard = true;
  Rig r(c);
  r.heartbeat();
  r.run(0.9);
  EXPECT_EQ(r.requests, 0);
  r.run(0.2);
  ASSERT_EQ(r.requests, 1);
  EXPECT_EQ(r.last_request.custom_mode, kOffboard);
}

TEST(BridgePolicy, NoRequestWhileTheNodesCommandsAreMissing) {
  BridgePolicyConfig c = px4_config();
  c.arm = true;
  c.offboard = true;
  Rig r(c);
  r.commands = false;
  r.run(10.0);
  EXPECT_EQ(r.requests, 0);
  EXPECT_EQ(r.policy.state(), BridgeState::Waiting);
}

TEST(BridgePolicy, ArduPilotHandshakeGuidedArmTakeoffAndNoSetpointBeforeTheClimbEnds) {
  BridgePolicyConfig c;
  c.arm = true;
  c.takeoff_altitude = 2.0;
  c.offboard = true;
  Rig r(c);
  r.hb = {Autopilot::ArduPilot, ardupilot::kLoiter, false};
  r.policy.on_altitude(0.0, r.clock.now());
  r.heartbeat();
  r.run(0.2);
  ASSERT_EQ(r.requests, 1);
  EXPECT_EQ(r.last_request.request, RequestKind::SetMode);
  EXPECT_EQ(r.last_request.custom_mode, ardupilot::kGuided);
  r.hb.custom_mode = ardupilot::kGuided;
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Offboard);  // GUIDED is ArduPilot's offboard mode
  r.run(0.1);
  EXPECT_EQ(r.last_request.request, RequestKind::Arm);
  const int setpoints_before_takeoff = r.setpoints;
  r.hb.armed = true;
  r.heartbeat();
  r.run(0.1);
  ASSERT_EQ(r.last_request.request, RequestKind::Takeoff);
  EXPECT_DOUBLE_EQ(r.last_request.climb, 2.0);
  for (double z = 0.2; z < 1.8; z += 0.2) {
    r.policy.on_altitude(z, r.clock.now());
    r.run(0.1);
  }
  EXPECT_EQ(r.setpoints, setpoints_before_takeoff);  // the take-off is not disturbed
  r.policy.on_altitude(1.85, r.clock.now());
  r.run(0.2);
  EXPECT_TRUE(r.policy.handshake_done());
  EXPECT_GT(r.setpoints, setpoints_before_takeoff);
  EXPECT_EQ(r.policy.state(), BridgeState::Offboard);
}

TEST(BridgePolicy, ARequestRefusedEveryAttemptAborts) {
  BridgePolicyConfig c = px4_config();
  c.arm = true;
  c.request_attempts = 3;
  Rig r(c);
  r.heartbeat();
  for (int i = 0; i < 10; ++i) {
    r.run(0.1);
    r.policy.on_ack(RequestKind::Arm, false, r.clock.now());
  }
  EXPECT_EQ(r.policy.state(), BridgeState::Aborted);
  EXPECT_EQ(r.policy.reason(), BridgeReason::RequestRefused);
  EXPECT_EQ(r.policy.failed_request(), RequestKind::Arm);
  EXPECT_EQ(r.requests, 3);
  const int setpoints = r.setpoints;
  r.run(3.0);
  EXPECT_EQ(r.setpoints, setpoints);
  EXPECT_EQ(r.requests, 3);
}

TEST(BridgePolicy, APilotsModeChangeDuringTheHandshakeIsAnOverride) {
  BridgePolicyConfig c = px4_config();
  c.arm = true;
  c.takeoff_altitude = 1.0;
  c.offboard = true;
  Rig r(c);
  r.hb = {Autopilot::Px4, kLoiter, true};
  r.heartbeat();
  r.run(0.2);
  ASSERT_EQ(r.last_request.request, RequestKind::Takeoff);
  r.hb.custom_mode = kTakeoff;
  r.heartbeat();
  r.hb.custom_mode = kPosctl;  // the pilot takes over during the climb
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Override);
  r.run(5.0);
  EXPECT_EQ(r.requests, 1);  // OFFBOARD never asked for
}

TEST(BridgePolicy, StaleCommandsStopTheStreamAndFreshOnesResumeIt) {
  Rig r;
  r.hb = {Autopilot::Px4, kOffboard, true};
  r.run(2.0);
  ASSERT_EQ(r.policy.state(), BridgeState::Offboard);
  r.commands = false;
  r.run(0.45);
  EXPECT_EQ(r.policy.state(), BridgeState::Offboard);
  r.run(0.1);
  EXPECT_EQ(r.policy.state(), BridgeState::Stale);
  EXPECT_EQ(r.policy.reason(), BridgeReason::CommandsStopped);
  r.commands = true;
  r.run(0.05);
  EXPECT_EQ(r.policy.state(), BridgeState::Offboard);
  EXPECT_EQ(r.policy.counters().stale_episodes, 1);
}

TEST(BridgePolicy, TheAutopilotsFailsafeAfterStaleCommandsIsAnOverride) {
  Rig r;
  r.hb = {Autopilot::Px4, kOffboard, true};
  r.run(2.0);
  r.commands = false;
  r.run(1.0);
  ASSERT_EQ(r.policy.state(), BridgeState::Stale);
  r.hb.custom_mode = kLoiter;  // PX4's offboard-loss failsafe (COM_OF_LOSS_T)
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Override);
  r.commands = true;
  const int setpoints = r.setpoints;
  r.run(2.0);
  EXPECT_EQ(r.setpoints, setpoints);
}

TEST(BridgePolicy, ALostHeartbeatStopsSendingAndItsReturnResumes) {
  Rig r;
  r.run(2.0);
  r.heartbeats = false;
  r.run(3.2);
  EXPECT_EQ(r.policy.state(), BridgeState::Waiting);
  EXPECT_EQ(r.policy.reason(), BridgeReason::HeartbeatLost);
  const int setpoints = r.setpoints;
  r.run(1.0);
  EXPECT_EQ(r.setpoints, setpoints);
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  EXPECT_EQ(r.policy.counters().link_losses, 1);
}

TEST(BridgePolicy, ReplayedOldAndFutureCommandsAreRefused) {
  Rig r;
  r.heartbeat();
  EXPECT_TRUE(r.command(5, r.velocity).send_setpoint);
  EXPECT_FALSE(r.command(5, r.velocity).send_setpoint);  // same seq
  EXPECT_FALSE(r.command(4, r.velocity).send_setpoint);  // lower seq
  EXPECT_FALSE(r.command(6, r.velocity, false, -600'000).send_setpoint);   // 0.6 s old
  EXPECT_FALSE(r.command(7, r.velocity, false, +100'000).send_setpoint);   // 0.1 s ahead
  EXPECT_TRUE(r.command(8, r.velocity, false, +40'000).send_setpoint);     // within future_tolerance
  EXPECT_EQ(r.policy.counters().commands_refused, 4);
  // A new stream after a timeout may count from 0 again, but never repeats the last seq.
  r.clock.advance(1.0);
  EXPECT_FALSE(r.command(8, r.velocity).send_setpoint);
  EXPECT_TRUE(r.command(0, r.velocity).send_setpoint);
}

TEST(BridgePolicy, ACommandSeqJumpBeyondTwoToThe31IsRefusedAndTheRealStreamGoesOn) {
  Rig r;
  r.heartbeat();
  EXPECT_TRUE(r.command(10, r.velocity).send_setpoint);
  EXPECT_FALSE(r.command(std::numeric_limits<int64_t>::max(), r.velocity).send_setpoint);  // forged
  EXPECT_FALSE(r.command(10 + kMaxSeqJump + 1, r.velocity).send_setpoint);
  EXPECT_TRUE(r.command(11, r.velocity).send_setpoint);  // not a replay of the forged one
  EXPECT_TRUE(r.command(11 + kMaxSeqJump, r.velocity).send_setpoint);  // 2^31 ahead: allowed
  EXPECT_EQ(r.policy.counters().commands_refused, 2);
}

TEST(BridgePolicy, UndecodableCommandsAreCountedNeverSent) {
  Rig r;
  r.heartbeat();
  r.policy.on_undecodable_command();
  EXPECT_EQ(r.policy.counters().commands_undecodable, 1);
  EXPECT_EQ(r.policy.counters().setpoints_sent, 0);
}

TEST(BridgePolicy, Px4StopInOffboardSendsZeroVelocityThenAsksForHold) {
  Rig r;
  r.hb = {Autopilot::Px4, kOffboard, true};
  r.run(2.0);
  r.commands = false;
  r.policy.request_stop(r.clock.now());
  EXPECT_EQ(r.policy.state(), BridgeState::Stopping);
  const int setpoints = r.setpoints, zeros = r.zero_setpoints;
  r.run(0.45);
  EXPECT_EQ(r.requests, 0);
  r.run(0.1);
  ASSERT_EQ(r.requests, 1);
  EXPECT_EQ(r.last_request.request, RequestKind::SetMode);
  EXPECT_EQ(r.last_request.custom_mode, kLoiter);
  EXPECT_GT(r.setpoints - setpoints, 8);
  EXPECT_EQ(r.setpoints - setpoints, r.zero_setpoints - zeros);  // every one of them zero
  r.hb.custom_mode = kLoiter;
  r.heartbeat();
  EXPECT_EQ(r.policy.state(), BridgeState::Stopped);
  EXPECT_EQ(r.policy.reason(), BridgeReason::HoldConfirmed);
  EXPECT_TRUE(r.policy.done());
}

TEST(BridgePolicy, StopEndsAtItsTimeoutWhenHoldIsNeverConfirmed) {
  Rig r;
  r.hb = {Autopilot::Px4, kOffboard, true};
  r.run(2.0);
  r.policy.request_stop(r.clock.now());
  r.commands = false;
  r.run(3.1);
  EXPECT_EQ(r.policy.state(), BridgeState::Stopped);
  EXPECT_EQ(r.policy.reason(), BridgeReason::HoldUnconfirmed);
  EXPECT_EQ(r.requests, 3);  // the hold asked for request_attempts times
}

TEST(BridgePolicy, ArduPilotStopHoversInGuidedWithoutAModeChange) {
  Rig r;
  r.hb = {Autopilot::ArduPilot, ardupilot::kGuided, true};
  r.run(2.0);
  ASSERT_EQ(r.policy.state(), BridgeState::Offboard);
  r.commands = false;
  r.policy.request_stop(r.clock.now());
  const int zeros = r.zero_setpoints;
  r.run(0.6);
  EXPECT_EQ(r.policy.state(), BridgeState::Stopped);
  EXPECT_EQ(r.policy.reason(), BridgeReason::HoldConfirmed);
  EXPECT_GT(r.zero_setpoints - zeros, 8);
  EXPECT_EQ(r.requests, 0);
}

TEST(BridgePolicy, AStopWhileNotCommandingDoesNothing) {
  Rig r;
  r.run(2.0);
  ASSERT_EQ(r.policy.state(), BridgeState::Streaming);
  r.policy.request_stop(r.clock.now());
  EXPECT_EQ(r.policy.state(), BridgeState::Stopped);
  EXPECT_EQ(r.policy.reason(), BridgeReason::NothingToStop);
  EXPECT_EQ(r.policy.tick(r.clock.now()).send_setpoint, false);
}

TEST(BridgePolicy, AnotherAutopilotThanTheOneGivenAborts) {
  Rig r(px4_config());
  r.hb = {Autopilot::ArduPilot, ardupilot::kGuided, true};
  r.run(2.0);
  EXPECT_EQ(r.policy.state(), BridgeState::Aborted);
  EXPECT_EQ(r.policy.reason(), BridgeReason::WrongAutopilot);
  EXPECT_EQ(r.setpoints, 0);
  Rig other;
  other.hb = {Autopilot::Other, 0, true};
  other.run(2.0);
  EXPECT_EQ(other.policy.state(), BridgeState::Aborted);
  EXPECT_EQ(other.setpoints, 0);
}

TEST(BridgePolicy, ModesOfBothAutopilots) {
  EXPECT_EQ(kOffboard, 6u << 16);
  EXPECT_EQ(kLoiter, (4u << 16) | (3u << 24));
  EXPECT_STREQ(mode_name(Autopilot::Px4, kOffboard), "OFFBOARD");
  EXPECT_STREQ(mode_name(Autopilot::Px4, kLoiter), "AUTO.LOITER");
  EXPECT_STREQ(mode_name(Autopilot::Px4, kPosctl), "POSCTL");
  EXPECT_STREQ(mode_name(Autopilot::ArduPilot, ardupilot::kGuided), "GUIDED");
  EXPECT_TRUE(is_offboard_mode(Autopilot::Px4, kOffboard));
  EXPECT_FALSE(is_offboard_mode(Autopilot::Px4, kLoiter));
  EXPECT_TRUE(is_offboard_mode(Autopilot::ArduPilot, 4));
  EXPECT_FALSE(is_offboard_mode(Autopilot::ArduPilot, kOffboard));
  EXPECT_EQ(hold_mode(Autopilot::Px4), kLoiter);
  EXPECT_EQ(hold_mode(Autopilot::ArduPilot), ardupilot::kGuided);
}

TEST(BridgePolicy, ConfigErrorsNameTheField) {
  auto fails_with = [](BridgePolicyConfig c, const std::string& field) {
    try {
      BridgePolicy p(c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what()).find(field) != std::string::npos;
    }
    return false;
  };
  BridgePolicyConfig c;
  c.command_timeout = 0.0;
  EXPECT_TRUE(fails_with(c, "command_timeout"));
  c = {};
  c.takeoff_altitude = -1.0;
  EXPECT_TRUE(fails_with(c, "takeoff_altitude"));
  c = {};
  c.request_attempts = 0;
  EXPECT_TRUE(fails_with(c, "request_attempts"));
  c = {};
  c.autopilot = Autopilot::Other;
  EXPECT_TRUE(fails_with(c, "autopilot"));
  c = {};
  c.target_system = 256;
  EXPECT_TRUE(fails_with(c, "target_system"));
  c = {};
  c.lock_window = -1.0;
  EXPECT_TRUE(fails_with(c, "lock_window"));
  c = {};
  c.bounds.max_position = std::nan("");
  EXPECT_TRUE(fails_with(c, "BridgePolicyConfig.bounds.max_position"));
}

// ---- the lock (issue 21: a heartbeat from any system before the autopilot's used to win) ----

namespace {
constexpr uint64_t kAutopilotAddress = (uint64_t{0x7f000001} << 16) | 14580;  // 127.0.0.1:14580
constexpr uint64_t kRogueAddress = (uint64_t{0x7f000001} << 16) | 40000;
const FrameSource kAutopilot{1, kAutopilotComponent, kAutopilotAddress};

/// The node's commands flowing and ticks running for `seconds`, with the given heartbeats at 1 Hz, each at its
/// phase [s] within the second.
void traffic(Rig& r, double seconds, const std::vector<std::pair<FrameSource, double>>& heartbeats) {
  const int steps = static_cast<int>(std::lround(seconds * 100));
  for (int i = 0; i < steps; ++i) {
    r.clock.advance(0.01);
    ++r.t_;
    for (const auto& [from, phase] : heartbeats) {
      if (r.t_ % 100 == std::lround(phase * 100)) (void)r.policy.on_heartbeat(r.hb, from, r.clock.now());
    }
    if (r.t_ % 2 == 0) r.command(++r.seq, r.velocity);
    if (r.t_ % 5 == 0) r.note(r.policy.tick(r.clock.now()));
  }
}
}  // namespace

TEST(BridgePolicy, LocksOnTheFirstAutopilotOnlyAfterTheLockWindowAndSendsNothingBefore) {
  Rig r;
  EXPECT_EQ(r.policy.on_heartbeat(r.hb, kAutopilot, r.clock.now()), SourceVerdict::Candidate);
  EXPECT_FALSE(r.policy.locked());
  EXPECT_FALSE(r.command(1, r.velocity).send_setpoint);  // a candidate is not commanded
  r.clock.advance(1.0);
  EXPECT_EQ(r.policy.on_heartbeat(r.hb, kAutopilot, r.clock.now()), SourceVerdict::Candidate);
  r.clock.advance(0.49);
  r.note(r.policy.tick(r.clock.now()));
  EXPECT_FALSE(r.policy.locked());
  EXPECT_EQ(r.setpoints, 0);
  r.clock.advance(0.02);  // 1.51 s after the first heartbeat
  r.note(r.policy.tick(r.clock.now()));
  ASSERT_TRUE(r.policy.locked());
  EXPECT_EQ(r.policy.autopilot_source(), kAutopilot);
  EXPECT_EQ(r.policy.reason(), BridgeReason::HeartbeatHeard);
  EXPECT_EQ(r.policy.autopilot(), Autopilot::Px4);
  EXPECT_TRUE(r.command(2, r.velocity).send_setpoint);
  EXPECT_EQ(r.policy.counters().heartbeats, 2);  // both of the candidate's, the last one taken at the lock
}

TEST(BridgePolicy, ARogueHeartbeatBeforeTheAutopilotsRefusesToChoose) {
  Rig r;
  const FrameSource rogue{42, kAutopilotComponent, kRogueAddress};
  traffic(r, 3.0, {{rogue, 0.1}, {kAutopilot, 0.4}});
  EXPECT_EQ(r.policy.state(), BridgeState::Aborted);
  EXPECT_EQ(r.policy.reason(), BridgeReason::SeveralAutopilots);
  EXPECT_FALSE(r.policy.locked());
  EXPECT_EQ(r.policy.first_candidate(), rogue);
  EXPECT_EQ(r.policy.rival_candidate(), kAutopilot);
  EXPECT_EQ(r.setpoints, 0);
  EXPECT_EQ(r.requests, 0);
  EXPECT_TRUE(std::string(to_string(BridgeReason::SeveralAutopilots)).find("--target-system") != std::string::npos);
}

TEST(BridgePolicy, TheAutopilotsIdsFromAnotherAddressWithinTheWindowRefuseToChooseToo) {
  Rig r;
  const FrameSource spoof{1, kAutopilotComponent, kRogueAddress};
  traffic(r, 3.0, {{kAutopilot, 0.1}, {spoof, 0.6}});
  EXPECT_EQ(r.policy.state(), BridgeState::Aborted);
  EXPECT_EQ(r.policy.reason(), BridgeReason::SeveralAutopilots);
  EXPECT_EQ(r.setpoints, 0);
}

TEST(BridgePolicy, TargetSystemChoosesAtOnceAndEveryOtherSenderIsForeign) {
  BridgePolicyConfig c;
  c.target_system = 1;
  Rig r(c);
  const FrameSource rogue{42, kAutopilotComponent, kRogueAddress};
  EXPECT_EQ(r.policy.on_heartbeat(r.hb, rogue, r.clock.now()), SourceVerdict::Foreign);
  EXPECT_EQ(r.policy.on_heartbeat(r.hb, kAutopilot, r.clock.now()), SourceVerdict::Autopilot);  // no window
  EXPECT_TRUE(r.policy.locked());
  traffic(r, 3.0, {{rogue, 0.0}, {kAutopilot, 0.3}, {FrameSource{1, kAutopilotComponent, kRogueAddress}, 0.6}});
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  EXPECT_EQ(r.policy.autopilot_source(), kAutopilot);
  EXPECT_EQ(r.policy.counters().heartbeats_foreign, 1 + 3 + 3);
  EXPECT_EQ(r.policy.counters().heartbeats, 1 + 3);
  EXPECT_GT(r.setpoints, 100);
}

TEST(BridgePolicy, OnlyTheAutopilotComponentIsACandidate) {
  Rig r;
  const FrameSource camera{1, 100, kAutopilotAddress};  // MAV_COMP_ID_CAMERA with an autopilot type
  traffic(r, 3.0, {{camera, 0.0}});
  EXPECT_FALSE(r.policy.locked());
  EXPECT_EQ(r.policy.state(), BridgeState::Waiting);
  EXPECT_EQ(r.policy.counters().heartbeats_foreign, 3);
  traffic(r, 3.0, {{camera, 0.0}, {kAutopilot, 0.5}});
  EXPECT_TRUE(r.policy.locked());
  EXPECT_EQ(r.policy.autopilot_source(), kAutopilot);
}

TEST(BridgePolicy, AfterTheLockFramesFromAnotherSourceAreForeignAndAnotherAutopilotIsIgnored) {
  Rig r;
  traffic(r, 3.0, {{kAutopilot, 0.0}});
  ASSERT_TRUE(r.policy.locked());
  EXPECT_TRUE(r.policy.from_autopilot(kAutopilot));
  EXPECT_FALSE(r.policy.from_autopilot({1, kAutopilotComponent, kRogueAddress}));  // another port
  EXPECT_FALSE(r.policy.from_autopilot({42, kAutopilotComponent, kAutopilotAddress}));  // another system
  EXPECT_FALSE(r.policy.from_autopilot({1, 191, kAutopilotAddress}));  // another component
  EXPECT_EQ(r.policy.counters().frames_foreign, 3);
  // A second autopilot after the lock: ignored, the flight goes on.
  AutopilotHeartbeat forged{Autopilot::Px4, kOffboard, true};
  EXPECT_EQ(r.policy.on_heartbeat(forged, {42, kAutopilotComponent, kRogueAddress}, r.clock.now()), SourceVerdict::Foreign);
  EXPECT_EQ(r.policy.state(), BridgeState::Streaming);
  EXPECT_EQ(r.policy.custom_mode(), kPosctl);
}

TEST(BridgePolicy, ZeroLockWindowLocksOnTheFirstAutopilotAtOnce) {
  BridgePolicyConfig c;
  c.lock_window = 0.0;
  Rig r(c);
  EXPECT_EQ(r.policy.on_heartbeat(r.hb, kAutopilot, r.clock.now()), SourceVerdict::Autopilot);
  EXPECT_TRUE(r.policy.locked());
}

TEST(BridgePolicy, AckOfNothingPendingIsIgnoredAndARefusalIsWorthOneMessagePerAttempt) {
  BridgePolicyConfig c = px4_config();
  c.arm = true;
  Rig r(c);
  EXPECT_FALSE(r.policy.on_ack(RequestKind::Arm, false, r.clock.now()));  // nothing asked yet
  r.heartbeat();
  r.run(0.2);
  ASSERT_EQ(r.last_request.request, RequestKind::Arm);
  int messages = 0;
  for (int i = 0; i < 1000; ++i) messages += r.policy.on_ack(RequestKind::Arm, false, r.clock.now()) ? 1 : 0;
  EXPECT_EQ(messages, 1);
  EXPECT_FALSE(r.policy.on_ack(RequestKind::SetMode, false, r.clock.now()));  // not the pending one
}

// ---- a state no vehicle can be in (issue 21) ----

TEST(BridgePolicy, AStateBeyondTheBoundsSendsTheCommandsAsZeroUntilAStateWithin) {
  Rig r;
  r.heartbeat();
  EXPECT_TRUE(r.policy.on_vehicle_state(Vector3d(1, 2, 3), Vector3d(1, 0, 0), 0.1, r.clock.now()));
  EXPECT_FALSE(r.command(1, r.velocity).velocity_body.isZero(0.0));
  EXPECT_FALSE(r.policy.on_vehicle_state(Vector3d(1e30, 2, 3), Vector3d::Zero(), 0.0, r.clock.now()));
  EXPECT_TRUE(r.policy.state_implausible());
  BridgeOutput o = r.command(2, r.velocity);
  ASSERT_TRUE(o.send_setpoint);
  EXPECT_TRUE(o.velocity_body.isZero(0.0));
  EXPECT_FALSE(r.policy.on_vehicle_state(Vector3d::Zero(), Vector3d(0, 0, -1e4), 0.0, r.clock.now()));
  EXPECT_FALSE(r.policy.on_vehicle_state(Vector3d::Zero(), Vector3d::Zero(), 1e3, r.clock.now()));
  EXPECT_FALSE(r.policy.on_vehicle_state(Vector3d(std::nan(""), 0, 0), Vector3d::Zero(), 0.0, r.clock.now()));
  EXPECT_TRUE(r.command(3, r.velocity).velocity_body.isZero(0.0));
  EXPECT_TRUE(r.policy.on_vehicle_state(Vector3d(1, 2, 3), Vector3d(1, 0, 0), 0.1, r.clock.now()));
  EXPECT_FALSE(r.command(4, r.velocity).velocity_body.isZero(0.0));
  EXPECT_EQ(r.policy.counters().states_implausible, 4);
  EXPECT_EQ(r.policy.counters().commands_implausible, 2);
}

TEST(BridgePolicy, ACommandFasterThanAnyVehicleIsSentAsZero) {
  Rig r;
  r.heartbeat();
  EXPECT_TRUE(r.command(1, Vector4d(1e30, 0, 0, 0)).velocity_body.isZero(0.0));
  EXPECT_TRUE(r.command(2, Vector4d(0, 0, 0, -1e3)).velocity_body.isZero(0.0));
  EXPECT_FALSE(r.command(3, Vector4d(3, 0, 0, 1)).velocity_body.isZero(0.0));
  EXPECT_EQ(r.policy.counters().commands_implausible, 2);
}

// ---- the stderr budget ----

TEST(LineRateLimit, AFloodWritesAtMostTheBurstThenTheRateAndCountsTheRest) {
  LineRateLimit limit(10.0, 20);
  int64_t now = 1'000'000'000;
  int written = 0;
  // 22,000 lines in 5 s (the ack flood of issue 21).
  for (int i = 0; i < 22000; ++i) {
    written += limit.allow(now) ? 1 : 0;
    now += 5'000'000'000 / 22000;
  }
  EXPECT_LE(written, 20 + 10 * 5 + 1);
  EXPECT_GE(written, 20 + 10 * 5 - 1);
  EXPECT_EQ(limit.suppressed_total(), 22000 - written);
  EXPECT_EQ(limit.take_suppressed(), 22000 - written);
  EXPECT_EQ(limit.take_suppressed(), 0);
  // Quiet for a while: the burst is back.
  now += 10'000'000'000;
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(limit.allow(now));
  EXPECT_FALSE(limit.allow(now));
}

TEST(LineRateLimit, RefusesABadBudget) {
  EXPECT_THROW(LineRateLimit(0.0, 1), std::invalid_argument);
  EXPECT_THROW(LineRateLimit(std::nan(""), 1), std::invalid_argument);
  EXPECT_THROW(LineRateLimit(1.0, 0), std::invalid_argument);
}

TEST(BridgePolicy, AllocatesNothingAfterConstruction) {
  BridgePolicyConfig c = px4_config();
  c.arm = true;
  c.offboard = true;
  Rig r(c);
  r.all_requests.reserve(64);
  const std::size_t before = quadpath::test::allocation_count();
  r.run(5.0);
  r.hb.custom_mode = kOffboard;
  r.hb.armed = true;
  r.run(2.0);
  r.policy.request_stop(r.clock.now());
  r.run(1.0);
  EXPECT_EQ(quadpath::test::allocation_count(), before);
  Rig l;  // the lock, foreign frames, states, the stderr budget
  const std::size_t before_lock = quadpath::test::allocation_count();
  LineRateLimit limit;
  for (int i = 0; i < 300; ++i) {
    l.clock.advance(0.01);
    (void)l.policy.on_heartbeat(l.hb, kAutopilot, l.clock.now());
    (void)l.policy.on_heartbeat(l.hb, {42, 1, kRogueAddress}, l.clock.now());
    (void)l.policy.from_autopilot({1, 1, kRogueAddress});
    (void)l.policy.on_vehicle_state(Vector3d(i % 2 ? 1e30 : 1.0, 0, 0), Vector3d::Zero(), 0.0, l.clock.now());
    (void)l.policy.tick(l.clock.now());
    (void)limit.allow(l.clock.now().monotonic_ns);
  }
  EXPECT_EQ(quadpath::test::allocation_count(), before_lock);
}
