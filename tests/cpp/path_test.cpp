#include "quadpath/path.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "test_util.hpp"

using namespace quadpath;
using quadpath::test::kPi;
using Rows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

namespace {
constexpr double kTol = 1e-9;

Rows rows(std::initializer_list<std::initializer_list<double>> pts) {
  Rows m(static_cast<Eigen::Index>(pts.size()), 3);
  Eigen::Index i = 0;
  for (const auto& p : pts) {
    Eigen::Index j = 0;
    for (double v : p) m(i, j++) = v;
    ++i;
  }
  return m;
}

std::string error_of(const Rows& pts, PathOptions opt = {}, std::vector<double> yaw = {}) {
  try {
    Path p(pts, opt, yaw);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Path, ResamplesAPolylineToEquidistantPoints) {
  const Path p(rows({{0, 0, 0}, {3, 0, 0}, {3, 4, 0}}), PathOptions{0.3, false});
  EXPECT_NEAR(p.length(), 7.0, kTol);
  EXPECT_LE(p.spacing(), 0.3);
  EXPECT_NEAR(p.length() / p.spacing(), std::round(p.length() / p.spacing()), 1e-9);
  EXPECT_EQ(p.size(), p.segments() + 1);
  // Along-path spacing is exact; chords are equal except across the corner.
  for (int i = 0; i + 1 < p.size(); ++i) EXPECT_LE((p.point(i + 1) - p.point(i)).norm(), p.spacing() + kTol);
  EXPECT_TRUE(p.point(0).isApprox(Vector3d(0, 0, 0)));
  EXPECT_TRUE(p.point(p.size() - 1).isApprox(Vector3d(3, 4, 0)));
}

TEST(Path, ClosedPathIncludesTheClosingSegmentAndWraps) {
  const Path p(rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}), PathOptions{0.25, true});
  EXPECT_NEAR(p.length(), 4.0, kTol);
  EXPECT_EQ(p.size(), 16);
  EXPECT_EQ(p.segments(), 16);
  EXPECT_EQ(p.wrap_index(16), 0);
  EXPECT_EQ(p.wrap_index(-1), 15);
  // Nearest to a point beside the closing segment (0,1)->(0,0).
  const PathPoint c = p.closest_point(Vector3d(-0.5, 0.5, 0));
  EXPECT_NEAR(c.point.x(), 0.0, kTol);
  EXPECT_NEAR(c.point.y(), 0.5, kTol);
  EXPECT_NEAR(c.s, 3.5, kTol);
  EXPECT_NEAR(c.theta_r, -kPi / 2, kTol);
}

TEST(Path, ARepeatedFirstPointClosesTheLoopWithoutADuplicate) {
  const Path p(rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 0, 0}}), PathOptions{0.1, true});
  EXPECT_NEAR(p.length(), 2.0 + std::sqrt(2.0), kTol);
}

TEST(Path, ClosestPointIsProjectedOntoTheSegmentNotTheNearestVertex) {
  const Path p(rows({{0, 0, 0}, {10, 0, 0}}), PathOptions{5.0, false});
  ASSERT_EQ(p.size(), 3);
  const PathPoint c = p.closest_point(Vector3d(2.5, 1.0, 0.0));
  EXPECT_NEAR(c.point.x(), 2.5, kTol);
  EXPECT_NEAR(c.point.y(), 0.0, kTol);
  EXPECT_NEAR(c.s, 2.5, kTol);
  EXPECT_EQ(c.index, 0);
  EXPECT_NEAR(c.fraction, 0.5, kTol);
  EXPECT_NEAR(c.distance, 1.0, kTol);
  // Beyond the end: clamped to the end point.
  const PathPoint e = p.closest_point(Vector3d(12.0, 0.0, 0.0));
  EXPECT_NEAR(e.s, 10.0, kTol);
  EXPECT_NEAR(e.distance, 2.0, kTol);
}

TEST(Path, TangentAnglesAreThoseOfEquationThree) {
  const Path p(rows({{0, 0, 0}, {1, 1, 1}}), PathOptions{0.1, false});
  const PathPoint c = p.closest_point(Vector3d(0.5, 0.5, 0.5));
  EXPECT_NEAR(c.theta_r, kPi / 4, kTol);
  EXPECT_NEAR(c.phi_r, std::atan(1.0 / std::sqrt(2.0)), kTol);
  const Path down(rows({{0, 0, 0}, {-1, 0, -1}}), PathOptions{0.1, false});
  const PathPoint d = down.closest_point(Vector3d(-0.5, 0, -0.5));
  EXPECT_NEAR(std::abs(d.theta_r), kPi, kTol);
  EXPECT_NEAR(d.phi_r, -kPi / 4, kTol);
}

TEST(Path, RejectsDegenerateInputNamingTheProblem) {
  EXPECT_NE(error_of(rows({{0, 0, 0}})).find("at least 2"), std::string::npos);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, nan, 0}})).find("row 1 is not finite"), std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}, {1, 0, 0}, {2, 0, 0}})).find("duplicates"), std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {0, 0, 0}})).find("duplicates"), std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}}), PathOptions{0.0, false}).find("spacing"), std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}}), PathOptions{nan, false}).find("spacing"), std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}}), PathOptions{0.1, true}).find("closed path needs at least 3"),
            std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}}), {}, {0.0}).find("yaw"), std::string::npos);
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}}), {}, {0.0, nan}).find("yaw"), std::string::npos);
}

TEST(Path, PerPointYawIsInterpolatedTheShortWayRound) {
  const Path p(rows({{0, 0, 0}, {1, 0, 0}}), PathOptions{0.5, false}, {kPi - 0.1, -kPi + 0.1});
  ASSERT_TRUE(p.has_yaw());
  const PathPoint c = p.closest_point(Vector3d(0.5, 0.0, 0.0));
  EXPECT_NEAR(std::abs(c.psi_r), kPi, 1e-9);
}

TEST(Path, CurvatureOfARightAngleIsHalfPiOverSpacing) {
  // Section IV-A: gamma = atan2(|v1 x v2|, <v1, v2>) = pi/2 at the corner, Gamma = gamma / Delta_l.
  Eigen::Matrix3Xd pts(3, 3);
  pts << 0, 1, 1, 0, 0, 1, 0, 0, 0;
  const Eigen::VectorXd g = path_curvature(pts, 1.0, false);
  EXPECT_NEAR(g[1], kPi / 2, kTol);
  // A reversal (gamma = pi) stays finite and correct: the reason for atan2 in Section IV-A.
  pts << 0, 1, 0, 0, 0, 0, 0, 0, 0;
  EXPECT_NEAR(path_curvature(pts, 1.0, false)[1], kPi, kTol);
}

TEST(Path, CurvatureOfACircleIsTheInverseRadius) {
  const double r = 4.0;
  const Path p = Path::from_sampler([&](double t) { return Vector3d(r * std::cos(t), r * std::sin(t), 0.0); }, 0.0,
                                    2 * kPi, 4000, PathOptions{0.02, true});
  for (int i = 0; i < p.size(); i += 97) EXPECT_NEAR(p.curvature()[i], 1.0 / r, 1e-3);
}

TEST(Path, CurvatureOfTheHyperellipsePeaksAtItsCorners) {
  const Path p = quadpath::test::paper_hyperellipse();
  Eigen::Index imax = 0;
  const double gmax = p.curvature().maxCoeff(&imax);
  // Analytic maximum of |x|^4 + |y|^4 = 6^4 at the diagonal: 384 / (128 sqrt(2) t), t = 6 / 2^(1/4).
  const double t = 6.0 / std::pow(2.0, 0.25);
  EXPECT_NEAR(gmax, 384.0 / (128.0 * std::sqrt(2.0) * t), 0.01);
  const Vector3d corner = p.point(static_cast<int>(imax));
  EXPECT_NEAR(std::abs(corner.x()), std::abs(corner.y()), 0.05);
}

TEST(Path, WindowedSearchMatchesGlobalSearchNearThePath) {
  const Path p = quadpath::test::paper_ellipse();
  ProgressTracker tracker(p, 1.0, 2.0, 1.0);
  bool re = false;
  for (double s = 0.0; s < 3 * p.length(); s += 0.07) {
    const PathPoint on = p.point_at(s);
    const Vector3d q = on.point + 0.2 * Vector3d(-on.tangent.y(), on.tangent.x(), 0.1);
    const PathPoint w = tracker.locate(p, q, re);
    const PathPoint g = p.closest_point(q);
    EXPECT_NEAR(w.distance, g.distance, 1e-9);
  }
}

TEST(Path, TrackerDoesNotJumpToTheOtherBranchAtACrossing) {
  const Path p = quadpath::test::figure_eight();
  ProgressTracker tracker(p, 1.0, 2.0, 1.0);
  bool re = false;
  double prev = tracker.locate(p, p.point_at(0.0).point, re).s;
  int crossings = 0;
  for (double s = 0.05; s < 2 * p.length(); s += 0.05) {
    const Vector3d q = p.point_at(s).point;
    if (q.head<2>().norm() < 0.05) ++crossings;
    const PathPoint w = tracker.locate(p, q, re);
    double ds = w.s - prev;
    if (ds < -p.length() / 2) ds += p.length();
    EXPECT_NEAR(ds, 0.05, 1e-6) << "at s = " << s;
    EXPECT_FALSE(re);
    prev = w.s;
  }
  EXPECT_GE(crossings, 4);
}

TEST(Path, TrackerReacquiresGloballyWhenFarFromTheWindow) {
  const Path p = quadpath::test::paper_ellipse();
  // A small window, so sliding it (at most 16 windows) cannot reach the far side of the ellipse.
  ProgressTracker tracker(p, 0.2, 0.5, 1.0);
  bool re = false;
  (void)tracker.locate(p, Vector3d(8.0, 0.0, 1.0), re);
  EXPECT_TRUE(re);  // first call is global
  (void)tracker.locate(p, Vector3d(8.0, 0.1, 1.0), re);
  EXPECT_FALSE(re);
  const PathPoint jump = tracker.locate(p, Vector3d(-8.0, 0.0, 1.0), re);  // teleported across
  EXPECT_TRUE(re);
  EXPECT_NEAR(jump.point.x(), -8.0, 1e-3);
}

TEST(Path, TrackerStaysInItsWindowWhenFlyingFarFromThePath) {
  // 1.5 m off the path the window still holds the closest point: no O(size) search on every call.
  const Path p = quadpath::test::paper_ellipse();
  ProgressTracker tracker(p, 0.5, 1.0, 1.0);
  bool re = false;
  (void)tracker.locate(p, Vector3d(9.5, 0.0, 1.0), re);
  EXPECT_TRUE(re);
  int global_searches = 0;
  for (double s = 0.05; s < 2 * p.length(); s += 0.05) {
    const PathPoint on = p.point_at(s);
    const Vector3d q = on.point + 1.5 * Vector3d(on.tangent.y(), -on.tangent.x(), 0.0);  // outside the ellipse
    const PathPoint w = tracker.locate(p, q, re);
    global_searches += re ? 1 : 0;
    EXPECT_NEAR(w.distance, p.closest_point(q).distance, 1e-9);
  }
  EXPECT_EQ(global_searches, 0);
}

TEST(Path, PointAtWrapsOnClosedAndClampsOnOpenPaths) {
  const Path c(rows({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}), PathOptions{0.25, true});
  EXPECT_TRUE(c.point_at(4.5).point.isApprox(Vector3d(0.5, 0, 0)));
  EXPECT_TRUE(c.point_at(-0.5).point.isApprox(Vector3d(0, 0.5, 0)));
  const Path o(rows({{0, 0, 0}, {2, 0, 0}}), PathOptions{0.5, false});
  EXPECT_TRUE(o.point_at(5.0).point.isApprox(Vector3d(2, 0, 0)));
  EXPECT_NEAR(o.point_at(-1.0).s, 0.0, kTol);
}
