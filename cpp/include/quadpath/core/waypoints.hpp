#pragma once
/// Waypoint missions as text: CSV waypoint files and QGroundControl .plan missions, parsed from their text (the
/// core reads no file: the caller passes the text in). One reader per format, used by quadpath-node and Python.
#include <stdexcept>
#include <string>
#include <vector>

#include "quadpath/core/path.hpp"

namespace quadpath {

/// A bad path spec or path file text: names the spec or file, the line or item, and the problem.
class PathSpecError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Waypoints read from a file or a message, before resampling.
struct Waypoints {
  PointRows xyz;                    ///< N x 3, world ENU [m].
  std::vector<double> yaw;          ///< N values or empty [rad], ENU (counter-clockwise from east).
  std::vector<double> speed_limit;  ///< N values or empty [m/s]; waypoint i's limit holds from it to the next; +inf = none.
  bool closed{false};               ///< The file says the path is closed (a '# closed' line in a CSV).
  std::vector<std::string> notes;   ///< What the reader skipped or merged (items without a position, ...).
};

/// Parses a CSV waypoint file's text. Rows "x,y,z[,yaw[,speed]]" [m, rad, m/s], or any order with a header
/// naming the columns: x, y, z, and optionally yaw [rad] or yaw_deg [deg], and speed (alias speed_limit) [m/s],
/// the limit from that waypoint on (inf = none); other columns are ignored. '#' lines are comments; a '# closed'
/// line marks a closed path. `source` names the file in messages. Throws PathSpecError naming the source, line
/// and row; more than `max_points` rows are refused as soon as they are met.
[[nodiscard]] Waypoints parse_waypoint_csv(const std::string& text, const std::string& source, int max_points);

/// Parses a QGroundControl .plan file's text (JSON: mission.items). Each SimpleItem that is a navigation command
/// with a position (MAV_CMD_NAV_WAYPOINT 16, LOITER_UNLIM 17, LOITER_TURNS 18, LOITER_TIME 19, LAND 21,
/// TAKEOFF 22, LOITER_TO_ALT 31, SPLINE_WAYPOINT 82) is a waypoint at params[4..6] = latitude, longitude [deg],
/// altitude [m]; DO_CHANGE_SPEED (178, ground or air speed) sets the speed limit from the last waypoint on;
/// params[3] of a waypoint is its heading [deg, clockwise from north] (null = keep the previous one).
/// Projection: x, y = the east and north components of the WGS-84 (ECEF) offset from the first waypoint, both
/// taken on the ellipsoid: the local tangent plane at the first waypoint, meant for missions of a few km (tested:
/// a 0.01 deg northward offset, 1.1 km, lies within 1 mm of the meridian arc).
/// z = the altitude above home: params[6] for the relative frames (3, 6), params[6] minus
/// plannedHomePosition's altitude for the AMSL frames (0, 5); terrain frames are refused. ComplexItems (surveys)
/// are refused; commands without a position are skipped and noted; consecutive items at the same position are
/// merged and noted. Throws PathSpecError naming the source and item.
[[nodiscard]] Waypoints parse_qgc_plan(const std::string& text, const std::string& source, int max_points);

/// The Path through `waypoints` built with `options`; closed as the file says when `closed` < 0, else closed
/// when > 0. Errors of the path itself (duplicates, ...) are std::invalid_argument prefixed with `source`.
[[nodiscard]] Path path_from_waypoints(const Waypoints& waypoints, PathOptions options, int closed,
                                       const std::string& source);

/// Local ENU [m] of a WGS-84 latitude / longitude [deg] around an origin, by the tangent-plane projection
/// parse_qgc_plan() uses (x east, y north, both on the ellipsoid); z = 0, the height is the caller's.
[[nodiscard]] Vector3d geodetic_to_local(double lat_deg, double lon_deg, double lat0_deg, double lon0_deg);

}  // namespace quadpath
