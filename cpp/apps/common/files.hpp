#pragma once
/// Files named by a user on the command line: read only when they are regular files of a bounded size, and
/// written without following a symlink or blocking on a FIFO. Errors are UsageError naming the file.
#include <cstddef>
#include <string>

namespace quadpath::apps {

/// Default limit of a config file [bytes].
inline constexpr std::size_t kMaxConfigFileBytes = std::size_t{1} << 20;
/// The longest line of a config file [bytes]: room for a 4096-character value and its key.
inline constexpr std::size_t kMaxConfigLineBytes = 8192;

/// The whole content of the regular file at `path`, at most `max_bytes`. `what` names it in errors ("config
/// file"). A FIFO, device, socket or directory is refused before it is opened for reading (`stat` first,
/// then the opened file is checked again, so one swapped in between is refused too; never blocks).
/// Throws UsageError: "cannot read <what> '<path>': <reason>".
[[nodiscard]] std::string read_user_file(const std::string& path, std::size_t max_bytes, const std::string& what);

/// Checks that `path` can be written as an output file before the run starts: its folder exists, and it is
/// absent or a regular file (not a symlink, FIFO, device or directory). Throws UsageError naming it.
void check_output_path(const std::string& path, const std::string& what);

/// Writes `text` to `path`, created or replaced as a regular file; never through a symlink, never blocking
/// on a FIFO. Returns "" on success, else the reason (for a warning: a run is not failed at its end).
[[nodiscard]] std::string write_output_file(const std::string& path, const std::string& text);

}  // namespace quadpath::apps
