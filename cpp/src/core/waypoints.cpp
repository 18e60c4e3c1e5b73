#include "quadpath/core/waypoints.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <string>

// nlohmann/json is used here only, privately (header-only, not part of the installed interface).
#include <nlohmann/json.hpp>

#include "quadpath/core/text_excerpt.hpp"

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
// WGS-84 ellipsoid.
constexpr double kWgs84A = 6378137.0;                   // semi-major axis [m]
constexpr double kWgs84F = 1.0 / 298.257223563;       // flattening
constexpr double kWgs84E2 = kWgs84F * (2.0 - kWgs84F);  // first eccentricity squared
// JSON nesting deeper than this is refused before it is built (a .plan nests about 5 levels).
constexpr int kMaxJsonDepth = 64;
// Two plan items closer than this are the same position [m].
constexpr double kSamePosition = 1e-6;

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A whole token as a number (strtod: also "inf", "nan"); false when it is not one.
bool to_number(const std::string& t, double& v) {
  if (t.empty()) return false;
  char* end = nullptr;
  v = std::strtod(t.c_str(), &end);
  return end != t.c_str() && *end == '\0';
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string::size_type start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    out.push_back(trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace

Waypoints parse_waypoint_csv(const std::string& text, const std::string& source, int max_points) {
  const std::string file = "path file '" + source + "'";
  Waypoints w;
  std::vector<std::string> names;  // column names from the header, else x, y, z[, yaw[, speed]]
  std::vector<std::vector<double>> rows;
  std::vector<int> row_lines;
  bool first_row = true;
  int line_no = 0;
  std::string::size_type pos = 0;
  while (pos <= text.size()) {
    const auto nl = text.find('\n', pos);
    const std::size_t length = (nl == std::string::npos ? text.size() : nl) - pos;
    ++line_no;
    if (length > kMaxLineBytes) {  // refused before it is copied; its start quoted
      throw PathSpecError(file + " line " + std::to_string(line_no) + ": longer than " + std::to_string(kMaxLineBytes) +
                          " bytes: '" + excerpt(std::string_view(text).substr(pos, length)) + "'");
    }
    const std::string line = text.substr(pos, length);
    pos = nl == std::string::npos ? text.size() + 1 : nl + 1;
    const std::string t = trim(line);
    if (t.empty()) continue;
    if (t[0] == '#') {
      if (lower(trim(t.substr(1))) == "closed") w.closed = true;
      continue;
    }
    const std::vector<std::string> tokens = split_csv(t);
    std::vector<double> row;
    bool numeric = true;
    for (const auto& tok : tokens) {
      double v = 0.0;
      if (!to_number(tok, v)) {
        numeric = false;
        break;
      }
      row.push_back(v);
    }
    const std::string where = file + " line " + std::to_string(line_no) + ": ";
    if (!numeric) {
      if (!first_row) {
        throw PathSpecError(where + "row " + std::to_string(rows.size() + 1) + " is not numeric: '" + excerpt(t) + "'");
      }
      for (const auto& tok : tokens) names.push_back(lower(tok));
      first_row = false;
      continue;
    }
    if (first_row) {
      if (row.size() < 3 || row.size() > 5) {
        throw PathSpecError(where + "expected 3 (x,y,z), 4 (x,y,z,yaw) or 5 (x,y,z,yaw,speed) columns, got " +
                            std::to_string(row.size()));
      }
      names = {"x", "y", "z", "yaw", "speed"};
      names.resize(row.size());
      first_row = false;
    }
    if (row.size() != names.size()) {
      throw PathSpecError(where + "row " + std::to_string(rows.size() + 1) + " has " + std::to_string(row.size()) +
                          " fields, expected " + std::to_string(names.size()));
    }
    if (static_cast<long long>(rows.size()) >= max_points) {
      throw PathSpecError(where + "more than PathOptions.max_points = " + std::to_string(max_points) + " waypoints");
    }
    rows.push_back(std::move(row));
    row_lines.push_back(line_no);
  }
  auto column = [&](std::initializer_list<const char*> aliases) {
    for (const char* a : aliases) {
      const auto it = std::find(names.begin(), names.end(), a);
      if (it != names.end()) return static_cast<int>(it - names.begin());
    }
    return -1;
  };
  const int cx = column({"x"}), cy = column({"y"}), cz = column({"z"});
  const int cyaw = column({"yaw"}), cyaw_deg = column({"yaw_deg"}), cspeed = column({"speed", "speed_limit"});
  if (rows.empty() && names.empty()) throw PathSpecError(file + " has no waypoints");
  for (const auto& [need, col] : {std::pair<const char*, int>{"x", cx}, {"y", cy}, {"z", cz}}) {
    if (col < 0) {
      std::string cols;
      for (const auto& n : names) cols += (cols.empty() ? "" : ", ") + n;
      throw PathSpecError(file + ": missing column '" + need + "' (columns: " + cols + ")");
    }
  }
  if (cyaw >= 0 && cyaw_deg >= 0) throw PathSpecError(file + ": give a yaw or a yaw_deg column, not both");
  if (rows.empty()) throw PathSpecError(file + " has no waypoints");
  if (rows.size() < 2) throw PathSpecError(file + ": needs at least 2 waypoints, found " + std::to_string(rows.size()));
  w.xyz.resize(static_cast<Eigen::Index>(rows.size()), 3);
  const int cy_any = cyaw >= 0 ? cyaw : cyaw_deg;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const std::vector<double>& r = rows[i];
    const std::string where = file + " line " + std::to_string(row_lines[i]) + ": row " + std::to_string(i + 1) + ": ";
    for (int c : {cx, cy, cz, cy_any}) {
      if (c >= 0 && !std::isfinite(r[static_cast<std::size_t>(c)])) throw PathSpecError(where + "NaN or inf");
    }
    w.xyz.row(static_cast<Eigen::Index>(i)) << r[static_cast<std::size_t>(cx)], r[static_cast<std::size_t>(cy)],
        r[static_cast<std::size_t>(cz)];
    if (cy_any >= 0) {
      const double y = r[static_cast<std::size_t>(cy_any)];
      w.yaw.push_back(cyaw_deg >= 0 ? wrap_angle(y * kDegToRad) : y);
    }
    if (cspeed >= 0) {
      const double v = r[static_cast<std::size_t>(cspeed)];
      if (std::isnan(v) || !(v > 0.0)) throw PathSpecError(where + "speed must be > 0 [m/s] (inf = no limit)");
      w.speed_limit.push_back(v);
    }
  }
  return w;
}

namespace {
/// Earth-centred, Earth-fixed position of a point on the WGS-84 ellipsoid (height 0) [m].
Vector3d ecef(double lat, double lon) {
  const double s = std::sin(lat);
  const double n = kWgs84A / std::sqrt(1.0 - kWgs84E2 * s * s);  // prime-vertical radius of curvature
  return {n * std::cos(lat) * std::cos(lon), n * std::cos(lat) * std::sin(lon), n * (1.0 - kWgs84E2) * s};
}
}  // namespace

Vector3d geodetic_to_local(double lat_deg, double lon_deg, double lat0_deg, double lon0_deg) {
  const double lat0 = lat0_deg * kDegToRad, lon0 = lon0_deg * kDegToRad;
  const Vector3d d = ecef(lat_deg * kDegToRad, lon_deg * kDegToRad) - ecef(lat0, lon0);
  const double sl = std::sin(lat0), cl = std::cos(lat0), so = std::sin(lon0), co = std::cos(lon0);
  // East and north components of the offset in the tangent plane at the origin; up is left to the caller.
  return {-so * d.x() + co * d.y(), -sl * co * d.x() - sl * so * d.y() + cl * d.z(), 0.0};
}

Waypoints parse_qgc_plan(const std::string& text, const std::string& source, int max_points) {
  using nlohmann::json;
  const std::string file = "plan file '" + source + "'";
  json doc;
  try {
    doc = json::parse(text, [](int depth, json::parse_event_t, json&) {
      if (depth > kMaxJsonDepth) throw PathSpecError("JSON nested deeper than " + std::to_string(kMaxJsonDepth));
      return true;
    });
  } catch (const PathSpecError& e) {
    throw PathSpecError(file + ": " + e.what());
  } catch (const json::exception& e) {
    throw PathSpecError(file + ": not valid JSON (" + excerpt(e.what()) + ")");
  }
  if (!doc.is_object() || !doc.contains("mission") || !doc["mission"].is_object() ||
      !doc["mission"].contains("items") || !doc["mission"]["items"].is_array()) {
    throw PathSpecError(file + ": not a QGroundControl plan (no mission.items array)");
  }
  const json& mission = doc["mission"];
  const json& items = mission["items"];
  auto number = [](const json& j) {
    return j.is_number() ? j.get<double>() : std::numeric_limits<double>::quiet_NaN();
  };
  double home_alt = std::numeric_limits<double>::quiet_NaN();
  if (mission.contains("plannedHomePosition") && mission["plannedHomePosition"].is_array() &&
      mission["plannedHomePosition"].size() >= 3) {
    home_alt = number(mission["plannedHomePosition"][2]);
  }

  Waypoints w;
  std::vector<Vector3d> pts;
  std::vector<double> heading;  // NaN = none given
  std::vector<double> speed;
  double current_speed = std::numeric_limits<double>::infinity();
  bool any_heading = false, any_speed = false;
  double lat0 = 0.0, lon0 = 0.0;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const json& it = items[i];
    const std::string where = file + " item " + std::to_string(i) + ": ";
    if (!it.is_object()) throw PathSpecError(where + "not an object");
    const std::string type = it.contains("type") && it["type"].is_string() ? it["type"].get<std::string>() : "";
    if (type == "ComplexItem") {
      throw PathSpecError(where + "a ComplexItem (survey, corridor or structure scan) is not supported; "
                                  "export it as waypoints in QGroundControl");
    }
    if (type != "SimpleItem") throw PathSpecError(where + "unknown item type '" + excerpt(type) + "'");
    if (!it.contains("command") || !it["command"].is_number_integer())
      throw PathSpecError(where + "no integer 'command'");
    const int command = it["command"].get<int>();
    if (!it.contains("params") || !it["params"].is_array() || it["params"].size() < 7)
      throw PathSpecError(where + "'params' must be an array of 7 values");
    const json& p = it["params"];
    if (command == 178) {  // MAV_CMD_DO_CHANGE_SPEED: params[0] speed type, params[1] speed [m/s]
      const double type_code = number(p[0]);
      const double v = number(p[1]);
      if ((type_code == 0.0 || type_code == 1.0) && v > 0.0 && std::isfinite(v)) {
        current_speed = v;
        any_speed = true;
        if (!speed.empty()) speed.back() = v;  // from the last waypoint on
      } else {
        w.notes.push_back(where + "DO_CHANGE_SPEED without a ground or air speed > 0: ignored");
      }
      continue;
    }
    static const int kPositional[] = {16, 17, 18, 19, 21, 22, 31, 82};
    if (std::find(std::begin(kPositional), std::end(kPositional), command) == std::end(kPositional)) {
      w.notes.push_back(where + "command " + std::to_string(command) + " has no position: skipped");
      continue;
    }
    const int frame = it.contains("frame") && it["frame"].is_number_integer() ? it["frame"].get<int>() : 3;
    const double lat = number(p[4]), lon = number(p[5]), alt = number(p[6]);
    if (!(std::isfinite(lat) && std::abs(lat) <= 90.0 && std::isfinite(lon) && std::abs(lon) <= 180.0)) {
      throw PathSpecError(where + "latitude / longitude (params[4], params[5]) missing or out of range");
    }
    if (!std::isfinite(alt)) throw PathSpecError(where + "altitude (params[6]) missing");
    double z = alt;
    if (frame == 0 || frame == 5) {  // MAV_FRAME_GLOBAL(_INT): AMSL
      if (!std::isfinite(home_alt))
        throw PathSpecError(where + "an AMSL altitude (frame " + std::to_string(frame) +
                            ") needs mission.plannedHomePosition's altitude");
      z = alt - home_alt;
    } else if (frame != 3 && frame != 6) {  // MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
      throw PathSpecError(where + "frame " + std::to_string(frame) +
                          " is not supported (relative 3, 6 or AMSL 0, 5; terrain frames need terrain data)");
    }
    if (pts.empty()) {
      lat0 = lat;
      lon0 = lon;
    }
    Vector3d q = geodetic_to_local(lat, lon, lat0, lon0);
    q.z() = z;
    const double yaw_param = number(p[3]);  // heading [deg], clockwise from north
    const double h = (command == 16 || command == 82) && std::isfinite(yaw_param) ? yaw_param : std::nan("");
    if (!pts.empty() && (q - pts.back()).norm() <= kSamePosition) {
      w.notes.push_back(where + "at the same position as the previous waypoint: merged");
      if (std::isfinite(h)) heading.back() = h;
      continue;
    }
    if (static_cast<long long>(pts.size()) >= max_points) {
      throw PathSpecError(where + "more than PathOptions.max_points = " + std::to_string(max_points) + " waypoints");
    }
    pts.push_back(q);
    heading.push_back(h);
    any_heading = any_heading || std::isfinite(h);
    speed.push_back(current_speed);
  }
  if (pts.size() < 2) {
    throw PathSpecError(file + ": needs at least 2 waypoints with a position, found " + std::to_string(pts.size()));
  }
  w.xyz.resize(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) w.xyz.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  if (any_heading) {
    // Waypoints without a heading keep the previous one (the first ones take the first given).
    double last = *std::find_if(heading.begin(), heading.end(), [](double v) { return std::isfinite(v); });
    for (double h : heading) {
      if (std::isfinite(h)) last = h;
      // NED heading (clockwise from north) -> ENU yaw (counter-clockwise from east).
      w.yaw.push_back(wrap_angle(kPi / 2.0 - last * kDegToRad));
    }
  }
  if (any_speed) w.speed_limit = speed;
  return w;
}

Path path_from_waypoints(const Waypoints& waypoints, PathOptions options, int closed, const std::string& source) {
  options.closed = closed < 0 ? waypoints.closed : closed > 0;
  try {
    return Path(waypoints.xyz, options, waypoints.yaw, waypoints.speed_limit);
  } catch (const PathSpecError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source.empty() ? std::string(e.what()) : source + ": " + e.what());
  }
}

}  // namespace quadpath
