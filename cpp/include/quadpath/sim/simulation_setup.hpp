#pragma once
/// Named simulation set-ups: a SimulatedVehicleConfig and a SimulationConfig that belong together.
/// "default" is the structs' own defaults. "paper" is the set-up of Gandolfo et al. 2017 (Sections V-VI) as
/// quadpath models it; every figure in it is either sourced (models.md, the paper, cvdrone, tum_ardrone) or an
/// estimate, labelled [E] in simulation_setup.cpp. The estimates that the paper does not publish and that set
/// the tables' magnitudes were chosen once for all four tables by `python calibration/calibrate_paper.py`
/// (never per table); that script prints how they were chosen. "crazyflie2" / "crazyflie2_decks" fly the
/// Crazyflie 2.0 presets of that name (vehicle, power model and 1S 240 mAh pack; bare 27 g or the shared flights'
/// deck-loaded 33 g) with SimulationConfig's defaults.
#include <string>

#include "quadpath/sim/simulator.hpp"

namespace quadpath {

/// A vehicle and the settings of a run.
struct SimulationSetup {
  SimulatedVehicleConfig vehicle{};  ///< Vehicle, adaptation, power, battery, navdata.
  SimulationConfig simulation{};     ///< Rates, delays, feedback, start, stop conditions.
};

/// The set-up by name: "default", "paper", "crazyflie2" or "crazyflie2_decks". Throws std::invalid_argument for an
/// unknown name.
[[nodiscard]] SimulationSetup simulation_setup(const std::string& name);

}  // namespace quadpath
