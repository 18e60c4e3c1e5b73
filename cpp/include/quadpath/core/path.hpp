#pragma once
/// Geometric reference path P: equidistant points, minimum-distance projection and curvature
/// (Sections III and IV-A of Gandolfo et al. 2017), plus what the paper's smooth curves did not need: the
/// corners of a waypoint polyline, rounded or flown stop-and-turn (see Path).
#include <cstddef>
#include <functional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "quadpath/core/kinematics.hpp"

namespace quadpath {

/// N x 3 row-major points [m]: how waypoints come in and go out.
using PointRows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// How a path is built from its input points. The one place these defaults live.
struct PathOptions {
  /// Spacing Delta_l of the resampled equidistant points [m]; Section IV-A requires equidistant points.
  /// The path uses the largest spacing <= this value that divides the length into equal steps.
  double spacing{0.05};
  /// Closed path: the last point joins the first and progress wraps.
  bool closed{false};
  /// Radius wanted for the circular arc that rounds each corner of a waypoint polyline [m]; 0 = no rounding.
  /// Pick it as V^2 / a_lat for the speed V through the corner and a lateral-acceleration limit a_lat
  /// (corner_radius_for()). It is reduced to respect corner_tolerance and to use at most half of each leg.
  double corner_radius{1.0};
  /// Largest distance from a waypoint to its rounded corner [m] (the radius shrinks to respect it).
  double corner_tolerance{0.1};
  /// Corners turning by this angle or more are flown stop-and-turn: V_d ramps to the waypoint, the reference
  /// stops there and leaves along the next leg [rad]. A reversal (pi) always is. In (0, pi].
  double stop_angle{1.0471975511965976};  // 60 deg
  /// Most points a path may have, as input waypoints and as resampled points; checked before anything of
  /// that size is allocated (a spec or file over it is refused). Raise it for longer paths.
  int max_points{1000000};
  /// Largest path file (CSV, QGroundControl .plan) the edges read [bytes].
  std::size_t max_file_bytes{64u << 20};

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// A turn of the reference between two straight legs tighter than this is never flown as given (it would tie
/// the minimum-distance reference at the vertex, Section III): it is rounded or made a stop [rad].
inline constexpr double kMaxSharpTurn = 0.7853981633974483;  // 45 deg

/// How a corner of the user's polyline was built.
enum class CornerKind {
  Arc,    ///< Rounded with a circular arc tangent to both legs.
  Stop,   ///< Kept exactly; flown stop-and-turn at the waypoint.
  Sharp,  ///< Kept exactly and passed as the paper does (a turn < kMaxSharpTurn that could not be rounded, or
          ///< corner_radius = 0).
};

/// What the path did with one corner of the user's polyline.
struct PathCorner {
  int waypoint{0};                   ///< Index of the waypoint at the corner (in the waypoints as given).
  double turn{0.0};                  ///< Angle between the incoming and outgoing legs [rad] (pi = reversal).
  CornerKind kind{CornerKind::Sharp};
  double radius{0.0};                ///< Arc radius [m] (0 unless Arc).
  double deviation{0.0};             ///< Distance from the waypoint to the built path [m] (0 unless Arc).
  double s{0.0};                     ///< Arc length of the corner on the built path: the arc's middle or the waypoint [m].
};

/// The point of minimum distance on P, eq. (3), and what the controller needs there.
struct PathPoint {
  Vector3d point{Vector3d::Zero()};    ///< x_r, y_r, z_r: point of minimum distance [m].
  Vector3d tangent{Vector3d::UnitX()}; ///< Unit tangent of the path at that point.
  double s{0.0};                        ///< Arc length of the point from the start [m].
  int index{0};                         ///< Index of the segment [index, index+1] holding the point.
  double fraction{0.0};                 ///< Position along that segment in [0, 1].
  double theta_r{0.0};                  ///< Tangent direction in the XY plane, eq. (3) [rad].
  double phi_r{0.0};                    ///< Tangent elevation from the XY plane, eq. (3) [rad].
  double psi_r{0.0};                    ///< Per-point yaw interpolated at the point (theta_r if none) [rad].
  double distance{0.0};                 ///< Distance from the query position to the point [m].
};

/// A reference path resampled to equidistant points. Built once (may throw std::invalid_argument);
/// queries never allocate.
///
/// Corners. The minimum-distance reference of eq. (3) ties at a polyline vertex: past a turn of 90 deg or more the
/// closest point stays on the vertex, whose tangent still points along the incoming leg, and the vehicle parks
/// there. A waypoint path therefore builds each corner of the user's polyline as one of (PathCorner):
///  - turn >= stop_angle: Stop. The geometry is kept, the waypoint is a point of the path (stops()), and the
///    controller flies it stop-and-turn (V_d ramps down to it and up from it; the reference never looks past it);
///  - else a circular Arc of radius min(corner_radius, the radius whose deviation is corner_tolerance, the radius
///    that uses half of the shorter leg), when that radius is >= 2 spacing: a smooth (C1) path on which Theorem 1
///    holds, whose curvature 1/R eq. (22) sees, within corner_tolerance of the waypoint;
///  - else (too short legs, or corner_radius = 0) Sharp when the turn is < kMaxSharpTurn, Stop otherwise.
/// A sampled curve (from_sampler) is smooth and never rounded; a point where it turns by
/// min(stop_angle, kMaxSharpTurn) or more (a cusp) is a stop.
class Path {
 public:
  /// Builds from waypoints (N x 3), an optional per-waypoint yaw (N values or empty) [rad] and an optional
  /// per-waypoint speed limit (N values or empty; the limit of waypoint i holds on the leg from it to the next
  /// waypoint, +inf = none) [m/s]. Throws std::invalid_argument naming the problem on fewer than 2 distinct
  /// points, NaN/inf, a zero length, duplicated consecutive points, bad options, more points than
  /// options.max_points or a yaw / speed limit of the wrong size.
  Path(const Eigen::Ref<const PointRows>& waypoints, const PathOptions& options = {},
       const std::vector<double>& yaw = {}, const std::vector<double>& speed_limit = {});

  /// Builds from a sampler p(t) evaluated at `samples` values of t spread evenly over [t0, t1]
  /// (t1 excluded on a closed path), then resampled at equal arc length; no corner rounding.
  static Path from_sampler(const std::function<Vector3d(double)>& sampler, double t0, double t1,
                           int samples, const PathOptions& options = {});

  /// Number of equidistant points.
  [[nodiscard]] int size() const noexcept { return static_cast<int>(points_.cols()); }
  /// Number of segments: size()-1 when open, size() when closed.
  [[nodiscard]] int segments() const noexcept { return closed_ ? size() : size() - 1; }
  /// Spacing Delta_l between consecutive points [m]: every segment has it, except that a stop point lying
  /// between two of them splits that one segment in two.
  [[nodiscard]] double spacing() const noexcept { return spacing_; }
  /// Total length of P [m] (including the closing segment of a closed path).
  [[nodiscard]] double length() const noexcept { return length_; }
  [[nodiscard]] bool closed() const noexcept { return closed_; }
  /// True when a per-point yaw was given.
  [[nodiscard]] bool has_yaw() const noexcept { return has_yaw_; }
  /// True when a per-waypoint speed limit was given.
  [[nodiscard]] bool has_speed_limit() const noexcept { return has_speed_limit_; }
  /// The equidistant points (3 x size()) [m].
  [[nodiscard]] const Eigen::Matrix3Xd& points() const noexcept { return points_; }
  /// Arc length s of each point from the start [m].
  [[nodiscard]] const Eigen::VectorXd& arc_length() const noexcept { return s_; }
  /// Per-point yaw (size() values; theta_r of the segment when none was given) [rad].
  [[nodiscard]] const Eigen::VectorXd& yaw() const noexcept { return yaw_; }
  /// Per-point speed limit (size() values; +inf where none) [m/s].
  [[nodiscard]] const Eigen::VectorXd& speed_limit() const noexcept { return speed_limit_; }
  /// Curvature Gamma at each point, Section IV-A [1/m].
  [[nodiscard]] const Eigen::VectorXd& curvature() const noexcept { return curvature_; }
  /// The waypoints as given (N x 3) [m] (the sampled points for from_sampler).
  [[nodiscard]] const PointRows& waypoints() const noexcept { return waypoints_; }
  /// What was done with each corner of the waypoints (none for from_sampler).
  [[nodiscard]] const std::vector<PathCorner>& corners() const noexcept { return corners_; }
  /// Largest PathCorner::deviation [m] (0 without rounded corners): the path stays this close to the waypoints.
  [[nodiscard]] double max_corner_deviation() const noexcept;
  /// Indices of the stop points, ascending: the controller flies each stop-and-turn.
  [[nodiscard]] const std::vector<int>& stops() const noexcept { return stops_; }
  /// The options the path was built with.
  [[nodiscard]] const PathOptions& options() const noexcept { return options_; }
  /// The per-waypoint yaw as given to the constructor (empty when none) [rad].
  [[nodiscard]] const std::vector<double>& given_yaw() const noexcept { return given_yaw_; }
  /// The per-waypoint speed limit as given to the constructor (empty when none) [m/s].
  [[nodiscard]] const std::vector<double>& given_speed_limit() const noexcept { return given_speed_limit_; }
  /// True for a path built by from_sampler / from_samples (waypoints() are its equidistant samples).
  [[nodiscard]] bool sampled() const noexcept { return sampled_; }
  /// The path of from_sampler rebuilt from its equidistant samples (N x 3, waypoints() of such a path) and
  /// options: the same path, point for point (how a sampled path is copied between processes).
  static Path from_samples(const Eigen::Ref<const PointRows>& samples, const PathOptions& options);
  /// Point i, with i wrapped on a closed path and clamped on an open one.
  [[nodiscard]] Vector3d point(int i) const noexcept { return points_.col(wrap_index(i)); }
  /// Index wrapped (closed) or clamped (open) into [0, size()).
  [[nodiscard]] int wrap_index(int i) const noexcept;
  /// Arc length of point i counted without wrapping (i in [0, 2 size()) on a closed path, i >= size() adding one
  /// lap; clamped on an open path) [m].
  [[nodiscard]] double unwrapped_arc_length(int i) const noexcept;

  /// Closest point over the whole path (minimum-distance criterion, projected on segments). O(size()).
  [[nodiscard]] PathPoint closest_point(const Vector3d& position) const noexcept;
  /// Closest point over the segments [first, last] only (on a closed path indices may exceed segments()-1 and
  /// wrap; last - first < segments()). O(last - first).
  [[nodiscard]] PathPoint closest_point_in_range(const Vector3d& position, int first, int last) const noexcept;
  /// Closest point over segments [center - back, center + forward] (wrapping on a closed path). O(window).
  /// `at_window_edge` tells whether the minimum lies on the window's boundary (it may lie beyond). With
  /// first <= last the window is also kept inside the segments [first, last] (as closest_point_in_range),
  /// whose two ends count as ends of the path, not as window edges.
  [[nodiscard]] PathPoint closest_point_in_window(const Vector3d& position, int center, int back, int forward,
                                                  bool* at_window_edge = nullptr, int first = 0,
                                                  int last = -1) const noexcept;
  /// The point at arc length s [m] (wrapped on a closed path, clamped on an open one). O(log size()).
  [[nodiscard]] PathPoint point_at(double s) const noexcept;

 private:
  struct Sampled {};
  Path(const Eigen::Ref<const PointRows>& points, const PathOptions& options, Sampled);
  void build(const Eigen::Ref<const PointRows>& waypoints, const PathOptions& options, const std::vector<double>& yaw,
             const std::vector<double>& speed_limit, bool as_given);
  PathPoint project_on_segment(const Vector3d& position, int segment) const noexcept;
  PathPoint search(const Vector3d& position, int lo, int hi, bool lo_is_end, bool hi_is_end,
                   bool* at_window_edge) const noexcept;
  void finish_point(PathPoint& p) const noexcept;
  void finish_build();

  PathOptions options_;
  PointRows waypoints_;
  std::vector<PathCorner> corners_;
  std::vector<int> stops_;
  Eigen::Matrix3Xd points_;
  Eigen::Matrix3Xd tangents_;  // unit tangent of segment i (from point i to i+1)
  Eigen::Matrix3Xd deltas_;    // segment i as a vector, point i+1 - point i (the closest-point search's hot loop)
  Eigen::VectorXd delta_sq_;   // |deltas_ i|^2
  Eigen::VectorXd s_;
  Eigen::VectorXd yaw_;
  Eigen::VectorXd speed_limit_;
  Eigen::VectorXd curvature_;
  double spacing_{0.0};
  double length_{0.0};
  bool closed_{false};
  bool has_yaw_{false};
  bool has_speed_limit_{false};
  bool sampled_{false};
  std::vector<double> given_yaw_;
  std::vector<double> given_speed_limit_;
};

/// The corner radius for a speed and a lateral-acceleration limit: R = V^2 / a_lat [m] (speed [m/s],
/// lateral_acceleration [m/s^2]; both > 0, else std::invalid_argument).
[[nodiscard]] double corner_radius_for(double speed, double lateral_acceleration);

/// Progress along a path between calls: a windowed minimum-distance search around the last progress
/// (O(window) per call, and no jump to another branch where a path crosses itself), slid forward while the
/// minimum lies at the window's edge. The whole path is searched again (O(size)) only when the vehicle is far
/// from the window: the minimum is still at the edge after the slides, or the distance to the path jumped by
/// more than `reacquire_distance` since the last call (a teleport or an estimator reset), never merely because
/// the vehicle flies far from the path. A range (set_range) confines every search, the whole-path one
/// included, to a stretch of segments: the controller's piece between two stops. Holds no reference to the path.
class ProgressTracker {
 public:
  ProgressTracker() = default;
  /// Window behind / ahead of the last progress [m], and the jump of the distance to the path between two calls
  /// beyond which the whole path is searched again [m].
  /// Throws std::invalid_argument naming a non-positive or non-finite field.
  ProgressTracker(const Path& path, double window_back, double window_forward, double reacquire_distance);
  /// The closest point to `position`; `reacquired` tells whether the whole path (or range) was searched.
  [[nodiscard]] PathPoint locate(const Path& path, const Vector3d& position, bool& reacquired) noexcept;
  /// Forgets the progress and the range: the next call searches the whole path.
  void reset() noexcept {
    last_index_ = -1;
    last_distance_ = 0.0;
    clear_range();
  }
  /// Confines the search to segments [first, last] (see Path::closest_point_in_range) and centres the next
  /// window on segment `start`.
  void set_range(int first, int last, int start) noexcept {
    range_first_ = first;
    range_last_ = last;
    last_index_ = start;
  }
  /// Searches the whole path again (keeps the progress).
  void clear_range() noexcept {
    range_first_ = 0;
    range_last_ = -1;
  }
  /// Segment index of the last located point (-1 before the first).
  [[nodiscard]] int last_index() const noexcept { return last_index_; }

 private:
  int back_points_{1};
  int forward_points_{1};
  double reacquire_distance_{1.0};
  int last_index_{-1};
  double last_distance_{0.0};
  int range_first_{0};
  int range_last_{-1};
};

/// Curvature approximation of Section IV-A at each point of an equidistant polyline (3 x N):
/// gamma = atan2(||v1 x v2||, <v1, v2>) between the incoming and outgoing segments, Gamma = gamma / Delta_l.
/// Open ends copy their neighbour's value; a closed polyline wraps.
[[nodiscard]] Eigen::VectorXd path_curvature(const Eigen::Matrix3Xd& points, double spacing, bool closed);

}  // namespace quadpath
