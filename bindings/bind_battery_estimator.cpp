// Bindings of the in-flight battery estimator (battery_estimator.hpp). Thin: conversion only.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>
#include <string>

#include "pickle.hpp"
#include "quadpath/energy/battery_estimator.hpp"

namespace py = pybind11;
using namespace pybind11::literals;
using namespace quadpath;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

const char* status_name(EstimatorStatus s) {
  switch (s) {
    case EstimatorStatus::Ok: return "Ok";
    case EstimatorStatus::Empty: return "Empty";
    case EstimatorStatus::InvalidInput: return "InvalidInput";
  }
  return "?";
}

Array one_d(const Array& a, const char* name) {
  if (a.ndim() != 1) throw py::value_error(std::string(name) + " must be a 1-D array");
  return a;
}

}  // namespace

void bind_battery_estimator(py::module_& m) {
  py::enum_<EstimatorStatus>(m, "EstimatorStatus", "Outcome of a BatteryEstimator update.")
      .value("Ok", EstimatorStatus::Ok)
      .value("Empty", EstimatorStatus::Empty)
      .value("InvalidInput", EstimatorStatus::InvalidInput);

  py::class_<BatteryEstimatorParams> p(m, "BatteryEstimatorParams",
                                       "The pack and the noise figures of a BatteryEstimator.");
  p.def(py::init([](const py::kwargs& kw) {
         py::object o = py::cast(BatteryEstimatorParams{});
         for (auto item : kw) {
           const std::string key = py::str(item.first);
           if (key.rfind("_", 0) == 0 || !py::hasattr(o, key.c_str())) {
             throw py::type_error("BatteryEstimatorParams: unknown field '" + key + "'");
           }
           py::setattr(o, key.c_str(), item.second);
         }
         return o.cast<BatteryEstimatorParams>();
       }),
       "Defaults, overridden by keyword arguments of the same names.")
      .def_readwrite("battery", &BatteryEstimatorParams::battery, "The pack (BatteryParams)")
      .def_readwrite("soc_std", &BatteryEstimatorParams::soc_std, "Prior std of the SOC [0-1]")
      .def_readwrite("r0_std", &BatteryEstimatorParams::r0_std, "Prior std of R0 per cell [Ohm]")
      .def_readwrite("rc_voltage_std", &BatteryEstimatorParams::rc_voltage_std, "Prior std of V_1 [V]")
      .def_readwrite("soc_random_walk", &BatteryEstimatorParams::soc_random_walk, "[1/sqrt(s)]")
      .def_readwrite("r0_random_walk", &BatteryEstimatorParams::r0_random_walk, "[Ohm/sqrt(s)]")
      .def_readwrite("rc_random_walk", &BatteryEstimatorParams::rc_random_walk, "[V/sqrt(s)]")
      .def_readwrite("voltage_noise", &BatteryEstimatorParams::voltage_noise, "Std of one voltage sample [V]")
      .def_readwrite("rest_current", &BatteryEstimatorParams::rest_current, "Current at rest (avionics) [A]")
      .def("validate", &BatteryEstimatorParams::validate);
  quadpath::bindings::def_field_pickle(p);  // read-write fields: pickles from its properties, as every struct
  p.def("__repr__", [](const BatteryEstimatorParams& q) {
        std::ostringstream os;
        os << "BatteryEstimatorParams(r0=" << q.battery.r0 << ", r0_std=" << q.r0_std << ", soc_std=" << q.soc_std
           << ", voltage_noise=" << q.voltage_noise << ", rest_current=" << q.rest_current << ")";
        return os.str();
      });

  py::class_<BatteryEstimate>(m, "BatteryEstimate", "The estimator's state after the last update.")
      .def_readonly("time", &BatteryEstimate::time, "[s]")
      .def_readonly("soc", &BatteryEstimate::soc, "[0-1]")
      .def_readonly("r0", &BatteryEstimate::r0, "Per cell [Ohm]")
      .def_readonly("rc_voltage", &BatteryEstimate::rc_voltage, "Per cell [V]")
      .def_readonly("soc_std", &BatteryEstimate::soc_std, "[0-1]")
      .def_readonly("r0_std", &BatteryEstimate::r0_std, "[Ohm]")
      .def_readonly("voltage", &BatteryEstimate::voltage, "Terminal voltage of the estimate [V]")
      .def_readonly("innovation", &BatteryEstimate::innovation, "Measured - predicted [V]")
      .def_readonly("current", &BatteryEstimate::current, "[A]")
      .def_readonly("updates", &BatteryEstimate::updates)
      .def_readonly("status", &BatteryEstimate::status)
      .def("__repr__", [](const BatteryEstimate& e) {
        std::ostringstream os;
        os << "BatteryEstimate(time=" << e.time << ", soc=" << e.soc << ", r0=" << e.r0 << ", rc_voltage="
           << e.rc_voltage << ", voltage=" << e.voltage << ", status=" << status_name(e.status) << ")";
        return os.str();
      });

  py::class_<BatteryForecast>(m, "BatteryForecast", "A forecast from the present estimate.")
      .def_readonly("final_voltage", &BatteryForecast::final_voltage, "[V]; NaN when empty before the end")
      .def_readonly("lowest_voltage", &BatteryForecast::lowest_voltage, "[V]")
      .def_readonly("final_soc", &BatteryForecast::final_soc, "[0-1]")
      .def_readonly("empty", &BatteryForecast::empty, "The cut-off is reached within the profile")
      .def_readonly("empty_after", &BatteryForecast::empty_after, "Time to the cut-off [s]; inf if not reached")
      .def_readonly("duration", &BatteryForecast::duration, "[s]")
      .def_readonly("steps", &BatteryForecast::steps)
      .def("__repr__", [](const BatteryForecast& f) {
        std::ostringstream os;
        os << "BatteryForecast(final_voltage=" << f.final_voltage << ", empty=" << (f.empty ? "True" : "False")
           << ", empty_after=" << f.empty_after << ", duration=" << f.duration << ")";
        return os.str();
      });

  py::class_<BatteryEstimator>(m, "BatteryEstimator",
                               "EKF over SOC, R0 and the RC polarisation (battery_estimator.hpp).")
      .def(py::init<const BatteryEstimatorParams&>(), "params"_a = BatteryEstimatorParams{})
      .def("reset_from_rest", &BatteryEstimator::reset_from_rest, "resting_voltage"_a,
           "Start from the pack at rest reading resting_voltage [V].")
      .def("reset", &BatteryEstimator::reset, "soc"_a, "r0"_a, "rc_voltage"_a = 0.0,
           "Start from soc [0-1], r0 [Ohm] and rc_voltage [V].")
      .def("update_current", &BatteryEstimator::update_current, "dt"_a, "voltage"_a, "current"_a,
           "One step dt [s] at current [A], then the voltage [V].")
      .def("update_power", &BatteryEstimator::update_power, "dt"_a, "voltage"_a, "power"_a,
           "One step dt [s] at power [W] (current = power / voltage), then the voltage [V].")
      .def(
          "update_power_series",
          [](BatteryEstimator& e, const Array& voltage, const Array& power, double dt) {
            one_d(voltage, "voltage");
            one_d(power, "power");
            if (voltage.size() != power.size()) {
              throw py::value_error("voltage and power must have the same length, got " +
                                    std::to_string(voltage.size()) + " and " + std::to_string(power.size()));
            }
            return e.update_power_series(voltage.data(), power.data(), static_cast<std::size_t>(voltage.size()), dt);
          },
          "voltage"_a, "power"_a, "dt"_a, "update_power over arrays at a fixed dt [s]; NaN samples skipped.")
      .def(
          "forecast",
          [](const BatteryEstimator& e, const Array& power, double dt) {
            one_d(power, "power");
            Array out(power.size());
            const BatteryForecast f =
                e.forecast(power.data(), static_cast<std::size_t>(power.size()), dt, out.mutable_data());
            return py::make_tuple(f, out);
          },
          "power"_a, "dt"_a,
          "(BatteryForecast, terminal voltage after each step [V], NaN from the cut-off on) under powers [W] held "
          "dt [s] each.")
      .def("remaining_time", &BatteryEstimator::remaining_time, "power"_a, "dt"_a = 0.1, "horizon"_a = 3600.0,
           "Time to the cut-off at constant power [W] [s]; inf beyond the horizon.")
      .def_property_readonly("estimate", &BatteryEstimator::estimate, py::return_value_policy::copy)
      .def_property_readonly("params", &BatteryEstimator::params, py::return_value_policy::copy)
      .def_property_readonly("covariance", &BatteryEstimator::covariance, py::return_value_policy::copy);
}
