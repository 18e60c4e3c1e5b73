#include "quadpath/path.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace quadpath {
namespace {

// Two consecutive input points closer than this are the same point [m].
constexpr double kDuplicateTolerance = 1e-9;

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("Path: " + what); }

std::string point_str(const Vector3d& p) {
  std::ostringstream os;
  os << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return os.str();
}

}  // namespace

Path::Path(const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& waypoints,
           const PathOptions& options, const std::vector<double>& yaw)
    : closed_(options.closed), has_yaw_(!yaw.empty()) {
  const Eigen::Index n_in = waypoints.rows();
  if (n_in < 2) fail("waypoints: need at least 2 points, got " + std::to_string(n_in));
  if (!std::isfinite(options.spacing) || options.spacing <= 0.0)
    fail("spacing must be a positive finite number [m], got " + std::to_string(options.spacing));
  if (has_yaw_ && static_cast<Eigen::Index>(yaw.size()) != n_in)
    fail("yaw: expected " + std::to_string(n_in) + " values (one per waypoint), got " + std::to_string(yaw.size()));
  for (Eigen::Index i = 0; i < n_in; ++i) {
    if (!waypoints.row(i).allFinite())
      fail("waypoints: row " + std::to_string(i) + " is not finite " + point_str(waypoints.row(i).transpose()));
    if (has_yaw_ && !std::isfinite(yaw[static_cast<size_t>(i)]))
      fail("yaw: value " + std::to_string(i) + " is not finite");
  }
  for (Eigen::Index i = 1; i < n_in; ++i) {
    if ((waypoints.row(i) - waypoints.row(i - 1)).norm() <= kDuplicateTolerance)
      fail("waypoints: points " + std::to_string(i - 1) + " and " + std::to_string(i) + " are duplicates " +
           point_str(waypoints.row(i).transpose()));
  }
  // A closed path given with its first point repeated at the end: drop the repeat.
  Eigen::Index n = n_in;
  if (closed_ && (waypoints.row(n - 1) - waypoints.row(0)).norm() <= kDuplicateTolerance) --n;
  if (n < (closed_ ? 3 : 2))
    fail(std::string("waypoints: a ") + (closed_ ? "closed path needs at least 3" : "path needs at least 2") +
         " distinct points, got " + std::to_string(n));

  // Cumulative arc length of the input polyline (with the closing segment when closed).
  const Eigen::Index n_seg_in = closed_ ? n : n - 1;
  std::vector<double> cum(static_cast<size_t>(n_seg_in) + 1, 0.0);
  auto in_point = [&](Eigen::Index i) -> Vector3d { return waypoints.row(i % n).transpose(); };
  for (Eigen::Index i = 0; i < n_seg_in; ++i)
    cum[static_cast<size_t>(i) + 1] = cum[static_cast<size_t>(i)] + (in_point(i + 1) - in_point(i)).norm();
  length_ = cum.back();
  if (!(length_ > 0.0)) fail("the path has zero length");

  // Equidistant resampling: the largest spacing <= options.spacing dividing the length evenly.
  const double steps = std::ceil(length_ / options.spacing - 1e-9);
  if (steps > 5e7) fail("spacing " + std::to_string(options.spacing) + " m gives more than 5e7 points");
  int n_steps = std::max(1, static_cast<int>(steps));
  if (closed_ && n_steps < 3) n_steps = 3;
  spacing_ = length_ / n_steps;
  const int n_out = closed_ ? n_steps : n_steps + 1;
  points_.resize(3, n_out);
  yaw_.resize(n_out);
  Eigen::Index seg = 0;
  for (int k = 0; k < n_out; ++k) {
    const double s = (k == n_steps) ? length_ : k * spacing_;
    while (seg + 1 < n_seg_in && cum[static_cast<size_t>(seg) + 1] < s) ++seg;
    const double s0 = cum[static_cast<size_t>(seg)];
    const double len = cum[static_cast<size_t>(seg) + 1] - s0;
    const double t = std::clamp((s - s0) / len, 0.0, 1.0);
    points_.col(k) = in_point(seg) + t * (in_point(seg + 1) - in_point(seg));
    if (has_yaw_) {
      const double y0 = yaw[static_cast<size_t>(seg % n)];
      const double y1 = yaw[static_cast<size_t>((seg + 1) % n)];
      yaw_[k] = wrap_angle(y0 + t * wrap_angle(y1 - y0));
    }
  }

  const int n_segments = segments();
  tangents_.resize(3, n_segments);
  for (int i = 0; i < n_segments; ++i) {
    const Vector3d d = points_.col(wrap_index(i + 1)) - points_.col(i);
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
  if (!std::isfinite(options.spacing) || options.spacing <= 0.0)
    fail("spacing must be a positive finite number [m], got " + std::to_string(options.spacing));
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
  int steps = std::max(1, static_cast<int>(std::ceil(length / options.spacing - 1e-9)));
  if (options.closed) steps = std::max(steps, 3);
  const int n_out = options.closed ? steps : steps + 1;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> pts(n_out, 3);
  size_t j = 0;
  for (int k = 0; k < n_out; ++k) {
    const double s = length * k / steps;
    while (j + 2 < cum.size() && cum[j + 1] < s) ++j;
    const double seg = cum[j + 1] - cum[j];
    const double f = seg > 0.0 ? std::clamp((s - cum[j]) / seg, 0.0, 1.0) : 0.0;
    pts.row(k) = sampler(ts[j] + f * (ts[j + 1] - ts[j])).transpose();
  }
  return Path(pts, options);
}

int Path::wrap_index(int i) const noexcept {
  const int n = size();
  if (closed_) {
    const int r = i % n;
    return r < 0 ? r + n : r;
  }
  return std::clamp(i, 0, n - 1);
}

PathPoint Path::project_on_segment(const Vector3d& position, int segment) const noexcept {
  const Vector3d a = points_.col(segment);
  const Vector3d d = points_.col(wrap_index(segment + 1)) - a;
  const double len2 = d.squaredNorm();
  const double t = std::clamp((position - a).dot(d) / len2, 0.0, 1.0);
  PathPoint p;
  p.point = a + t * d;
  p.index = segment;
  p.fraction = t;
  p.distance = (position - p.point).norm();
  return p;
}

void Path::finish_point(PathPoint& p) const noexcept {
  p.tangent = tangents_.col(p.index);
  p.s = (p.index + p.fraction) * spacing_;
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

PathPoint Path::closest_point(const Vector3d& position) const noexcept {
  PathPoint best;
  best.distance = std::numeric_limits<double>::infinity();
  const int n = segments();
  for (int i = 0; i < n; ++i) {
    const PathPoint p = project_on_segment(position, i);
    if (p.distance < best.distance) best = p;
  }
  finish_point(best);
  return best;
}

PathPoint Path::closest_point_in_window(const Vector3d& position, int center, int back, int forward,
                                        bool* at_window_edge) const noexcept {
  const int n = segments();
  back = std::max(back, 0);
  forward = std::max(forward, 0);
  int lo = center - back;
  int hi = center + forward;
  bool wraps_all = false;
  if (closed_) {
    if (hi - lo + 1 >= n) {
      lo = 0;
      hi = n - 1;
      wraps_all = true;
    }
  } else {
    lo = std::clamp(lo, 0, n - 1);
    hi = std::clamp(hi, 0, n - 1);
  }
  PathPoint best;
  best.distance = std::numeric_limits<double>::infinity();
  int best_k = lo;
  for (int k = lo; k <= hi; ++k) {
    const PathPoint p = project_on_segment(position, closed_ ? wrap_index(k) : k);
    if (p.distance < best.distance) {
      best = p;
      best_k = k;
    }
  }
  if (at_window_edge != nullptr) {
    const bool lo_is_end = !closed_ && lo == 0;
    const bool hi_is_end = !closed_ && hi == n - 1;
    *at_window_edge = !wraps_all && ((best_k == lo && best.fraction <= 0.0 && !lo_is_end) ||
                                     (best_k == hi && best.fraction >= 1.0 && !hi_is_end));
  }
  finish_point(best);
  return best;
}

PathPoint Path::point_at(double s) const noexcept {
  if (closed_) {
    s = std::fmod(s, length_);
    if (s < 0.0) s += length_;
  } else {
    s = std::clamp(s, 0.0, length_);
  }
  PathPoint p;
  const double u = s / spacing_;
  p.index = std::clamp(static_cast<int>(std::floor(u)), 0, segments() - 1);
  p.fraction = std::clamp(u - p.index, 0.0, 1.0);
  const Vector3d a = points_.col(p.index);
  p.point = a + p.fraction * (points_.col(wrap_index(p.index + 1)) - a);
  p.distance = 0.0;
  finish_point(p);
  return p;
}

ProgressTracker::ProgressTracker(const Path& path, double window_back, double window_forward,
                                 double reacquire_distance)
    : reacquire_distance_(reacquire_distance) {
  auto check = [](double v, const char* name) {
    if (!std::isfinite(v) || v <= 0.0)
      throw std::invalid_argument(std::string("ProgressTracker: ") + name + " must be positive [m], got " +
                                  std::to_string(v));
  };
  check(window_back, "window_back");
  check(window_forward, "window_forward");
  check(reacquire_distance, "reacquire_distance");
  back_points_ = std::max(1, static_cast<int>(std::ceil(window_back / path.spacing())));
  forward_points_ = std::max(1, static_cast<int>(std::ceil(window_forward / path.spacing())));
}

PathPoint ProgressTracker::locate(const Path& path, const Vector3d& position, bool& reacquired) noexcept {
  // Hill-climbing steps of the window before falling back to a global search.
  constexpr int kMaxWindowSlides = 16;
  reacquired = false;
  PathPoint best;
  if (last_index_ < 0 || last_index_ >= path.segments()) {
    reacquired = true;
    best = path.closest_point(position);
  } else {
    bool at_edge = false;
    best = path.closest_point_in_window(position, last_index_, back_points_, forward_points_, &at_edge);
    for (int slide = 0; at_edge && slide < kMaxWindowSlides; ++slide)
      best = path.closest_point_in_window(position, best.index, back_points_, forward_points_, &at_edge);
    // Far from the window: the minimum may lie beyond it, or the vehicle jumped. Only then search the whole
    // path, and keep the window's point unless the global one is clearly closer.
    const bool jumped = best.distance - last_distance_ > reacquire_distance_;
    if (at_edge || jumped) {
      const PathPoint global = path.closest_point(position);
      const double margin = at_edge ? 0.0 : 0.5 * reacquire_distance_;
      if (global.distance < best.distance - margin) {
        reacquired = true;
        best = global;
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
    const Vector3d v1 = points.col(i) - points.col(prev);
    const Vector3d v2 = points.col(next) - points.col(i);
    // Section IV-A: gamma = atan2(||v1 x v2||, <v1, v2>), free of the singularities of asin/acos.
    return std::atan2(v1.cross(v2).norm(), v1.dot(v2)) / spacing;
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
