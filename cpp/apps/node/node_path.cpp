#include "node/node_path.hpp"

#include <poll.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <exception>

#include "common/app_util.hpp"
#include "common/msg_guard.hpp"
#include "node/path_spec.hpp"
#include "quadpath/core/controller.hpp"
#include "quadpath_msgs/controller_status_t.hpp"

namespace quadpath::apps {

using StatusMsg = quadpath_msgs::controller_status_t;

// The core's PathRefusal is the wire's controller_status_t.path_refusal (lcm_types/controller_status_t.lcm).
static_assert(static_cast<int8_t>(PathRefusal::None) == StatusMsg::PATH_OK, "refusal codes differ");
static_assert(static_cast<int8_t>(PathRefusal::Undecodable) == StatusMsg::PATH_UNDECODABLE, "refusal codes differ");
static_assert(static_cast<int8_t>(PathRefusal::TooLarge) == StatusMsg::PATH_TOO_LARGE, "refusal codes differ");
static_assert(static_cast<int8_t>(PathRefusal::Invalid) == StatusMsg::PATH_INVALID, "refusal codes differ");
static_assert(kPathRefusalCount == 4, "a new PathRefusal needs its PATH_* code and assertion above");

quadpath_msgs::path_t path_message(const Path& path, const std::string& name, int64_t utime) {
  quadpath_msgs::path_t m;
  m.utime = utime;
  m.num_points = path.size();
  const auto n = static_cast<std::size_t>(path.size());
  m.x.resize(n);
  m.y.resize(n);
  m.z.resize(n);
  m.yaw.resize(n);
  for (int i = 0; i < path.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    m.x[k] = path.points()(0, i);
    m.y[k] = path.points()(1, i);
    m.z[k] = path.points()(2, i);
    m.yaw[k] = path.yaw()(i);
  }
  m.has_yaw = path.has_yaw();
  m.closed = path.closed();
  m.name = name.substr(0, kPathNameChars);
  return m;
}

DecodedPath decode_path(const void* data, std::size_t size, const NodeOptions& o) {
  DecodedPath d;
  auto refuse = [&d](PathRefusal code, const std::string& why) {
    d.refusal = code;
    d.reason = why;
    return std::move(d);
  };
  int32_t n = 0;
  const WireCheck check = check_path(data, size, o.path_options.max_points, kPathNameChars, n);
  if (check == WireCheck::TooLarge) {
    return refuse(PathRefusal::TooLarge, "a path_t of " + std::to_string(n) + " points (or a name over " +
                                             std::to_string(kPathNameChars) + " characters) was refused: more than --max-path-points " +
                                             std::to_string(o.path_options.max_points));
  }
  if (check != WireCheck::Ok) {
    return refuse(PathRefusal::Undecodable, std::string("a message on the path channel is not a path_t (") + to_string(check) + ")");
  }
  quadpath_msgs::path_t m;
  if (m.decode(data, 0, static_cast<int>(size)) < 0) {
    return refuse(PathRefusal::Undecodable, "a message on the path channel does not decode as path_t");
  }
  d.utime = m.utime;
  Waypoints w;
  w.xyz.resize(m.num_points, 3);
  double length = 0.0;
  for (int i = 0; i < m.num_points; ++i) {
    const auto k = static_cast<std::size_t>(i);
    w.xyz.row(i) << m.x[k], m.y[k], m.z[k];
    if (m.has_yaw) w.yaw.push_back(m.yaw[k]);
    if (i > 0) length += (w.xyz.row(i) - w.xyz.row(i - 1)).norm();
  }
  const bool yaw_finite = std::all_of(w.yaw.begin(), w.yaw.end(), [](double y) { return std::isfinite(y); });
  if (!w.xyz.allFinite() || !yaw_finite || !std::isfinite(length)) {
    return refuse(PathRefusal::Invalid, "a path_t with NaN/inf coordinates was refused");
  }
  if (m.closed && m.num_points > 1) length += (w.xyz.row(0) - w.xyz.row(m.num_points - 1)).norm();
  // Bounded before the resampling allocates: about length / spacing points.
  const PathOptions& opt = o.path_options;
  if (length / opt.spacing + 2.0 > static_cast<double>(opt.max_points)) {
    return refuse(PathRefusal::TooLarge, "a path_t " + format_number(length) + " m long was refused: at --spacing " +
                                             format_number(opt.spacing) + " m it would have more than --max-path-points " +
                                             std::to_string(opt.max_points) + " points");
  }
  try {
    PathOptions po = opt;
    po.closed = m.closed;
    Path path(w.xyz, po, w.yaw);
    o.controller.validate_for(path);  // e.g. --yaw-mode waypoint needs its yaw
    d.path.emplace(std::move(path));
  } catch (const std::exception& e) {
    return refuse(PathRefusal::Invalid, std::string("a path_t was refused: ") + e.what());
  }
  return d;
}

void take_path(const void* data, std::size_t size, const NodeOptions& o, PathIntake& in) {
  DecodedPath d = decode_path(data, size, o);
  if (!d.path) {
    ++in.refused;
    in.last_refusal = static_cast<int8_t>(d.refusal);
    in.last_reason = std::move(d.reason);
    return;
  }
  in.utime = d.utime;
  in.path = std::move(d.path);
}

PathIntake receive_path(lcm_t* lcm, const NodeOptions& o, StopSignals& signals, PathSwitchPolicy& paths) {
  struct Ctx {
    const NodeOptions* o;
    PathSwitchPolicy* paths;
    PathIntake in;
  } ctx{&o, &paths, {}};
  auto handler = [](const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* c = static_cast<Ctx*>(user);
    if (c->in.path) return;
    c->paths->on_received();
    take_path(rbuf->data, rbuf->data_size, *c->o, c->in);
    if (!c->in.path) c->paths->on_refused(static_cast<PathRefusal>(c->in.last_refusal), {monotonic_ns(), wall_utime()});
  };
  lcm_subscription_t* sub = lcm_subscribe(lcm, o.path_channel.c_str(), handler, &ctx);
  const int64_t until = monotonic_ns() + static_cast<int64_t>(o.path_wait_s * 1e9);
  std::array<pollfd, 2> fds{{{lcm_get_fileno(lcm), POLLIN, 0}, {signals.fd(), POLLIN, 0}}};
  while (!ctx.in.path && monotonic_ns() < until) {
    const int left_ms = static_cast<int>(std::max<int64_t>(1, (until - monotonic_ns()) / 1000000));
    const int n = poll(fds.data(), fds.size(), std::min(left_ms, 100));
    if (n < 0 && errno != EINTR) break;
    if (n <= 0) continue;
    if (fds[1].revents & POLLIN) {
      ctx.in.signal = signals.take();
      if (ctx.in.signal != 0) break;
    }
    if (fds[0].revents & POLLIN) drain_lcm(lcm, kMaxMessagesPerWake);
  }
  lcm_unsubscribe(lcm, sub);
  return std::move(ctx.in);
}

}  // namespace quadpath::apps
