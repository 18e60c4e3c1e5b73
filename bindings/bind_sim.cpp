// Bindings of the simulation: vehicle, adaptation stage, power model, battery, closed-loop simulator.
// Thin: conversion only; the batch helpers loop in C++ without the GIL.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "pickle.hpp"
#include "quadpath/models/adaptation.hpp"
#include "quadpath/models/battery.hpp"
#include "quadpath/models/dead_reckoning.hpp"
#include "quadpath/models/model_spec.hpp"
#include "quadpath/models/navdata.hpp"
#include "quadpath/models/power.hpp"
#include "quadpath/models/vehicle.hpp"
#include "quadpath/models/vehicle_models.hpp"
#include "quadpath/sim/simulation_setup.hpp"
#include "quadpath/sim/simulator.hpp"

namespace py = pybind11;
using namespace pybind11::literals;
using namespace quadpath;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Keyword construction of a plain struct: defaults, then each keyword set as an attribute (unknown names refused).
template <class T>
void def_kwargs_init(py::class_<T>& cls, const char* name) {
  cls.def(py::init([name](const py::kwargs& kw) {
            py::object o = py::cast(T{});
            for (auto item : kw) {
              const std::string key = py::str(item.first);
              if (key.rfind("_", 0) == 0 || !py::hasattr(o, key.c_str())) {
                throw py::type_error(std::string(name) + ": unknown field '" + key + "'");
              }
              py::setattr(o, key.c_str(), item.second);
            }
            return o.cast<T>();
          }),
          "Defaults, overridden by keyword arguments of the same names.");
}

/// repr listing the named fields; a struct with read-write fields also pickles (pickle.hpp).
template <class T>
void def_fields_repr(py::class_<T>& cls, const char* name, std::vector<const char*> fields) {
  if (!quadpath::bindings::writable_fields(cls).empty()) quadpath::bindings::def_field_pickle(cls);
  cls.def("__repr__", [name, fields](py::object self) {
    std::string s = std::string(name) + "(";
    for (size_t i = 0; i < fields.size(); ++i) {
      s += (i ? ", " : "") + std::string(fields[i]) + "=" + std::string(py::repr(self.attr(fields[i])));
    }
    return s + ")";
  });
}

const char* battery_status_name(BatteryStatus s) {
  switch (s) {
    case BatteryStatus::Ok: return "Ok";
    case BatteryStatus::Empty: return "Empty";
    case BatteryStatus::Overload: return "Overload";
    case BatteryStatus::InvalidInput: return "InvalidInput";
  }
  return "?";
}

std::vector<double> to_vector(const Array& a, const char* field) {
  if (a.ndim() != 1) throw py::value_error(std::string(field) + " must be a 1-D array, got " + std::to_string(a.ndim()) + "-D");
  return std::vector<double>(a.data(), a.data() + a.size());
}

/// Integrates a sampled load (current [A] or power [W], zero-order hold over [t_k, t_k+1]) from `battery`'s
/// present state. Outputs at each sample time. Overload / invalid samples are skipped (state held) and flagged.
py::dict discharge(Battery& battery, const Array& time_a, const Array& load_a, bool is_power, const char* load_name) {
  const std::vector<double> t = to_vector(time_a, "time");
  const std::vector<double> load = to_vector(load_a, load_name);
  if (t.size() != load.size()) {
    throw py::value_error(std::string(load_name) + " must have as many samples as time (" + std::to_string(t.size()) +
                          "), got " + std::to_string(load.size()));
  }
  for (size_t k = 0; k < t.size(); ++k) {
    if (!std::isfinite(t[k])) throw py::value_error("time[" + std::to_string(k) + "] is not finite");
    if (k > 0 && t[k] < t[k - 1]) throw py::value_error("time must be non-decreasing (time[" + std::to_string(k) + "] < time[" + std::to_string(k - 1) + "])");
  }
  const size_t n = t.size();
  Eigen::VectorXd soc(n), voltage(n), current(n), energy(n), charge(n), consumed(n);
  Eigen::VectorXi status(n);
  {
    py::gil_scoped_release release;
    auto write = [&](size_t k, BatteryStatus s) {
      const BatteryState& b = battery.state();
      soc[k] = b.soc;
      voltage[k] = b.voltage;
      current[k] = b.current;
      energy[k] = b.consumed_energy;
      charge[k] = b.consumed_charge;
      consumed[k] = b.consumed_soc;
      status[k] = static_cast<int>(s);
    };
    if (n > 0) write(0, battery.state().status);
    for (size_t k = 1; k < n; ++k) {
      const double dt = t[k] - t[k - 1];
      BatteryStatus s = battery.state().status;
      if (dt > 0.0) {
        const double x = load[k - 1];
        s = is_power ? battery.step_power(x, dt) : battery.step_current(x, dt);
      }
      write(k, s);
    }
  }
  py::dict d;
  d["time"] = Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(n)));
  d["soc"] = soc;
  d["voltage"] = voltage;
  d["current"] = current;
  d["energy_wh"] = energy;
  d["charge_mah"] = charge;
  d["consumed_soc"] = consumed;
  d["status"] = status;
  return d;
}

}  // namespace

void bind_sim(py::module_& m) {
  // ---- vehicle ----
  py::class_<AttitudeCommand> ac(m, "AttitudeCommand", "Low-level command of the onboard loops [rad, rad, m/s, rad/s].");
  ac.def(py::init([](double roll, double pitch, double vz, double r) { return AttitudeCommand{roll, pitch, vz, r}; }),
         "roll"_a = AttitudeCommand{}.roll, "pitch"_a = AttitudeCommand{}.pitch,
         "vertical_speed"_a = AttitudeCommand{}.vertical_speed, "yaw_rate"_a = AttitudeCommand{}.yaw_rate)
      .def_readwrite("roll", &AttitudeCommand::roll, "[rad], positive accelerates toward -y_body")
      .def_readwrite("pitch", &AttitudeCommand::pitch, "[rad], positive accelerates toward +x_body")
      .def_readwrite("vertical_speed", &AttitudeCommand::vertical_speed, "[m/s]")
      .def_readwrite("yaw_rate", &AttitudeCommand::yaw_rate, "[rad/s]");
  def_fields_repr(ac, "AttitudeCommand", {"roll", "pitch", "vertical_speed", "yaw_rate"});

  py::enum_<VehicleModel>(m, "VehicleModel", "Which response a Vehicle integrates (vehicle_models.hpp).")
      .value("RigidBody", VehicleModel::RigidBody)
      .value("Identified", VehicleModel::Identified)
      .value("TumArdrone", VehicleModel::TumArdrone);

  py::class_<IdentifiedModelParams> imp(m, "IdentifiedModelParams",
                                        "Santana et al. ICUAS 2014: v_dot_b = Ku u - Kv v_b (models.md section 2).");
  def_kwargs_init(imp, "IdentifiedModelParams");
  imp.def_readwrite("ku", &IdentifiedModelParams::ku, "Ku per axis (x_b, y_b, z, psi) [m/s^2 | rad/s^2 per unit]")
      .def_readwrite("kv", &IdentifiedModelParams::kv, "Kv per axis [1/s]")
      .def_readwrite("command_per_unit", &IdentifiedModelParams::command_per_unit,
                     "Physical command of u = 1: pitch [rad], roll [rad], vertical speed [m/s], yaw rate [rad/s]")
      .def("validate", &IdentifiedModelParams::validate);
  def_fields_repr(imp, "IdentifiedModelParams", {"ku", "kv", "command_per_unit"});

  py::class_<TumArdroneModelParams> tmp(m, "TumArdroneModelParams",
                                        "tum_ardrone's prediction model, constants c1..c8 (models.md section 2).");
  def_kwargs_init(tmp, "TumArdroneModelParams");
  tmp.def_readwrite("drag", &TumArdroneModelParams::drag, "c1 [1/s]")
      .def_readwrite("force_gain", &TumArdroneModelParams::force_gain, "c2 [m/s]")
      .def_readwrite("attitude_rate", &TumArdroneModelParams::attitude_rate, "c3 [1/s]")
      .def_readwrite("tilt_per_unit", &TumArdroneModelParams::tilt_per_unit, "c4 [rad]")
      .def_readwrite("tilt_command_limit", &TumArdroneModelParams::tilt_command_limit, "|u| clamp on roll/pitch")
      .def_readwrite("yaw_rate_response", &TumArdroneModelParams::yaw_rate_response, "c5 [1/s]")
      .def_readwrite("yaw_rate_per_unit", &TumArdroneModelParams::yaw_rate_per_unit, "c6 [rad/s]")
      .def_readwrite("vertical_rate", &TumArdroneModelParams::vertical_rate, "c7 [1/s]")
      .def_readwrite("vertical_speed_per_unit", &TumArdroneModelParams::vertical_speed_per_unit, "c8 [m/s]")
      .def_readwrite("descent_factor", &TumArdroneModelParams::descent_factor, "descent target factor")
      .def("validate", &TumArdroneModelParams::validate);
  def_fields_repr(tmp, "TumArdroneModelParams", {"drag", "force_gain", "attitude_rate", "tilt_per_unit",
                                                 "yaw_rate_per_unit", "vertical_rate", "vertical_speed_per_unit"});

  py::class_<VehicleParams> vp(m, "VehicleParams", "Multirotor parameters; defaults = ardrone2 (models.md section 2).");
  def_kwargs_init(vp, "VehicleParams");
  vp.def_readwrite("mass", &VehicleParams::mass, "[kg]")
      .def_readwrite("gravity", &VehicleParams::gravity, "[m/s^2]")
      .def_readwrite("air_density", &VehicleParams::air_density, "[kg/m^3]")
      .def_readwrite("rotor_drag", &VehicleParams::rotor_drag, "Linear drag per unit mass [1/s]")
      .def_readwrite("body_drag_area", &VehicleParams::body_drag_area, "Cd*A [m^2]")
      .def_readwrite("max_thrust", &VehicleParams::max_thrust, "[N]")
      .def_readwrite("attitude_time_constant", &VehicleParams::attitude_time_constant, "[s]")
      .def_readwrite("max_tilt", &VehicleParams::max_tilt, "[rad]")
      .def_readwrite("max_tilt_rate", &VehicleParams::max_tilt_rate, "[rad/s]")
      .def_readwrite("vertical_time_constant", &VehicleParams::vertical_time_constant, "[s]")
      .def_readwrite("max_vertical_speed", &VehicleParams::max_vertical_speed, "[m/s]")
      .def_readwrite("yaw_time_constant", &VehicleParams::yaw_time_constant, "[s]")
      .def_readwrite("max_yaw_rate", &VehicleParams::max_yaw_rate, "[rad/s]")
      .def_readwrite("wind_world", &VehicleParams::wind_world, "Constant wind [m/s]")
      .def_readwrite("velocity_noise_std", &VehicleParams::velocity_noise_std, "[m/s]")
      .def_readwrite("seed", &VehicleParams::seed)
      .def_readwrite("model", &VehicleParams::model, "VehicleModel integrated by Vehicle.step")
      .def_readwrite("identified", &VehicleParams::identified, "Coefficients of VehicleModel.Identified")
      .def_readwrite("tum_ardrone", &VehicleParams::tum_ardrone, "Coefficients of VehicleModel.TumArdrone")
      .def("validate", &VehicleParams::validate, "Raises ValueError naming the first bad field.");
  def_fields_repr(vp, "VehicleParams", {"mass", "rotor_drag", "body_drag_area", "max_thrust", "max_tilt",
                                        "attitude_time_constant", "vertical_time_constant", "wind_world",
                                        "velocity_noise_std", "model"});
  m.def("vehicle_preset", &vehicle_preset, "name"_a,
        "VehicleParams by name ('ardrone2', 'ardrone2_identified', 'ardrone2_tum', 'crazyflie2', 'crazyflie2_decks').");
  m.def("horizontal_drag", &horizontal_drag, "params"_a, "speed"_a,
        "Drag force opposing level flight at a horizontal airspeed [N], by the vehicle's model.");

  py::class_<VehicleState> vs(m, "VehicleState", "State of the simulated vehicle.");
  vs.def(py::init<>())
      .def_readwrite("time", &VehicleState::time, "[s]")
      .def_readwrite("position_world", &VehicleState::position_world, "[m]")
      .def_readwrite("velocity_world", &VehicleState::velocity_world, "[m/s]")
      .def_readwrite("roll", &VehicleState::roll, "[rad]")
      .def_readwrite("pitch", &VehicleState::pitch, "[rad]")
      .def_readwrite("yaw", &VehicleState::yaw, "[rad]")
      .def_readwrite("yaw_rate", &VehicleState::yaw_rate, "[rad/s]")
      .def_readwrite("thrust", &VehicleState::thrust, "[N]")
      .def_readonly("thrust_direction_world", &VehicleState::thrust_direction_world)
      .def_readonly("airspeed_world", &VehicleState::airspeed_world, "[m/s]")
      .def_readonly("thrust_saturated", &VehicleState::thrust_saturated)
      .def_readonly("on_ground", &VehicleState::on_ground);
  def_fields_repr(vs, "VehicleState", {"time", "position_world", "velocity_world", "roll", "pitch", "yaw", "thrust"});

  py::enum_<VehicleStatus>(m, "VehicleStatus", "Result of Vehicle.step().")
      .value("Ok", VehicleStatus::Ok)
      .value("ThrustSaturated", VehicleStatus::ThrustSaturated)
      .value("InvalidCommand", VehicleStatus::InvalidCommand);

  py::class_<Vehicle>(m, "Vehicle", "Vehicle dynamics with onboard attitude / vertical-speed / yaw-rate loops.")
      .def(py::init<const VehicleParams&, const VehicleState&>(), "params"_a = VehicleParams{},
           "initial"_a = VehicleState{})
      .def("step", &Vehicle::step, "command"_a, "dt"_a, "Advance dt [s] under an AttitudeCommand.")
      .def_property_readonly("state", &Vehicle::state, py::return_value_policy::copy)
      .def_property_readonly("pose", &Vehicle::pose, "[x, y, z, psi] [m, rad]")
      .def_property_readonly("velocity_body", &Vehicle::velocity_body, "[v_ax, v_ay, v_az, w_az]")
      .def_property_readonly("measured_velocity_body", &Vehicle::measured_velocity_body, "With sensor noise.")
      .def_property_readonly("params", &Vehicle::params, py::return_value_policy::copy)
      .def("steady_tilt", [](const Vehicle& v, py::object s) { return py::vectorize([&v](double x) { return v.steady_tilt(x); })(s); }, "speed"_a,
           "Steady level-flight tilt for a horizontal airspeed [rad].")
      .def("drag_force", [](const Vehicle& v, py::object s) { return py::vectorize([&v](double x) { return v.drag_force(x); })(s); }, "speed"_a, "[N]")
      .def("reset", &Vehicle::reset, "initial"_a)
      .def("reset_hover", &Vehicle::reset_hover, "pose"_a, "Hover at rest at [x, y, z, psi].")
      .def("__repr__", [](const Vehicle& v) {
        std::ostringstream os;
        os << "Vehicle(mass=" << v.params().mass << " kg, t=" << v.state().time << " s, position=["
           << v.state().position_world.transpose() << "])";
        return os.str();
      });

  // ---- adaptation stage, Fig. 4 ----
  py::class_<PidGains> pg(m, "PidGains", "Gains of one PID velocity loop.");
  def_kwargs_init(pg, "PidGains");
  pg.def_readwrite("kp", &PidGains::kp, "[rad/(m/s)]")
      .def_readwrite("ki", &PidGains::ki, "[rad/m]")
      .def_readwrite("kd", &PidGains::kd, "[rad/(m/s^2)]")
      .def_readwrite("integral_limit", &PidGains::integral_limit, "[rad]")
      .def("validate", &PidGains::validate);
  def_fields_repr(pg, "PidGains", {"kp", "ki", "kd", "integral_limit"});

  py::class_<PidAdaptationParams> pap(m, "PidAdaptationParams", "PID velocity-to-attitude adaptation (Fig. 4).");
  def_kwargs_init(pap, "PidAdaptationParams");
  pap.def_readwrite("x", &PidAdaptationParams::x)
      .def_readwrite("y", &PidAdaptationParams::y)
      .def_readwrite("max_tilt", &PidAdaptationParams::max_tilt, "[rad]")
      .def_readwrite("derivative_time_constant", &PidAdaptationParams::derivative_time_constant, "[s]")
      .def_readwrite("drag_feedforward", &PidAdaptationParams::drag_feedforward, "[1/s]; 0 = plain PID")
      .def_readwrite("gravity", &PidAdaptationParams::gravity, "[m/s^2]")
      .def("validate", &PidAdaptationParams::validate);
  def_fields_repr(pap, "PidAdaptationParams", {"x", "y", "max_tilt", "derivative_time_constant", "drag_feedforward"});

  py::class_<PidVelocityAdaptation>(m, "PidVelocityAdaptation", "The paper's adaptation stage (Section V, Fig. 4).")
      .def(py::init<const PidAdaptationParams&>(), "params"_a = PidAdaptationParams{})
      .def("update", &PidVelocityAdaptation::update, "command_body"_a, "measured_body"_a, "dt"_a,
           "u_c and measured u ([v_ax, v_ay, v_az, w_az]) -> AttitudeCommand.")
      .def("reset", &PidVelocityAdaptation::reset)
      .def_property_readonly("params", &PidVelocityAdaptation::params, py::return_value_policy::copy)
      .def("__repr__", [](const PidVelocityAdaptation& a) {
        std::ostringstream os;
        os << "PidVelocityAdaptation(kp=" << a.params().x.kp << ", ki=" << a.params().x.ki << ", max_tilt="
           << a.params().max_tilt << ")";
        return os.str();
      });

  // ---- power ----
  py::class_<PowerParams> pp(m, "PowerParams", "Power model parameters; defaults = ardrone2, hover ~55 W.");
  def_kwargs_init(pp, "PowerParams");
  pp.def_readwrite("rotor_count", &PowerParams::rotor_count)
      .def_readwrite("rotor_radius", &PowerParams::rotor_radius, "[m]")
      .def_readwrite("air_density", &PowerParams::air_density, "[kg/m^3]")
      .def_readwrite("induced_power_factor", &PowerParams::induced_power_factor)
      .def_readwrite("profile_power_hover", &PowerParams::profile_power_hover, "[W]")
      .def_readwrite("tip_speed", &PowerParams::tip_speed, "[m/s]")
      .def_readwrite("profile_advance_factor", &PowerParams::profile_advance_factor)
      .def_readwrite("motor_efficiency", &PowerParams::motor_efficiency)
      .def_readwrite("esc_efficiency", &PowerParams::esc_efficiency)
      .def_readwrite("avionics_power", &PowerParams::avionics_power, "[W]")
      .def("validate", &PowerParams::validate);
  def_fields_repr(pp, "PowerParams", {"rotor_count", "rotor_radius", "induced_power_factor", "profile_power_hover",
                                      "tip_speed", "motor_efficiency", "esc_efficiency", "avionics_power"});
  m.def("power_preset", &power_preset, "name"_a, "PowerParams by name ('ardrone2', 'crazyflie2').");

  py::class_<PowerBreakdown> pb(m, "PowerBreakdown", "One power evaluation [W], induced velocity [m/s].");
  pb.def_readonly("induced_velocity", &PowerBreakdown::induced_velocity)
      .def_readonly("induced", &PowerBreakdown::induced)
      .def_readonly("parasitic", &PowerBreakdown::parasitic)
      .def_readonly("profile", &PowerBreakdown::profile)
      .def_readonly("shaft", &PowerBreakdown::shaft)
      .def_readonly("electrical", &PowerBreakdown::electrical);
  def_fields_repr(pb, "PowerBreakdown", {"induced_velocity", "induced", "parasitic", "profile", "shaft", "electrical"});

  py::class_<LevelFlightTrim> lt(m, "LevelFlightTrim", "Steady level-flight tilt [rad] and thrust [N].");
  lt.def_readonly("tilt", &LevelFlightTrim::tilt).def_readonly("thrust", &LevelFlightTrim::thrust);
  def_fields_repr(lt, "LevelFlightTrim", {"tilt", "thrust"});
  m.def("level_flight_trim", &level_flight_trim, "vehicle"_a, "speed"_a, "Trim at a horizontal airspeed [m/s].");

  py::class_<PowerModel>(m, "PowerModel", "Electrical power from thrust, tilt and airspeed (models.md section 3).")
      .def(py::init<const PowerParams&>(), "params"_a = PowerParams{})
      .def(
          "evaluate",
          [](const PowerModel& p, double thrust, double va, double ve) { return p.evaluate(thrust, va, ve); },
          "thrust"_a, "axial_airspeed"_a, "edgewise_airspeed"_a,
          "PowerBreakdown for thrust [N], axial and edgewise airspeed [m/s].")
      .def("electrical_power",
           [](const PowerModel& p, py::object thrust, py::object va, py::object ve) {
             return py::vectorize([&p](double t, double a, double e) { return p.evaluate(t, a, e).electrical; })(thrust, va, ve);
           },
           "thrust"_a, "axial_airspeed"_a, "edgewise_airspeed"_a, "Electrical power [W] (numpy-vectorised).")
      .def("hover_power", &PowerModel::hover_power, "vehicle"_a = VehicleParams{}, "Hover power [W].")
      .def(
          "path_flight_power",
          [](const PowerModel& p, const VehicleParams& v, py::object speed, py::object at, py::object an,
             py::object climb) {
            return py::vectorize([&p, &v](double s, double a, double n, double c) {
              return p.path_flight_power(v, s, a, n, c);
            })(speed, at, an, climb);
          },
          "vehicle"_a, "speed"_a, "tangential_acceleration"_a = 0.0, "normal_acceleration"_a = 0.0,
          "climb_angle"_a = 0.0,
          "Electrical power [W] along a path at ground speed [m/s], accelerations [m/s^2], climb [rad] (vectorised).")
      .def(
          "level_flight_power",
          [](const PowerModel& p, const Array& speed, py::object tilt, const VehicleParams& v) -> py::object {
            Array sp = speed;
            const std::vector<double> s = to_vector(sp.ndim() == 0 ? Array(sp.reshape({1})) : sp, "speed");
            std::vector<double> a;
            if (!tilt.is_none()) {
              Array ta = tilt.cast<Array>();
              a = to_vector(ta.ndim() == 0 ? Array(ta.reshape({1})) : ta, "tilt");
              if (a.size() != s.size() && a.size() != 1) {
                throw py::value_error("tilt must have as many samples as speed (" + std::to_string(s.size()) +
                                      "), got " + std::to_string(a.size()));
              }
            }
            Eigen::VectorXd out(static_cast<Eigen::Index>(s.size()));
            for (size_t i = 0; i < s.size(); ++i) {
              out[static_cast<Eigen::Index>(i)] =
                  a.empty() ? p.level_flight_power(v, s[i]) : p.level_flight_power_at_tilt(v, s[i], a.size() == 1 ? a[0] : a[i]);
            }
            if (speed.ndim() == 0) return py::float_(out[0]);
            return py::cast(out);
          },
          "speed"_a, "tilt"_a = py::none(), "vehicle"_a = VehicleParams{},
          "Electrical power [W] in level flight at horizontal airspeed `speed` [m/s] (scalar or array): with the\n"
          "vehicle's steady trim, or at the given tilt [rad] (T = m g / cos(tilt)). For logs without an electrical signal.")
      .def_property_readonly("disk_area", &PowerModel::disk_area, "[m^2]")
      .def_property_readonly("params", &PowerModel::params, py::return_value_policy::copy)
      .def("__repr__", [](const PowerModel& p) {
        std::ostringstream os;
        os << "PowerModel(hover=" << p.hover_power(VehicleParams{}) << " W for ardrone2, disk_area=" << p.disk_area()
           << " m^2)";
        return os.str();
      });

  // ---- battery ----
  py::enum_<BatteryStatus>(m, "BatteryStatus", "Outcome of a battery step.")
      .value("Ok", BatteryStatus::Ok)
      .value("Empty", BatteryStatus::Empty)
      .value("Overload", BatteryStatus::Overload)
      .value("InvalidInput", BatteryStatus::InvalidInput);

  py::class_<BatteryParams> bp(m, "BatteryParams", "Thevenin LiPo model; defaults = the paper's 3S 1050 mAh pack.");
  def_kwargs_init(bp, "BatteryParams");
  bp.def_readwrite("series_cells", &BatteryParams::series_cells)
      .def_readwrite("capacity", &BatteryParams::capacity, "[Ah]")
      .def_readwrite("r0", &BatteryParams::r0, "Per cell [Ohm]")
      .def_readwrite("rc_resistance", &BatteryParams::rc_resistance, "Per cell, 2 branches [Ohm]")
      .def_readwrite("rc_time_constant", &BatteryParams::rc_time_constant, "2 branches [s]")
      .def_readwrite("ocv_coefficients", &BatteryParams::ocv_coefficients, "OCV per cell, ascending powers of SOC [V]")
      .def_readwrite("ocv_table", &BatteryParams::ocv_table, "OCV per cell at SOC i/(ocv_table_points-1) [V]")
      .def_readwrite("ocv_table_points", &BatteryParams::ocv_table_points, "0 = the polynomial, else 2..11")
      .def_readwrite("initial_soc", &BatteryParams::initial_soc, "[0-1]")
      .def_readwrite("cutoff_cell_voltage", &BatteryParams::cutoff_cell_voltage, "[V]")
      .def("validate", &BatteryParams::validate);
  def_fields_repr(bp, "BatteryParams", {"series_cells", "capacity", "r0", "rc_resistance", "rc_time_constant",
                                        "initial_soc", "cutoff_cell_voltage"});
  m.def("battery_preset", &battery_preset, "name"_a,
        "BatteryParams by name ('3s1050', 'ardrone2_3s1050', 'crazyflie2_1s240', 'crazyflie2_1s240_fw').");
  m.attr("CRAZYFLIE_FIRMWARE_OCV_TABLE") = kCrazyflieFirmwareOcvTable;
  m.def("soc_from_open_circuit_voltage", &soc_from_open_circuit_voltage, "battery"_a, "pack_voltage"_a,
        "SOC [0-1] whose pack OCV is pack_voltage [V] (clamped to [0, 1]).");
  m.def("cell_open_circuit_voltage_slope", &cell_open_circuit_voltage_slope, "battery"_a, "soc"_a,
        "dOCV/dSOC of one cell [V].");
  m.def("battery_from_spec", &battery_from_spec, "spec"_a,
        "BatteryParams from a preset, 'NsCAPACITY' ('4s5000') and/or FIELD=VALUE items ('4s5000,r0=0.004').");
  m.def("vehicle_from_spec", &vehicle_from_spec, "spec"_a,
        "VehicleParams from a preset and/or FIELD=VALUE items ('mass=1.5,max_thrust=30').");
  m.def("power_from_spec", &power_from_spec, "spec"_a,
        "PowerParams from a vehicle spec's PowerParams items ('rotor_radius=0.12').");
  m.def("spec_from_text", &spec_from_text, "text"_a,
        "A spec file's text (one item per line, '#' comments) as one spec string.");

  py::class_<BatteryState> bs(m, "BatteryState", "Battery state; consumed figures count from the last reset.");
  bs.def_readonly("time", &BatteryState::time, "[s]")
      .def_readonly("soc", &BatteryState::soc, "[0-1]")
      .def_readonly("voltage", &BatteryState::voltage, "Terminal [V]")
      .def_readonly("open_circuit_voltage", &BatteryState::open_circuit_voltage, "[V]")
      .def_readonly("current", &BatteryState::current, "[A]")
      .def_readonly("power", &BatteryState::power, "[W]")
      .def_readonly("rc_voltage", &BatteryState::rc_voltage, "Per cell [V]")
      .def_readonly("consumed_soc", &BatteryState::consumed_soc, "[0-1]")
      .def_readonly("consumed_energy", &BatteryState::consumed_energy, "[Wh]")
      .def_readonly("consumed_charge", &BatteryState::consumed_charge, "[mAh]")
      .def_readonly("status", &BatteryState::status);
  def_fields_repr(bs, "BatteryState", {"time", "soc", "voltage", "current", "consumed_energy", "consumed_charge", "status"});

  py::class_<Battery>(m, "Battery", "LiPo equivalent-circuit battery (models.md section 4).")
      .def(py::init<const BatteryParams&>(), "params"_a = BatteryParams{})
      .def(py::init([](const std::string& preset) { return Battery(battery_preset(preset)); }), "preset"_a)
      .def("step_power", &Battery::step_power, "power"_a, "dt"_a, "Constant power [W] for dt [s].")
      .def("step_current", &Battery::step_current, "current"_a, "dt"_a, "Constant current [A] for dt [s].")
      .def_property_readonly("state", &Battery::state, py::return_value_policy::copy)
      .def("reset", py::overload_cast<double>(&Battery::reset), "soc"_a, "At rest at soc [0-1].")
      .def("reset", py::overload_cast<>(&Battery::reset), "At rest at params.initial_soc.")
      .def("cell_ocv", [](const Battery& b, py::object s) { return py::vectorize([&b](double x) { return b.cell_ocv(x); })(s); }, "soc"_a,
           "OCV of one cell [V] (numpy-vectorised).")
      .def("current_for_power", &Battery::current_for_power, "power"_a, "[A], NaN if it cannot be delivered.")
      .def("max_power", &Battery::max_power, "Largest deliverable power now [W].")
      .def_property_readonly("params", &Battery::params, py::return_value_policy::copy)
      .def(
          "discharge_current",
          [](Battery& b, const Array& time, const Array& current, bool reset) {
            if (reset) b.reset();
            return discharge(b, time, current, false, "current");
          },
          "time"_a, "current"_a, "reset"_a = true,
          "Integrates a logged current series [A] at times [s] (zero-order hold). Returns a dict of arrays:\n"
          "time, soc, voltage, current, energy_wh, charge_mah, consumed_soc, status (BatteryStatus values).")
      .def(
          "discharge_power",
          [](Battery& b, const Array& time, const Array& power, bool reset) {
            if (reset) b.reset();
            return discharge(b, time, power, true, "power");
          },
          "time"_a, "power"_a, "reset"_a = true,
          "Integrates a power series [W] at times [s] (zero-order hold); Overload samples are skipped and flagged.\n"
          "Returns the same dict as discharge_current.")
      .def("__repr__", [](const Battery& b) {
        std::ostringstream os;
        os << "Battery(" << b.params().series_cells << "S " << b.params().capacity * 1000.0 << " mAh, soc="
           << b.state().soc << ", voltage=" << b.state().voltage << " V, status="
           << battery_status_name(b.state().status) << ")";
        return os.str();
      });

  // ---- navdata measurement and dead reckoning (Section V) ----
  py::class_<NavdataParams> np(m, "NavdataParams", "Navdata-like measurement of the AR.Drone (navdata.hpp).");
  def_kwargs_init(np, "NavdataParams");
  np.def_readwrite("enabled", &NavdataParams::enabled)
      .def_readwrite("rate", &NavdataParams::rate, "[Hz]")
      .def_readwrite("latency", &NavdataParams::latency, "[s]")
      .def_readwrite("velocity_resolution", &NavdataParams::velocity_resolution, "[m/s]")
      .def_readwrite("velocity_noise_std", &NavdataParams::velocity_noise_std, "[m/s]")
      .def_readwrite("velocity_bias_std", &NavdataParams::velocity_bias_std, "Per-flight bias std [m/s]")
      .def_readwrite("velocity_scale_std", &NavdataParams::velocity_scale_std, "Per-flight scale error std [-]")
      .def_readwrite("altitude_resolution", &NavdataParams::altitude_resolution, "[m]")
      .def_readwrite("altitude_noise_std", &NavdataParams::altitude_noise_std, "[m]")
      .def_readwrite("yaw_resolution", &NavdataParams::yaw_resolution, "[rad]")
      .def_readwrite("yaw_noise_std", &NavdataParams::yaw_noise_std, "[rad]")
      .def_readwrite("yaw_offset_std", &NavdataParams::yaw_offset_std, "Per-flight offset std [rad]")
      .def_readwrite("yaw_drift_std", &NavdataParams::yaw_drift_std, "Per-flight drift-rate std [rad/s]")
      .def_readwrite("seed", &NavdataParams::seed)
      .def("validate", &NavdataParams::validate);
  def_fields_repr(np, "NavdataParams", {"enabled", "rate", "latency", "velocity_resolution", "velocity_noise_std",
                                        "velocity_bias_std", "velocity_scale_std", "yaw_offset_std", "yaw_drift_std",
                                        "seed"});

  py::class_<NavdataSample> ns(m, "NavdataSample", "One navdata sample as the PC receives it.");
  ns.def(py::init<>())
      .def_readwrite("sequence", &NavdataSample::sequence)
      .def_readwrite("time", &NavdataSample::time, "[s]")
      .def_readwrite("arrival", &NavdataSample::arrival, "[s]")
      .def_readwrite("velocity_body", &NavdataSample::velocity_body, "[v_ax, v_ay, v_az] [m/s]")
      .def_readwrite("yaw_rate", &NavdataSample::yaw_rate, "[rad/s]")
      .def_readwrite("altitude", &NavdataSample::altitude, "[m]")
      .def_readwrite("yaw", &NavdataSample::yaw, "[rad]");
  def_fields_repr(ns, "NavdataSample", {"sequence", "time", "velocity_body", "altitude", "yaw"});

  py::class_<NavdataSensor>(m, "NavdataSensor", "Samples a VehicleState into navdata (navdata.hpp).")
      .def(py::init<const NavdataParams&>(), "params"_a = NavdataParams{})
      .def("reset", &NavdataSensor::reset, "truth"_a, "Starts a flight (draws the per-flight errors again).")
      .def("update", &NavdataSensor::update, "truth"_a, "Samples when due; returns how many samples arrived.")
      .def_property_readonly("latest", &NavdataSensor::latest, py::return_value_policy::copy)
      .def_property_readonly("velocity_bias", &NavdataSensor::velocity_bias, "[m/s]")
      .def_property_readonly("velocity_scale_error", &NavdataSensor::velocity_scale_error)
      .def_property_readonly("yaw_offset", &NavdataSensor::yaw_offset, "[rad]")
      .def_property_readonly("yaw_drift", &NavdataSensor::yaw_drift, "[rad/s]")
      .def_property_readonly("params", &NavdataSensor::params, py::return_value_policy::copy)
      .def("__repr__", [](const NavdataSensor& n) {
        std::ostringstream os;
        os << "NavdataSensor(rate=" << n.params().rate << " Hz, latency=" << n.params().latency
           << " s, latest=" << n.latest().sequence << ")";
        return os.str();
      });

  py::class_<DeadReckoning>(m, "DeadReckoning", "Section V: position integrated from the navdata body velocities.")
      .def(py::init<>())
      .def("reset", &DeadReckoning::reset, "pose"_a, "Start at [x, y, z, psi].")
      .def("update", &DeadReckoning::update, "sample"_a, "Integrates a newer sample; returns whether it was used.")
      .def_property_readonly("pose", &DeadReckoning::pose, "[x, y, z, psi]")
      .def_property_readonly("velocity_world", &DeadReckoning::velocity_world, "[m/s]")
      .def_property_readonly("samples", &DeadReckoning::samples)
      .def("__repr__", [](const DeadReckoning& d) {
        std::ostringstream os;
        os << "DeadReckoning(pose=[" << d.pose().transpose() << "], samples=" << d.samples() << ")";
        return os.str();
      });

  // ---- closed-loop simulator ----
  py::class_<SimulatedVehicleConfig> svc(m, "SimulatedVehicleConfig", "Vehicle + adaptation + power + battery.");
  def_kwargs_init(svc, "SimulatedVehicleConfig");
  svc.def_readwrite("vehicle", &SimulatedVehicleConfig::vehicle)
      .def_readwrite("adaptation", &SimulatedVehicleConfig::adaptation)
      .def_readwrite("power", &SimulatedVehicleConfig::power)
      .def_readwrite("battery", &SimulatedVehicleConfig::battery)
      .def_readwrite("navdata", &SimulatedVehicleConfig::navdata)
      .def("validate", &SimulatedVehicleConfig::validate, "Raises ValueError naming the first bad field of any part.");
  def_fields_repr(svc, "SimulatedVehicleConfig", {"vehicle", "adaptation", "power", "battery", "navdata"});

  py::class_<SimulatedVehicleStatus> svs(m, "SimulatedVehicleStatus", "Vehicle and battery status of one step.");
  svs.def_readonly("vehicle", &SimulatedVehicleStatus::vehicle).def_readonly("battery", &SimulatedVehicleStatus::battery);
  def_fields_repr(svs, "SimulatedVehicleStatus", {"vehicle", "battery"});

  py::class_<SimulatedVehicle>(m, "SimulatedVehicle", "A vehicle flown by body velocity commands (Fig. 4).")
      .def(py::init<const SimulatedVehicleConfig&>(), "config"_a = SimulatedVehicleConfig{})
      .def("step", py::overload_cast<const Vector4d&, double>(&SimulatedVehicle::step), "command_body"_a, "dt"_a,
           "Adaptation + dynamics + power + battery over dt [s] for u_c = [v_axc, v_ayc, v_azc, w_azc].")
      .def("reset", &SimulatedVehicle::reset, "pose"_a, "Hover at [x, y, z, psi], battery at its initial SOC.")
      .def_property_readonly("vehicle", &SimulatedVehicle::vehicle, py::return_value_policy::reference_internal)
      .def_property_readonly("battery", &SimulatedVehicle::battery, py::return_value_policy::reference_internal)
      .def_property_readonly("navdata", &SimulatedVehicle::navdata, py::return_value_policy::reference_internal)
      .def_property_readonly("measured_velocity_body", &SimulatedVehicle::measured_velocity_body,
                             "What the adaptation stage is fed (navdata when enabled) [m/s, rad/s]")
      .def("drain_hover", &SimulatedVehicle::drain_hover, "duration"_a, "dt"_a,
           "Draws hover power from the battery for duration [s] without moving; returns the BatteryStatus.")
      .def_property_readonly("power", &SimulatedVehicle::power, "Power of the last step [W].")
      .def_property_readonly("attitude_command", &SimulatedVehicle::attitude_command, py::return_value_policy::copy)
      .def("__repr__", [](const SimulatedVehicle& v) {
        std::ostringstream os;
        os << "SimulatedVehicle(t=" << v.vehicle().state().time << " s, power=" << v.power()
           << " W, soc=" << v.battery().state().soc << ")";
        return os.str();
      });

  py::enum_<PoseFeedback>(m, "PoseFeedback", "Which pose the controller is fed.")
      .value("Truth", PoseFeedback::Truth)
      .value("DeadReckoned", PoseFeedback::DeadReckoned);

  py::enum_<StopReason>(m, "StopReason", "Why a simulated flight stopped.")
      .value("Duration", StopReason::Duration)
      .value("Distance", StopReason::Distance)
      .value("TrackingError", StopReason::TrackingError)
      .value("BatteryEmpty", StopReason::BatteryEmpty)
      .value("BatteryOverload", StopReason::BatteryOverload)
      .value("EndOfPath", StopReason::EndOfPath)
      .value("InvalidState", StopReason::InvalidState)
      .value("Stalled", StopReason::Stalled);

  py::class_<SimulationConfig> sc(m, "SimulationConfig", "Rates, stop conditions and start of a closed-loop run.");
  def_kwargs_init(sc, "SimulationConfig");
  sc.def_readwrite("dynamics_rate", &SimulationConfig::dynamics_rate, "[Hz]")
      .def_readwrite("controller_rate", &SimulationConfig::controller_rate, "[Hz]")
      .def_readwrite("command_delay", &SimulationConfig::command_delay, "Link dead time [s]")
      .def_readwrite("duration", &SimulationConfig::duration, "[s]")
      .def_readwrite("max_distance", &SimulationConfig::max_distance, "[m]")
      .def_readwrite("max_tracking_error", &SimulationConfig::max_tracking_error, "[m]")
      .def_readwrite("error_check_delay", &SimulationConfig::error_check_delay, "[s]")
      .def_readwrite("stop_when_battery_empty", &SimulationConfig::stop_when_battery_empty)
      .def_readwrite("start_on_path", &SimulationConfig::start_on_path)
      .def_readwrite("initial_pose", &SimulationConfig::initial_pose, "[x, y, z, psi]")
      .def_readwrite("record_every", &SimulationConfig::record_every)
      .def_readwrite("pose_feedback", &SimulationConfig::pose_feedback, "PoseFeedback fed to the controller")
      .def_readwrite("start_offset", &SimulationConfig::start_offset, "Start left of the first tangent [m]")
      .def_readwrite("error_check_after_reaching_path", &SimulationConfig::error_check_after_reaching_path)
      .def_readwrite("hover_overhead", &SimulationConfig::hover_overhead, "Hover drawn before the flight [s]")
      .def("validate", &SimulationConfig::validate);
  def_fields_repr(sc, "SimulationConfig", {"dynamics_rate", "controller_rate", "command_delay", "duration", "max_distance",
                                           "max_tracking_error", "error_check_delay", "start_on_path", "pose_feedback",
                                           "start_offset", "hover_overhead"});

  py::class_<FlightMetrics> fm(m, "FlightMetrics", "The paper's table columns plus time and mean speed.");
  fm.def_readonly("time", &FlightMetrics::time, "[s]")
      .def_readonly("distance", &FlightMetrics::distance, "TD [m]")
      .def_readonly("mean_speed", &FlightMetrics::mean_speed, "[m/s]")
      .def_readonly("rmse", &FlightMetrics::rmse, "[m]")
      .def_readonly("max_error", &FlightMetrics::max_error, "[m]")
      .def_readonly("max_error_on_path", &FlightMetrics::max_error_on_path,
                    "Largest distance to the path once the tracking-error stop was armed [m]")
      .def_readonly("true_rmse", &FlightMetrics::true_rmse, "True position's RMS distance to the path [m]")
      .def_readonly("true_max_error", &FlightMetrics::true_max_error, "[m]")
      .def_readonly("overhead_soc", &FlightMetrics::overhead_soc, "Part of consumed_soc drawn by the overhead [0-1]")
      .def_readonly("consumed_soc", &FlightMetrics::consumed_soc, "[0-1]")
      .def_readonly("consumed_energy", &FlightMetrics::consumed_energy, "[Wh]")
      .def_readonly("consumed_charge", &FlightMetrics::consumed_charge, "[mAh]")
      .def_readonly("final_soc", &FlightMetrics::final_soc, "[0-1]")
      .def_readonly("mean_power", &FlightMetrics::mean_power, "[W]")
      .def_readonly("controller_rate", &FlightMetrics::controller_rate,
                    "Controller rate flown [Hz]: dynamics_rate / round(dynamics_rate / requested rate)")
      .def_readonly("stop_reason", &FlightMetrics::stop_reason);
  def_fields_repr(fm, "FlightMetrics", {"time", "distance", "mean_speed", "rmse", "max_error", "true_rmse", "consumed_soc",
                                        "consumed_energy", "consumed_charge", "controller_rate", "stop_reason"});

  py::class_<SimulationSetup> ss(m, "SimulationSetup", "A vehicle and a simulation configuration (simulation_setup.hpp).");
  def_kwargs_init(ss, "SimulationSetup");
  ss.def_readwrite("vehicle", &SimulationSetup::vehicle)
      .def_readwrite("simulation", &SimulationSetup::simulation);
  def_fields_repr(ss, "SimulationSetup", {"vehicle", "simulation"});
  m.def("simulation_setup", &simulation_setup, "name"_a,
        "SimulationSetup by name: 'default' (the structs' defaults), 'paper' (the paper's set-up, every estimate\n"
        "labelled in simulation_setup.hpp) or 'crazyflie2' / 'crazyflie2_decks' (the Crazyflie 2.0 presets).");

  m.attr("RECORD_COLUMNS") = [] {
    py::list l;
    for (const char* n : record_column_names()) l.append(n);
    return py::tuple(l);
  }();

  m.def(
      "simulate_flight",
      [](PathFollowingController& controller, SimulatedVehicle& vehicle, const SimulationConfig& config) {
        SimulationResult r;
        {
          py::gil_scoped_release release;
          r = simulate(controller, vehicle, config);
        }
        return py::make_tuple(std::move(r.record), r.metrics);
      },
      "controller"_a, "vehicle"_a, "config"_a = SimulationConfig{},
      "Closed-loop flight in C++ (no per-step Python). Returns (record, metrics): record is an (n, len(RECORD_COLUMNS))\n"
      "array, one row per recorded controller step; metrics a FlightMetrics. quadpath.simulate() wraps this.");
}
