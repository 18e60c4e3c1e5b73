#pragma once
/// Electrical power of a multirotor from its thrust, tilt and airspeed: momentum theory with the
/// forward-flight induced velocity (Stolaroff et al. 2018, models.md section 3), a profile term growing with
/// the advance ratio, the parasitic power T (V_axial) that the tilted thrust spends against drag,
/// motor/ESC efficiencies and a constant avionics load. Feeds Battery::step_power.
#include <string>

#include <Eigen/Core>

#include "quadpath/core/kinematics.hpp"
#include "quadpath/models/vehicle.hpp"

namespace quadpath {

/// Parameters of the power model. Defaults: the ardrone2 preset, which hovers at about 55 W
/// (models.md section 3: 10-12 min on the 1000 mAh pack -> 50-57 W; suggested 55 W = 50 W propulsion + 5 W electronics).
struct PowerParams {
  int rotor_count{4};                  ///< Number of rotors.
  double rotor_radius{0.095};          ///< Rotor radius [m]; estimate 0.09-0.10 m, models.md section 2.
  double air_density{1.225};           ///< Air density rho [kg/m^3] (ISA sea level, standard value).
  double induced_power_factor{1.15};   ///< kappa: real / ideal induced power [-]; textbook estimate.
  double profile_power_hover{11.4};    ///< Rotor profile power in hover, all rotors [W]; estimate, sets the ardrone2 hover at ~55 W (models.md section 3).
  double tip_speed{33.0};              ///< Blade tip speed Omega R in hover [m/s]; estimate (~3300 rpm at R = 0.095 m).
  double profile_advance_factor{4.65}; ///< k in P_0 (1 + k mu^2), mu = V_edgewise / (Omega R) [-]; textbook.
  double motor_efficiency{0.60};       ///< Motor (and gearbox) efficiency [-]; estimate.
  double esc_efficiency{0.90};         ///< ESC efficiency [-]; estimate.
  double avionics_power{5.0};          ///< Constant electronics load [W]; models.md section 3 (5 W electronics) [E].

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Preset by name: "ardrone2" (the defaults; also "ardrone2_identified", "ardrone2_tum"), "crazyflie2" (also
/// "crazyflie2_decks": the power model follows the airframe). Throws std::invalid_argument for an unknown name.
[[nodiscard]] PowerParams power_preset(const std::string& name);

/// The Crazyflie 2.0's power model (the "crazyflie2" preset):
/// - rotor_radius 0.0225 m (45 mm propellers; CrazyS crazyflie2.xacro, Silano et al.) [S];
/// - tip_speed 42.8 m/s: 18179 rpm at 32.8 g total thrust in Bitcraze's thrust-stand table (2015,
///   crazyflie-firmware docs/functional-areas/pwm-to-thrust.md) times 0.0225 m [S];
/// - avionics_power 0.96 W: the same table's 0.24 A at 4.01 V with the motors off [S];
/// - induced_power_factor 1.15 and profile_advance_factor 4.65: the textbook defaults [E];
/// - profile_power_hover 0.742 W and the drive's efficiency 0.316 (esc_efficiency 1: brushed motors switched by
///   MOSFETs, the drive's losses lumped into one efficiency): fitted here to the same table's electrical power V I
///   against thrust over 17.3-46.0 g (the hover range of a 27-40 g Crazyflie; residuals -0.11 to +0.14 W), step 1
///   of `python calibration/calibrate_crazyflie.py`;
/// - motor_efficiency 0.300: that 0.316 x 0.95, the scale fitted with r0 on the 20 real flights of
///   shared/samples/crazyflie/flown at the "crazyflie2_decks" mass (step 2 of the same command) [C]. Hover: 7.28 W
///   at 27 g by the table's fit, 8.67 W at 33 g (the same command prints both), 5 % more with 0.300.
[[nodiscard]] PowerParams crazyflie2_power_params();

/// Breakdown of one power evaluation.
struct PowerBreakdown {
  double induced_velocity{0.0};  ///< v_i solving v_i = T / (2 rho A sqrt(V_e^2 + (V_a + v_i)^2)) [m/s].
  double induced{0.0};           ///< kappa T v_i, shaft [W].
  double parasitic{0.0};         ///< T V_a (work of the tilted thrust against drag / climb), shaft [W]; may be < 0 in descent.
  double profile{0.0};           ///< P_0 (1 + k mu^2), shaft [W].
  double shaft{0.0};             ///< induced + parasitic + profile, floored at 0 [W].
  double electrical{0.0};        ///< shaft / (eta_motor eta_esc) + avionics [W].
};

/// Steady level-flight trim at a horizontal airspeed: tilt alpha and thrust T with T sin(alpha) = D, T cos(alpha) = m g.
struct LevelFlightTrim {
  double tilt{0.0};    ///< alpha [rad].
  double thrust{0.0};  ///< T [N].
};

/// Steady level-flight trim of a vehicle at horizontal airspeed `speed` [m/s] (the drag of its model, horizontal_drag()).
[[nodiscard]] LevelFlightTrim level_flight_trim(const VehicleParams& vehicle, double speed) noexcept;

/// Thrust, tilt and rotor-disk airspeeds of a flight along a path (path_flight_trim()).
struct PathFlightTrim {
  double tilt{0.0};               ///< Angle of the thrust from the vertical [rad].
  double thrust{0.0};             ///< T [N].
  double axial_airspeed{0.0};     ///< V_a: airspeed through the disks, along the thrust [m/s].
  double edgewise_airspeed{0.0};  ///< V_e: airspeed in the disk plane [m/s].
};

/// The trim of flying along a path in still air at ground speed `speed` [m/s] on a tangent climbing at
/// `climb_angle` [rad], with the tangential acceleration `tangential_acceleration` [m/s^2] and a horizontal normal
/// (centripetal) acceleration `normal_acceleration` = v^2 kappa [m/s^2]: T n = m (a + g e_z) + D(v cos(climb)) t_h,
/// the drag of the vehicle's model (horizontal_drag()) along the horizontal tangent t_h (vertical drag neglected).
/// Level (climb 0), unaccelerated flight gives level_flight_trim().
[[nodiscard]] PathFlightTrim path_flight_trim(const VehicleParams& vehicle, double speed, double tangential_acceleration,
                                              double normal_acceleration, double climb_angle = 0.0) noexcept;

/// The power model. Construct once (validates); evaluations allocate nothing and throw nothing.
class PowerModel {
 public:
  explicit PowerModel(const PowerParams& params = {});

  /// Electrical power [W] for thrust T [N], axial airspeed V_a through the disks (positive when the air
  /// flows down through them: climb, or forward flight with the disk tilted forward) [m/s] and edgewise
  /// airspeed V_e (in the disk plane) [m/s]. Non-finite or negative thrust gives NaN in every field.
  /// `induced_velocity_guess` [m/s] (e.g. the previous step's v_i) speeds up the solve; < 0 = none.
  [[nodiscard]] PowerBreakdown evaluate(double thrust, double axial_airspeed, double edgewise_airspeed,
                                        double induced_velocity_guess = -1.0) const noexcept;
  /// Same for thrust T [N] along the unit vector `thrust_direction_world` with the air-relative velocity
  /// `airspeed_world` [m/s]: V_a = v_air . n, V_e = |v_air - V_a n|.
  [[nodiscard]] PowerBreakdown evaluate(double thrust, const Vector3d& thrust_direction_world,
                                        const Vector3d& airspeed_world,
                                        double induced_velocity_guess = -1.0) const noexcept;
  /// Electrical power [W] for thrust T [N] along the unit vector `thrust_direction_world`, with the
  /// air-relative velocity `airspeed_world` [m/s] (V_a = v_air . n, V_e = |v_air - V_a n|).
  [[nodiscard]] double electrical_power(double thrust, const Vector3d& thrust_direction_world,
                                        const Vector3d& airspeed_world) const noexcept;
  /// Electrical power [W] in steady level flight at horizontal airspeed `speed` [m/s] with the vehicle's trim.
  [[nodiscard]] double level_flight_power(const VehicleParams& vehicle, double speed) const noexcept;
  /// Electrical power [W] in level flight at horizontal airspeed `speed` [m/s] and a known tilt [rad]
  /// (T = m g / cos(tilt), V_a = V sin(tilt), V_e = V cos(tilt)).
  [[nodiscard]] double level_flight_power_at_tilt(const VehicleParams& vehicle, double speed,
                                                  double tilt) const noexcept;
  /// Electrical power [W] of a flight along a path: path_flight_trim() of the same arguments evaluated by the
  /// power model. The query the speed-profile optimiser (energy_profile.hpp) makes per grid transition.
  [[nodiscard]] double path_flight_power(const VehicleParams& vehicle, double speed, double tangential_acceleration,
                                         double normal_acceleration, double climb_angle = 0.0) const noexcept;
  /// Electrical hover power of a vehicle [W].
  [[nodiscard]] double hover_power(const VehicleParams& vehicle) const noexcept;

  /// Total rotor disk area A [m^2].
  [[nodiscard]] double disk_area() const noexcept { return disk_area_; }
  [[nodiscard]] const PowerParams& params() const noexcept { return params_; }

 private:
  /// evaluate() with V_e^2 [m^2/s^2] given and every input already known finite, thrust >= 0.
  [[nodiscard]] PowerBreakdown evaluate_squared(double thrust, double axial_airspeed, double edgewise_airspeed_sq,
                                                double induced_velocity_guess) const noexcept;

  PowerParams params_;
  double disk_area_{0.0};
  double inv_2_rho_a_{0.0};       // 1 / (2 rho A)
  double inv_efficiency_{0.0};    // 1 / (eta_motor eta_esc)
  double inv_tip_speed_sq_{0.0};  // 1 / (Omega R)^2
};

}  // namespace quadpath
