#pragma once
/// Curvature-based speed profile, eq. (22), bounded by eq. (23) (Section IV-B), beside the constant speed of the
/// paper's baselines and any V_d(s) given as a table over arc length (e.g. the energy-optimal profile of
/// energy_profile.hpp, or a CSV `s,v` read by the caller and parsed by parse_speed_table_csv()).
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "quadpath/core/path.hpp"

namespace quadpath {

/// Constant speed (the paper's baselines), the curvature profile of eq. (22), or a table V_d(s).
enum class SpeedMode {
  Constant,   ///< V_d = V_max.
  Curvature,  ///< Eq. (22).
  Table,      ///< V_d(s) interpolated linearly in the table (table_s, table_speed) over arc length.
};

/// Parameters of the speed profile.
struct SpeedProfileParams {
  SpeedMode mode{SpeedMode::Curvature};
  double vmax{2.0};          ///< V_max of eq. (22); also the constant speed in Constant mode [m/s].
  double ksc{2.0};           ///< k_sc of eq. (22): sets the minimum V_max / (1 + k_sc) [-].
  double kc{0.8};            ///< k_c of eq. (22): tanh mapping of the curvature [m].
  int lookahead_points{0};   ///< N of eq. (22): look-ahead in points (the paper uses 0).
  /// Look over the whole window: |Gamma(i + N)| of eq. (22) replaced by the largest |Gamma| of the points
  /// i..i+N, so V_d slows N points before a corner and stays slow until it is passed. The paper's Gamma(i + N)
  /// (false) speeds up again N points before a corner ends, and skips a corner shorter than N points.
  bool lookahead_window{false};
  /// SpeedMode::Table: arc lengths s of the table's knots, strictly increasing [m]. Between knots V_d is linear in
  /// s; before the first / after the last knot it holds the end value (a closed path's s is taken modulo its
  /// length first).
  std::vector<double> table_s{};
  /// SpeedMode::Table: V_d at each knot, finite and > 0 [m/s] (the controller's stop_deceleration brings V_d to 0
  /// at the end of an open path and at its stops).
  std::vector<double> table_speed{};
  /// Deceleration with which V_d comes down to a lower per-waypoint speed limit of the path ahead (Path::speed_limit())
  /// [m/s^2]: V_d(s) <= sqrt(limit(s')^2 + 2 a (s' - s)) for every s' >= s. 0 (the default) caps V_d by the limit
  /// as a step at the waypoint where it changes, with no deceleration before it.
  double limit_deceleration{0.0};

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
  /// SpeedMode::Table parameters from knots (validated: std::invalid_argument naming the problem).
  [[nodiscard]] static SpeedProfileParams table(std::vector<double> s, std::vector<double> speed);
};

/// V_d(s) knots read from CSV text: a header line naming the columns `s` and `v` (alias `speed`, in any order,
/// other columns ignored) or no header (the first two columns are s, v); `#` lines and blank lines skipped;
/// s [m] strictly increasing, v [m/s] finite and > 0. At most `max_rows` rows. Throws std::invalid_argument naming
/// `source`, the line and the problem. The core reads no file: the caller passes the text.
struct SpeedTable {
  std::vector<double> s;      ///< Arc length of each knot [m].
  std::vector<double> speed;  ///< V_d at each knot [m/s].
};
[[nodiscard]] SpeedTable parse_speed_table_csv(const std::string& text, const std::string& source = "speed table",
                                               std::size_t max_rows = 10000000);
/// The CSV text parse_speed_table_csv() reads back exactly: a `# comment` line per entry of `comments`, the header
/// `s,v`, one row per knot with 17 significant digits. Throws std::invalid_argument on mismatched sizes.
[[nodiscard]] std::string format_speed_table_csv(const std::vector<double>& s, const std::vector<double>& speed,
                                                 const std::vector<std::string>& comments = {});

/// V_d along a path: precomputed per point at construction, evaluated without allocation.
/// SpeedMode::Table samples its knots at the path's points (linear in s), so update() interpolates between two
/// points as for eq. (22); a table finer than the path's spacing is seen at that spacing.
/// A path with per-waypoint speed limits caps the table by them (Path::speed_limit(): a step at the waypoint
/// where the limit changes, or the deceleration limit_deceleration ahead of it; eq. (23)'s bounds then hold below
/// the limit).
class SpeedProfile {
 public:
  /// Validates the parameters (std::invalid_argument naming the field) and tabulates V_d per point.
  SpeedProfile(const Path& path, const SpeedProfileParams& params);
  /// V_d at point i, eq. (22): V_max / (1 + k_sc tanh(k_c |Gamma(i + N)|)) (the window's largest |Gamma| with
  /// lookahead_window), capped by the point's speed limit [m/s].
  [[nodiscard]] double at_index(int i) const noexcept;
  /// V_d at a path point, interpolated between the two ends of its segment [m/s].
  [[nodiscard]] double at(const PathPoint& p) const noexcept;
  /// The lower bound of eq. (23), V_max / (1 + k_sc) (V_max in Constant mode; the table's smallest knot speed in
  /// Table mode) [m/s].
  [[nodiscard]] double min_speed() const noexcept;
  /// The upper bound of eq. (23), V_max (the table's largest knot speed in Table mode) [m/s].
  [[nodiscard]] double max_speed() const noexcept;
  [[nodiscard]] const SpeedProfileParams& params() const noexcept { return params_; }
  /// Tabulated V_d per point [m/s].
  [[nodiscard]] const Eigen::VectorXd& table() const noexcept { return table_; }
  /// Time to fly from arc length `s` to the end of an open path at V_d, the integral of ds / V_d (V_d linear
  /// between points; the stops' ramps not counted) [s]: 0 from the end on, +inf on a closed path, NaN for a
  /// non-finite s.
  [[nodiscard]] double time_to_end(double s) const noexcept;

 private:
  SpeedProfileParams params_;
  Eigen::VectorXd table_;
  Eigen::VectorXd arc_;        // arc length of each point [m]
  Eigen::VectorXd tail_time_;  // time_to_end at each point (open paths) [s]
  bool closed_{false};
};

/// V_d of a table at arc length s: linear between knots, the end values outside [m/s] (knots as validated by
/// SpeedProfileParams; NaN for an empty table).
[[nodiscard]] double interpolate_speed_table(const std::vector<double>& table_s, const std::vector<double>& table_speed,
                                             double s) noexcept;

/// The smallest V_d a profile's parameters can give, before the path's speed limits: V_max / (1 + k_sc) for eq. (22),
/// V_max for Constant, the smallest knot speed for Table [m/s].
[[nodiscard]] double slowest_speed(const SpeedProfileParams& params) noexcept;

/// Eq. (22) for one curvature value [m/s].
[[nodiscard]] double speed_from_curvature(double curvature, double vmax, double ksc, double kc) noexcept;

}  // namespace quadpath
