#include "quadpath/core/path.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Two consecutive input points closer than this are the same point [m].
constexpr double kDuplicateTolerance = 1e-9;
// A turn below this is no corner at all [rad].
constexpr double kStraightTurn = 1e-9;
// A stop this close to a grid point (as a fraction of the spacing) replaces it instead of splitting a segment.
constexpr double kStopSnap = 1e-6;

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("Path: " + what); }

std::string point_str(const Vector3d& p) {
  std::ostringstream os;
  os << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return os.str();
}

/// Angle between two directions, Section IV-A's atan2 form (no singularity at 0 or pi) [rad].
double turn_angle(const Vector3d& u, const Vector3d& v) { return std::atan2(u.cross(v).norm(), u.dot(v)); }

/// One piece of the built geometry, a straight line or a circular arc, and the stretch [u0, u1] of the user's
/// polyline (its arc length) that it stands for.
struct Primitive {
  bool arc{false};
  Vector3d a{Vector3d::Zero()};   // line: start; arc: centre
  Vector3d b{Vector3d::Zero()};   // line: unit direction; arc: unit vector from the centre to the start
  Vector3d c{Vector3d::Zero()};   // arc: unit vector of travel at the start
  double radius{0.0};
  double length{0.0};
  double u0{0.0};
  double u1{0.0};
  int corner{-1};  // index in corners_ for an arc, else -1
  int leg{0};      // the leg a line lies on

  [[nodiscard]] Vector3d at(double t) const {
    if (!arc) return a + t * b;
    const double phi = t / radius;
    return a + radius * (std::cos(phi) * b + std::sin(phi) * c);
  }
  [[nodiscard]] double user_arc_length(double t) const { return length > 0.0 ? u0 + (u1 - u0) * (t / length) : u0; }
};

/// Yaw of the user's waypoints interpolated (the short way round) at user arc length u along legs with
/// cumulative lengths `cum` (cum[k] at waypoint k) [rad].
double yaw_at(const std::vector<double>& cum, const std::vector<double>& yaw, int n_waypoints, double u) {
  const double total = cum.back();
  if (u > total) u -= total;  // a closed path's last arc wraps onto its first leg
  const auto it = std::upper_bound(cum.begin(), cum.end(), u);
  const int k = std::clamp(static_cast<int>(it - cum.begin()) - 1, 0, static_cast<int>(cum.size()) - 2);
  const double len = cum[static_cast<size_t>(k) + 1] - cum[static_cast<size_t>(k)];
  const double t = len > 0.0 ? std::clamp((u - cum[static_cast<size_t>(k)]) / len, 0.0, 1.0) : 0.0;
  const double y0 = yaw[static_cast<size_t>(k % n_waypoints)];
  const double y1 = yaw[static_cast<size_t>((k + 1) % n_waypoints)];
  return wrap_angle(y0 + t * wrap_angle(y1 - y0));
}

}  // namespace

void PathOptions::validate() const {
  using namespace detail;
  const char* o = "PathOptions";
  require_positive(o, "spacing", spacing, " [m]");
  require_non_negative(o, "corner_radius", corner_radius, " [m]");
  require_non_negative(o, "corner_tolerance", corner_tolerance, " [m]");
  require(std::isfinite(stop_angle) && stop_angle > 0.0 && stop_angle <= kPi, o, "stop_angle", "in (0, pi] [rad]",
          stop_angle);
  require_at_least(o, "max_points", max_points, 2);
  require_at_least(o, "max_file_bytes", static_cast<long long>(max_file_bytes), 1);
}

double corner_radius_for(double speed, double lateral_acceleration) {
  detail::require_positive("corner_radius_for", "speed", speed, " [m/s]");
  detail::require_positive("corner_radius_for", "lateral_acceleration", lateral_acceleration, " [m/s^2]");
  return speed * speed / lateral_acceleration;
}

Path::Path(const Eigen::Ref<const PointRows>& waypoints, const PathOptions& options, const std::vector<double>& yaw,
           const std::vector<double>& speed_limit) {
  build(waypoints, options, yaw, speed_limit, false);
}

Path Path::from_samples(const Eigen::Ref<const PointRows>& samples, const PathOptions& options) {
  return Path(samples, options, Sampled{});
}

Path::Path(const Eigen::Ref<const PointRows>& points, const PathOptions& options, Sampled) {
  build(points, options, {}, {}, true);
  sampled_ = true;
  // A smooth curve is resampled as it is; where it turns sharply anyway (a cusp), it is flown stop-and-turn.
  const int n = size();
  const double threshold = std::min(options.stop_angle, kMaxSharpTurn);
  const int first = closed_ ? 0 : 1;
  const int last = closed_ ? n - 1 : n - 2;
  for (int i = first; i <= last; ++i) {
    const Vector3d in = points_.col(i) - points_.col(wrap_index(i - 1));
    const Vector3d out = points_.col(wrap_index(i + 1)) - points_.col(i);
    if (turn_angle(in, out) >= threshold) stops_.push_back(i);
  }
}

void Path::build(const Eigen::Ref<const PointRows>& waypoints, const PathOptions& options,
                 const std::vector<double>& yaw, const std::vector<double>& speed_limit, bool as_given) {
  options.validate();
  options_ = options;
  closed_ = options.closed;
  has_yaw_ = !yaw.empty();
  has_speed_limit_ = !speed_limit.empty();
  given_yaw_ = yaw;
  given_speed_limit_ = speed_limit;
  const Eigen::Index n_in = waypoints.rows();
  if (n_in < 2) fail("waypoints: need at least 2 points, got " + std::to_string(n_in));
  if (n_in > options.max_points) {
    fail("waypoints: " + std::to_string(n_in) + " points exceed PathOptions.max_points = " +
         std::to_string(options.max_points));
  }
  if (has_yaw_ && static_cast<Eigen::Index>(yaw.size()) != n_in)
    fail("yaw: expected " + std::to_string(n_in) + " values (one per waypoint), got " + std::to_string(yaw.size()));
  if (has_speed_limit_ && static_cast<Eigen::Index>(speed_limit.size()) != n_in) {
    fail("speed_limit: expected " + std::to_string(n_in) + " values (one per waypoint), got " +
         std::to_string(speed_limit.size()));
  }
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (!waypoints.row(i).allFinite())
      fail("waypoints: row " + std::to_string(i) + " is not finite " + point_str(waypoints.row(i).transpose()));
    if (has_yaw_ && !std::isfinite(yaw[static_cast<size_t>(i)]))
      fail("yaw: value " + std::to_string(i) + " is not finite");
    if (has_speed_limit_) {
      const double v = speed_limit[static_cast<size_t>(i)];
      if (std::isnan(v) || !(v > 0.0))
        fail("speed_limit: value " + std::to_string(i) + " must be > 0 [m/s] (inf = none), got " + std::to_string(v));
    }
  }
  for (Eigen::Index i = 1; i < n_in; ++i) {
    if ((waypoints.row(i) - waypoints.row(i - 1)).norm() <= kDuplicateTolerance)
      fail("waypoints: points " + std::to_string(i - 1) + " and " + std::to_string(i) + " are duplicates " +
           point_str(waypoints.row(i).transpose()));
  }
  waypoints_ = waypoints;
  // A closed path given with its first point repeated at the end: drop the repeat.
  Eigen::Index n_e = n_in;
  if (closed_ && (waypoints.row(n_e - 1) - waypoints.row(0)).norm() <= kDuplicateTolerance) --n_e;
  const int n = static_cast<int>(n_e);
  if (n < (closed_ ? 3 : 2))
    fail(std::string("waypoints: a ") + (closed_ ? "closed path needs at least 3" : "path needs at least 2") +
         " distinct points, got " + std::to_string(n));

  // ---- the legs of the user's polyline ----
  const int n_legs = closed_ ? n : n - 1;
  auto wp = [&](int i) -> Vector3d { return waypoints.row(i % n).transpose(); };
  std::vector<double> cum(static_cast<size_t>(n_legs) + 1, 0.0), leg_len(static_cast<size_t>(n_legs));
  std::vector<Vector3d> dir(static_cast<size_t>(n_legs));
  for (int k = 0; k < n_legs; ++k) {
    const Vector3d d = wp(k + 1) - wp(k);
    leg_len[static_cast<size_t>(k)] = d.norm();
    dir[static_cast<size_t>(k)] = d / d.norm();
    cum[static_cast<size_t>(k) + 1] = cum[static_cast<size_t>(k)] + leg_len[static_cast<size_t>(k)];
  }
  if (!(cum.back() > 0.0)) fail("the path has zero length");
  auto leg_limit = [&](int k) {  // leg k runs from waypoint k to the next: waypoint k's limit holds on it
    return has_speed_limit_ ? speed_limit[static_cast<size_t>((k + n_legs) % n_legs)]
                            : std::numeric_limits<double>::infinity();
  };

  // ---- corners: classify each vertex and size its rounding (tangent length d along each leg) ----
  std::vector<double> tangent_len(static_cast<size_t>(n), 0.0);
  std::vector<int> corner_at(static_cast<size_t>(n), -1);
  const int first_vertex = closed_ ? 0 : 1;
  const int last_vertex = closed_ ? n - 1 : n - 2;
  for (int v = first_vertex; v <= last_vertex && !as_given; ++v) {
    const int in = (v - 1 + n_legs) % n_legs;
    const int out = v % n_legs;
    const double turn = turn_angle(dir[static_cast<size_t>(in)], dir[static_cast<size_t>(out)]);
    if (turn <= kStraightTurn) continue;
    PathCorner c;
    c.waypoint = v;
    c.turn = turn;
    if (turn >= options.stop_angle) {
      c.kind = CornerKind::Stop;
    } else {
      double r = options.corner_radius;
      const double h = 0.5 * turn;
      if (r > 0.0) {
        const double one_minus_cos = 2.0 * std::sin(0.5 * h) * std::sin(0.5 * h);
        const double r_tol = options.corner_tolerance * std::cos(h) / one_minus_cos;
        const double r_cap = 0.5 * std::min(leg_len[static_cast<size_t>(in)], leg_len[static_cast<size_t>(out)]) /
                             std::tan(h);
        r = std::min({r, r_tol, r_cap});
      }
      if (r >= 2.0 * options.spacing) {
        c.kind = CornerKind::Arc;
        c.radius = r;
        c.deviation = r * (1.0 / std::cos(h) - 1.0);
        tangent_len[static_cast<size_t>(v)] = r * std::tan(h);
      } else {
        c.kind = turn < kMaxSharpTurn ? CornerKind::Sharp : CornerKind::Stop;
      }
    }
    corner_at[static_cast<size_t>(v)] = static_cast<int>(corners_.size());
    corners_.push_back(c);
  }

  // ---- the built geometry: lines along the legs, arcs at rounded corners ----
  std::vector<Primitive> prims;
  prims.reserve(static_cast<size_t>(2 * n_legs));
  std::vector<double> stop_s;  // arc length of each stop corner on the built path
  std::vector<int> stop_corner;
  double s_acc = 0.0;
  auto add_corner = [&](int v) {
    const int ci = corner_at[static_cast<size_t>(v % n)];
    if (ci < 0) return;
    PathCorner& c = corners_[static_cast<size_t>(ci)];
    if (c.kind != CornerKind::Arc) {
      c.s = (closed_ && v % n == 0) ? 0.0 : s_acc;
      if (c.kind == CornerKind::Stop) {
        stop_s.push_back(c.s);
        stop_corner.push_back(ci);
      }
      return;
    }
    const Vector3d t1 = dir[static_cast<size_t>((v - 1 + n_legs) % n_legs)];
    const Vector3d t2 = dir[static_cast<size_t>(v % n_legs)];
    const double d = tangent_len[static_cast<size_t>(v % n)];
    const Vector3d normal = (t2 - t2.dot(t1) * t1).normalized();  // towards the inside of the turn
    Primitive p;
    p.arc = true;
    p.radius = c.radius;
    p.a = wp(v) - d * t1 + c.radius * normal;
    p.b = -normal;
    p.c = t1;
    p.length = c.radius * c.turn;
    const double u_v = cum[static_cast<size_t>(v % n == 0 && closed_ ? n_legs : v)];
    p.u0 = u_v - d;
    p.u1 = u_v + d;
    p.corner = ci;
    c.s = s_acc + 0.5 * p.length;
    s_acc += p.length;
    prims.push_back(p);
  };
  const int first_corner = corner_at[0];
  const bool first_is_arc = closed_ && first_corner >= 0 && corners_[static_cast<size_t>(first_corner)].kind == CornerKind::Arc;
  // A stop (or sharp corner) at a closed path's first waypoint sits at s = 0; an arc there closes the loop instead
  // (the path then starts where that arc ends, on the first leg).
  if (closed_ && !first_is_arc) add_corner(0);
  for (int k = 0; k < n_legs; ++k) {
    const double d0 = tangent_len[static_cast<size_t>(k % n)];
    const double d1 = tangent_len[static_cast<size_t>((k + 1) % n)];
    Primitive p;
    p.b = dir[static_cast<size_t>(k)];
    p.a = wp(k) + d0 * p.b;
    p.length = std::max(0.0, leg_len[static_cast<size_t>(k)] - d0 - d1);
    p.u0 = cum[static_cast<size_t>(k)] + d0;
    p.u1 = cum[static_cast<size_t>(k) + 1] - d1;
    p.leg = k;
    if (p.length > 0.0) {
      prims.push_back(p);
      s_acc += p.length;
    }
    if (k + 1 < n_legs) {
      add_corner(k + 1);
    } else if (first_is_arc) {
      add_corner(n);
    }
  }
  length_ = s_acc;
  if (!(length_ > 0.0)) fail("the path has zero length");

  // ---- equidistant resampling, plus each stop point exactly ----
  const double steps_real = std::ceil(length_ / options.spacing - 1e-9);
  const double max_steps = static_cast<double>(options.max_points) - 1.0 - static_cast<double>(stop_s.size());
  if (!(steps_real <= max_steps)) {
    fail("length " + std::to_string(length_) + " m at spacing " + std::to_string(options.spacing) + " m needs " +
         std::to_string(steps_real + 1.0) + " points, more than PathOptions.max_points = " +
         std::to_string(options.max_points));
  }
  int n_steps = std::max(1, static_cast<int>(steps_real));
  if (closed_ && n_steps < 3) n_steps = 3;
  spacing_ = length_ / n_steps;
  const int n_grid = closed_ ? n_steps : n_steps + 1;
  // Sorted sample list: grid points, with stops snapped onto a grid point or inserted between two.
  struct Sample {
    double s;
    int corner;  // a stop corner, else -1
  };
  std::vector<Sample> samples;
  samples.reserve(static_cast<size_t>(n_grid) + stop_s.size());
  size_t next_stop = 0;
  for (int k = 0; k < n_grid; ++k) {
    const double s = (k == n_steps) ? length_ : k * spacing_;
    while (next_stop < stop_s.size() && stop_s[next_stop] < s - kStopSnap * spacing_) {
      samples.push_back({stop_s[next_stop], stop_corner[next_stop]});
      ++next_stop;
    }
    if (next_stop < stop_s.size() && std::abs(stop_s[next_stop] - s) <= kStopSnap * spacing_) {
      samples.push_back({stop_s[next_stop], stop_corner[next_stop]});
      ++next_stop;
    } else {
      samples.push_back({s, -1});
    }
  }
  for (; next_stop < stop_s.size(); ++next_stop) samples.push_back({stop_s[next_stop], stop_corner[next_stop]});

  const int n_out = static_cast<int>(samples.size());
  points_.resize(3, n_out);
  s_.resize(n_out);
  yaw_.resize(n_out);
  speed_limit_.setConstant(n_out, std::numeric_limits<double>::infinity());
  size_t j = 0;
  double prim_start = 0.0;
  for (int k = 0; k < n_out; ++k) {
    const Sample& smp = samples[static_cast<size_t>(k)];
    s_[k] = smp.s;
    while (j + 1 < prims.size() && prim_start + prims[j].length < smp.s) {
      prim_start += prims[j].length;
      ++j;
    }
    const Primitive& p = prims[j];
    const double t = std::clamp(smp.s - prim_start, 0.0, p.length);
    double u = p.user_arc_length(t);
    if (smp.corner >= 0) {
      const int v = corners_[static_cast<size_t>(smp.corner)].waypoint;
      points_.col(k) = wp(v);
      u = cum[static_cast<size_t>(v)];
    } else {
      points_.col(k) = p.at(t);
    }
    if (has_yaw_) yaw_[k] = yaw_at(cum, yaw, n, u);
    if (has_speed_limit_) {
      const int corner = smp.corner >= 0 ? smp.corner : p.corner;
      if (corner >= 0) {
        const int v = corners_[static_cast<size_t>(corner)].waypoint;
        speed_limit_[k] = std::min(leg_limit(v - 1), leg_limit(v));
      } else {
        speed_limit_[k] = leg_limit(p.leg);
      }
    }
    if (smp.corner >= 0) stops_.push_back(k);
  }
  finish_build();
}

void Path::finish_build() {
  const int n_segments = segments();
  const int n_out = size();
  tangents_.resize(3, n_segments);
  deltas_.resize(3, n_segments);
  delta_sq_.resize(n_segments);
  for (int i = 0; i < n_segments; ++i) {
    const Vector3d d = points_.col(wrap_index(i + 1)) - points_.col(i);
    deltas_.col(i) = d;
    delta_sq_[i] = d.squaredNorm();
    tangents_.col(i) = d / d.norm();
  }
  if (!has_yaw_) {
    for (int k = 0; k < n_out; ++k) {
      const Vector3d t = tangents_.col(std::min(k, n_segments - 1));
      yaw_[k] = std::atan2(t.y(), t.x());
    }
  }
  curvature_ = path_curvature(points_, spacing_, closed_);
}

Path Path::from_sampler(const std::function<Vector3d(double)>& sampler, double t0, double t1, int samples,
                        const PathOptions& options) {
  if (!sampler) fail("sampler is empty");
  if (samples < 2) fail("samples must be >= 2, got " + std::to_string(samples));
  if (!std::isfinite(t0) || !std::isfinite(t1) || !(t1 > t0)) fail("sampler range needs finite t0 < t1");
  options.validate();
  if (samples > options.max_points)
    fail("samples " + std::to_string(samples) + " exceed PathOptions.max_points = " + std::to_string(options.max_points));
  // Dense pass: the arc length as a function of t.
  const int n = samples;
  std::vector<double> ts(static_cast<size_t>(n) + 1), cum(static_cast<size_t>(n) + 1, 0.0);
  const double dt = (t1 - t0) / n;
  Vector3d prev = sampler(t0);
  if (!prev.allFinite()) fail("sampler returned a non-finite point at t = " + std::to_string(t0));
  ts[0] = t0;
  for (int i = 1; i <= n; ++i) {
    ts[static_cast<size_t>(i)] = t0 + i * dt;
    const Vector3d p = sampler(ts[static_cast<size_t>(i)]);
    if (!p.allFinite()) fail("sampler returned a non-finite point at t = " + std::to_string(ts[static_cast<size_t>(i)]));
    cum[static_cast<size_t>(i)] = cum[static_cast<size_t>(i) - 1] + (p - prev).norm();
    prev = p;
  }
  const double length = cum.back();
  if (!(length > 0.0)) fail("the sampled path has zero length");
  // Second pass: evaluate the sampler at the t of each equidistant arc length, so the points lie on the
  // curve itself (resampling the dense polyline would put them on its chords and alias the curvature).
  const double steps_real = std::ceil(length / options.spacing - 1e-9);
  if (!(steps_real < static_cast<double>(options.max_points))) {
    fail("length " + std::to_string(length) + " m at spacing " + std::to_string(options.spacing) + " m needs " +
         std::to_string(steps_real + 1.0) + " points, more than PathOptions.max_points = " +
         std::to_string(options.max_points));
  }
  int steps = std::max(1, static_cast<int>(steps_real));
  if (options.closed) steps = std::max(steps, 3);
  const int n_out = options.closed ? steps : steps + 1;
  PointRows pts(n_out, 3);
  size_t j = 0;
  for (int k = 0; k < n_out; ++k) {
    const double s = length * k / steps;
    while (j + 2 < cum.size() && cum[j + 1] < s) ++j;
    const double seg = cum[j + 1] - cum[j];
    const double f = seg > 0.0 ? std::clamp((s - cum[j]) / seg, 0.0, 1.0) : 0.0;
    pts.row(k) = sampler(ts[j] + f * (ts[j + 1] - ts[j])).transpose();
  }
  return Path(pts, options, Sampled{});
}

double Path::max_corner_deviation() const noexcept {
  double m = 0.0;
  for (const PathCorner& c : corners_) m = std::max(m, c.deviation);
  return m;
}

int Path::wrap_index(int i) const noexcept {
  const int n = size();
  if (closed_) {
    const int r = i % n;
    return r < 0 ? r + n : r;
  }
  return std::clamp(i, 0, n - 1);
}

double Path::unwrapped_arc_length(int i) const noexcept {
  const int n = size();
  if (!closed_) return s_[std::clamp(i, 0, n - 1)];
  const int laps = i >= 0 ? i / n : -((-i + n - 1) / n);
  return s_[wrap_index(i)] + laps * length_;
}

PathPoint Path::project_on_segment(const Vector3d& position, int segment) const noexcept {
  const Vector3d a = points_.col(segment);
  const Vector3d d = deltas_.col(segment);
  const double t = std::clamp((position - a).dot(d) / delta_sq_[segment], 0.0, 1.0);
  PathPoint p;
  p.point = a + t * d;
  p.index = segment;
  p.fraction = t;
  p.distance = (position - p.point).norm();
  return p;
}

void Path::finish_point(PathPoint& p) const noexcept {
  p.tangent = tangents_.col(p.index);
  const double s0 = s_[p.index];
  const double s1 = p.index + 1 < size() ? s_[p.index + 1] : length_;
  p.s = s0 + p.fraction * (s1 - s0);
  p.theta_r = std::atan2(p.tangent.y(), p.tangent.x());
  p.phi_r = std::atan2(p.tangent.z(), std::hypot(p.tangent.x(), p.tangent.y()));
  if (has_yaw_) {
    const double y0 = yaw_[p.index];
    const double y1 = yaw_[wrap_index(p.index + 1)];
    p.psi_r = wrap_angle(y0 + p.fraction * wrap_angle(y1 - y0));
  } else {
    p.psi_r = p.theta_r;
  }
}

PathPoint Path::search(const Vector3d& position, int lo, int hi, bool lo_is_end, bool hi_is_end,
                       bool* at_window_edge) const noexcept {
  // The hot loop of every controller step: squared distances to the precomputed segments, the segment index
  // wrapped by a compare (no integer division per segment); the winner is projected once more in full.
  const int n = segments();
  int seg = closed_ ? wrap_index(lo) : lo;
  double best_sq = std::numeric_limits<double>::infinity();
  int best_k = lo;
  int best_seg = seg;
  for (int k = lo; k <= hi; ++k) {
    const Vector3d a = points_.col(seg);
    const Vector3d d = deltas_.col(seg);
    const double t = std::clamp((position - a).dot(d) / delta_sq_[seg], 0.0, 1.0);
    const double dist_sq = (position - (a + t * d)).squaredNorm();
    if (dist_sq < best_sq) {
      best_sq = dist_sq;
      best_k = k;
      best_seg = seg;
    }
    if (++seg == n) seg = 0;
  }
  PathPoint best = project_on_segment(position, best_seg);
  if (at_window_edge != nullptr) {
    *at_window_edge = (best_k == lo && best.fraction <= 0.0 && !lo_is_end) ||
                      (best_k == hi && best.fraction >= 1.0 && !hi_is_end);
  }
  finish_point(best);
  return best;
}

PathPoint Path::closest_point(const Vector3d& position) const noexcept {
  return search(position, 0, segments() - 1, true, true, nullptr);
}

PathPoint Path::closest_point_in_range(const Vector3d& position, int first, int last) const noexcept {
  const int n = segments();
  if (closed_) {
    if (last - first + 1 >= n || last < first) return closest_point(position);
    return search(position, first, last, true, true, nullptr);
  }
  first = std::clamp(first, 0, n - 1);
  last = std::clamp(last, first, n - 1);
  return search(position, first, last, true, true, nullptr);
}

PathPoint Path::closest_point_in_window(const Vector3d& position, int center, int back, int forward,
                                        bool* at_window_edge, int first, int last) const noexcept {
  const int n = segments();
  back = std::max(back, 0);
  forward = std::max(forward, 0);
  const bool ranged = first <= last && !(closed_ && last - first + 1 >= n);
  if (ranged) {
    if (!closed_) {
      first = std::clamp(first, 0, n - 1);
      last = std::clamp(last, first, n - 1);
    }
    int c = center;
    if (closed_) {
      c = wrap_index(c);
      if (c < first) c += n;
    }
    c = std::clamp(c, first, last);
    const int lo = std::max(c - back, first);
    const int hi = std::min(c + forward, last);
    return search(position, lo, hi, lo == first, hi == last, at_window_edge);
  }
  int lo = center - back;
  int hi = center + forward;
  if (closed_) {
    if (hi - lo + 1 >= n) return search(position, 0, n - 1, true, true, at_window_edge);
    return search(position, lo, hi, false, false, at_window_edge);
  }
  lo = std::clamp(lo, 0, n - 1);
  hi = std::clamp(hi, 0, n - 1);
  return search(position, lo, hi, lo == 0, hi == n - 1, at_window_edge);
}

PathPoint Path::point_at(double s) const noexcept {
  if (closed_) {
    s = std::fmod(s, length_);
    if (s < 0.0) s += length_;
  } else {
    s = std::clamp(s, 0.0, length_);
  }
  PathPoint p;
  const double* begin = s_.data();
  const double* end = begin + s_.size();
  p.index = std::clamp(static_cast<int>(std::upper_bound(begin, end, s) - begin) - 1, 0, segments() - 1);
  const double s0 = s_[p.index];
  const double s1 = p.index + 1 < size() ? s_[p.index + 1] : length_;
  p.fraction = s1 > s0 ? std::clamp((s - s0) / (s1 - s0), 0.0, 1.0) : 0.0;
  const Vector3d a = points_.col(p.index);
  p.point = a + p.fraction * (points_.col(wrap_index(p.index + 1)) - a);
  p.distance = 0.0;
  finish_point(p);
  return p;
}

ProgressTracker::ProgressTracker(const Path& path, double window_back, double window_forward,
                                 double reacquire_distance)
    : reacquire_distance_(reacquire_distance) {
  detail::require_positive("ProgressTracker", "window_back", window_back, " [m]");
  detail::require_positive("ProgressTracker", "window_forward", window_forward, " [m]");
  detail::require_positive("ProgressTracker", "reacquire_distance", reacquire_distance, " [m]");
  back_points_ = std::max(1, static_cast<int>(std::ceil(window_back / path.spacing())));
  forward_points_ = std::max(1, static_cast<int>(std::ceil(window_forward / path.spacing())));
}

PathPoint ProgressTracker::locate(const Path& path, const Vector3d& position, bool& reacquired) noexcept {
  // Hill-climbing steps of the window before falling back to a global search.
  constexpr int kMaxWindowSlides = 16;
  const bool ranged = range_first_ <= range_last_;
  auto global = [&]() {
    return ranged ? path.closest_point_in_range(position, range_first_, range_last_) : path.closest_point(position);
  };
  reacquired = false;
  PathPoint best;
  if (last_index_ < 0 || last_index_ >= path.segments()) {
    reacquired = true;
    best = global();
  } else {
    bool at_edge = false;
    best = path.closest_point_in_window(position, last_index_, back_points_, forward_points_, &at_edge, range_first_,
                                        range_last_);
    for (int slide = 0; at_edge && slide < kMaxWindowSlides; ++slide) {
      best = path.closest_point_in_window(position, best.index, back_points_, forward_points_, &at_edge, range_first_,
                                          range_last_);
    }
    // Far from the window: the minimum may lie beyond it, or the vehicle jumped. Only then search the whole
    // path, and keep the window's point unless the global one is clearly closer.
    const bool jumped = best.distance - last_distance_ > reacquire_distance_;
    if (at_edge || jumped) {
      const PathPoint g = global();
      const double margin = at_edge ? 0.0 : 0.5 * reacquire_distance_;
      if (g.distance < best.distance - margin) {
        reacquired = true;
        best = g;
      }
    }
  }
  last_index_ = best.index;
  last_distance_ = best.distance;
  return best;
}

Eigen::VectorXd path_curvature(const Eigen::Matrix3Xd& points, double spacing, bool closed) {
  const Eigen::Index n = points.cols();
  if (n < 2) throw std::invalid_argument("path_curvature: need at least 2 points, got " + std::to_string(n));
  if (!std::isfinite(spacing) || spacing <= 0.0)
    throw std::invalid_argument("path_curvature: spacing must be positive, got " + std::to_string(spacing));
  Eigen::VectorXd gamma = Eigen::VectorXd::Zero(n);
  auto angle = [&](Eigen::Index prev, Eigen::Index i, Eigen::Index next) {
    // Section IV-A: gamma = atan2(||v1 x v2||, <v1, v2>), free of the singularities of asin/acos.
    return turn_angle(points.col(i) - points.col(prev), points.col(next) - points.col(i)) / spacing;
  };
  if (closed) {
    for (Eigen::Index i = 0; i < n; ++i) gamma[i] = angle((i + n - 1) % n, i, (i + 1) % n);
  } else {
    for (Eigen::Index i = 1; i + 1 < n; ++i) gamma[i] = angle(i - 1, i, i + 1);
    if (n > 2) {
      gamma[0] = gamma[1];
      gamma[n - 1] = gamma[n - 2];
    }
  }
  return gamma;
}

}  // namespace quadpath
