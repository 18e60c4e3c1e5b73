// Tests of the executables' path specs and CSV files (cpp/apps/path_spec.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "common/app_util.hpp"
#include "node/path_spec.hpp"

using quadpath::apps::make_path;
using quadpath::apps::UsageError;

namespace {
constexpr double kTol = 1e-9;
constexpr double kSpacing = 0.05;

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST(PathSpec, PaperEllipseIsClosedWithTheRightPerimeter) {
  const auto p = make_path("ellipse", kSpacing, -1);
  EXPECT_TRUE(p.closed());
  EXPECT_NEAR(p.length(), 38.7538, 1e-3);  // Ramanujan's perimeter of a = 8, b = 4
  EXPECT_NEAR(p.points()(0, 0), 8.0, kTol);
  EXPECT_NEAR(p.points()(2, 0), 1.0, kTol);
}

TEST(PathSpec, ParametersOverrideDefaults) {
  const auto p = make_path("ellipse:a=2,b=2,z=3", kSpacing, -1);
  EXPECT_NEAR(p.length(), 2.0 * M_PI * 2.0, 1e-3);
  EXPECT_NEAR(p.points()(2, 5), 3.0, kTol);
  const auto h = make_path("hyperellipse", kSpacing, -1);
  EXPECT_NEAR(h.points()(2, 0), 1.8, kTol);
  EXPECT_FALSE(make_path("line:length=10", kSpacing, -1).closed());
  EXPECT_NEAR(make_path("line:length=10", kSpacing, -1).length(), 10.0, kTol);
}

TEST(PathSpec, UnknownNamesAndParametersAreNamed) {
  try {
    (void)make_path("circle", kSpacing, -1);
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("circle"), std::string::npos);
  }
  try {
    (void)make_path("ellipse:c=1", kSpacing, -1);
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'c'"), std::string::npos);
  }
  EXPECT_THROW((void)make_path("ellipse:a=x", kSpacing, -1), UsageError);
}

TEST(PathSpec, CsvWithHeaderYawAndClosedComment) {
  const auto f = write_file("sq.csv", "# closed\nyaw,x,y,z\n0,0,0,1\n0.5,4,0,1\n1,4,4,1\n1.5,0,4,1\n");
  const auto p = make_path(f, kSpacing, -1);
  EXPECT_TRUE(p.closed());
  EXPECT_TRUE(p.has_yaw());
  EXPECT_NEAR(p.length(), 16.0, kTol);
  EXPECT_FALSE(make_path("csv:" + f, kSpacing, 0).closed());  // --open wins over the comment
}

TEST(PathSpec, CsvErrorsNameFileAndLine) {
  const auto f = write_file("bad.csv", "0,0,1\n1,0\n");
  try {
    (void)make_path(f, kSpacing, -1);
    FAIL();
  } catch (const UsageError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(f), std::string::npos);
    EXPECT_NE(what.find("line 2"), std::string::npos);
  }
  EXPECT_THROW((void)make_path(write_file("one.csv", "0,0,1\n"), kSpacing, -1), UsageError);
  EXPECT_THROW((void)make_path(write_file("nan.csv", "0,0,1\nnan,0,1\n"), kSpacing, -1), UsageError);
  EXPECT_THROW((void)make_path(::testing::TempDir() + "missing.csv", kSpacing, -1), UsageError);
}

TEST(PathSpec, DegeneratePathIsRejectedByTheCore) {
  const auto f = write_file("dup.csv", "1,1,1\n1,1,1\n");
  EXPECT_THROW((void)make_path(f, kSpacing, -1), std::invalid_argument);
}
