// Waypoint files as text (quadpath/core/waypoints.hpp): CSV with yaw and speed columns, QGroundControl .plan.
#include "quadpath/core/waypoints.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

using namespace quadpath;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kTol = 1e-9;

std::string csv_error(const std::string& text) {
  try {
    (void)parse_waypoint_csv(text, "f.csv", 1000);
  } catch (const PathSpecError& e) {
    return e.what();
  }
  return "";
}

std::string item(int command, double lat, double lon, double alt, const std::string& yaw = "null", int frame = 3,
                 double p0 = 0, double p1 = 0) {
  return R"({"type": "SimpleItem", "autoContinue": true, "command": )" + std::to_string(command) +
         R"(, "frame": )" + std::to_string(frame) + R"(, "params": [)" + std::to_string(p0) + ", " +
         std::to_string(p1) + ", 0, " + yaw + ", " + std::to_string(lat) + ", " + std::to_string(lon) + ", " +
         std::to_string(alt) + "]}";
}

std::string plan(const std::string& items, const std::string& home = "[47.0, 8.0, 500.0]") {
  return R"({"fileType": "Plan", "groundStation": "QGroundControl", "version": 1, "mission": {"version": 2,
            "plannedHomePosition": )" + home + R"(, "items": [)" + items + "]}}";
}

std::string plan_error(const std::string& text) {
  try {
    (void)parse_qgc_plan(text, "m.plan", 1000);
  } catch (const PathSpecError& e) {
    return e.what();
  }
  return "";
}

// Meridian radius of curvature of WGS-84 at a latitude [m], written out independently of the reader.
double meridian_radius(double lat) {
  const double a = 6378137.0, f = 1.0 / 298.257223563, e2 = f * (2 - f), s = std::sin(lat);
  return a * (1 - e2) / std::pow(1 - e2 * s * s, 1.5);
}
}  // namespace

TEST(WaypointCsv, ColumnsByPositionOrByHeader) {
  const Waypoints a = parse_waypoint_csv("0,0,1\n1,0,1\n", "a", 10);
  EXPECT_EQ(a.xyz.rows(), 2);
  EXPECT_TRUE(a.yaw.empty() && a.speed_limit.empty() && !a.closed);
  const Waypoints b = parse_waypoint_csv("# closed\nspeed,z,y,x,yaw_deg,t\n1.5,1,0,0,90,0\ninf,1,0,2,180,1\n", "b", 10);
  EXPECT_TRUE(b.closed);
  EXPECT_TRUE(b.xyz.row(1).isApprox(Eigen::RowVector3d(2, 0, 1)));
  ASSERT_EQ(b.yaw.size(), 2u);
  EXPECT_NEAR(b.yaw[0], kPi / 2, kTol);
  EXPECT_NEAR(std::abs(b.yaw[1]), kPi, kTol);
  EXPECT_EQ(b.speed_limit[0], 1.5);
  EXPECT_TRUE(std::isinf(b.speed_limit[1]));
  const Waypoints c = parse_waypoint_csv("0,0,1,0.5,2\n1,0,1,0.5,3\n", "c", 10);  // x,y,z,yaw,speed
  EXPECT_EQ(c.yaw[0], 0.5);
  EXPECT_EQ(c.speed_limit[1], 3.0);
}

TEST(WaypointCsv, ErrorsNameTheFileTheLineAndTheRow) {
  EXPECT_NE(csv_error("").find("has no waypoints"), std::string::npos);
  EXPECT_NE(csv_error("0,0,1\n").find("at least 2 waypoints, found 1"), std::string::npos);
  EXPECT_NE(csv_error("x,y\n0,0\n1,1\n").find("missing column 'z'"), std::string::npos);
  const std::string row = csv_error("x,y,z\n0,0,1\n1,1\n");
  EXPECT_NE(row.find("'f.csv' line 3: row 2 has 2 fields, expected 3"), std::string::npos) << row;
  EXPECT_NE(csv_error("0,0,1\n1,a,1\n").find("line 2: row 2 is not numeric"), std::string::npos);
  EXPECT_NE(csv_error("0,0,1\nnan,0,1\n").find("NaN or inf"), std::string::npos);
  EXPECT_NE(csv_error("x,y,z,speed\n0,0,1,0\n1,0,1,1\n").find("speed must be > 0"), std::string::npos);
  EXPECT_NE(csv_error("x,y,z,yaw,yaw_deg\n0,0,1,0,0\n1,0,1,0,0\n").find("not both"), std::string::npos);
  EXPECT_NE(csv_error("0,0\n1,0\n").find("expected 3"), std::string::npos);
}

TEST(WaypointCsv, RowsAreCountedAgainstTheLimitWhileParsing) {
  std::string text;
  for (int i = 0; i < 50; ++i) text += std::to_string(i) + ",0,1\n";
  EXPECT_NO_THROW((void)parse_waypoint_csv(text, "n", 50));
  try {
    (void)parse_waypoint_csv(text, "n", 49);
    FAIL();
  } catch (const PathSpecError& e) {
    EXPECT_NE(std::string(e.what()).find("line 50: more than PathOptions.max_points = 49"), std::string::npos) << e.what();
  }
}

TEST(QgcPlan, LatitudeIsNorthLongitudeIsEastAltitudeIsUp) {
  // Origin at the first item; +0.01 deg of latitude is north (+y), +0.01 deg of longitude east (+x).
  const Waypoints w = parse_qgc_plan(
      plan(item(22, 47.0, 8.0, 10) + "," + item(16, 47.01, 8.0, 20) + "," + item(16, 47.01, 8.01, 30)), "m", 100);
  ASSERT_EQ(w.xyz.rows(), 3);
  EXPECT_NEAR(w.xyz(0, 0), 0.0, kTol);
  EXPECT_NEAR(w.xyz(0, 2), 10.0, kTol);
  EXPECT_NEAR(w.xyz(1, 0), 0.0, 1e-6);
  // North: the meridian arc, to a millimetre over 1.1 km.
  EXPECT_NEAR(w.xyz(1, 1), meridian_radius(47.005 * kPi / 180) * 0.01 * kPi / 180, 1e-3);
  EXPECT_GT(w.xyz(2, 0), 750.0);  // east
  EXPECT_LT(w.xyz(2, 0), 770.0);
  EXPECT_NEAR(w.xyz(2, 2), 30.0, kTol);
  EXPECT_TRUE(w.yaw.empty() && w.speed_limit.empty());
}

TEST(QgcPlan, HeadingIsConvertedFromNedToEnuYaw) {
  // MAVLink heading: clockwise from north. ENU yaw: counter-clockwise from east.
  const Waypoints w = parse_qgc_plan(plan(item(16, 47.0, 8.0, 10, "0") + "," + item(16, 47.001, 8.0, 10, "90") + "," +
                                          item(16, 47.002, 8.0, 10, "null") + "," + item(16, 47.003, 8.0, 10, "-90")),
                                     "m", 100);
  ASSERT_EQ(w.yaw.size(), 4u);
  EXPECT_NEAR(w.yaw[0], kPi / 2, kTol);  // north
  EXPECT_NEAR(w.yaw[1], 0.0, kTol);      // east
  EXPECT_NEAR(w.yaw[2], 0.0, kTol);      // null: keeps the previous heading
  EXPECT_NEAR(std::abs(w.yaw[3]), kPi, kTol);  // west
}

TEST(QgcPlan, ChangeSpeedHoldsFromTheLastWaypointOn) {
  const Waypoints w = parse_qgc_plan(plan(item(16, 47.0, 8.0, 10) + "," + item(16, 47.001, 8.0, 10) + "," +
                                          item(178, 0, 0, 0, "0", 2, 1, 2.5) + "," + item(16, 47.002, 8.0, 10)),
                                     "m", 100);
  ASSERT_EQ(w.speed_limit.size(), 3u);
  EXPECT_TRUE(std::isinf(w.speed_limit[0]));
  EXPECT_EQ(w.speed_limit[1], 2.5);
  EXPECT_EQ(w.speed_limit[2], 2.5);
}

TEST(QgcPlan, AmslAltitudesAreTakenAboveHome) {
  const Waypoints w =
      parse_qgc_plan(plan(item(16, 47.0, 8.0, 510, "null", 0) + "," + item(16, 47.001, 8.0, 520, "null", 0)), "m", 10);
  EXPECT_NEAR(w.xyz(0, 2), 10.0, kTol);
  EXPECT_NEAR(w.xyz(1, 2), 20.0, kTol);
}

TEST(QgcPlan, WhatIsNotAWaypointIsSkippedMergedOrRefusedWithTheItem) {
  const Waypoints w = parse_qgc_plan(plan(item(16, 47.0, 8.0, 10) + "," + item(20, 0, 0, 0) + "," +
                                          item(16, 47.0, 8.0, 10) + "," + item(16, 47.001, 8.0, 10)),
                                     "m", 100);
  EXPECT_EQ(w.xyz.rows(), 2);
  ASSERT_EQ(w.notes.size(), 2u);
  EXPECT_NE(w.notes[0].find("item 1: command 20 has no position"), std::string::npos);
  EXPECT_NE(w.notes[1].find("item 2: at the same position"), std::string::npos);
  EXPECT_NE(plan_error(plan(R"({"type": "ComplexItem", "complexItemType": "survey"})")).find("item 0: a ComplexItem"),
            std::string::npos);
  EXPECT_NE(plan_error(plan(item(16, 47.0, 8.0, 10, "null", 10))).find("frame 10 is not supported"), std::string::npos);
  EXPECT_NE(plan_error(plan(item(16, 95.0, 8.0, 10))).find("out of range"), std::string::npos);
  EXPECT_NE(plan_error(plan(item(16, 47.0, 8.0, 10))).find("at least 2 waypoints"), std::string::npos);
  EXPECT_NE(plan_error(plan(item(16, 47.0, 8.0, 10, "null", 0), "[47.0, 8.0, null]")).find("plannedHomePosition"),
            std::string::npos);
  EXPECT_NE(plan_error("{\"mission\": 3}").find("no mission.items"), std::string::npos);
  EXPECT_NE(plan_error("{not json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(plan_error(std::string(10000, '[') + std::string(10000, ']')).find("deeper than"), std::string::npos);
}

TEST(QgcPlan, ItemsAreCountedAgainstTheLimit) {
  std::string items;
  for (int i = 0; i < 20; ++i) items += (i ? "," : "") + item(16, 47.0 + 0.001 * i, 8.0, 10);
  EXPECT_NO_THROW((void)parse_qgc_plan(plan(items), "m", 20));
  EXPECT_NE(std::string([&] {
              try {
                (void)parse_qgc_plan(plan(items), "m", 19);
              } catch (const PathSpecError& e) {
                return std::string(e.what());
              }
              return std::string();
            }())
                .find("max_points = 19"),
            std::string::npos);
}

TEST(QgcPlan, TheProjectionCrossesTheAntimeridian) {
  const Vector3d e = geodetic_to_local(0.0, -179.999, 0.0, 179.999);
  EXPECT_NEAR(e.x(), 6378137.0 * 0.002 * kPi / 180, 1e-3);
  EXPECT_NEAR(e.y(), 0.0, 1e-3);
}

TEST(Waypoints, PathErrorsNameTheFile) {
  Waypoints w;
  w.xyz.resize(2, 3);
  w.xyz << 1, 1, 1, 1, 1, 1;
  try {
    (void)path_from_waypoints(w, PathOptions{}, -1, "path file 'dup.csv'");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("path file 'dup.csv': Path: waypoints: points 0 and 1 are duplicates"),
              std::string::npos);
  }
  w.xyz << 0, 0, 0, 1, 0, 0;
  w.closed = true;
  EXPECT_THROW((void)path_from_waypoints(w, PathOptions{}, -1, ""), std::invalid_argument);  // closed needs 3
  EXPECT_FALSE(path_from_waypoints(w, PathOptions{}, 0, "").closed());
}

TEST(Waypoints, AnErrorQuotesAtMost200BytesOfTheBadLineAndALongLineIsRefusedUncopied) {
  const std::string huge = csv_error("0,0,1\n" + std::string(8u << 20, '9') + "\n1,0,1\n");
  EXPECT_NE(huge.find("line 2: longer than 4096 bytes: '9999"), std::string::npos) << huge.substr(0, 300);
  EXPECT_LT(huge.size(), 300u);
  const std::string row = csv_error("0,0,1\n1,0," + std::string(3000, 'z') + "\n");
  EXPECT_NE(row.find("is not numeric"), std::string::npos);
  EXPECT_LT(row.size(), 330u);
}
