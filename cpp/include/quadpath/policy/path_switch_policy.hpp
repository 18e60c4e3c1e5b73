#pragma once
/// The onboard node's policy for a new path in flight (issue 9), beside CommandPolicy and as pure: when a path
/// message that passed the wire check may be handed to the builder (one build at a time, at most one started per
/// min_interval, the newest waiting message winning), what a refusal or a switch counts, and when the status
/// channel announces it. It knows no clock, thread or socket: every time is an argument (a test drives it with a
/// fake clock) and the app does the copying, the building and the swap. Construct once (validates, may throw
/// std::invalid_argument); every other call allocates nothing and throws nothing.
///
/// What a switch means for the controller is the controller's own start: the node builds a new
/// PathFollowingController for the new path, so its progress tracker searches the whole new path once from the
/// vehicle's position (re-acquisition), the stall check (Status::Stalled) restarts, an open path's end-reached
/// hold is left (the new path is tracked from its closest point), and the yaw reference is the new path's
/// (tangent, fixed or per-point as configured; the yaw error is bounded by K_s tanh(K x~) like any other).
#include <array>
#include <cstdint>

#include "quadpath/policy/command_policy.hpp"

namespace quadpath {

/// Why a path message was refused. The values are controller_status_t's PATH_* codes
/// (lcm_types/controller_status_t.lcm; quadpath-node static_asserts that they match).
enum class PathRefusal : int8_t {
  None = 0,         ///< Not refused (PATH_OK).
  Undecodable = 1,  ///< Not a path message, or a length that does not fit the datagram.
  TooLarge = 2,     ///< More points than allowed, as sent or once resampled.
  Invalid = 3,      ///< NaN/inf coordinates, or a path the core (or the controller's config) refuses.
};
/// Number of PathRefusal values (the size of the per-reason counters).
inline constexpr int kPathRefusalCount = 4;

/// "none", "undecodable", "too large", "invalid".
[[nodiscard]] const char* to_string(PathRefusal r) noexcept;

/// Settings of the path switch policy, validated once.
struct PathSwitchConfig {
  /// At most one new path is handed to the builder per this interval, and a refusal is announced at most this
  /// often; a path arriving sooner waits, and a newer one replaces it (the newest wins) [s]. In [0, 3600].
  double min_interval{0.25};

  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// Counts since construction (the wait for a first path at start-up included).
struct PathSwitchCounters {
  int64_t received{0};    ///< Messages on the path channel, decodable or not.
  int64_t refused{0};     ///< Refused, for any reason.
  std::array<int64_t, kPathRefusalCount> refused_by{};  ///< Refused, per PathRefusal value (index 0 stays 0).
  PathRefusal last_refusal{PathRefusal::None};          ///< The reason of the last refusal.
  int64_t superseded{0};  ///< Passed the wire check but replaced by a newer one before its build began.
  int64_t builds{0};      ///< Handed to the builder.
  int64_t switches{0};    ///< Built and swapped in (the first path of the flight not counted).
};

/// The node's path switch policy. For each message on the path channel: on_received(); then on_refused() when the
/// wire check refuses it, else on_staged() once its bytes are kept (replacing any waiting one). At each cycle
/// boundary: build_due() says whether to hand the waiting message to the builder now; when the builder's outcome
/// is taken, on_built() with PathRefusal::None (swapped in) or the reason it was refused. announce_due() says when
/// to publish a status message at once (a switch at once, refusals at most once per min_interval).
class PathSwitchPolicy {
 public:
  explicit PathSwitchPolicy(const PathSwitchConfig& config = {});

  /// A message arrived on the path channel.
  void on_received() noexcept;
  /// A message was refused before any build (by the wire check, or while waiting for the first path).
  void on_refused(PathRefusal reason, const PolicyTime& now) noexcept;
  /// A message passed the wire check and its bytes now wait for the builder (a waiting one is superseded).
  void on_staged() noexcept;
  /// True when the waiting message should be handed to the builder at `now`: one waits, no build is outstanding,
  /// and min_interval has passed since the last one was handed over. Marks the build outstanding.
  [[nodiscard]] bool build_due(const PolicyTime& now) noexcept;
  /// The outstanding build ended at `now`: swapped in (PathRefusal::None) or refused for `outcome`.
  void on_built(PathRefusal outcome, const PolicyTime& now) noexcept;
  /// True when a status message should be published at `now`: a switch not yet announced, or a refusal not yet
  /// announced and min_interval since the last announcement. Marks it announced.
  [[nodiscard]] bool announce_due(const PolicyTime& now) noexcept;

  /// A message waits for the builder.
  [[nodiscard]] bool waiting() const noexcept { return waiting_; }
  /// A build was handed over and its outcome not yet taken.
  [[nodiscard]] bool building() const noexcept { return building_; }
  /// Monotonic time of the last switch [ns]; meaningful when counters().switches > 0.
  [[nodiscard]] int64_t last_switch_ns() const noexcept { return last_switch_ns_; }
  [[nodiscard]] const PathSwitchCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const PathSwitchConfig& config() const noexcept { return config_; }

 private:
  PathSwitchConfig config_;
  int64_t interval_ns_;
  bool waiting_{false};
  bool building_{false};
  bool built_once_{false};
  int64_t last_build_ns_{0};
  int64_t last_switch_ns_{0};
  bool switch_unannounced_{false};
  bool refusal_unannounced_{false};
  bool announced_once_{false};
  int64_t last_announce_ns_{0};
  PathSwitchCounters counters_{};
};

}  // namespace quadpath
