#include "quadpath/core/speed_profile.hpp"
#include "quadpath/core/text_excerpt.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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

TEST(SpeedProfile, TimeToTheEndIsTheIntegralOfDsOverVd) {
  Rows pts(3, 3);
  pts << 0, 0, 0, 10, 0, 0, 10, 10, 0;
  const Path p(pts, PathOptions{0.1, false});
  const SpeedProfile constant(p, SpeedProfileParams{SpeedMode::Constant, 1.5, 2.0, 0.8, 0});
  EXPECT_NEAR(constant.time_to_end(0.0), p.length() / 1.5, 1e-9);
  EXPECT_NEAR(constant.time_to_end(5.05), (p.length() - 5.05) / 1.5, 1e-9);
  EXPECT_EQ(constant.time_to_end(p.length()), 0.0);
  EXPECT_EQ(constant.time_to_end(p.length() + 1.0), 0.0);
  EXPECT_NEAR(constant.time_to_end(-1.0), p.length() / 1.5, 1e-9);
  EXPECT_TRUE(std::isnan(constant.time_to_end(std::nan(""))));
  // Eq. (22) over the corner: against a fine midpoint sum of ds / V_d(s), V_d linear between points.
  const SpeedProfile curved(p, SpeedProfileParams{SpeedMode::Curvature, 2.0, 2.0, 0.8, 10});
  for (double s0 : {0.0, 3.33, 9.97, 15.0}) {
    double sum = 0.0;
    const int k = 200000;
    const double h = (p.length() - s0) / k;
    for (int j = 0; j < k; ++j) {
      const double s = s0 + (j + 0.5) * h;
      const double x = s / p.spacing();
      const int i = std::min(static_cast<int>(x), p.size() - 2);
      const double f = x - i;
      sum += h / (curved.at_index(i) + f * (curved.at_index(i + 1) - curved.at_index(i)));
    }
    EXPECT_NEAR(curved.time_to_end(s0), sum, 1e-6 * sum) << "from s = " << s0;
  }
  const SpeedProfile loop(quadpath::test::paper_ellipse(), SpeedProfileParams{});
  EXPECT_TRUE(std::isinf(loop.time_to_end(1.0)));  // a closed path has no end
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

TEST(SpeedProfile, ATableOfEquation22sValuesReproducesEquation22) {
  // The table mode given eq. (22)'s own values at the path's points flies eq. (22): the same V_d everywhere.
  for (const Path& path : {quadpath::test::paper_ellipse(), quadpath::test::paper_hyperellipse()}) {
    const SpeedProfile eq22(path, SpeedProfileParams{SpeedMode::Curvature, 3.0, 2.0, 0.8, 0});
    const Eigen::VectorXd& s = path.arc_length();
    const SpeedProfile table(path, SpeedProfileParams::table(std::vector<double>(s.data(), s.data() + s.size()),
                                                             std::vector<double>(eq22.table().data(),
                                                                                 eq22.table().data() + s.size())));
    EXPECT_EQ(table.params().mode, SpeedMode::Table);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(0.0, path.length());
    for (int i = 0; i < quadpath::test::property_cases(); ++i) {
      const PathPoint p = path.point_at(u(rng));
      EXPECT_NEAR(table.at(p), eq22.at(p), kTol) << "s = " << p.s;
    }
    EXPECT_NEAR(table.min_speed(), eq22.table().minCoeff(), kTol);
    EXPECT_NEAR(table.max_speed(), eq22.table().maxCoeff(), kTol);
  }
}

TEST(SpeedProfile, ATableIsLinearInArcLengthAndHoldsItsEndValues) {
  Rows pts(2, 3);
  pts << 0, 0, 1, 10, 0, 1;
  const Path p(pts, PathOptions{0.05, false});
  const SpeedProfile sp(p, SpeedProfileParams::table({2.0, 6.0}, {1.0, 3.0}));
  EXPECT_NEAR(sp.at(p.point_at(1.0)), 1.0, kTol);   // before the first knot: its value
  EXPECT_NEAR(sp.at(p.point_at(4.0)), 2.0, 1e-9);   // half way between the knots
  EXPECT_NEAR(sp.at(p.point_at(5.0)), 2.5, 1e-9);
  EXPECT_NEAR(sp.at(p.point_at(9.0)), 3.0, kTol);   // after the last: its value
  EXPECT_NEAR(interpolate_speed_table({2.0, 6.0}, {1.0, 3.0}, 3.0), 1.5, kTol);
}

TEST(SpeedProfile, ATableIsCappedByThePathsSpeedLimits) {
  Rows pts(3, 3);
  pts << 0, 0, 0, 10, 0, 0, 20, 0, 0;
  const Path p(pts, PathOptions{}, {}, {0.5, 3.0, 3.0});
  const SpeedProfile sp(p, SpeedProfileParams::table({0.0, 20.0}, {2.0, 2.0}));
  EXPECT_EQ(sp.at_index(p.point_at(5.0).index), 0.5);
  EXPECT_EQ(sp.at_index(p.point_at(15.0).index), 2.0);
}

TEST(SpeedProfile, ALimitDecelerationSlowsDownBeforeALowerLimit) {
  // Limit 3 m/s on the first leg, 0.5 m/s from x = 10: with limit_deceleration a, V_d <= sqrt(0.5^2 + 2 a d) at the
  // distance d before the lower limit, and eq. (22)'s step (the default) is unchanged.
  Rows pts(3, 3);
  pts << 0, 0, 0, 10, 0, 0, 20, 0, 0;
  const Path p(pts, PathOptions{}, {}, {3.0, 0.5, 0.5});
  SpeedProfileParams prm{SpeedMode::Constant, 2.0, 0.0, 0.0, 0};
  const SpeedProfile step(p, prm);
  prm.limit_deceleration = 0.5;
  const SpeedProfile ramp(p, prm);
  int at_limit = 0;  // the first point under the 0.5 m/s limit
  while (p.speed_limit()[at_limit] > 0.5) ++at_limit;
  ASSERT_NEAR(p.arc_length()[at_limit], 10.0, 0.06);  // the waypoint's leg starts at x = 10
  for (int i = 0; i < p.size(); ++i) {
    const double d = p.arc_length()[at_limit] - p.arc_length()[i];
    const double expected = d > 0.0 ? std::min(2.0, std::sqrt(0.25 + 2.0 * 0.5 * d)) : 0.5;
    EXPECT_NEAR(ramp.at_index(i), expected, 1e-9) << i;
  }
  EXPECT_EQ(step.at_index(at_limit - 1), 2.0);  // the step: no deceleration ahead of the limit
  EXPECT_EQ(step.at_index(at_limit), 0.5);
}

TEST(SpeedProfile, ALimitDecelerationReachesBackAcrossTheSeamOfAClosedPath) {
  Rows pts(4, 3);
  pts << 0, 0, 0, 10, 0, 0, 10, 10, 0, 0, 10, 0;
  PathOptions o;
  o.closed = true;
  o.corner_radius = 0.0;
  o.stop_angle = 3.14159;  // keep the square's corners sharp: only the limits shape V_d
  const Path p(pts, o, {}, {0.5, 3.0, 3.0, 3.0});
  SpeedProfileParams prm{SpeedMode::Constant, 2.0, 0.0, 0.0, 0};
  prm.limit_deceleration = 1.0;
  const SpeedProfile sp(p, prm);
  EXPECT_NEAR(sp.at_index(0), 0.5, kTol);
  const int before_seam = p.size() - 1;  // 5 cm before the first point, on the last leg
  EXPECT_NEAR(sp.at_index(before_seam), std::sqrt(0.25 + 2.0 * (p.length() - p.arc_length()[before_seam])), 1e-9);
}

TEST(SpeedProfile, RejectsABadTableNamingTheKnot) {
  auto message = [](const SpeedProfileParams& prm) {
    try {
      prm.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  SpeedProfileParams prm;
  prm.mode = SpeedMode::Table;
  EXPECT_NE(message(prm).find("SpeedProfileParams.table_s"), std::string::npos);
  prm.table_s = {0.0, 1.0, 1.0};
  prm.table_speed = {1.0, 1.0, 1.0};
  EXPECT_NE(message(prm).find("table_s[2]"), std::string::npos);
  prm.table_s = {0.0, 1.0, 2.0};
  prm.table_speed = {1.0, 0.0, 1.0};
  EXPECT_NE(message(prm).find("table_speed[1]"), std::string::npos);
  prm.table_speed = {1.0, 1.0};
  EXPECT_NE(message(prm).find("table_speed"), std::string::npos);
  prm.table_speed = {1.0, std::nan(""), 1.0};
  EXPECT_NE(message(prm).find("table_speed[1]"), std::string::npos);
  prm = SpeedProfileParams{};
  prm.limit_deceleration = -1.0;
  EXPECT_NE(message(prm).find("limit_deceleration"), std::string::npos);
}

TEST(SpeedProfile, ASpeedTableCsvRoundTripsAndBadRowsAreNamed) {
  const std::vector<double> s{0.0, 0.05, 0.1 + 1e-13}, v{0.1, 1.0 / 3.0, 2.0};
  const std::string text = format_speed_table_csv(s, v, {"made by a test"});
  EXPECT_EQ(text.rfind("# made by a test\ns,v\n", 0), 0u);
  const SpeedTable t = parse_speed_table_csv(text);
  EXPECT_EQ(t.s, s);  // 17 significant digits: exact
  EXPECT_EQ(t.speed, v);
  // Header in any order with other columns, or none.
  const SpeedTable h = parse_speed_table_csv("speed, note, s\n1.5, a, 0\n2.5, b, 3\n");
  EXPECT_EQ(h.s, (std::vector<double>{0.0, 3.0}));
  EXPECT_EQ(h.speed, (std::vector<double>{1.5, 2.5}));
  const SpeedTable bare = parse_speed_table_csv("# c\n\n0,1\r\n2,3\n");
  EXPECT_EQ(bare.s, (std::vector<double>{0.0, 2.0}));
  auto error = [](const std::string& csv) {
    try {
      (void)parse_speed_table_csv(csv, "prof.csv", 3);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("s,v\n0,1\n0,2\n").find("prof.csv:3: s must increase strictly"), std::string::npos);
  EXPECT_NE(error("s,v\n0,-1\n").find("prof.csv:2: v must be a finite number > 0"), std::string::npos);
  EXPECT_NE(error("s,v\n0,nan\n").find("prof.csv:2: v must"), std::string::npos);
  EXPECT_NE(error("s,v\n0,1x\n").find("prof.csv:2: v must"), std::string::npos);
  EXPECT_NE(error("x,y\n0,1\n").find("prof.csv:1: the header must name"), std::string::npos);
  EXPECT_NE(error("s,v\n0\n").find("prof.csv:2: expected at least 2 columns"), std::string::npos);
  EXPECT_NE(error("s,v\n0,1\n1,1\n2,1\n3,1\n").find("more than 3 rows"), std::string::npos);
  EXPECT_NE(error("# nothing\n").find("prof.csv: no rows"), std::string::npos);
  EXPECT_THROW((void)format_speed_table_csv({0.0}, {}), std::invalid_argument);
}

TEST(SpeedProfile, ASpeedTableErrorQuotesAtMost200BytesOfTheBadLine) {
  auto error = [](const std::string& csv) {
    try {
      (void)parse_speed_table_csv(csv, "prof.csv", 1000);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  // One 8 MB line (issue 21 echoed a 60 MB one whole): refused by its length, its first 200 bytes quoted.
  const std::string huge = error("s,v\n0,1\n" + std::string(8u << 20, 'x') + "\n");
  EXPECT_NE(huge.find("prof.csv:3: longer than 4096 bytes: 'xxxx"), std::string::npos) << huge.substr(0, 300);
  EXPECT_NE(huge.find("... (8388608 bytes)"), std::string::npos);
  EXPECT_LT(huge.size(), 300u);
  // A bad cell or header within the line bound: quoted up to 200 bytes.
  const std::string cell = error("s,v\n0," + std::string(3000, '7') + "q\n");
  EXPECT_NE(cell.find("v must be a finite number"), std::string::npos);
  EXPECT_LT(cell.size(), 330u);
  const std::string header = error(std::string(4000, 'h') + "\n0,1\n");
  EXPECT_NE(header.find("the header must name"), std::string::npos);
  EXPECT_LT(header.size(), 330u);
  EXPECT_EQ(error("s,v\n0,1\n" + std::string(4096 - 4, ' ') + "1,2\n"), "");  // 4096 bytes: taken
}

TEST(TextExcerpt, ShortTextWholeLongTextCutWithItsSizeNeverInAUtf8Sequence) {
  EXPECT_EQ(quadpath::excerpt("abc"), "abc");
  EXPECT_EQ(quadpath::excerpt(std::string(200, 'a')), std::string(200, 'a'));
  EXPECT_EQ(quadpath::excerpt(std::string(201, 'a')), std::string(200, 'a') + "... (201 bytes)");
  std::string utf8(199, 'a');
  utf8 += "\xc3\xa9\xc3\xa9";  // byte 200 is inside the first "é"
  EXPECT_EQ(quadpath::excerpt(utf8), std::string(199, 'a') + "... (203 bytes)");
}
