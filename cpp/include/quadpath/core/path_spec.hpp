#pragma once
/// The path grammar: one spec string names a built-in shape with its parameters, or a waypoint file. One
/// implementation, used by quadpath-node and bound to Python (quadpath.paths). The core reads no file: a file
/// spec asks the caller's PathFileReader for the text.
///
///   spec   := shape [":" param ("," param)*] | "csv:" FILE | "plan:" FILE | FILE
///   param  := key "=" number ("," number)*
///
/// A parameter's numbers run up to the next "key=", so a point needs no brackets: "line:start=0,0,1,end=10,0,1".
/// Each key takes a fixed count of numbers (1, a 2-D point, a 3-D point, or a list of 3-D points). A spec
/// that is neither a shape nor "csv:" / "plan:" is a file name when it contains '/' or '.'; a file ending in
/// ".plan" is a QGroundControl plan, any other a CSV (see waypoints.hpp).
#include <cstddef>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "quadpath/core/path.hpp"
#include "quadpath/core/waypoints.hpp"

namespace quadpath {

/// Where a spec's path comes from.
enum class PathSource { Shape, CsvFile, PlanFile };

/// Numbers of each parameter of a shape, by key.
using ShapeParams = std::vector<std::pair<std::string, std::vector<double>>>;

/// A parsed spec.
struct PathSpec {
  PathSource source{PathSource::Shape};
  std::string name;    ///< Shape name (Shape).
  std::string file;    ///< File name (CsvFile, PlanFile).
  ShapeParams params;  ///< The parameters given, in their order (Shape).
};

/// One parameter of a shape, with its default.
struct ShapeParam {
  std::string key;
  int count{1};                 ///< Numbers it takes: 1, 2 (x, y), 3 (x, y, z) or -3 (a list of >= 2 points).
  std::vector<double> value;    ///< Default (empty: required, or unused unless given).
  std::string doc;              ///< One line, with the unit.
};

/// A built-in shape: its name, what it is, and its parameters.
struct ShapeInfo {
  std::string name;
  std::string doc;
  std::vector<ShapeParam> params;
};

/// The built-in shapes (ellipse, hyperellipse, lemniscate, helix, line, polyline), their parameters and defaults.
[[nodiscard]] const std::vector<ShapeInfo>& path_shapes();

/// Reads a path file's text, at most `max_bytes` of it: the caller's file access (the core does none).
using PathFileReader = std::function<std::string(const std::string& file, std::size_t max_bytes)>;

/// Parses a spec (no file is read, no path built). Throws PathSpecError naming the spec and the problem.
[[nodiscard]] PathSpec parse_path_spec(const std::string& spec);

/// Builds a shape from its parameters (unknown keys, wrong counts and bad values are PathSpecError); the shape
/// decides whether it is closed (options.closed is ignored). The point count is bounded by options.max_points
/// before anything of that size is allocated.
[[nodiscard]] Path make_shape(const std::string& name, const ShapeParams& params, const PathOptions& options);

/// Builds the path a spec names. Files are read through `read_file` (PathSpecError without one) and parsed by
/// parse_waypoint_csv / parse_qgc_plan; `closed` < 0 keeps what the file says, 0 / 1 forces open / closed
/// (files only). Throws PathSpecError for the spec or file text, std::invalid_argument for a degenerate path.
[[nodiscard]] Path make_path(const std::string& spec, const PathOptions& options = {},
                             const PathFileReader& read_file = {}, int closed = -1);

/// The waypoints a file spec names, read through `read_file` (for the edges that need the waypoints as such).
[[nodiscard]] Waypoints read_waypoints(const PathSpec& spec, const PathOptions& options,
                                       const PathFileReader& read_file);

/// The grammar and every shape with its defaults, for --help and the README; lines start with `indent`.
[[nodiscard]] std::string path_spec_help(const std::string& indent = "  ");

}  // namespace quadpath
