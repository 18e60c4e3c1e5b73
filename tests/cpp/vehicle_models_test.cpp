#include "quadpath/models/vehicle_models.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "quadpath/models/power.hpp"
#include "quadpath/models/vehicle.hpp"

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kDt = 1e-3;
constexpr double kPi = 3.14159265358979323846;
constexpr double kExact = 1e-9;  // the identified model's steps are exact for a held command

Vehicle hovering(const std::string& preset, double yaw = 0.0) {
  Vehicle v(vehicle_preset(preset));
  v.reset_hover(Vector4d(0.0, 0.0, 1.0, yaw));
  return v;
}

void fly(Vehicle& v, const AttitudeCommand& c, double seconds) {
  const int n = static_cast<int>(std::lround(seconds / kDt));
  for (int i = 0; i < n; ++i) ASSERT_NE(v.step(c, kDt), VehicleStatus::InvalidCommand);
}

/// Published step response of one axis of Santana et al. (2014): v(t) = (Ku u / Kv) (1 - e^(-Kv t)), and its
/// integral.
double identified_speed(double ku, double kv, double u, double t) { return ku * u / kv * (1.0 - std::exp(-kv * t)); }
double identified_distance(double ku, double kv, double u, double t) {
  return ku * u / kv * (t - (1.0 - std::exp(-kv * t)) / kv);
}

TEST(IdentifiedModel, EachAxisFollowsThePublishedFirstOrderStepResponse) {
  const IdentifiedModelParams m;
  // Ku, Kv of models.md section 2.
  EXPECT_EQ(m.ku, Eigen::Vector4d(4.72, 6.23, 2.65, 2.38));
  EXPECT_EQ(m.kv, Eigen::Vector4d(0.28, 0.53, 2.58, 1.52));
  const double u = 0.2;  // a fifth of the SDK range
  for (int axis = 0; axis < 4; ++axis) {
    AttitudeCommand c;
    if (axis == 0) c.pitch = u * m.command_per_unit[0];
    if (axis == 1) c.roll = -u * m.command_per_unit[1];  // negative roll: toward +y_body
    if (axis == 2) c.vertical_speed = u * m.command_per_unit[2];
    if (axis == 3) c.yaw_rate = u * m.command_per_unit[3];
    Vehicle v = hovering("ardrone2_identified");
    for (double t : {0.5, 2.0, 6.0}) {
      fly(v, c, t - v.state().time);
      const VehicleState& s = v.state();
      const double speed = identified_speed(m.ku[axis], m.kv[axis], u, t);
      const double distance = identified_distance(m.ku[axis], m.kv[axis], u, t);
      SCOPED_TRACE("axis " + std::to_string(axis) + ", t = " + std::to_string(t));
      switch (axis) {
        case 0:
          EXPECT_NEAR(s.velocity_world.x(), speed, kExact);
          EXPECT_NEAR(s.position_world.x(), distance, kExact);
          break;
        case 1:
          EXPECT_NEAR(s.velocity_world.y(), speed, kExact);
          EXPECT_NEAR(s.position_world.y(), distance, kExact);
          break;
        case 2:
          EXPECT_NEAR(s.velocity_world.z(), speed, kExact);
          EXPECT_NEAR(s.position_world.z(), 1.0 + distance, kExact);
          break;
        default:
          EXPECT_NEAR(s.yaw_rate, speed, kExact);
          EXPECT_NEAR(s.yaw, distance, kExact);
      }
    }
  }
}

TEST(IdentifiedModel, PositionIsTheExactIntegralAtAFixedYaw) {
  const IdentifiedModelParams m;
  AttitudeCommand c;
  c.pitch = 0.1;
  Vehicle v = hovering("ardrone2_identified");
  fly(v, c, 10.0);
  const double u = 0.1 / m.command_per_unit[0];
  EXPECT_NEAR(v.state().position_world.x(), identified_distance(m.ku[0], m.kv[0], u, 10.0), kExact);
  EXPECT_NEAR(v.state().position_world.y(), 0.0, kExact);
}

TEST(IdentifiedModel, CommandScalesAreDerivedFromKuAndKv) {
  const IdentifiedModelParams m;
  EXPECT_DOUBLE_EQ(m.command_per_unit[0], 4.72 / 9.81);
  EXPECT_DOUBLE_EQ(m.command_per_unit[1], 6.23 / 9.81);
  EXPECT_DOUBLE_EQ(m.command_per_unit[2], 2.65 / 2.58);
  EXPECT_DOUBLE_EQ(m.command_per_unit[3], 2.38 / 1.52);
  AttitudeCommand c;
  c.pitch = 10.0;  // beyond the SDK range
  c.vertical_speed = -0.5 * m.command_per_unit[2];
  const Eigen::Vector4d u = identified_model_command(m, c);
  EXPECT_EQ(u[0], 1.0);
  EXPECT_DOUBLE_EQ(u[2], -0.5);
  // A held vertical-speed command is reached in steady state (Ku / Kv per unit).
  Vehicle v = hovering("ardrone2_identified");
  AttitudeCommand climb;
  climb.vertical_speed = 0.4;
  fly(v, climb, 10.0);
  EXPECT_NEAR(v.state().velocity_world.z(), 0.4, 1e-9);
}

TEST(IdentifiedModel, AccelerationIsInTheYawFrame) {
  AttitudeCommand c;
  c.pitch = 0.05;
  Vehicle v = hovering("ardrone2_identified", kPi / 2.0);  // nose toward +y (yaw counter-clockwise from east)
  fly(v, c, 3.0);
  EXPECT_NEAR(v.state().velocity_world.x(), 0.0, 1e-9);
  EXPECT_GT(v.state().velocity_world.y(), 0.1);
  EXPECT_NEAR(v.velocity_body()[0], v.state().velocity_world.y(), 1e-9);
}

TEST(IdentifiedModel, ThrustAndTiltAreTheQuasiStaticOnesOfTheIdentifiedAcceleration) {
  const IdentifiedModelParams m;
  AttitudeCommand c;
  c.pitch = 0.15;
  Vehicle v = hovering("ardrone2_identified");
  fly(v, c, 30.0);  // steady: the whole Ku u balances the damping
  const double a = m.ku[0] * 0.15 / m.command_per_unit[0];
  const VehicleState& s = v.state();
  EXPECT_NEAR(s.pitch, std::atan2(a, 9.81), 1e-9);
  EXPECT_NEAR(s.roll, 0.0, 1e-12);
  EXPECT_NEAR(s.thrust, 0.380 * std::hypot(9.81, a), 1e-9);
  EXPECT_NEAR(s.thrust_direction_world.norm(), 1.0, 1e-12);
  // And the drag a level flight works against is m Kv_x V.
  EXPECT_NEAR(v.drag_force(3.0), 0.380 * m.kv[0] * 3.0, 1e-12);
  EXPECT_NEAR(level_flight_trim(v.params(), 3.0).tilt, std::atan2(0.380 * m.kv[0] * 3.0, 0.380 * 9.81), 1e-12);
}

/// The tum_ardrone prediction model written as its source does, integrated with small RK4 steps: roll/pitch
/// [deg], yaw rate [deg/s], horizontal velocity from the horizontal projection of the body z axis.
struct TumReference {
  double roll{0}, pitch{0}, yaw_rate{0}, yaw{0}, vx{0}, vy{0}, vz{0}, x{0}, y{0}, z{1};
  void step(double u_roll, double u_pitch, double u_yaw, double u_z, double h) {
    auto clamp = [](double u, double l) { return std::max(-l, std::min(l, u)); };
    const double c1 = 0.58, c2 = 17.8, c3 = 10, c4 = 35, c5 = 10, c6 = 25, c7 = 1.4, c8 = 1.0;
    using S = std::array<double, 10>;
    auto f = [&](const S& s) {
      const double r = s[0] * kPi / 180, p = s[1] * kPi / 180, y = s[3] * kPi / 180;
      const Vector3d n(std::cos(y) * std::sin(p) * std::cos(r) + std::sin(y) * std::sin(r),
                       std::sin(y) * std::sin(p) * std::cos(r) - std::cos(y) * std::sin(r), 0.0);
      S d{};
      d[0] = c3 * (c4 * clamp(u_roll, 0.5) - s[0]);
      d[1] = c3 * (c4 * clamp(u_pitch, 0.5) - s[1]);
      d[2] = c5 * (c6 * u_yaw - s[2]);
      d[3] = s[2];
      d[4] = c1 * (c2 * n.x() - s[4]);
      d[5] = c1 * (c2 * n.y() - s[5]);
      d[6] = c7 * (c8 * u_z * (u_z < 0 ? 2 : 1) - s[6]);
      d[7] = s[4];
      d[8] = s[5];
      d[9] = s[6];
      return d;
    };
    S s{roll, pitch, yaw_rate, yaw, vx, vy, vz, x, y, z};
    auto add = [](const S& a, const S& b, double k) {
      S o;
      for (int i = 0; i < 10; ++i) o[i] = a[i] + k * b[i];
      return o;
    };
    const S k1 = f(s), k2 = f(add(s, k1, h / 2)), k3 = f(add(s, k2, h / 2)), k4 = f(add(s, k3, h));
    for (int i = 0; i < 10; ++i) s[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    roll = s[0], pitch = s[1], yaw_rate = s[2], yaw = s[3], vx = s[4], vy = s[5], vz = s[6], x = s[7], y = s[8],
    z = s[9];
  }
};

TEST(TumArdroneModel, StepResponseMatchesTheSourcesEquations) {
  const TumArdroneModelParams m;
  const double u_pitch = 0.3, u_roll = -0.2, u_yaw = 0.4, u_z = 0.5;
  AttitudeCommand c;
  c.pitch = u_pitch * m.tilt_per_unit;
  c.roll = u_roll * m.tilt_per_unit;
  c.yaw_rate = u_yaw * m.yaw_rate_per_unit;
  c.vertical_speed = u_z * m.vertical_speed_per_unit;
  Vehicle v = hovering("ardrone2_tum");
  TumReference ref;
  for (int i = 0; i < 8000; ++i) {
    ASSERT_NE(v.step(c, kDt), VehicleStatus::InvalidCommand);
    for (int k = 0; k < 10; ++k) ref.step(u_roll, u_pitch, u_yaw, u_z, kDt / 10);
    if (i % 1000 == 999) {
      const VehicleState& s = v.state();
      SCOPED_TRACE("t = " + std::to_string(s.time));
      EXPECT_NEAR(s.roll, ref.roll * kPi / 180, 1e-9);
      EXPECT_NEAR(s.pitch, ref.pitch * kPi / 180, 1e-9);
      EXPECT_NEAR(s.yaw_rate, ref.yaw_rate * kPi / 180, 1e-9);
      EXPECT_NEAR(s.yaw, std::remainder(ref.yaw * kPi / 180, 2 * kPi), 1e-6);
      EXPECT_NEAR(s.velocity_world.x(), ref.vx, 5e-3);
      EXPECT_NEAR(s.velocity_world.y(), ref.vy, 5e-3);
      EXPECT_NEAR(s.velocity_world.z(), ref.vz, 1e-9);
      EXPECT_NEAR(s.position_world.z(), ref.z, 1e-9);
    }
  }
}

TEST(TumArdroneModel, ClampsAsTheSourceDoes) {
  const TumArdroneModelParams m;
  AttitudeCommand c;
  c.pitch = 1.0;        // u = 1.64: clamped to 0.5 -> 17.5 deg
  c.yaw_rate = 2.0;     // u > 1: clamped to 1 -> 25 deg/s
  c.vertical_speed = -3.0;  // u < -1: clamped -> 2 m/s down
  VehicleParams p = vehicle_preset("ardrone2_tum");
  p.max_tilt = 1.2;
  p.max_yaw_rate = 3.0;
  p.max_vertical_speed = 3.0;
  Vehicle v(p);
  v.reset_hover(Vector4d(0.0, 0.0, 50.0, 0.0));
  fly(v, c, 5.0);
  EXPECT_NEAR(v.state().pitch, 17.5 * kPi / 180, 1e-9);
  EXPECT_NEAR(v.state().yaw_rate, 25.0 * kPi / 180, 1e-9);
  EXPECT_NEAR(v.state().velocity_world.z(), -2.0, 2e-3);
  AttitudeCommand up;
  up.vertical_speed = 3.0;
  fly(v, up, 10.0);
  EXPECT_NEAR(v.state().velocity_world.z(), 1.0, 1e-5);
}

TEST(TumArdroneModel, SteadySpeedIsC2TimesTheHorizontalThrustProjection) {
  const double tilt = 0.12;
  AttitudeCommand c;
  c.pitch = tilt;
  Vehicle v = hovering("ardrone2_tum");
  fly(v, c, 20.0);
  EXPECT_NEAR(v.state().velocity_world.x(), 17.8 * std::sin(tilt), 1e-3);
  EXPECT_NEAR(v.state().thrust, 0.380 * 9.81 / std::cos(tilt), 1e-6);
}

TEST(VehicleModels, PresetsSelectTheModelAndNameTheKnownOnes) {
  EXPECT_EQ(vehicle_preset("ardrone2").model, VehicleModel::RigidBody);
  EXPECT_EQ(vehicle_preset("ardrone2_identified").model, VehicleModel::Identified);
  EXPECT_EQ(vehicle_preset("ardrone2_tum").model, VehicleModel::TumArdrone);
  try {
    (void)vehicle_preset("bebop");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ardrone2_identified"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)power_preset("ardrone2_identified"));
  EXPECT_NO_THROW((void)power_preset("ardrone2_tum"));
}

TEST(VehicleModels, InvalidCoefficientsNameTheField) {
  VehicleParams p = vehicle_preset("ardrone2_identified");
  p.identified.kv[1] = -0.1;
  try {
    Vehicle v(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("IdentifiedModelParams.kv[1]"), std::string::npos) << e.what();
  }
  VehicleParams q = vehicle_preset("ardrone2_tum");
  q.tum_ardrone.drag = 0.0;
  try {
    Vehicle v(q);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("TumArdroneModelParams.drag"), std::string::npos) << e.what();
  }
}

TEST(VehicleModels, RejectNonFiniteCommandsAndRestOnTheGround) {
  for (const char* preset : {"ardrone2_identified", "ardrone2_tum"}) {
    Vehicle v = hovering(preset);
    AttitudeCommand bad;
    bad.yaw_rate = std::nan("");
    EXPECT_EQ(v.step(bad, kDt), VehicleStatus::InvalidCommand) << preset;
    EXPECT_EQ(v.state().time, 0.0);
    AttitudeCommand down;
    down.vertical_speed = -1.0;
    fly(v, down, 10.0);
    EXPECT_TRUE(v.state().on_ground) << preset;
    EXPECT_EQ(v.state().position_world.z(), 0.0);
  }
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(VehicleModels, StepAllocatesNothing) {
  for (const char* preset : {"ardrone2_identified", "ardrone2_tum"}) {
    Vehicle v = hovering(preset);
    AttitudeCommand c;
    c.pitch = 0.1;
    c.roll = -0.05;
    c.vertical_speed = 0.2;
    c.yaw_rate = 0.3;
    const std::size_t before = test::allocation_count();
    Eigen::internal::set_is_malloc_allowed(false);
    for (int i = 0; i < 5000; ++i) (void)v.step(c, kDt);
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(test::allocation_count(), before) << preset;
    EXPECT_TRUE(v.state().position_world.allFinite());
  }
}
#endif


TEST(IncrementalSinCos, FollowsStdSinAndCosOverALongWalkOfSmallSteps) {
  IncrementalSinCos sc;
  sc.set(0.3);
  double a = 0.3;
  double worst = 0.0;
  for (int i = 0; i < 100000; ++i) {
    a += 4e-3 * std::sin(1e-3 * i) + ((i % 977) == 0 ? 0.02 : 0.0);  // small steps and the odd jump
    sc.update(a);
    worst = std::max({worst, std::abs(sc.s - std::sin(a)), std::abs(sc.c - std::cos(a))});
  }
  EXPECT_LT(worst, 1e-14);
}

TEST(IdentifiedModel, VehicleRollAndPitchReadLaterAreTheStepsOwn) {
  // The Vehicle computes the identified model's roll and pitch only when state() is read; they are those the
  // free step function gives with its attitude.
  const VehicleParams p = vehicle_preset("ardrone2_identified");
  Vehicle v(p);
  v.reset_hover(Vector4d(0.0, 0.0, 1.0, 0.4));
  VehicleState s = v.state();
  ModelStepCache cache;
  const AttitudeCommand c{0.05, 0.1, 0.2, 0.3};
  for (int i = 0; i < 500; ++i) {
    ASSERT_NE(v.step(c, kDt), VehicleStatus::InvalidCommand);
    (void)identified_model_step(p, c, kDt, s, cache);
    if (i % 7 == 0) {
      EXPECT_NEAR(v.state().roll, s.roll, 1e-14);
      EXPECT_NEAR(v.state().pitch, s.pitch, 1e-14);
    }
  }
  EXPECT_NE(v.motion_state().roll, 0.0);  // read above: current
  ASSERT_NE(v.step(c, kDt), VehicleStatus::InvalidCommand);
  (void)identified_model_step(p, c, kDt, s, cache);
  EXPECT_NEAR(v.state().pitch, s.pitch, 1e-14);
  EXPECT_EQ(v.state().position_world, s.position_world);
}

}  // namespace
}  // namespace quadpath
