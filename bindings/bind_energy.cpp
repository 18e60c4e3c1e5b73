// Bindings of the energy-optimal speed profile (energy_profile.hpp) and the queries it makes of the power and
// battery models. Thin: conversion only; the optimiser runs without the GIL.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>
#include <string>

#include "quadpath/energy/energy_profile.hpp"
#include "quadpath/models/battery.hpp"
#include "quadpath/models/power.hpp"
#include "pickle.hpp"

namespace py = pybind11;
using namespace pybind11::literals;
using namespace quadpath;

namespace {

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// One of energy_profile.hpp's solvers, fn(path, [path_args...,] vehicle, power, battery, params), run without the
// GIL, the models and settings defaulting to their structs' defaults.
template <typename Fn, typename... PathArgs>
void def_profile_solver(py::module_& m, const char* name, Fn fn, const char* doc, PathArgs... path_args) {
  m.def(name, fn, py::call_guard<py::gil_scoped_release>(), "path"_a, path_args..., "vehicle"_a = VehicleParams{},
        "power"_a = PowerParams{}, "battery"_a = BatteryParams{}, "params"_a = EnergyProfileParams{}, doc);
}

}  // namespace

void bind_energy(py::module_& m) {
  py::enum_<EnergyCost>(m, "EnergyCost", "What the energy-optimal profile minimises.")
      .value("Battery", EnergyCost::Battery, "E(SOC_0) integral of I dt: the cells' energy, I^2 R losses included.")
      .value("Electrical", EnergyCost::Electrical, "Integral of P dt: the electrical energy delivered.");

  const EnergyProfileParams d{};
  py::class_<EnergyProfileParams> energy_params_cls(m, "EnergyProfileParams",
                                                   "Settings of the energy-optimal speed profile (energy_profile.hpp).");
  quadpath::bindings::def_field_pickle(energy_params_cls);  // fields found at pickling time (pickle.hpp)
  energy_params_cls
      .def(py::init([](double vmax, double max_acceleration, double max_lateral_acceleration, double tilt_fraction,
                       double time_weight, EnergyCost cost, double start_speed, double end_speed, double initial_soc,
                       int levels_per_step, int min_levels, long long max_decisions) {
             EnergyProfileParams p;
             p.vmax = vmax;
             p.max_acceleration = max_acceleration;
             p.max_lateral_acceleration = max_lateral_acceleration;
             p.tilt_fraction = tilt_fraction;
             p.time_weight = time_weight;
             p.cost = cost;
             p.start_speed = start_speed;
             p.end_speed = end_speed;
             p.initial_soc = initial_soc;
             p.levels_per_step = levels_per_step;
             p.min_levels = min_levels;
             p.max_decisions = max_decisions;
             return p;
           }),
           "vmax"_a = d.vmax, "max_acceleration"_a = d.max_acceleration,
           "max_lateral_acceleration"_a = d.max_lateral_acceleration, "tilt_fraction"_a = d.tilt_fraction,
           "time_weight"_a = d.time_weight, "cost"_a = d.cost, "start_speed"_a = d.start_speed,
           "end_speed"_a = d.end_speed, "initial_soc"_a = d.initial_soc, "levels_per_step"_a = d.levels_per_step,
           "min_levels"_a = d.min_levels, "max_decisions"_a = d.max_decisions)
      .def_readwrite("vmax", &EnergyProfileParams::vmax, "V_max [m/s].")
      .def_readwrite("max_acceleration", &EnergyProfileParams::max_acceleration, "|dV/dt| bound [m/s^2].")
      .def_readwrite("max_lateral_acceleration", &EnergyProfileParams::max_lateral_acceleration,
                     "v^2 kappa bound [m/s^2]; inf = the tilt limit alone.")
      .def_readwrite("tilt_fraction", &EnergyProfileParams::tilt_fraction, "Share of the vehicle's max_tilt [-].")
      .def_readwrite("time_weight", &EnergyProfileParams::time_weight, "lambda of energy + lambda time [W].")
      .def_readwrite("cost", &EnergyProfileParams::cost)
      .def_readwrite("start_speed", &EnergyProfileParams::start_speed, "Open path: speed at the start [m/s].")
      .def_readwrite("end_speed", &EnergyProfileParams::end_speed, "Open path: speed at the end [m/s].")
      .def_readwrite("initial_soc", &EnergyProfileParams::initial_soc, "SOC of the pack's OCV for the cost [0-1].")
      .def_readwrite("levels_per_step", &EnergyProfileParams::levels_per_step,
                     "Levels of b = v^2 spanned by max_acceleration over one spacing.")
      .def_readwrite("min_levels", &EnergyProfileParams::min_levels, "At least this many levels of b.")
      .def_readwrite("max_decisions", &EnergyProfileParams::max_decisions, "Largest n x levels kept (bytes).")
      .def("validate", &EnergyProfileParams::validate, "Raises ValueError naming the first bad field.")
      .def("__repr__", [](const EnergyProfileParams& p) {
        return "EnergyProfileParams(vmax=" + num(p.vmax) + ", max_acceleration=" + num(p.max_acceleration) +
               ", max_lateral_acceleration=" + num(p.max_lateral_acceleration) + ", tilt_fraction=" +
               num(p.tilt_fraction) + ", time_weight=" + num(p.time_weight) + ", cost=" +
               (p.cost == EnergyCost::Battery ? "Battery" : "Electrical") + ")";
      });

  py::class_<EnergyProfile>(m, "EnergyProfile", "A speed profile along a path and what the models predict for it.")
      .def_readonly("s", &EnergyProfile::s, "Arc length per point [m].")
      .def_readonly("speed", &EnergyProfile::speed, "Speed per point [m/s].")
      .def_readonly("envelope", &EnergyProfile::envelope, "Time-optimal envelope per point [m/s].")
      .def_readonly("power", &EnergyProfile::power, "Electrical power per segment [W].")
      .def_readonly("tilt", &EnergyProfile::tilt, "Thrust tilt per segment [rad].")
      .def_readonly("acceleration", &EnergyProfile::acceleration, "Tangential acceleration per segment [m/s^2].")
      .def_readonly("lateral_acceleration", &EnergyProfile::lateral_acceleration, "v^2 kappa per segment [m/s^2].")
      .def_readonly("time", &EnergyProfile::time, "[s]")
      .def_readonly("length", &EnergyProfile::length, "[m]")
      .def_readonly("electrical_energy", &EnergyProfile::electrical_energy, "[Wh]")
      .def_readonly("battery_energy", &EnergyProfile::battery_energy, "[Wh]")
      .def_readonly("charge", &EnergyProfile::charge, "[mAh]")
      .def_readonly("cost", &EnergyProfile::cost, "The objective [J].")
      .def_readonly("lateral_limit", &EnergyProfile::lateral_limit, "a_lat in force [m/s^2].")
      .def_readonly("tilt_limit", &EnergyProfile::tilt_limit, "[rad]")
      .def_readonly("level_step", &EnergyProfile::level_step, "Step of the b grid [m^2/s^2].")
      .def_readonly("levels", &EnergyProfile::levels)
      .def_readonly("closed_path", &EnergyProfile::closed_path, "The path is closed (the profile periodic).")
      .def("table", &EnergyProfile::table, "min_speed"_a = 0.05,
           "SpeedProfileParams (SpeedMode.Table) of the profile, speeds floored at min_speed [m/s].")
      .def("__repr__", [](const EnergyProfile& e) {
        return "EnergyProfile(points=" + std::to_string(e.speed.size()) + ", length=" + num(e.length) + " m, time=" +
               num(e.time) + " s, electrical=" + num(e.electrical_energy) + " Wh, battery=" + num(e.battery_energy) +
               " Wh, charge=" + num(e.charge) + " mAh)";
      });

  def_profile_solver(m, "optimal_speed_profile", &optimal_speed_profile,
                     "The energy-optimal speed profile (dynamic programming over b = v^2; energy_profile.hpp).");
  def_profile_solver(m, "time_optimal_speed_profile", &time_optimal_speed_profile,
                     "The time-optimal profile under the same bounds, evaluated alike.");
  def_profile_solver(m, "evaluate_speed_profile", &evaluate_speed_profile,
                     "Any per-point speed profile [m/s] evaluated with the same models.", "speed"_a);

  py::class_<SteadyDraw>(m, "SteadyDraw", "A pack's draw under a steady load (RC branches settled).")
      .def_readonly("current", &SteadyDraw::current, "[A]")
      .def_readonly("voltage", &SteadyDraw::voltage, "[V]")
      .def_readonly("chemical_power", &SteadyDraw::chemical_power, "E I: delivered power plus losses [W].")
      .def("__repr__", [](const SteadyDraw& s) {
        return "SteadyDraw(current=" + num(s.current) + ", voltage=" + num(s.voltage) +
               ", chemical_power=" + num(s.chemical_power) + ")";
      });
  m.def("steady_draw", &steady_draw, "battery"_a, "soc"_a, "power"_a,
        "Steady draw of power [W] from a pack at soc [0-1]: current, terminal voltage, chemical power.");
  m.def("cell_open_circuit_voltage", &cell_open_circuit_voltage, "battery"_a, "soc"_a, "OCV of one cell [V].");

  py::class_<PathFlightTrim>(m, "PathFlightTrim", "Thrust, tilt and disk airspeeds of a flight along a path.")
      .def_readonly("tilt", &PathFlightTrim::tilt, "[rad]")
      .def_readonly("thrust", &PathFlightTrim::thrust, "[N]")
      .def_readonly("axial_airspeed", &PathFlightTrim::axial_airspeed, "[m/s]")
      .def_readonly("edgewise_airspeed", &PathFlightTrim::edgewise_airspeed, "[m/s]")
      .def("__repr__", [](const PathFlightTrim& t) {
        return "PathFlightTrim(tilt=" + num(t.tilt) + ", thrust=" + num(t.thrust) + ", axial_airspeed=" +
               num(t.axial_airspeed) + ", edgewise_airspeed=" + num(t.edgewise_airspeed) + ")";
      });
  m.def("path_flight_trim", &path_flight_trim, "vehicle"_a, "speed"_a, "tangential_acceleration"_a = 0.0,
        "normal_acceleration"_a = 0.0, "climb_angle"_a = 0.0,
        "Trim of a flight along a path at ground speed [m/s], accelerations [m/s^2] and climb [rad], still air.");
}
