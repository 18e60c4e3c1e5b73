#include "quadpath/models/power.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kTol = 1e-9;

TEST(PowerModel, Ardrone2HoversAtAbout55Watts) {
  // models.md section 3: 50-57 W in hover, suggested default 55 W.
  const PowerModel m(power_preset("ardrone2"));
  const double p = m.hover_power(vehicle_preset("ardrone2"));
  EXPECT_NEAR(p, 55.0, 1.0);
}

TEST(PowerModel, HoverInducedVelocityIsMomentumTheory) {
  const PowerModel m;
  const double thrust = 3.7278;
  const PowerBreakdown b = m.evaluate(thrust, 0.0, 0.0);
  EXPECT_NEAR(b.induced_velocity, std::sqrt(thrust / (2.0 * 1.225 * m.disk_area())), kTol);
  EXPECT_NEAR(b.induced, 1.15 * std::pow(thrust, 1.5) / std::sqrt(2.0 * 1.225 * m.disk_area()), 1e-8);
  EXPECT_DOUBLE_EQ(b.parasitic, 0.0);
}

TEST(PowerModel, ForwardFlightInducedVelocitySolvesStolaroffsEquation) {
  const PowerModel m;
  const double rho_a2 = 2.0 * 1.225 * m.disk_area();
  for (double thrust : {2.0, 3.8, 6.0}) {
    for (double va : {-1.0, 0.0, 0.3, 2.0}) {
      for (double ve : {0.0, 1.0, 3.5, 8.0}) {
        const double vi = m.evaluate(thrust, va, ve).induced_velocity;
        const double rhs = thrust / (rho_a2 * std::sqrt(ve * ve + (va + vi) * (va + vi)));
        EXPECT_NEAR(vi, rhs, 1e-8) << thrust << " " << va << " " << ve;
      }
    }
  }
}

TEST(PowerModel, InducedPowerFallsWithEdgewiseSpeed) {
  const PowerModel m;
  double prev = m.evaluate(3.8, 0.0, 0.0).induced;
  for (double ve = 0.5; ve < 6.0; ve += 0.5) {
    const double p = m.evaluate(3.8, 0.0, ve).induced;
    EXPECT_LT(p, prev);
    prev = p;
  }
}

TEST(PowerModel, ClimbAndMoreThrustCostMorePower) {
  const PowerModel m;
  EXPECT_GT(m.evaluate(3.8, 1.0, 0.0).electrical, m.evaluate(3.8, 0.0, 0.0).electrical);
  EXPECT_GT(m.evaluate(4.5, 0.0, 0.0).electrical, m.evaluate(3.8, 0.0, 0.0).electrical);
  EXPECT_LT(m.evaluate(3.8, -0.5, 0.0).electrical, m.evaluate(3.8, 0.0, 0.0).electrical);
}

TEST(PowerModel, LevelFlightNearHoverAtThePapersSpeeds) {
  // models.md section 3: at 1.4-3.6 m/s power stays within a few % of hover for the AR.Drone.
  const PowerModel m;
  const VehicleParams v = vehicle_preset("ardrone2");
  const double hover = m.hover_power(v);
  for (double speed : {1.38, 2.63, 3.57}) {
    const double p = m.level_flight_power(v, speed);
    EXPECT_NEAR(p / hover, 1.0, 0.06) << speed;
  }
  // And the parasitic term makes fast flight expensive eventually.
  EXPECT_GT(m.level_flight_power(v, 12.0), 1.2 * hover);
}

TEST(PowerModel, VectorFormMatchesTheTrimForm) {
  const PowerModel m;
  const VehicleParams v;
  const double speed = 2.5;
  const LevelFlightTrim trim = level_flight_trim(v, speed);
  EXPECT_NEAR(trim.thrust * std::cos(trim.tilt), v.mass * v.gravity, kTol);
  const Vector3d n(std::sin(trim.tilt), 0.0, std::cos(trim.tilt));  // tilted toward +x
  const double p = m.electrical_power(trim.thrust, n, Vector3d(speed, 0.0, 0.0));
  EXPECT_NEAR(p, m.level_flight_power(v, speed), 1e-9);
  EXPECT_NEAR(m.level_flight_power_at_tilt(v, speed, trim.tilt), p, 1e-9);
}

TEST(PowerModel, NonFiniteOrNegativeThrustGivesNaN) {
  const PowerModel m;
  EXPECT_TRUE(std::isnan(m.evaluate(-1.0, 0.0, 0.0).electrical));
  EXPECT_TRUE(std::isnan(m.evaluate(std::numeric_limits<double>::infinity(), 0.0, 0.0).electrical));
  EXPECT_TRUE(std::isnan(m.evaluate(3.0, std::numeric_limits<double>::quiet_NaN(), 0.0).electrical));
  EXPECT_NEAR(m.evaluate(0.0, 0.0, 0.0).electrical,
              m.params().profile_power_hover / (0.6 * 0.9) + m.params().avionics_power, kTol);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(PowerModel, EvaluateAllocatesNothing) {
  const PowerModel m;
  double sum = 0.0, vi = -1.0;
  const std::size_t before = test::allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 5000; ++i) {
    const double speed = 0.001 * i;
    const PowerBreakdown b = m.evaluate(3.8, Vector3d(0.05, 0.0, 1.0).normalized(), Vector3d(speed, 0.0, 0.0), vi);
    vi = b.induced_velocity;
    sum += b.electrical;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(test::allocation_count(), before);
  EXPECT_TRUE(std::isfinite(sum));
}
#endif

TEST(PowerModel, PathFlightTrimIsTheLevelTrimWhenSteadyAndTiltsForAcceleration) {
  const PowerModel model;
  for (const char* name : {"ardrone2", "ardrone2_identified", "ardrone2_tum"}) {
    const VehicleParams v = vehicle_preset(name);
    for (double speed : {0.0, 0.5, 1.5, 3.0}) {
      const LevelFlightTrim level = level_flight_trim(v, speed);
      const PathFlightTrim t = path_flight_trim(v, speed, 0.0, 0.0);
      EXPECT_NEAR(t.tilt, level.tilt, kTol) << name << " " << speed;
      EXPECT_NEAR(t.thrust, level.thrust, kTol);
      EXPECT_NEAR(t.axial_airspeed, speed * std::sin(level.tilt), kTol);
      EXPECT_NEAR(t.edgewise_airspeed, speed * std::cos(level.tilt), kTol);
      EXPECT_NEAR(model.path_flight_power(v, speed, 0.0, 0.0), model.level_flight_power(v, speed), 1e-9);
    }
    // A turn: the thrust also carries m v^2 kappa sideways, T = m sqrt((g)^2 + a_n^2 + (D/m)^2).
    const double an = 1.5, speed = 2.0;
    const PathFlightTrim turn = path_flight_trim(v, speed, 0.0, an);
    const double d = horizontal_drag(v, speed);
    EXPECT_NEAR(turn.thrust, std::sqrt(std::pow(v.mass * v.gravity, 2) + std::pow(v.mass * an, 2) + d * d), kTol);
    EXPECT_GT(model.path_flight_power(v, speed, 0.0, an), model.path_flight_power(v, speed, 0.0, 0.0));
    // Accelerating tilts forward more than braking; a climb at constant speed costs more than level flight.
    EXPECT_GT(path_flight_trim(v, speed, 1.0, 0.0).tilt, path_flight_trim(v, speed, -1.0, 0.0).tilt);
    EXPECT_GT(model.path_flight_power(v, 1.0, 0.0, 0.0, 0.5), model.path_flight_power(v, 1.0, 0.0, 0.0, 0.0));
  }
}

TEST(PowerModel, InvalidParametersNameTheField) {
  PowerParams p;
  p.motor_efficiency = 1.5;
  try {
    PowerModel m(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("motor_efficiency"), std::string::npos) << e.what();
  }
  PowerParams q;
  q.rotor_radius = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(PowerModel{q}, std::invalid_argument);
  EXPECT_THROW((void)power_preset("nope"), std::invalid_argument);
}


TEST(PowerModel, WarmStartedSolveAgreesWithTheColdOne) {
  // The simulator passes the previous step's v_i: one Halley step is accepted when short, else the safeguarded
  // Newton solve runs. Either way v_i solves v sqrt(ve^2 + (va + v)^2) = T / (2 rho A) to the cold solve's
  // residual (1e-10 relative), and the two agree far inside the simulator's stated tolerance (1e-9).
  const PowerModel m;
  const double k = 1.0 / (2.0 * 1.225 * m.disk_area());
  for (double thrust : {0.5, 3.7, 6.0}) {
    for (double va : {-2.0, -0.3, 0.0, 0.4, 1.5}) {
      for (double ve : {0.0, 0.8, 3.0, 8.0}) {
        const double cold = m.evaluate(thrust, va, ve).induced_velocity;
        for (double rel : {1e-6, 1e-4, 1e-2, 0.3}) {
          const double v = m.evaluate(thrust, va, ve, cold * (1.0 + rel)).induced_velocity;
          const double residual = v * std::sqrt(ve * ve + (va + v) * (va + v)) - thrust * k;
          EXPECT_LE(std::abs(residual), 1.01e-10 * thrust * k) << thrust << " " << va << " " << ve << " " << rel;
          EXPECT_NEAR(v, cold, 1e-10 * cold) << thrust << " " << va << " " << ve << " " << rel;
        }
      }
    }
  }
}

}  // namespace
}  // namespace quadpath
