#include "node/path_builder.hpp"

#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <stdexcept>
#include <utility>

#include "common/msg_guard.hpp"
#include "node/node_path.hpp"

namespace quadpath::apps {
namespace {

/// The worker's nice value: below the loop's share whenever they compete for a CPU.
constexpr int kWorkerNice = 10;

/// Normal priority and, when the loop is pinned, every other CPU (best effort: a refusal leaves it as it was).
void worker_scheduling(int loop_cpu) noexcept {
  sched_param normal{};
  normal.sched_priority = 0;
  (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);  // never SCHED_FIFO beside the loop
  (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), kWorkerNice);  // this thread only
  if (loop_cpu < 0) return;
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  cpu_set_t others;
  CPU_ZERO(&others);
  for (long c = 0; c < n && c < CPU_SETSIZE; ++c) {
    if (c != loop_cpu) CPU_SET(static_cast<int>(c), &others);
  }
  if (CPU_COUNT(&others) > 0) (void)sched_setaffinity(0, sizeof(others), &others);  // 0: the calling thread
}

}  // namespace

FlightPath::FlightPath(Path path, const NodeOptions& o, const std::string& name, int64_t stamp)
    : controller(std::move(path), o.controller), utime(stamp) {
  const auto m = path_message(controller.path(), name, stamp);
  message.resize(static_cast<std::size_t>(m.getEncodedSize()));
  const int len = m.encode(message.data(), 0, static_cast<int>(message.size()));
  if (len < 0) throw std::runtime_error("cannot encode the path_t of a path");
  message.resize(static_cast<std::size_t>(len));
}

PathBuilder::PathBuilder(const NodeOptions& options, std::string name, int loop_cpu, const std::string& lcm_url)
    : o_(options),
      name_(std::move(name)),
      loop_cpu_(loop_cpu),
      capacity_(max_path_bytes(options.path_options.max_points, kPathNameChars)) {
  for (auto& b : buffers_) {
    b.reset(new uint8_t[capacity_]);
    std::memset(b.get(), 0, capacity_);  // touched now: no page fault when the loop first copies into it
  }
  wake_fd_ = eventfd(0, EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  if (!o_.path_out_channel.empty()) {
    lcm_ = lcm_create(lcm_url.empty() ? nullptr : lcm_url.c_str());  // never subscribed: a sender only
    if (lcm_ == nullptr) {
      std::fprintf(stderr, "quadpath-node: warning: cannot open the path builder's LCM instance: the loop "
                           "publishes each new path itself\n");
    }
  }
  worker_ = std::thread([this] { run(); });
}

PathBuilder::~PathBuilder() {
  stop_.store(true, std::memory_order_release);
  wake();
  if (worker_.joinable()) worker_.join();
  destroy_retired();
  delete outcome_.exchange(nullptr);
  if (wake_fd_ >= 0) close(wake_fd_);
  if (lcm_ != nullptr) lcm_destroy(lcm_);
}

bool PathBuilder::stage(const void* data, std::size_t size) noexcept {
  if (size > capacity_) return false;
  std::memcpy(buffers_[staging_].get(), data, size);
  staged_size_ = size;
  return true;
}

void PathBuilder::hand_over() noexcept {
  job_size_ = staged_size_;
  job_.store(staging_, std::memory_order_release);
  staging_ ^= 1;  // the worker reads that buffer until its outcome is taken; the next one is staged in the other
  wake();
}

BuildOutcome* PathBuilder::take() noexcept {
  if (outcome_.load(std::memory_order_relaxed) == nullptr) return nullptr;
  return outcome_.exchange(nullptr, std::memory_order_acquire);
}

void PathBuilder::retire(BuildOutcome* outcome) noexcept {
  if (outcome == nullptr) return;
  BuildOutcome* head = retired_.load(std::memory_order_relaxed);
  do {
    outcome->next_retired = head;
  } while (!retired_.compare_exchange_weak(head, outcome, std::memory_order_release, std::memory_order_relaxed));
  wake();
}

bool PathBuilder::publish(const FlightPath* path) noexcept {
  if (lcm_ == nullptr || path == nullptr) return false;
  to_publish_.store(path, std::memory_order_release);  // a newer one replaces one not yet sent
  wake();
  return true;
}

void PathBuilder::set_pose(const Vector4d& pose) noexcept {
  const uint64_t seq = pose_seq_.load(std::memory_order_relaxed);
  pose_seq_.store(seq + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  for (int i = 0; i < 4; ++i) pose_[i].store(pose(i), std::memory_order_relaxed);
  pose_seq_.store(seq + 2, std::memory_order_release);
}

bool PathBuilder::read_pose(Vector4d& pose) const noexcept {
  for (;;) {
    const uint64_t before = pose_seq_.load(std::memory_order_acquire);
    if (before == 0) return false;
    if (before & 1U) continue;  // the loop is writing it: a few stores, retry
    for (int i = 0; i < 4; ++i) pose(i) = pose_[i].load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (pose_seq_.load(std::memory_order_relaxed) == before) return true;
  }
}

void PathBuilder::wake() noexcept {
  const uint64_t one = 1;
  (void)!write(wake_fd_, &one, sizeof(one));  // an eventfd counter: never blocks below 2^64 - 1
}

void PathBuilder::destroy_retired() noexcept {
  BuildOutcome* r = retired_.exchange(nullptr, std::memory_order_acquire);
  while (r != nullptr) {
    BuildOutcome* next = r->next_retired;
    delete r;  // the old path's controller and buffers are freed here, off the loop
    retired_done_.fetch_add(1, std::memory_order_release);
    r = next;
  }
}

BuildOutcome* PathBuilder::build(const uint8_t* data, std::size_t size) noexcept {
  try {
    auto out = std::make_unique<BuildOutcome>();
    DecodedPath d = decode_path(data, size, o_);
    if (!d.path) {
      out->refusal = d.refusal;
      out->reason = std::move(d.reason);
      return out.release();
    }
    try {
      out->path = std::make_unique<FlightPath>(std::move(*d.path), o_, name_, d.utime);
      Vector4d pose;
      if (read_pose(pose) && pose.allFinite()) {
        // Re-acquisition: the whole-path search here, off the loop (untimed: the stall check starts on the loop).
        ControllerOutput discard;
        out->path->prelocated = out->path->controller.update(pose, discard) != Status::InvalidState;
      }
    } catch (const std::bad_alloc&) {
      out->refusal = PathRefusal::TooLarge;
      out->reason = "a path_t was refused: out of memory building it";
    } catch (const std::exception& e) {
      out->refusal = PathRefusal::Invalid;
      out->reason = std::string("a path_t was refused: ") + e.what();
    }
    return out.release();
  } catch (...) {
    // Not even an outcome could be made (out of memory): refused without a reason, so that the loop still
    // learns the build ended. A plain new of the small struct; if that fails too there is no outcome, and
    // the node keeps flying its path with no further switch.
    auto* out = new (std::nothrow) BuildOutcome();
    if (out != nullptr) out->refusal = PathRefusal::Invalid;
    return out;
  }
}

void PathBuilder::run() noexcept {
  worker_scheduling(loop_cpu_);
  pollfd p{wake_fd_, POLLIN, 0};
  for (;;) {
    if (poll(&p, 1, -1) < 0 && errno != EINTR) break;
    uint64_t count = 0;
    (void)!read(wake_fd_, &count, sizeof(count));
    if (stop_.load(std::memory_order_acquire)) break;
    // The path in use first: it is alive until a later switch retires it, and only this thread destroys it
    // (below, after this send).
    if (const FlightPath* in_use = to_publish_.exchange(nullptr, std::memory_order_acquire)) {
      const auto t0 = std::chrono::steady_clock::now();
      lcm_publish(lcm_, o_.path_out_channel.c_str(), in_use->message.data(), static_cast<unsigned>(in_use->message.size()));
      last_publish_us_.store(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count(),
                             std::memory_order_release);
      published_.fetch_add(1, std::memory_order_release);
    }
    const int job = job_.exchange(-1, std::memory_order_acquire);
    destroy_retired();  // what the loop gave back before this job was handed over (visible after the acquire)
    if (job < 0) continue;
    BuildOutcome* out = build(buffers_[static_cast<std::size_t>(job)].get(), job_size_);
    builds_done_.fetch_add(1, std::memory_order_release);
    outcome_.store(out, std::memory_order_release);
  }
}

}  // namespace quadpath::apps
