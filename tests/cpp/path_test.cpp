#include "quadpath/core/path.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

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

// ---- corners of a waypoint polyline (issue 9): rounded, stop-and-turn or kept ----

namespace {
/// A -> B -> C with legs of `leg` m and a turn of `turn_deg` at B.
Rows corner(double turn_deg, double leg = 4.0) {
  const double t = turn_deg * kPi / 180.0;
  return rows({{0, 0, 1}, {leg, 0, 1}, {leg + leg * std::cos(t), leg * std::sin(t), 1}});
}

double distance_to_polyline(const Vector3d& q, const Rows& pts, bool closed) {
  double best = std::numeric_limits<double>::infinity();
  const Eigen::Index n = pts.rows();
  for (Eigen::Index i = 0; i + 1 < n + (closed ? 1 : 0); ++i) {
    const Vector3d a = pts.row(i).transpose(), b = pts.row((i + 1) % n).transpose();
    const double t = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    best = std::min(best, (q - (a + t * (b - a))).norm());
  }
  return best;
}

double largest_turn(const Path& p) {
  double m = 0.0;
  for (int i = 1; i + 1 < p.size(); ++i) {
    const Vector3d u = p.point(i) - p.point(i - 1), v = p.point(i + 1) - p.point(i);
    m = std::max(m, std::atan2(u.cross(v).norm(), u.dot(v)));
  }
  return m;
}
}  // namespace

TEST(PathCorners, TurnsFromTheStopAngleOnAreKeptExactlyWithTheWaypointAsAStopPoint) {
  for (double turn : {60.0, 90.0, 120.0, 150.0, 179.0, 180.0}) {
    const Rows w = corner(turn);
    const Path p(w, PathOptions{0.05, false});
    ASSERT_EQ(p.corners().size(), 1u) << turn;
    const PathCorner& c = p.corners()[0];
    EXPECT_EQ(c.kind, CornerKind::Stop) << turn;
    EXPECT_EQ(c.waypoint, 1);
    EXPECT_NEAR(c.turn, turn * kPi / 180.0, 1e-9);
    EXPECT_EQ(c.deviation, 0.0);
    EXPECT_NEAR(p.length(), 8.0, kTol);
    ASSERT_EQ(p.stops().size(), 1u);
    EXPECT_TRUE(p.point(p.stops()[0]).isApprox(Vector3d(4, 0, 1), kTol)) << turn;
    EXPECT_NEAR(p.arc_length()[p.stops()[0]], 4.0, kTol);
    for (int i = 0; i < p.size(); ++i) EXPECT_LT(distance_to_polyline(p.point(i), w, false), 1e-12);
    EXPECT_EQ(p.max_corner_deviation(), 0.0);
  }
}

TEST(PathCorners, MildTurnsAreRoundedTangentiallyWithinTheTolerance) {
  const PathOptions o{};  // corner_radius 1 m, corner_tolerance 0.1 m, stop_angle 60 deg
  for (double turn : {1.0, 10.0, 30.0, 45.0, 59.0}) {
    const Rows w = corner(turn);
    const Path p(w, o);
    ASSERT_EQ(p.corners().size(), 1u);
    const PathCorner& c = p.corners()[0];
    ASSERT_EQ(c.kind, CornerKind::Arc) << turn;
    const double h = 0.5 * c.turn;
    EXPECT_LE(c.radius, o.corner_radius + kTol);
    EXPECT_LE(c.deviation, o.corner_tolerance + 1e-12);
    EXPECT_NEAR(c.deviation, c.radius * (1.0 / std::cos(h) - 1.0), 1e-12);
    EXPECT_TRUE(p.stops().empty());
    // The built path passes the waypoint at the stated deviation, and never farther from the polyline.
    double farthest = 0.0;
    for (int i = 0; i < p.size(); ++i) farthest = std::max(farthest, distance_to_polyline(p.point(i), w, false));
    EXPECT_NEAR(p.closest_point(Vector3d(4, 0, 1)).distance, c.deviation, 1e-3) << turn;
    EXPECT_LE(farthest, c.deviation * std::cos(h) + 1e-9) << turn;
    // C1: no kink anywhere; along the arc the Section IV-A curvature is 1 / R.
    EXPECT_LE(largest_turn(p), p.spacing() / c.radius + 1e-9) << turn;
    const int mid = p.point_at(c.s).index;
    if (c.radius * c.turn > 4 * p.spacing()) {
      EXPECT_NEAR(p.curvature()[mid], 1.0 / c.radius, 1e-6 / c.radius) << turn;
    }
    // The length is the legs' minus the cut-off tangents plus the arc.
    const double d = c.radius * std::tan(h);
    EXPECT_NEAR(p.length(), 8.0 - 2.0 * d + c.radius * c.turn, 1e-9);
  }
}

TEST(PathCorners, TheRadiusIsCappedByTheToleranceAndByHalfTheShorterLeg) {
  PathOptions o;
  o.corner_radius = 10.0;
  o.corner_tolerance = 1.0;
  const Path p(rows({{0, 0, 0}, {0.5, 0, 0}, {0.5 + 3 * std::cos(0.8), 3 * std::sin(0.8), 0}}), o);
  ASSERT_EQ(p.corners()[0].kind, CornerKind::Arc);
  EXPECT_NEAR(p.corners()[0].radius * std::tan(0.4), 0.25, 1e-12);  // the tangent uses half of the 0.5 m leg
  o.corner_tolerance = 0.01;
  const Path q(corner(40.0), o);
  EXPECT_NEAR(q.corners()[0].deviation, 0.01, 1e-12);
}

TEST(PathCorners, UnroundableCornersAreSharpBelowFortyFiveDegreesAndStopsAbove) {
  PathOptions none;
  none.corner_radius = 0.0;
  EXPECT_EQ(Path(corner(30.0), none).corners()[0].kind, CornerKind::Sharp);
  EXPECT_EQ(Path(corner(50.0), none).corners()[0].kind, CornerKind::Stop);
  // Legs too short for an arc of at least two spacings.
  EXPECT_EQ(Path(corner(30.0, 0.04), PathOptions{0.05, false}).corners()[0].kind, CornerKind::Sharp);
  EXPECT_EQ(Path(corner(50.0, 0.08), PathOptions{0.05, false}).corners()[0].kind, CornerKind::Stop);
  // A sharp corner never leaves a turn the minimum-distance reference could tie on.
  EXPECT_LT(largest_turn(Path(corner(30.0), none)), kMaxSharpTurn);
}

TEST(PathCorners, AClosedPathRoundsItsFirstCornerAndStartsWhereThatArcEnds) {
  PathOptions o{0.05, true};
  o.stop_angle = kPi;  // round the square's 90 deg corners
  o.corner_tolerance = 1.0;
  const Rows w = rows({{0, 0, 1}, {4, 0, 1}, {4, 4, 1}, {0, 4, 1}});
  const Path p(w, o);
  ASSERT_EQ(p.corners().size(), 4u);
  for (const PathCorner& c : p.corners()) {
    EXPECT_EQ(c.kind, CornerKind::Arc);
    EXPECT_NEAR(c.radius, 1.0, kTol);
  }
  EXPECT_NEAR(p.length(), 16.0 - 8.0 + 2.0 * kPi, 1e-9);
  EXPECT_TRUE(p.point(0).isApprox(Vector3d(1, 0, 1), 1e-12));     // leg 0, past the first corner's arc
  EXPECT_LT((p.point(p.size() - 1) - p.point(0)).norm(), p.spacing() + 1e-9);  // and the loop closes
  EXPECT_LE(largest_turn(p), p.spacing() + 1e-9);
  EXPECT_NEAR(p.corners()[0].s, p.length() - 0.25 * kPi, 1e-9);    // corner 0 is the last piece of the loop
}

TEST(PathCorners, AStopOffTheGridSplitsOneSegment) {
  const Path p(rows({{0, 0, 0}, {3, 0, 0}, {3, 4, 0}}), PathOptions{0.3, false});  // the stop at s = 3 is off-grid
  ASSERT_EQ(p.stops().size(), 1u);
  const int k = p.stops()[0];
  EXPECT_TRUE(p.point(k).isApprox(Vector3d(3, 0, 0), kTol));
  EXPECT_LT(p.arc_length()[k - 1], 3.0);
  EXPECT_GT(p.arc_length()[k + 1], 3.0);
  EXPECT_NEAR(p.arc_length()[k + 1] - p.arc_length()[k - 1], p.spacing(), 1e-12);
  const PathPoint q = p.closest_point(Vector3d(3.1, 2.0, 0.0));
  EXPECT_NEAR(q.s, 5.0, 1e-12);
  EXPECT_NEAR(p.point_at(3.0).point.x(), 3.0, 1e-12);
}

TEST(PathCorners, SpeedLimitsHoldFromTheirWaypointOn) {
  const Path p(corner(90.0), PathOptions{0.05, false}, {}, {1.0, 0.5, std::numeric_limits<double>::infinity()});
  ASSERT_TRUE(p.has_speed_limit());
  EXPECT_EQ(p.speed_limit()[0], 1.0);
  EXPECT_EQ(p.speed_limit()[p.stops()[0]], 0.5);  // the corner takes the lower of its legs
  EXPECT_EQ(p.speed_limit()[p.stops()[0] - 1], 1.0);
  EXPECT_EQ(p.speed_limit()[p.size() - 1], 0.5);
  try {
    Path bad(corner(90.0), PathOptions{}, {}, {1.0, 0.0, 1.0});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("speed_limit"), std::string::npos);
  }
}

TEST(PathCorners, YawIsInterpolatedAlongTheBuiltPath) {
  const Path p(corner(30.0), PathOptions{}, {0.0, 1.0, 2.0});
  EXPECT_NEAR(p.yaw()[0], 0.0, kTol);
  EXPECT_NEAR(p.yaw()[p.size() - 1], 2.0, kTol);
  for (int i = 1; i < p.size(); ++i) EXPECT_GE(p.yaw()[i], p.yaw()[i - 1] - 1e-12);
}

TEST(PathCorners, ACuspOfASampledCurveIsAStop) {
  // Hyperellipse with n = 2/3 (an astroid): cusps on the axes, where the tangent reverses.
  const Path p = Path::from_sampler(
      [](double t) {
        const double c = std::cos(t), s = std::sin(t);
        return Vector3d(3 * std::copysign(std::pow(std::abs(c), 3.0), c), 3 * std::copysign(std::pow(std::abs(s), 3.0), s),
                        1.0);
      },
      0.0, 2 * kPi, 4000, PathOptions{0.05, true});
  ASSERT_EQ(p.stops().size(), 4u);
  for (int k : p.stops()) EXPECT_NEAR(std::min(std::abs(p.point(k).x()), std::abs(p.point(k).y())), 0.0, 1e-3);
  EXPECT_TRUE(quadpath::test::paper_ellipse().stops().empty());
}

TEST(Path, PointCountIsBoundedByMaxPoints) {
  PathOptions o{0.05, false};
  o.max_points = 1000;
  EXPECT_NE(error_of(rows({{0, 0, 0}, {100, 0, 0}}), o).find("max_points"), std::string::npos);
  EXPECT_EQ(error_of(rows({{0, 0, 0}, {49, 0, 0}}), o), "");
  o.max_points = 2;
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}, {2, 1, 0}}), o).find("exceed"), std::string::npos);
  PathOptions bad;
  bad.stop_angle = 4.0;
  EXPECT_NE(error_of(rows({{0, 0, 0}, {1, 0, 0}}), bad).find("PathOptions.stop_angle"), std::string::npos);
}

TEST(Path, ARangeConfinesTheSearchToItsSegments) {
  // A reversal: the way out lies on the way in; within the second piece only the way out is found.
  const Path p(rows({{0, 0, 0}, {4, 0, 0}, {1, 0, 0}}), PathOptions{0.5, false});
  ASSERT_EQ(p.stops().size(), 1u);
  const int stop = p.stops()[0];
  const Vector3d q(2.0, 0.1, 0.0);
  EXPECT_LT(p.closest_point(q).s, 4.0);
  const PathPoint out = p.closest_point_in_range(q, stop, p.segments() - 1);
  EXPECT_NEAR(out.s, 6.0, 1e-12);
  bool edge = true;
  const PathPoint w = p.closest_point_in_window(q, stop, 1, 1, &edge, stop, p.segments() - 1);
  EXPECT_GE(w.index, stop);
  EXPECT_TRUE(edge);  // the minimum lies beyond the window, inside the range
}

TEST(Path, FromSamplesRebuildsASampledPathPointForPoint) {
  const Path h = quadpath::test::paper_hyperellipse();
  ASSERT_TRUE(h.sampled());
  const Path back = Path::from_samples(h.waypoints(), h.options());
  EXPECT_EQ(back.points(), h.points());
  EXPECT_EQ(back.curvature(), h.curvature());
  EXPECT_EQ(back.stops(), h.stops());
  EXPECT_TRUE(back.sampled());
}

TEST(Path, KeepsWhatItWasGiven) {
  PointRows w(3, 3);
  w << 0, 0, 1, 4, 0, 1, 4, 3, 1;
  const Path p(w, PathOptions{}, {0.0, 0.5, 1.0}, {1.0, 2.0, 3.0});
  EXPECT_FALSE(p.sampled());
  EXPECT_EQ(p.given_yaw(), (std::vector<double>{0.0, 0.5, 1.0}));
  EXPECT_EQ(p.given_speed_limit(), (std::vector<double>{1.0, 2.0, 3.0}));
  const Path q(w);
  EXPECT_TRUE(q.given_yaw().empty() && q.given_speed_limit().empty());
}

TEST(Path, WindowSearchMatchesABruteForceProjection) {
  // The closest-point search loops over precomputed segments: the same point as projecting on every segment.
  const Path h = quadpath::test::paper_hyperellipse();
  for (int k = 0; k < 200; ++k) {
    const Vector3d q(6.0 * std::cos(0.1 * k), 3.0 * std::sin(0.13 * k), 1.0 + 0.2 * std::sin(0.7 * k));
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < h.segments(); ++i) {
      const Vector3d a = h.point(i);
      const Vector3d d = h.point(i + 1) - a;
      const double t = std::clamp((q - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
      best = std::min(best, (q - (a + t * d)).norm());
    }
    EXPECT_NEAR(h.closest_point(q).distance, best, 1e-12);
  }
}
