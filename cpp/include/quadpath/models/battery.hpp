#pragma once
/// LiPo battery as a Thevenin equivalent circuit (models.md section 4): OCV(SOC) per cell (default the
/// Gandolfo [24] polynomial), series resistance R0 and up to two RC branches per cell, N_s cells in series,
/// coulomb-counted SOC. Under a constant-power load P the current solves P = V I with
/// V = N_s (OCV - R0 I - sum V_j):  I = (E - sqrt(E^2 - 4 R P)) / (2 R), E = N_s (OCV - sum V_j), R = N_s R0;
/// no real root = the pack cannot deliver P (voltage collapse), reported as a status.
#include <array>
#include <string>

namespace quadpath {

/// Number of coefficients of the OCV polynomial (7th order).
inline constexpr int kOcvOrder = 8;
/// Most points of an OCV table (BatteryParams::ocv_table): 11 = every 10 % of SOC.
inline constexpr int kOcvTableMaxPoints = 11;

/// Parameters of the equivalent circuit. Resistances are per cell; the pack has `series_cells` cells.
struct BatteryParams {
  int series_cells{3};        ///< N_s: 3S, the paper's 11.1 V pack (Section II).
  double capacity{1.05};      ///< Q [Ah]: the paper's 1050 mAh pack (Section II, models.md section 4).
  double r0{0.025};           ///< Series resistance R0 per cell [Ohm]; models.md section 4 suggests 20-30 mOhm [E].
  std::array<double, 2> rc_resistance{0.015, 0.0};      ///< R_j per cell [Ohm]; branch 1: 10-20 mOhm, models.md section 4 [E]; 0 disables a branch.
  std::array<double, 2> rc_time_constant{20.0, 100.0};  ///< tau_j = R_j C_j [s]; branch 1: 10-30 s, models.md section 4 [E]; branch 2 unused while R_2 = 0 [E].
  /// OCV per cell, ascending powers of SOC in [0, 1] [V]: the Gandolfo [24] polynomial as published in sim4cd,
  /// models.md section 4 (SOC 0 -> 2.588 V, 1 -> 4.217 V).
  std::array<double, kOcvOrder> ocv_coefficients{2.5881836050934073,  19.977045504620776, -140.6535733701412,
                                                 515.4239704625197,   -1057.4258331010678, 1226.7602703659068,
                                                 -750.1861137479827,  187.73276915201495};
  /// OCV per cell as a table instead of the polynomial [V]: ocv_table[i] at SOC = i / (ocv_table_points - 1),
  /// linear in between (non-decreasing). Used when ocv_table_points >= 2; 0 (the default) = the polynomial.
  std::array<double, kOcvTableMaxPoints> ocv_table{};
  int ocv_table_points{0};  ///< Number of points of ocv_table in use: 0 (polynomial) or 2..kOcvTableMaxPoints.
  double initial_soc{1.0};         ///< SOC at construction / reset [0-1] (the paper starts every flight full).
  double cutoff_cell_voltage{3.0}; ///< Terminal voltage per cell at which the pack counts as empty [V]; estimate (common LiPo cut-off).

  /// Throws std::invalid_argument naming the first bad field (e.g. "capacity must be > 0, got -1").
  void validate() const;
};

/// Preset by name: "ardrone2_3s1050" (alias "3s1050", "ardrone2"): 3S 1050 mAh 11.1 V, the paper's pack;
/// "crazyflie2_1s240" (alias "crazyflie2", "crazyflie2_decks"): the Crazyflie 2.0's 1S 240 mAh LiPo
/// (crazyflie2_battery_params()); "crazyflie2_1s240_fw" (alias "crazyflie2_fw"): the same pack with the
/// Crazyflie firmware's own OCV table and an RC branch (crazyflie2_fw_battery_params()). Throws
/// std::invalid_argument for an unknown name.
[[nodiscard]] BatteryParams battery_preset(const std::string& name);

/// The Crazyflie 2.0's stock pack (the "crazyflie2_1s240" preset):
/// - series_cells 1, capacity 0.240 Ah: the 1-cell 240 mAh LiPo of the Crazyflie 2.0 (Bitcraze; MANIFEST.md of
///   the shared flights) [S];
/// - OCV: the BatteryParams default, the Gandolfo [24] polynomial of another LiPo (models.md section 4) [E];
/// - r0 0.200 Ohm: fitted here [C] on the 20 real flights of shared/samples/crazyflie/flown with the
///   "crazyflie2_decks" vehicle and power model (grid 0.10-0.40 Ohm, jointly with the drive efficiency), by
///   `python calibration/calibrate_crazyflie.py` (step 2; the in-sample and leave-one-flight-out figures it
///   prints are in calibration/README.md). It lumps the cell, its connector and the board's power path, as the
///   Crazyflie's own voltage reading sees them;
/// - no RC branch (rc_resistance 0): not fitted, to keep the fitted parameters few [E];
/// - cutoff_cell_voltage 3.0 V: the common LiPo cut-off [E].
[[nodiscard]] BatteryParams crazyflie2_battery_params();

/// The Crazyflie firmware's 1S LiPo table, per cell [V] at SOC 0, 10, ..., 90 %: `bat671723HS25C` of
/// bitcraze/crazyflie-firmware, src/hal/src/pm_stm32f4.c (the table pmBatteryChargeFromVoltage() reads the charge
/// level `pm.batteryLevel` from) [S]; the 100 % point, 4.20 V, is the LiPo's full-charge voltage [E] (the
/// firmware's table stops at 90 %, 4.10 V).
inline constexpr std::array<double, kOcvTableMaxPoints> kCrazyflieFirmwareOcvTable{
    3.00, 3.78, 3.83, 3.87, 3.89, 3.92, 3.96, 4.00, 4.04, 4.10, 4.20};

/// The Crazyflie 2.0's stock pack with the firmware's OCV curve (the "crazyflie2_1s240_fw" preset), the pack of
/// calibration/predict_crazyflie.py and of the in-flight estimator (battery_estimator.hpp):
/// - series_cells 1, capacity 0.240 Ah: as crazyflie2_battery_params() [S]; no capacity fade (stated: scale
///   `capacity` for an aged pack, it is not fitted);
/// - OCV: kCrazyflieFirmwareOcvTable, the firmware's own table [S] (+ 4.20 V at 100 % [E]), at room temperature
///   (the table states none; the model has no temperature term);
/// - r0 0.214 Ohm: the mean over the shared flights of each flight's series resistance identified from its
///   take-off sag (calibration/predict_crazyflie.py step 1; 19 of the 20 flights, one log starts airborne) [C];
///   it differs from flight to flight (0.154-0.274 Ohm: their spread is the before-flight interval, and the
///   in-flight estimator identifies it per flight);
/// - one RC branch, rc_resistance[0] 0.025 Ohm, rc_time_constant[0] 10 s: fitted on the flights' traces given each
///   flight's own r0 (step 2, grid 0-0.5 Ohm x 10-2000 s) [C]; the fit sits at the grid's shortest tau, so the
///   branch is a small transient after take-off and the slow fall of the voltage in flight is the OCV curve's;
/// - cutoff_cell_voltage 3.0 V: the common LiPo cut-off and the table's 0 % point [E].
[[nodiscard]] BatteryParams crazyflie2_fw_battery_params();

/// SOC [0-1] whose pack OCV N_s OCV(SOC) is `pack_voltage` [V], inverting the OCV curve of `params` on its
/// monotonic part (clamped to [0, 1] outside the curve's range; NaN for a non-finite voltage).
[[nodiscard]] double soc_from_open_circuit_voltage(const BatteryParams& params, double pack_voltage) noexcept;

/// dOCV/dSOC of one cell of `params` at `soc` (clamped to [0, 1]) [V per unit SOC]; the table's segment slope.
[[nodiscard]] double cell_open_circuit_voltage_slope(const BatteryParams& params, double soc) noexcept;

/// A pack's draw under a steady load: the RC branches settled (their voltage R_j I), so the pack behaves as
/// E - R I with E = N_s OCV(SOC), R = N_s (R0 + R_1 + R_2) (steady_draw()).
struct SteadyDraw {
  double current{0.0};         ///< I solving P = (E - R I) I (the smaller root) [A]; NaN when the pack cannot deliver P.
  double voltage{0.0};         ///< Terminal voltage E - R I [V].
  double chemical_power{0.0};  ///< E I: what the cells give up, the delivered P plus the losses R I^2 [W].
};

/// The steady draw of power `power` [W] from a pack of `params` at state of charge `soc` [0-1] (clamped). NaN in
/// every field for a power the pack cannot deliver (E^2 < 4 R P), or a negative or non-finite power.
[[nodiscard]] SteadyDraw steady_draw(const BatteryParams& params, double soc, double power) noexcept;

/// OCV of one cell of `params` at `soc` (clamped to [0, 1]) [V]: BatteryParams::ocv_table when it is in use,
/// else the polynomial of BatteryParams::ocv_coefficients.
[[nodiscard]] double cell_open_circuit_voltage(const BatteryParams& params, double soc) noexcept;

/// Outcome of one battery step.
enum class BatteryStatus {
  Ok,             ///< Load delivered.
  Empty,          ///< SOC reached 0 or the terminal voltage fell below the cut-off (load delivered this step).
  Overload,       ///< The pack cannot deliver the requested power (E^2 < 4 R P): state unchanged.
  InvalidInput,   ///< NaN/inf load, negative power or dt <= 0: state unchanged.
};

/// Battery state after the last step. "Consumed" figures count from construction / reset.
struct BatteryState {
  double time{0.0};             ///< Time integrated so far [s].
  double soc{1.0};              ///< State of charge [0-1].
  double voltage{0.0};          ///< Terminal voltage of the pack [V].
  double open_circuit_voltage{0.0};  ///< N_s OCV(SOC) [V].
  double current{0.0};          ///< Discharge current (positive out of the pack) [A].
  double power{0.0};            ///< Delivered electrical power V I [W].
  std::array<double, 2> rc_voltage{0.0, 0.0};  ///< Polarisation voltage V_j of each branch, per cell [V].
  double consumed_soc{0.0};     ///< Consumed SOC, initial - current [0-1] (x100 for the paper's %).
  double consumed_energy{0.0};  ///< Delivered energy, integral of V I [Wh].
  double consumed_charge{0.0};  ///< Delivered charge, integral of I [mAh].
  BatteryStatus status{BatteryStatus::Ok};
};

/// The battery model, stepped one fixed step at a time with a load held constant over the step (zero-order
/// hold; exact RC update V_j <- V_j e^(-dt/tau_j) + R_j (1 - e^(-dt/tau_j)) I). Construct once (validates,
/// may throw); steps allocate nothing and throw nothing.
class Battery {
 public:
  explicit Battery(const BatteryParams& params = {});

  /// Draws constant electrical power P [W] for dt [s]. Overload / InvalidInput leave the state unchanged.
  [[nodiscard]] BatteryStatus step_power(double power, double dt) noexcept;
  /// Draws constant current I [A] (negative = charge) for dt [s].
  [[nodiscard]] BatteryStatus step_current(double current, double dt) noexcept;

  /// Current state.
  [[nodiscard]] const BatteryState& state() const noexcept { return state_; }
  /// Back to `soc` [0-1] at rest (RC branches relaxed, counters zeroed). Throws std::invalid_argument outside [0, 1].
  void reset(double soc);
  /// Back to params().initial_soc at rest.
  void reset() noexcept;

  /// OCV of one cell at `soc` (clamped to [0, 1]) [V].
  [[nodiscard]] double cell_ocv(double soc) const noexcept;
  /// Current the pack would draw for power P [W] in its present state, or NaN if it cannot deliver it [A].
  [[nodiscard]] double current_for_power(double power) const noexcept;
  /// Largest power the pack can deliver in its present state, E^2 / (4 R) [W].
  [[nodiscard]] double max_power() const noexcept;
  [[nodiscard]] const BatteryParams& params() const noexcept { return params_; }

 private:
  [[nodiscard]] double polarisation() const noexcept { return state_.rc_voltage[0] + state_.rc_voltage[1]; }  // sum of V_j per cell
  void advance(double current, double dt) noexcept;

  BatteryParams params_;
  BatteryState state_;
  double decay_cache_dt_{-1.0};                  // dt of the two caches below (< 0: none yet)
  std::array<double, 2> decay_cache_{0.0, 0.0};  // a_j = e^(-dt/tau_j), 0 for a disabled branch
  std::array<double, 2> rc_gain_cache_{0.0, 0.0};  // R_j (1 - a_j)
  double cutoff_voltage_{0.0};                   // N_s x cutoff_cell_voltage [V]
  double initial_soc_{1.0};
  double soc_per_coulomb_{0.0};  // 1 / (3600 Q)
};

}  // namespace quadpath
