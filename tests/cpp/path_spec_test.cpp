// The path grammar (quadpath/core/path_spec.hpp): shapes, points in parameters, files through a reader, bounds.
#include "quadpath/core/path_spec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <stdexcept>
#include <string>

#include "alloc_counter.hpp"

using namespace quadpath;

namespace {
constexpr double kTol = 1e-9;
constexpr double kPi = 3.14159265358979323846;

std::string error_of(const std::string& spec, const PathOptions& o = {}) {
  try {
    (void)make_path(spec, o);
  } catch (const std::invalid_argument& e) {  // PathSpecError, or the core's own bound
    return e.what();
  }
  return "";
}

/// A reader over in-memory files, as an edge would supply.
PathFileReader memory(const std::map<std::string, std::string>& files) {
  return [files](const std::string& name, std::size_t) {
    const auto it = files.find(name);
    if (it == files.end()) throw PathSpecError("cannot read path file '" + name + "'");
    return it->second;
  };
}
}  // namespace

TEST(PathGrammar, TodaysSpecsKeepWorking) {
  EXPECT_NEAR(make_path("ellipse").length(), 38.7538, 1e-3);
  EXPECT_TRUE(make_path("ellipse:a=2,b=2,z=3").closed());
  EXPECT_NEAR(make_path("line:length=10").length(), 10.0, kTol);
  EXPECT_NEAR(make_path("line:length=10,z=2").point(0).z(), 2.0, kTol);
  EXPECT_NEAR(make_path("line").length(), 500.0, kTol);  // Table I
  EXPECT_NEAR(make_path("hyperellipse:n=4").point(0).z(), 1.8, kTol);
  EXPECT_TRUE(make_path("lemniscate").closed());
  const Path h = make_path("helix:turns=2,pitch=2");
  EXPECT_FALSE(h.closed());
  EXPECT_NEAR(h.point(h.size() - 1).z() - h.point(0).z(), 4.0, 1e-9);
}

TEST(PathGrammar, APointParameterIsItsNumbersAfterTheKey) {
  const Path l = make_path("line:start=1,2,3,end=4,6,3");
  EXPECT_TRUE(l.point(0).isApprox(Vector3d(1, 2, 3), kTol));
  EXPECT_NEAR(l.length(), 5.0, kTol);
  const Path e = make_path("ellipse:center=1,-2,a=3,b=1");
  EXPECT_NEAR(e.point(0).x(), 4.0, 1e-9);
  EXPECT_NEAR(e.point(0).y(), -2.0, 1e-9);
  const Path p = make_path("polyline:points=0,0,1,4,0,1,4,4,1,closed=1");
  EXPECT_TRUE(p.closed());
  EXPECT_EQ(p.waypoints().rows(), 3);
  const PathSpec s = parse_path_spec(" line : start = 0 , 0 , 1 , end=1,0,1 ");
  ASSERT_EQ(s.params.size(), 2u);
  EXPECT_EQ(s.params[0].first, "start");
  EXPECT_EQ(s.params[0].second, (std::vector<double>{0, 0, 1}));
}

TEST(PathGrammar, ErrorsNameTheSpecAndTheProblem) {
  EXPECT_NE(error_of("circle").find("unknown path 'circle'"), std::string::npos);
  EXPECT_NE(error_of("ellipse:c=1").find("unknown parameter 'c'"), std::string::npos);
  EXPECT_NE(error_of("ellipse:a=big").find("a=big is not a number"), std::string::npos);
  EXPECT_NE(error_of("ellipse:a=-1").find("a must be a positive finite number"), std::string::npos);
  EXPECT_NE(error_of("line:start=0,0").find("'start' takes 3 numbers, got 2"), std::string::npos);
  EXPECT_NE(error_of("line:start=0,0,0,length=3").find("not both"), std::string::npos);
  EXPECT_NE(error_of("ellipse:a=1,a=2").find("given twice"), std::string::npos);
  EXPECT_NE(error_of("ellipse:1").find("expected key=value"), std::string::npos);
  EXPECT_NE(error_of("polyline:points=0,0,0,1").find("multiple of 3"), std::string::npos);
  EXPECT_NE(error_of("polyline").find("needs points"), std::string::npos);
  EXPECT_NE(error_of("ellipse:a=inf").find("not a number"), std::string::npos);
  EXPECT_NE(error_of("csv:").find("needs a file name"), std::string::npos);
  EXPECT_NE(error_of("").find("empty path spec"), std::string::npos);
  // A degenerate path is the core's std::invalid_argument, not a grammar error.
  EXPECT_THROW((void)make_path("line:start=1,1,1,end=1,1,1"), std::invalid_argument);
}

TEST(PathGrammar, FilesAreReadThroughTheCallersReader) {
  const auto reader = memory({{"square.csv", "# closed\nx,y,z\n0,0,1\n4,0,1\n4,4,1\n0,4,1\n"},
                              {"dir/line", "0,0,1\n10,0,1\n"}});
  const Path sq = make_path("csv:square.csv", PathOptions{}, reader);
  EXPECT_TRUE(sq.closed());
  EXPECT_NEAR(sq.length(), 16.0, kTol);
  EXPECT_FALSE(make_path("square.csv", PathOptions{}, reader, 0).closed());  // forced open
  EXPECT_NEAR(make_path("dir/line", PathOptions{}, reader).length(), 10.0, kTol);
  EXPECT_EQ(parse_path_spec("mission.PLAN").source, PathSource::PlanFile);
  EXPECT_EQ(parse_path_spec("plan:x").source, PathSource::PlanFile);
  EXPECT_EQ(parse_path_spec("./x").source, PathSource::CsvFile);
  try {
    (void)make_path("square.csv");  // no reader: the core reads no file
    FAIL();
  } catch (const PathSpecError& e) {
    EXPECT_NE(std::string(e.what()).find("no file reader"), std::string::npos);
  }
  // A reader's text over the limit is refused even if the reader did not.
  PathOptions small;
  small.max_file_bytes = 10;
  EXPECT_THROW((void)make_path("square.csv", small, reader), PathSpecError);
}

TEST(PathGrammar, TheSizeIsBoundedBeforeAnythingOfThatSizeIsAllocated) {
  // issue 8: "ellipse:a=3e6" allocated 15 GB before refusing. Refused now after a handful of small allocations.
  for (const char* spec : {"ellipse:a=3e6", "hyperellipse:a=3e6", "lemniscate:a=3e6", "helix:turns=1e9",
                           "line:length=1e9", "polyline:points=0,0,0,1e9,0,0"}) {
    const std::size_t before = quadpath::test::allocation_count();
    const std::string e = error_of(spec);
    const std::size_t allocations = quadpath::test::allocation_count() - before;
    EXPECT_NE(e.find("max_points"), std::string::npos) << spec << ": " << e;
    EXPECT_LT(allocations, 200u) << spec;
  }
  // Raised, the same spec is built.
  PathOptions big;
  big.max_points = 20000;
  EXPECT_EQ(error_of("line:length=900", PathOptions{}).find("max_points"), std::string::npos);
  PathOptions few;
  few.max_points = 100;
  EXPECT_NE(error_of("ellipse", few).find("max_points"), std::string::npos);
  EXPECT_NEAR(make_path("line:length=900", big).length(), 900.0, kTol);
}

TEST(PathGrammar, SampledShapesAreEquidistantOnTheCurve) {
  const Path e = make_path("ellipse:a=8,b=4");
  double worst = 0.0;
  for (int i = 0; i < e.size(); ++i) {
    const Vector3d q = e.point(i);
    worst = std::max(worst, std::abs(q.x() * q.x() / 64.0 + q.y() * q.y() / 16.0 - 1.0));
    const double chord = (e.point(i + 1) - q).norm();
    EXPECT_NEAR(chord, e.spacing(), 1e-4);
  }
  EXPECT_LT(worst, 1e-6);  // on the curve (the equidistant resampling moves points by ~1e-7 of the size)
  const Path h = make_path("hyperellipse");
  for (int i = 0; i < h.size(); i += 7) {
    const Vector3d q = h.point(i);
    EXPECT_NEAR(std::pow(std::abs(q.x() / 6), 4) + std::pow(std::abs(q.y() / 6), 4), 1.0, 1e-6);
  }
  EXPECT_NEAR(make_path("helix:radius=1,pitch=0,turns=1").length(), 2 * kPi, 1e-3);
}

TEST(PathGrammar, HelpListsEveryShapeWithItsDefaults) {
  const std::string h = path_spec_help();
  for (const ShapeInfo& s : path_shapes()) EXPECT_NE(h.find(s.name), std::string::npos) << s.name;
  EXPECT_NE(h.find("a=8 b=4 z=1 center=0,0"), std::string::npos) << h;
  EXPECT_NE(h.find("plan:FILE"), std::string::npos);
}
