#pragma once
/// Geometric reference path P: equidistant points, minimum-distance projection and curvature
/// (Sections III and IV-A of Gandolfo et al. 2017).
#include <functional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "quadpath/kinematics.hpp"

namespace quadpath {

/// How a path is built from its input points.
struct PathOptions {
  /// Spacing Delta_l of the resampled equidistant points [m]; Section IV-A requires equidistant points.
  /// The path uses the largest spacing <= this value that divides the length into equal steps.
  double spacing{0.05};
  /// Closed path: the last point joins the first and progress wraps.
  bool closed{false};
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
class Path {
 public:
  /// Builds from waypoints (N x 3) and an optional per-waypoint yaw (N values or empty) [rad].
  /// Throws std::invalid_argument naming the problem on fewer than 2 distinct points, NaN/inf, a zero
  /// length, duplicated consecutive points that leave < 2 points, a bad spacing or a yaw of the wrong size.
  Path(const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& waypoints,
       const PathOptions& options = {}, const std::vector<double>& yaw = {});

  /// Builds from a sampler p(t) evaluated at `samples` values of t spread evenly over [t0, t1]
  /// (t1 excluded on a closed path), then resampled like the waypoint constructor.
  static Path from_sampler(const std::function<Vector3d(double)>& sampler, double t0, double t1,
                           int samples, const PathOptions& options = {});

  /// Number of equidistant points.
  [[nodiscard]] int size() const noexcept { return static_cast<int>(points_.cols()); }
  /// Number of segments: size()-1 when open, size() when closed.
  [[nodiscard]] int segments() const noexcept { return closed_ ? size() : size() - 1; }
  /// Actual spacing Delta_l between consecutive points [m].
  [[nodiscard]] double spacing() const noexcept { return spacing_; }
  /// Total length of P [m] (including the closing segment of a closed path).
  [[nodiscard]] double length() const noexcept { return length_; }
  [[nodiscard]] bool closed() const noexcept { return closed_; }
  /// True when a per-point yaw was given.
  [[nodiscard]] bool has_yaw() const noexcept { return has_yaw_; }
  /// The equidistant points (3 x size()) [m].
  [[nodiscard]] const Eigen::Matrix3Xd& points() const noexcept { return points_; }
  /// Per-point yaw (size() values; theta_r of the segment when none was given) [rad].
  [[nodiscard]] const Eigen::VectorXd& yaw() const noexcept { return yaw_; }
  /// Curvature Gamma at each point, Section IV-A [1/m].
  [[nodiscard]] const Eigen::VectorXd& curvature() const noexcept { return curvature_; }
  /// Point i, with i wrapped on a closed path and clamped on an open one.
  [[nodiscard]] Vector3d point(int i) const noexcept { return points_.col(wrap_index(i)); }
  /// Index wrapped (closed) or clamped (open) into [0, size()).
  [[nodiscard]] int wrap_index(int i) const noexcept;

  /// Closest point over the whole path (minimum-distance criterion, projected on segments). O(size()).
  [[nodiscard]] PathPoint closest_point(const Vector3d& position) const noexcept;
  /// Closest point over segments [center - back, center + forward] (wrapping on a closed path). O(window).
  /// `at_window_edge` tells whether the minimum lies on the window's boundary (it may lie beyond).
  [[nodiscard]] PathPoint closest_point_in_window(const Vector3d& position, int center, int back,
                                                  int forward, bool* at_window_edge = nullptr) const noexcept;
  /// The point at arc length s [m] (wrapped on a closed path, clamped on an open one).
  [[nodiscard]] PathPoint point_at(double s) const noexcept;

 private:
  PathPoint project_on_segment(const Vector3d& position, int segment) const noexcept;
  void finish_point(PathPoint& p) const noexcept;

  Eigen::Matrix3Xd points_;
  Eigen::Matrix3Xd tangents_;  // unit tangent of segment i (from point i to i+1)
  Eigen::VectorXd yaw_;
  Eigen::VectorXd curvature_;
  double spacing_{0.0};
  double length_{0.0};
  bool closed_{false};
  bool has_yaw_{false};
};

/// Progress along a path between calls: a windowed minimum-distance search around the last progress
/// (O(window) per call, and no jump to another branch where a path crosses itself), slid forward while the
/// minimum lies at the window's edge. The whole path is searched again (O(size)) only when the vehicle is far
/// from the window: the minimum is still at the edge after the slides, or the distance to the path jumped by
/// more than `reacquire_distance` since the last call (a teleport or an estimator reset), never merely because
/// the vehicle flies far from the path. Holds no reference to the path.
class ProgressTracker {
 public:
  ProgressTracker() = default;
  /// Window behind / ahead of the last progress [m], and the jump of the distance to the path between two calls
  /// beyond which the whole path is searched again [m].
  /// Throws std::invalid_argument naming a non-positive or non-finite field.
  ProgressTracker(const Path& path, double window_back, double window_forward, double reacquire_distance);
  /// The closest point to `position`; `reacquired` tells whether the whole path was searched.
  [[nodiscard]] PathPoint locate(const Path& path, const Vector3d& position, bool& reacquired) noexcept;
  /// Forgets the progress: the next call searches the whole path.
  void reset() noexcept {
    last_index_ = -1;
    last_distance_ = 0.0;
  }
  /// Segment index of the last located point (-1 before the first).
  [[nodiscard]] int last_index() const noexcept { return last_index_; }

 private:
  int back_points_{1};
  int forward_points_{1};
  double reacquire_distance_{1.0};
  int last_index_{-1};
  double last_distance_{0.0};
};

/// Curvature approximation of Section IV-A at each point of an equidistant polyline (3 x N):
/// gamma = atan2(||v1 x v2||, <v1, v2>) between the incoming and outgoing segments, Gamma = gamma / Delta_l.
/// Open ends copy their neighbour's value; a closed polyline wraps.
[[nodiscard]] Eigen::VectorXd path_curvature(const Eigen::Matrix3Xd& points, double spacing, bool closed);

}  // namespace quadpath
