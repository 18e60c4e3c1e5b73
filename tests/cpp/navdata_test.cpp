#include "quadpath/models/navdata.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#if __has_include("alloc_counter.hpp")
#include "alloc_counter.hpp"
#define QUADPATH_HAVE_ALLOC_COUNTER 1
#endif

namespace quadpath {
namespace {

constexpr double kDt = 1e-3;
constexpr double kPi = 3.14159265358979323846;

VehicleState moving(double t, double vx, double vy, double yaw = 0.0) {
  VehicleState s;
  s.time = t;
  s.position_world = Vector3d(vx * t, vy * t, 1.0);
  s.velocity_world = Vector3d(vx, vy, 0.0);
  s.yaw = yaw;
  return s;
}

bool on_grid(double value, double step) {
  const double k = value / step;
  return std::abs(k - std::round(k)) < 1e-6;
}

TEST(NavdataSensor, QuantisesToTheNavdataUnits) {
  NavdataParams p;
  p.velocity_noise_std = 0.037;
  p.altitude_noise_std = 0.004;
  p.yaw_noise_std = 0.003;
  NavdataSensor n(p);
  n.reset(moving(0.0, 1.2345678, -0.3210987, 0.4321));
  int checked = 0;
  for (int i = 1; i <= 2000; ++i) {
    VehicleState s = moving(i * kDt, 1.2345678, -0.3210987, 0.4321);
    s.position_world.z() = 1.23456789;
    if (n.update(s) == 0) continue;
    const NavdataSample& m = n.latest();
    EXPECT_TRUE(on_grid(m.velocity_body.x(), 0.001)) << m.velocity_body.x();  // mm/s
    EXPECT_TRUE(on_grid(m.velocity_body.y(), 0.001)) << m.velocity_body.y();
    EXPECT_TRUE(on_grid(m.velocity_body.z(), 0.001)) << m.velocity_body.z();
    EXPECT_TRUE(on_grid(m.altitude, 0.001)) << m.altitude;                     // mm
    EXPECT_TRUE(on_grid(m.yaw, 1e-3 * kPi / 180.0)) << m.yaw;                 // millidegrees
    ++checked;
  }
  EXPECT_GT(checked, 150);
}

TEST(NavdataSensor, DeliversAtItsRateAfterItsLatency) {
  NavdataParams p;  // 100 Hz, 40 ms
  NavdataSensor n(p);
  n.reset(moving(0.0, 0.0, 0.0));
  EXPECT_EQ(n.latest().sequence, 0);  // a sample of the start is there at once
  std::vector<double> arrivals;
  double step_seen = -1.0;
  for (int i = 1; i <= 1000; ++i) {
    const double t = i * kDt;
    const double vx = t >= 0.5 ? 1.0 : 0.0;  // a velocity step at 0.5 s
    if (n.update(moving(t, vx, 0.0)) > 0) {
      arrivals.push_back(t);
      EXPECT_NEAR(n.latest().arrival - n.latest().time, 0.04, 1e-9);
      if (step_seen < 0.0 && n.latest().velocity_body.x() > 0.5) step_seen = t;
    }
  }
  ASSERT_GT(arrivals.size(), 90u);
  for (std::size_t k = 1; k < arrivals.size(); ++k) EXPECT_NEAR(arrivals[k] - arrivals[k - 1], 0.01, 1.5e-3);
  EXPECT_NEAR(arrivals.front(), 0.05, 1e-9);  // sample 1 taken at 10 ms, delivered 40 ms later
  EXPECT_NEAR(step_seen, 0.54, 1e-9);        // taken at 0.50 s, delivered at 0.54 s
}

TEST(NavdataSensor, NoiseAndBiasHaveTheirStatedSpread) {
  NavdataParams p;
  p.velocity_noise_std = 0.05;
  p.velocity_resolution = 0.0;
  p.velocity_bias_std = 0.02;
  p.seed = 7;
  NavdataSensor n(p);
  n.reset(moving(0.0, 0.0, 0.0));
  double sum = 0.0, sum_sq = 0.0;
  int count = 0;
  for (int i = 1; i <= 200000; ++i) {
    if (n.update(moving(i * kDt, 0.0, 0.0)) == 0) continue;
    const double e = n.latest().velocity_body.x() - n.velocity_bias().x();
    sum += e;
    sum_sq += e * e;
    ++count;
  }
  const double mean = sum / count;
  EXPECT_NEAR(mean, 0.0, 3e-3);
  EXPECT_NEAR(std::sqrt(sum_sq / count - mean * mean), 0.05, 1e-3);
  // The per-flight bias over many flights: mean 0, spread velocity_bias_std.
  double bs = 0.0, bss = 0.0;
  const int flights = 4000;
  for (int k = 0; k < flights; ++k) {
    NavdataParams q = p;
    q.seed = 1000 + k;
    NavdataSensor f(q);
    bs += f.velocity_bias().y();
    bss += f.velocity_bias().y() * f.velocity_bias().y();
  }
  EXPECT_NEAR(bs / flights, 0.0, 1.5e-3);
  EXPECT_NEAR(std::sqrt(bss / flights), 0.02, 1e-3);
}

TEST(NavdataSensor, IsReproducibleAndRedrawsTheSameFlightOnReset) {
  NavdataParams p;
  p.velocity_noise_std = 0.03;
  p.velocity_bias_std = 0.01;
  p.yaw_drift_std = 1e-3;
  p.seed = 99;
  NavdataSensor a(p), b(p);
  const double bias = a.velocity_bias().x(), drift = a.yaw_drift();
  EXPECT_NE(bias, 0.0);
  for (int i = 1; i <= 500; ++i) {
    (void)a.update(moving(i * kDt, 1.0, 0.0));
    (void)b.update(moving(i * kDt, 1.0, 0.0));
    ASSERT_EQ(a.latest().velocity_body.x(), b.latest().velocity_body.x());
  }
  a.reset(moving(0.0, 0.0, 0.0));
  EXPECT_EQ(a.velocity_bias().x(), bias);
  EXPECT_EQ(a.yaw_drift(), drift);
}

TEST(NavdataSensor, YawCarriesOffsetAndDrift) {
  NavdataParams p;
  p.yaw_offset_std = 0.05;
  p.yaw_drift_std = 0.01;
  p.yaw_resolution = 0.0;
  p.seed = 3;
  NavdataSensor n(p);
  n.reset(moving(0.0, 0.0, 0.0, 0.2));
  for (int i = 1; i <= 10000; ++i) (void)n.update(moving(i * kDt, 0.0, 0.0, 0.2));
  const NavdataSample& s = n.latest();
  EXPECT_NEAR(s.yaw, 0.2 + n.yaw_offset() + n.yaw_drift() * s.time, 1e-12);
  EXPECT_NE(n.yaw_offset(), 0.0);
}

TEST(NavdataSensor, VelocitiesAreInTheYawFrame) {
  NavdataParams p;
  NavdataSensor n(p);
  n.reset(moving(0.0, 0.0, 1.0, kPi / 2.0));  // flying +y with the nose along +y
  EXPECT_NEAR(n.latest().velocity_body.x(), 1.0, 1e-12);
  EXPECT_NEAR(n.latest().velocity_body.y(), 0.0, 1e-12);
}

#ifdef QUADPATH_HAVE_ALLOC_COUNTER
TEST(NavdataSensor, UpdateAllocatesNothing) {
  NavdataParams p;
  p.velocity_noise_std = 0.03;
  p.latency = 0.2;
  NavdataSensor n(p);
  n.reset(moving(0.0, 1.0, 0.0));
  const std::size_t before = test::allocation_count();
  for (int i = 1; i <= 5000; ++i) (void)n.update(moving(i * kDt, 1.0, 0.0));
  EXPECT_EQ(test::allocation_count(), before);
}
#endif

TEST(NavdataSensor, InvalidParametersNameTheField) {
  NavdataParams p;
  p.rate = 0.0;
  try {
    NavdataSensor n(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("NavdataParams.rate"), std::string::npos) << e.what();
  }
  NavdataParams q;
  q.velocity_noise_std = -1.0;
  EXPECT_THROW(NavdataSensor{q}, std::invalid_argument);
  NavdataParams r;
  r.latency = std::nan("");
  EXPECT_THROW(NavdataSensor{r}, std::invalid_argument);
}

}  // namespace
}  // namespace quadpath
