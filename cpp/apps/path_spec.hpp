#pragma once
/// Reference paths for the executables: built-in specs (the paper's ellipse and hyperellipse, ...) and CSV files.
#include <string>
#include <vector>

#include "quadpath/path.hpp"

namespace quadpath::apps {

/// Waypoints read from a file or a message, before resampling.
struct Waypoints {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> xyz;  ///< N x 3 [m].
  std::vector<double> yaw;                                        ///< N values or empty [rad].
  bool closed{false};                                             ///< A '# closed' comment line was present.
};

/// Builds the path named by `spec` with resampling `spacing` [m]:
///  - "ellipse[:a=8,b=4,z=1]": x = a cos t, y = b sin t (Section VI-A; models.md section 1), closed;
///  - "hyperellipse[:a=6,b=6,n=4,z=1.8]": x = ±a cos^(2/n) t, y = ±b sin^(2/n) t (Section VI-A), closed;
///  - "line[:length=500,z=1]": from (0, 0, z) along +x, open (Table I: a 500 m straight path);
///  - "lemniscate[:a=6,z=1.5]": figure-eight of Gerono, x = a cos t, y = a sin t cos t, closed;
///  - "helix[:radius=3,pitch=1,turns=3,z0=1]": open;
///  - "csv:FILE" or a FILE name: rows "x,y,z[,yaw]" (yaw [rad]), optional header naming the columns,
///    '#' comments; closed if `closed_csv` > 0, open if 0, else as a '# closed' comment line says.
/// The same specs and defaults as quadpath.paths.from_spec in Python.
/// Throws UsageError naming the problem (unknown spec or parameter, unreadable file, bad row) and
/// std::invalid_argument from the core for a degenerate path.
[[nodiscard]] Path make_path(const std::string& spec, double spacing, int closed_csv);

/// Reads a CSV path file (see make_path). Throws UsageError with the file name and line number.
[[nodiscard]] Waypoints read_path_csv(const std::string& file);

/// The built-in spec names, for --help.
[[nodiscard]] const char* builtin_path_help() noexcept;

}  // namespace quadpath::apps
