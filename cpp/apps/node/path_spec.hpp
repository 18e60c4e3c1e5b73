#pragma once
/// Reference paths for the executables: the core's path grammar (quadpath/core/path_spec.hpp), with the file reading
/// that the core leaves to its callers (regular files only, at most PathOptions::max_file_bytes).
#include <string>

#include "quadpath/core/path.hpp"
#include "quadpath/core/path_spec.hpp"
#include "quadpath/core/waypoints.hpp"

namespace quadpath::apps {

/// Waypoints read from a file or a message, before resampling.
using Waypoints = quadpath::Waypoints;

/// Builds the path named by `spec` (see path_spec_help()) with `options`; `closed_file` > 0 / 0 forces a
/// waypoint file closed / open, < 0 keeps what the file says. Throws UsageError naming the problem (bad spec,
/// unreadable file, bad row) and std::invalid_argument from the core for a degenerate path.
[[nodiscard]] Path make_path(const std::string& spec, const PathOptions& options, int closed_file);
/// The same with default options but the spacing [m].
[[nodiscard]] Path make_path(const std::string& spec, double spacing, int closed_file);

/// The text of a path file: a regular file of at most `max_bytes`. Throws UsageError naming the file.
[[nodiscard]] std::string read_path_file(const std::string& file, std::size_t max_bytes);

/// The path grammar and built-in shapes with their defaults, for --help.
[[nodiscard]] std::string builtin_path_help();

}  // namespace quadpath::apps
