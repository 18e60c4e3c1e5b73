#pragma once
/// quadpath-node's path builder (issue 9): a new path in flight is decoded, validated and built into its own
/// PathFollowingController on a worker thread, never on the control loop's, and handed over lock-free.
///
/// The loop thread (which must not allocate or block) only copies a datagram that passed the wire check
/// (msg_guard.hpp) into one of two staging buffers allocated here, of the largest size the check accepts, hands
/// it over, later takes the worker's outcome with one atomic exchange, swaps the controller pointer at a cycle
/// boundary, and gives the outcome (now holding the old path) back to be destroyed on the worker. When to hand a
/// path over, one build at a time, is quadpath::PathSwitchPolicy's decision; this class is only the mechanism,
/// and relies on it: hand_over() only when no outcome is outstanding.
///
/// Re-acquisition: the new controller's progress tracker searches the whole new path once for the closest point
/// to the vehicle. The worker does that search, with the newest accepted pose the loop gave it (set_pose()), by
/// one untimed update of the new controller (no stall check, nothing else kept); the loop's first update on the
/// new path then searches the window around it, and again the whole path only if the distance to the path jumped
/// by more than reacquire_distance since (the controller's own rule). Without a pose yet, the loop's first update
/// searches the whole path.
///
/// The path now in use is republished (--path-out-channel) by the worker, on an LCM instance of its own (its own
/// socket and liblcm's transmit lock): sending a path_t of up to --max-path-points (3.2 MB at the default 100000)
/// takes milliseconds, which would otherwise be the loop's, and on the loop's instance its lock would make the
/// next command wait for it. A path answered on request is still the loop's (rate-limited, as before).
///
/// The worker runs at normal priority (SCHED_OTHER, nice 10) whatever the loop's, and off the loop's CPU when
/// the node is pinned (--cpu) and another CPU is allowed: a build never preempts a deadline. Its allocations are
/// not the loop thread's (the node's allocation counter is thread-local to the loop).
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <lcm/lcm.h>

#include "node/node_options.hpp"
#include "quadpath/core/controller.hpp"
#include "quadpath/policy/path_switch_policy.hpp"

namespace quadpath::apps {

/// A path the node flies: its controller and the path_t published for it on --path-out-channel.
struct FlightPath {
  FlightPath(Path path, const NodeOptions& o, const std::string& name, int64_t utime);
  PathFollowingController controller;
  std::vector<uint8_t> message;  ///< The encoded path_t of the resampled path (name and utime as given).
  int64_t utime{0};              ///< path_t.utime as its sender stamped it (identifies the path) [us].
  bool prelocated{false};        ///< The whole-path search was done on the worker, from the pose given.
};

/// What one build gave: the new path, or why it was refused. Given back with retire() once taken, holding
/// whatever the loop swapped into it (the old path), so that both are destroyed on the worker.
struct BuildOutcome {
  std::unique_ptr<FlightPath> path;  ///< The new path; null when refused.
  PathRefusal refusal{PathRefusal::None};
  std::string reason;                ///< Why it was refused.
  BuildOutcome* next_retired{nullptr};
};

class PathBuilder {
 public:
  /// Allocates (and touches) the two staging buffers of max_path_bytes() for the options' --max-path-points,
  /// opens the worker's LCM instance at `lcm_url` (with a --path-out-channel) and starts the worker. `name`: the
  /// name the built paths are published under. `loop_cpu`: the CPU the loop is pinned to (-1: none). Throws
  /// std::runtime_error when the thread or its eventfd cannot be made; without its LCM instance (a warning on
  /// stderr) the loop publishes the path itself.
  PathBuilder(const NodeOptions& options, std::string name, int loop_cpu, const std::string& lcm_url = "");
  /// Stops and joins the worker; frees whatever was not taken or retired.
  ~PathBuilder();
  PathBuilder(const PathBuilder&) = delete;
  PathBuilder& operator=(const PathBuilder&) = delete;

  // ---- loop thread: allocate nothing, never block ----
  /// The bytes a staging buffer holds [bytes]: a datagram that passed check_path() always fits.
  [[nodiscard]] std::size_t capacity() const noexcept { return capacity_; }
  /// Copies a datagram that passed check_path() into the staging buffer, replacing what waited there; false
  /// (nothing copied) when it is larger than capacity().
  bool stage(const void* data, std::size_t size) noexcept;
  /// Hands the staged datagram to the worker. Only when PathSwitchPolicy::build_due() says so.
  void hand_over() noexcept;
  /// The outcome of the build handed over, once ready (else null). The caller owns it until retire().
  [[nodiscard]] BuildOutcome* take() noexcept;
  /// Gives an outcome back to be destroyed on the worker (with the old path the caller swapped into it).
  void retire(BuildOutcome* outcome) noexcept;
  /// Has the worker publish `path` (the one now in use, which the loop only retires after a later switch) on
  /// --path-out-channel; false when the worker cannot (no LCM instance of its own): the caller publishes it.
  bool publish(const FlightPath* path) noexcept;
  /// The vehicle's newest accepted pose x = [x, y, z, psi] [m, rad], for the worker's re-acquisition (a seqlock:
  /// never blocks).
  void set_pose(const Vector4d& pose) noexcept;

  /// Builds done on the worker since start (for tests).
  [[nodiscard]] int64_t builds_done() const noexcept { return builds_done_.load(std::memory_order_acquire); }
  /// Outcomes destroyed on the worker since start (for tests).
  [[nodiscard]] int64_t retired_done() const noexcept { return retired_done_.load(std::memory_order_acquire); }
  /// Paths the worker published since start (for tests).
  [[nodiscard]] int64_t published() const noexcept { return published_.load(std::memory_order_acquire); }
  /// Time the worker took to send the last path it published [us] (-1: none yet).
  [[nodiscard]] double last_publish_us() const noexcept { return last_publish_us_.load(std::memory_order_acquire); }

 private:
  void run() noexcept;
  void wake() noexcept;
  void destroy_retired() noexcept;
  [[nodiscard]] BuildOutcome* build(const uint8_t* data, std::size_t size) noexcept;
  /// The newest pose set_pose() gave; false before the first.
  [[nodiscard]] bool read_pose(Vector4d& pose) const noexcept;

  const NodeOptions& o_;
  std::string name_;
  int loop_cpu_;
  std::size_t capacity_;
  std::unique_ptr<uint8_t[]> buffers_[2];
  std::size_t staged_size_{0};  // loop only: the bytes waiting in buffers_[staging_]
  int staging_{0};              // loop only: the buffer the loop writes into
  std::atomic<int> job_{-1};    // the buffer handed over (-1: none); its size in job_size_
  std::size_t job_size_{0};
  std::atomic<BuildOutcome*> outcome_{nullptr};
  std::atomic<BuildOutcome*> retired_{nullptr};  // a stack of outcomes to destroy
  std::atomic<uint64_t> pose_seq_{0};  // seqlock: odd while the loop writes, 0 before the first pose
  std::atomic<double> pose_[4] = {};
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> builds_done_{0};
  std::atomic<int64_t> retired_done_{0};
  std::atomic<const FlightPath*> to_publish_{nullptr};
  std::atomic<int64_t> published_{0};
  std::atomic<double> last_publish_us_{-1.0};
  lcm_t* lcm_{nullptr};  // the worker's own instance, for publishing only
  int wake_fd_{-1};
  std::thread worker_;
};

}  // namespace quadpath::apps
