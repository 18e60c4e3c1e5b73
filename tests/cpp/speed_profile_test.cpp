#include "quadpath/speed_profile.hpp"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

#include "test_util.hpp"

using namespace quadpath;
using Rows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

namespace {
constexpr double kTol = 1e-12;
}

TEST(SpeedProfile, MatchesEquation22ByHand) {
  // V_d = 2 / (1 + 2 tanh(0.8 * 0.25)) for a curvature of 0.25 1/m.
  EXPECT_NEAR(speed_from_curvature(0.25, 2.0, 2.0, 0.8), 2.0 / (1.0 + 2.0 * std::tanh(0.2)), kTol);
  EXPECT_NEAR(speed_from_curvature(-0.25, 2.0, 2.0, 0.8), speed_from_curvature(0.25, 2.0, 2.0, 0.8), kTol);
  EXPECT_NEAR(speed_from_curvature(0.0, 3.0, 2.0, 0.8), 3.0, kTol);
}

TEST(SpeedProfile, StaysWithinTheBoundsOfEquation23) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> g(-1e3, 1e3), v(0.1, 10.0), k(0.0, 5.0);
  for (int i = 0; i < quadpath::test::property_cases(); ++i) {
    const double vmax = v(rng), ksc = k(rng), kc = k(rng);
    const double vd = speed_from_curvature(g(rng), vmax, ksc, kc);
    EXPECT_GE(vd, vmax / (1.0 + ksc) - 1e-12);
    EXPECT_LE(vd, vmax + 1e-12);
  }
}

TEST(SpeedProfile, SlowsDownInCurvesAndSpeedsUpOnStraights) {
  const Path p = quadpath::test::paper_ellipse();
  const SpeedProfile sp(p, SpeedProfileParams{});
  Eigen::Index imin = 0, imax = 0;
  sp.table().minCoeff(&imin);
  sp.table().maxCoeff(&imax);
  // Slowest at the ends of the major axis (highest curvature), fastest at the minor axis.
  EXPECT_NEAR(std::abs(p.point(static_cast<int>(imin)).x()), 8.0, 0.05);
  EXPECT_NEAR(std::abs(p.point(static_cast<int>(imax)).y()), 4.0, 0.05);
  EXPECT_GE(sp.table().minCoeff(), sp.min_speed());
  EXPECT_LE(sp.table().maxCoeff(), sp.max_speed());
}

TEST(SpeedProfile, SlowsDownBeforeACornerWhenLookingAhead) {
  Rows pts(3, 3);
  pts << 0, 0, 0, 10, 0, 0, 10, 10, 0;
  const Path p(pts, PathOptions{0.1, false});
  const int corner = 100;
  ASSERT_TRUE(p.point(corner).isApprox(Vector3d(10, 0, 0)));
  const SpeedProfile now(p, SpeedProfileParams{SpeedMode::Curvature, 2.0, 2.0, 0.8, 0});
  const SpeedProfile ahead(p, SpeedProfileParams{SpeedMode::Curvature, 2.0, 2.0, 0.8, 10});
  EXPECT_NEAR(now.at_index(corner - 10), 2.0, kTol);
  EXPECT_NEAR(ahead.at_index(corner - 10), now.at_index(corner), kTol);
  EXPECT_LT(ahead.at_index(corner - 10), 1.0);
}

TEST(SpeedProfile, ConstantModeIsFlat) {
  const SpeedProfile sp(quadpath::test::paper_ellipse(), SpeedProfileParams{SpeedMode::Constant, 1.5, 2.0, 0.8, 0});
  EXPECT_NEAR(sp.table().minCoeff(), 1.5, kTol);
  EXPECT_NEAR(sp.table().maxCoeff(), 1.5, kTol);
  EXPECT_NEAR(sp.min_speed(), 1.5, kTol);
}

TEST(SpeedProfile, InterpolatesAlongASegment) {
  const Path p = quadpath::test::paper_ellipse();
  const SpeedProfile sp(p, SpeedProfileParams{});
  PathPoint q = p.point_at(10.0);
  const double a = sp.at_index(q.index), b = sp.at_index(q.index + 1);
  EXPECT_NEAR(sp.at(q), a + q.fraction * (b - a), kTol);
}

TEST(SpeedProfile, RejectsBadParametersNamingTheField) {
  const Path p = quadpath::test::paper_ellipse();
  auto msg = [&](SpeedProfileParams prm) {
    try {
      SpeedProfile sp(p, prm);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(msg({SpeedMode::Curvature, 0.0, 2.0, 0.8, 0}).find("vmax"), std::string::npos);
  EXPECT_NE(msg({SpeedMode::Curvature, 2.0, -1.0, 0.8, 0}).find("ksc"), std::string::npos);
  EXPECT_NE(msg({SpeedMode::Curvature, 2.0, 2.0, std::nan(""), 0}).find("kc"), std::string::npos);
  EXPECT_NE(msg({SpeedMode::Curvature, 2.0, 2.0, 0.8, -3}).find("lookahead_points"), std::string::npos);
}

TEST(SpeedProfile, TheLookaheadWindowSlowsBeforeACornerAndUntilItIsPassed) {
  // A rounded 40 deg corner: an arc of about 0.24 m, shorter than the 20-point (1 m) look-ahead.
  const double t = 40.0 * 3.14159265358979323846 / 180.0;
  Rows pts(3, 3);
  pts << 0, 0, 0, 10, 0, 0, 10 + 10 * std::cos(t), 10 * std::sin(t), 0;
  PathOptions o;
  o.corner_tolerance = 0.01;
  const Path p(pts, o);
  ASSERT_EQ(p.corners()[0].kind, CornerKind::Arc);
  const SpeedProfileParams now{SpeedMode::Curvature, 2.0, 2.0, 0.8, 0};
  const SpeedProfileParams shifted{SpeedMode::Curvature, 2.0, 2.0, 0.8, 20};
  const SpeedProfileParams window{SpeedMode::Curvature, 2.0, 2.0, 0.8, 20, true};
  const SpeedProfile a(p, now), b(p, shifted), w(p, window);
  const int mid = p.point_at(p.corners()[0].s).index;
  const double slow = a.at_index(mid);
  ASSERT_LT(slow, 1.5);
  // The window is slow from 20 points before the arc's middle through it; the paper's shift is already fast
  // again at the arc (it looked 1 m past it).
  for (int i = mid - 20; i <= mid; ++i) EXPECT_LE(w.at_index(i), slow + 1e-12) << i;
  EXPECT_GT(b.at_index(mid), 1.9);
  EXPECT_NEAR(b.at_index(mid - 20), slow, 1e-12);
  // Window or not, eq. (23) holds.
  EXPECT_GE(w.table().minCoeff(), w.min_speed() - 1e-12);
  EXPECT_LE(w.table().maxCoeff(), w.max_speed() + 1e-12);
}

TEST(SpeedProfile, ThePathsSpeedLimitsCapTheTable) {
  Rows pts(3, 3);
  pts << 0, 0, 0, 10, 0, 0, 20, 0, 0;  // straight: eq. (22) gives V_max everywhere
  const Path p(pts, PathOptions{}, {}, {0.5, 3.0, 3.0});
  const SpeedProfile sp(p, SpeedProfileParams{SpeedMode::Constant, 2.0, 0.0, 0.0, 0});
  EXPECT_EQ(sp.at_index(0), 0.5);
  EXPECT_EQ(sp.at_index(p.size() - 1), 2.0);
  EXPECT_EQ(sp.at_index(p.point_at(5.0).index), 0.5);
  EXPECT_EQ(sp.at_index(p.point_at(15.0).index), 2.0);
}

TEST(SpeedProfile, ParamsValidateWithoutAPath) {
  EXPECT_NO_THROW(SpeedProfileParams{}.validate());
  try {
    SpeedProfileParams{SpeedMode::Curvature, 2.0, 2.0, -0.1, 0}.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("SpeedProfileParams.kc"), std::string::npos);
  }
}
