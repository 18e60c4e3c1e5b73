#pragma once
/// quadpath-node's path over LCM: the path_t it publishes, and the ones it takes on --path-channel (the first at
/// start-up, new ones in flight: path_builder.hpp), checked (msg_guard.hpp), bounded by --max-path-points before
/// anything is resampled, and built, or refused with a controller_status_t PATH_* code (quadpath::PathRefusal).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include <lcm/lcm.h>

#include "common/event_loop.hpp"
#include "node/node_options.hpp"
#include "quadpath/core/path.hpp"
#include "quadpath/policy/path_switch_policy.hpp"
#include "quadpath_msgs/path_t.hpp"

namespace quadpath::apps {

/// path_t.name: a longer one is refused (and a published one cut there).
inline constexpr std::size_t kPathNameChars = 255;

/// The path message of `path`, named `name` (cut to kPathNameChars) and stamped `utime` [us].
[[nodiscard]] quadpath_msgs::path_t path_message(const Path& path, const std::string& name, int64_t utime = 0);

/// One path_t datagram made into a Path, or the reason it is refused.
struct DecodedPath {
  std::optional<Path> path;
  PathRefusal refusal{PathRefusal::None};
  std::string reason;   ///< Why it was refused, for an error line.
  int64_t utime{0};     ///< path_t.utime as its sender stamped it [us].
};

/// Checks, decodes, bounds and builds one datagram from the path channel (allocates: never on the loop thread).
/// Needs the options' path options (spacing, corners, --max-path-points) and controller config.
[[nodiscard]] DecodedPath decode_path(const void* data, std::size_t size, const NodeOptions& o);

/// The path taken from path_t messages, and what was refused on the way.
struct PathIntake {
  std::optional<Path> path;
  int64_t refused{0};        ///< path_t messages refused.
  int8_t last_refusal{0};    ///< controller_status_t.PATH_* code of the last refusal (PATH_OK: none).
  int64_t utime{0};          ///< path_t.utime of the path taken [us].
  std::string last_reason;   ///< Why the last one was refused, for the error line.
  int signal{0};             ///< The stop signal that ended the wait (0: none).
};

/// One datagram from the path channel: decode_path() into in.path, or refused (counted, with its reason).
void take_path(const void* data, std::size_t size, const NodeOptions& o, PathIntake& in);

/// Waits up to --path-wait for one acceptable path_t on --path-channel (before the loop: allocation is fine
/// here), watching the stop signals. Refused messages are counted (also in `paths`) and the wait goes on.
[[nodiscard]] PathIntake receive_path(lcm_t* lcm, const NodeOptions& o, StopSignals& signals, PathSwitchPolicy& paths);

}  // namespace quadpath::apps
