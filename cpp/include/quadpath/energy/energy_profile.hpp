#pragma once
/// The energy-optimal speed profile V_d(s) along a path, the next step the paper names in Section VII: for a vehicle,
/// its power model and its battery, the speeds that minimise the battery energy (or energy + lambda time) of flying
/// the path, subject to V_max, the per-waypoint speed limits, a longitudinal acceleration bound, a lateral bound
/// v^2 kappa <= a_lat and the vehicle's tilt limit, with the power evaluated at the tilt that speed, acceleration and
/// curvature need (PowerModel::path_flight_power()).
///
/// Formulation (in b = v^2, as Verscheure et al. 2009 for robot paths): on the path's grid s_0..s_{n-1},
///   minimise  sum_i (P_bat(v_i_bar, a_i, kappa_i, climb_i) + lambda) h_i / v_i_bar
///   over b_i >= 0, with v_i_bar = (sqrt(b_i) + sqrt(b_{i+1})) / 2 (so h_i / v_i_bar is the exact time of a segment
///   flown at constant acceleration), a_i = (b_{i+1} - b_i) / (2 h_i),
///   subject to b_i <= min(V_max^2, limit_i^2, a_lat / kappa_i), |a_i| <= a_max, the thrust's tilt on segment i
///   <= tilt_fraction * max_tilt, b = 0 at stop points and the ends of an open path (start_speed / end_speed), and a
///   closed path's profile periodic.
/// P_bat is the power the cells give up, E I(P) with the steady draw of battery.hpp (I^2 R losses included): it
/// is proportional to the charge drawn, so the optimum minimises the SOC used, the paper's "consumed energy".
///
/// Solution: dynamic programming over b on a grid uniform in b (a constant acceleration moves b by the same step
/// everywhere: max_acceleration over one spacing spans levels_per_step levels), restricted below the time-optimal
/// envelope (the caps with acceleration ramps both ways). The transition cost is tabulated once per (level, step)
/// over the normal acceleration (and the climb angle on a 3-D path) and interpolated linearly in them; the
/// profile found is then evaluated exactly. Cost O(n M (2K + 1)) for n points, M levels, K levels per step; memory
/// n M bytes for the decisions. A closed path is solved periodic: a free-ended stretch around the seam (20 distances
/// from rest to V_max each side, at least 20 m, at most a lap) settles the level there, then one lap from it to it.
#include <limits>

#include <Eigen/Core>

#include "quadpath/core/path.hpp"
#include "quadpath/core/speed_profile.hpp"
#include "quadpath/models/battery.hpp"
#include "quadpath/models/power.hpp"
#include "quadpath/models/vehicle.hpp"

namespace quadpath {

/// What the optimiser minimises.
enum class EnergyCost {
  Battery,     ///< E(SOC_0) integral of I dt: the energy the cells give up, I^2 R losses included (prop. to the charge).
  Electrical,  ///< Integral of P dt: the electrical energy delivered (battery losses left out).
};

/// Settings of the optimiser. Defaults: estimates [E] for an AR.Drone-class vehicle, stated beside each.
struct EnergyProfileParams {
  double vmax{2.0};              ///< V_max [m/s] (the paper's ellipse value, models.md section 1).
  /// Bound on |dV/dt| along the path [m/s^2]; [E], the controller's stop_deceleration default.
  double max_acceleration{1.0};
  /// Lateral bound v^2 kappa <= a_lat [m/s^2], e.g. from a tracking-error budget; inf = the tilt limit alone.
  double max_lateral_acceleration{std::numeric_limits<double>::infinity()};
  /// Share of VehicleParams::max_tilt the profile may use; the rest is left to the feedback of eq. (2) [-] [E].
  double tilt_fraction{0.7};
  /// lambda: the cost is energy + lambda * time [W] (J per second of flight); 0 = energy alone.
  double time_weight{0.0};
  EnergyCost cost{EnergyCost::Battery};
  double start_speed{0.0};       ///< Speed at the start of an open path [m/s] (0: from hover).
  double end_speed{0.0};         ///< Speed at the end of an open path [m/s] (0: to hover).
  double initial_soc{1.0};       ///< SOC at which the pack's OCV E is taken for the Battery cost [0-1].
  int levels_per_step{4};        ///< Levels of b spanned by max_acceleration over one spacing (>= 1).
  int min_levels{100};           ///< At least this many levels of b in [0, V_max^2] (>= 2).
  /// Largest number of decisions n M kept (one byte each): a larger problem is refused before it is allocated.
  long long max_decisions{1LL << 30};

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// A speed profile along a path and what the models predict for it.
struct EnergyProfile {
  Eigen::VectorXd s;                     ///< Arc length of each path point [m].
  Eigen::VectorXd speed;                 ///< Speed at each point [m/s].
  Eigen::VectorXd envelope;              ///< Time-optimal envelope: the caps with acceleration ramps [m/s].
  Eigen::VectorXd power;                 ///< Electrical power per segment (n - 1 open, n closed) [W].
  Eigen::VectorXd tilt;                  ///< Tilt of the thrust per segment [rad].
  Eigen::VectorXd acceleration;          ///< Tangential acceleration per segment [m/s^2].
  Eigen::VectorXd lateral_acceleration;  ///< v_bar^2 kappa per segment (kappa the mean of its ends) [m/s^2].
  double time{0.0};                      ///< Flight time [s].
  double length{0.0};                    ///< Path length flown [m].
  double electrical_energy{0.0};         ///< Integral of P dt [Wh].
  double battery_energy{0.0};            ///< E integral of I dt [Wh].
  double charge{0.0};                    ///< Integral of I dt [mAh].
  double cost{0.0};                      ///< The objective: energy of params.cost + lambda time [J].
  double lateral_limit{0.0};             ///< a_lat in force: min(max_lateral_acceleration, g tan(tilt limit)) [m/s^2].
  double tilt_limit{0.0};                ///< tilt_fraction * max_tilt [rad].
  double level_step{0.0};                ///< Step of the b grid [m^2/s^2] (0 for an evaluated profile).
  int levels{0};                         ///< Levels of b (0 for an evaluated profile).
  bool closed_path{false};               ///< The path is closed (the profile is periodic).

  /// The profile as SpeedMode::Table parameters for the controller: the knots (s_i, max(speed_i, min_speed))
  /// [m, m/s], min_speed > 0 (a table's V_d must be positive). A point slower than min_speed (a stop, an end) takes
  /// its neighbours' speed instead: there the controller's own ramp (stop_deceleration) brings V_d to 0.
  [[nodiscard]] SpeedProfileParams table(double min_speed = 0.05) const;
};

/// The energy-optimal profile of `path` for a vehicle, its power model and its pack (formulation above). Throws
/// std::invalid_argument naming a bad field of any part, or when no profile satisfies the bounds.
[[nodiscard]] EnergyProfile optimal_speed_profile(const Path& path, const VehicleParams& vehicle,
                                                  const PowerParams& power, const BatteryParams& battery,
                                                  const EnergyProfileParams& params = {});

/// The time-optimal profile under the same bounds (the envelope of the caps with acceleration ramps; the tilt
/// coupling of acceleration and curvature checked at the caps only, a_t = 0), evaluated like the optimum.
[[nodiscard]] EnergyProfile time_optimal_speed_profile(const Path& path, const VehicleParams& vehicle,
                                                       const PowerParams& power, const BatteryParams& battery,
                                                       const EnergyProfileParams& params = {});

/// Any per-point speed profile (path.size() speeds >= 0 [m/s], e.g. SpeedProfile::table() of eq. (22)) evaluated
/// with the same models: time, energies, charge, per-segment power, tilt and accelerations. A segment between two
/// zero speeds is flown at max_acceleration up and down. Throws std::invalid_argument on a size mismatch or a bad
/// speed.
[[nodiscard]] EnergyProfile evaluate_speed_profile(const Path& path, const Eigen::VectorXd& speed,
                                                   const VehicleParams& vehicle, const PowerParams& power,
                                                   const BatteryParams& battery,
                                                   const EnergyProfileParams& params = {});

}  // namespace quadpath
