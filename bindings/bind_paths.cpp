// Bindings of the path grammar and the waypoint readers (quadpath/core/path_spec.hpp, quadpath/core/waypoints.hpp).
// Thin: the file itself is read by the caller's Python function (quadpath.paths), passed in as read_file.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

#include "quadpath/core/path_spec.hpp"
#include "quadpath/core/waypoints.hpp"

namespace py = pybind11;
using namespace pybind11::literals;
using namespace quadpath;

namespace {

// {key: number or sequence of numbers} -> ShapeParams, in the dict's order.
ShapeParams to_params(const py::dict& d) {
  ShapeParams out;
  for (auto item : d) {
    const std::string key = py::str(item.first);
    std::vector<double> values;
    if (py::isinstance<py::sequence>(item.second) && !py::isinstance<py::str>(item.second)) {
      py::object flat = py::module_::import("numpy").attr("ravel")(item.second);
      values = flat.cast<std::vector<double>>();
    } else {
      try {
        values.push_back(item.second.cast<double>());
      } catch (const py::cast_error&) {
        throw PathSpecError(key + " must be a number or a sequence of numbers, got " +
                            std::string(py::repr(item.second)));
      }
    }
    out.emplace_back(key, std::move(values));
  }
  return out;
}

}  // namespace

void bind_paths(py::module_& m) {
  py::register_exception<PathSpecError>(m, "PathSpecError", PyExc_ValueError);

  py::enum_<PathSource>(m, "PathSource", "Where a path spec's path comes from.")
      .value("Shape", PathSource::Shape)
      .value("CsvFile", PathSource::CsvFile)
      .value("PlanFile", PathSource::PlanFile);

  py::class_<PathSpec>(m, "PathSpec", "A parsed path spec (parse_path_spec).")
      .def_readonly("source", &PathSpec::source)
      .def_readonly("name", &PathSpec::name, "Shape name.")
      .def_readonly("file", &PathSpec::file, "File name (CsvFile, PlanFile).")
      .def_property_readonly(
          "params",
          [](const PathSpec& s) {
            py::dict d;
            for (const auto& [k, v] : s.params) d[py::str(k)] = v;
            return d;
          },
          "{key: [numbers]} as given.")
      .def("__repr__", [](const PathSpec& s) {
        if (s.source != PathSource::Shape) {
          return std::string("PathSpec(source=") + (s.source == PathSource::CsvFile ? "CsvFile" : "PlanFile") +
                 ", file='" + s.file + "')";
        }
        return "PathSpec(source=Shape, name='" + s.name + "', params=" + std::to_string(s.params.size()) + ")";
      });

  py::class_<Waypoints>(m, "Waypoints", "Waypoints read from a file's text, before resampling.")
      .def_readonly("xyz", &Waypoints::xyz, "(N, 3) world ENU [m].")
      .def_readonly("yaw", &Waypoints::yaw, "N values or empty [rad].")
      .def_readonly("speed_limit", &Waypoints::speed_limit, "N values or empty [m/s] (inf = none).")
      .def_readonly("closed", &Waypoints::closed, "The file says closed.")
      .def_readonly("notes", &Waypoints::notes, "What the reader skipped or merged.")
      .def("__repr__", [](const Waypoints& w) {
        return "Waypoints(n=" + std::to_string(w.xyz.rows()) + ", yaw=" + (w.yaw.empty() ? "False" : "True") +
               ", speed_limit=" + (w.speed_limit.empty() ? "False" : "True") +
               ", closed=" + (w.closed ? "True" : "False") + ", notes=" + std::to_string(w.notes.size()) + ")";
      });

  m.def("parse_path_spec", &parse_path_spec, "spec"_a, "Parses a path spec (no file read, no path built).");
  m.def(
      "make_shape",
      [](const std::string& name, const py::dict& params, const PathOptions& options) {
        return make_shape(name, to_params(params), options);
      },
      "name"_a, "params"_a = py::dict(), "options"_a = PathOptions{},
      "A built-in shape from {key: number or point}; unknown keys and bad values raise PathSpecError.");
  m.def("make_path", &make_path, "spec"_a, "options"_a = PathOptions{}, "read_file"_a = PathFileReader{},
        "closed"_a = -1,
        "The path a spec names. read_file(file, max_bytes) -> str reads a file spec's text; closed: -1 = as the\n"
        "file says, 0 / 1 = open / closed (files only).");
  m.def("read_waypoints", &read_waypoints, "spec"_a, "options"_a, "read_file"_a,
        "The waypoints a file spec names, through read_file(file, max_bytes) -> str.");
  m.def("parse_waypoint_csv", &parse_waypoint_csv, "text"_a, "source"_a = "<text>",
        "max_points"_a = PathOptions{}.max_points, "Waypoints from a CSV waypoint file's text.");
  m.def("parse_qgc_plan", &parse_qgc_plan, "text"_a, "source"_a = "<text>", "max_points"_a = PathOptions{}.max_points,
        "Waypoints from a QGroundControl .plan file's text (local ENU metres around the first waypoint).");
  m.def("path_from_waypoints", &path_from_waypoints, "waypoints"_a, "options"_a = PathOptions{}, "closed"_a = -1,
        "source"_a = "", "The Path through parsed waypoints.");
  m.def("geodetic_to_local", &geodetic_to_local, "lat_deg"_a, "lon_deg"_a, "lat0_deg"_a, "lon0_deg"_a,
        "Local ENU [m] (z = 0) of a latitude / longitude around an origin, by the .plan reader's projection.");
  m.def("path_spec_help", &path_spec_help, "indent"_a = "  ", "The grammar and every shape with its defaults.");
  m.def(
      "path_shapes",
      [] {
        py::dict d;
        for (const ShapeInfo& s : path_shapes()) {
          py::dict params;
          for (const ShapeParam& p : s.params) {
            params[py::str(p.key)] = py::dict("count"_a = p.count, "default"_a = p.value, "doc"_a = p.doc);
          }
          d[py::str(s.name)] = py::dict("doc"_a = s.doc, "params"_a = params);
        }
        return d;
      },
      "{shape: {doc, params: {key: {count, default, doc}}}} of the built-in shapes.");
}
