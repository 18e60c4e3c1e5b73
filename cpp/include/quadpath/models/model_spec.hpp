#pragma once
/// Vehicle, power and battery parameters from one spec string, the one parser the analyzer
/// (`quadpath-analyze --battery/--vehicle`) and `quadpath-sim-vehicle` share.
///
/// A spec is a preset name, or a base and `FIELD=VALUE` overrides separated by commas:
///   battery: "ardrone2_3s1050" | "NsCAPACITY" (e.g. "4s5000": 4 cells in series, 5000 mAh) |
///            "4s5000,r0=0.004" | "series_cells=4,capacity=5.0"  (fields of BatteryParams, SI: capacity [Ah])
///   vehicle: "ardrone2" | "mass=1.5,max_thrust=30,rotor_radius=0.12" (fields of VehicleParams and of
///            PowerParams: vehicle_from_spec takes the first, power_from_spec the second, over the ardrone2
///            preset or a preset named first: "ardrone2,mass=0.42").
/// "NsCAPACITY" scales the preset's per-cell resistances by 1.05 Ah / capacity (models.md section 4: "scale
/// R proportional to 1/capacity when borrowing from another cell") [E]. Every result is validated; a bad
/// spec throws std::invalid_argument naming the item and the fields that exist. Parsing a string is all this
/// does (no files: the apps read a spec file and pass its text).
#include <string>

#include "quadpath/models/battery.hpp"
#include "quadpath/models/power.hpp"
#include "quadpath/models/vehicle.hpp"

namespace quadpath {

/// The battery spec of a vehicle when none is given: the paper's 3S 1050 mAh pack (Section II).
inline constexpr const char* kDefaultBatterySpec = "ardrone2_3s1050";

/// Battery parameters from a spec (see the file comment). Throws std::invalid_argument.
[[nodiscard]] BatteryParams battery_from_spec(const std::string& spec);

/// Vehicle parameters from a spec (its VehicleParams fields; PowerParams fields are allowed and skipped).
/// Throws std::invalid_argument.
[[nodiscard]] VehicleParams vehicle_from_spec(const std::string& spec);

/// Power-model parameters from a vehicle spec (its PowerParams fields; VehicleParams fields are allowed
/// and skipped). Throws std::invalid_argument.
[[nodiscard]] PowerParams power_from_spec(const std::string& spec);

/// A spec file's text (one FIELD=VALUE or a preset per line, '#' comments, blank lines) as one spec.
[[nodiscard]] std::string spec_from_text(const std::string& text);

}  // namespace quadpath
