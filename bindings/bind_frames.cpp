// Bindings of the frame conventions (frames.hpp): the NED/FRD <-> REP-103 maps stated once in the core, so that
// the log readers' vectorised conversions (quadpath.analysis.frames) use or are tested against the same maps.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <stdexcept>

#include "quadpath/core/frames.hpp"
#include "quadpath/core/waypoints.hpp"

namespace py = pybind11;
using namespace pybind11::literals;

void bind_frames(py::module_& m) {
  namespace f = quadpath::frames;
  m.def("enu_from_ned", &f::enu_from_ned, "ned"_a, "A world vector NED -> ENU (its own inverse).");
  m.def("flu_from_frd", &f::flu_from_frd, "frd"_a, "A body vector FRD -> FLU (its own inverse).");
  m.def("yaw_enu_from_ned", py::vectorize(&f::yaw_enu_from_ned), "yaw_ned"_a,
        "Yaw clockwise from north -> counter-clockwise from east, wrapped to (-pi, pi] [rad]; element-wise.");
  m.def("yaw_ned_from_enu", py::vectorize(&f::yaw_ned_from_enu), "yaw_enu"_a,
        "Yaw counter-clockwise from east -> clockwise from north, wrapped to (-pi, pi] [rad]; element-wise.");
  m.def("attitude_enu_from_ned", &f::attitude_enu_from_ned, "rpy_ned"_a,
        "Z-Y-X [roll, pitch, yaw] of an FRD body in NED -> the same body as FLU in ENU [rad].");
  m.def("euler_from_quaternion", &f::euler_from_quaternion, "w"_a, "x"_a, "y"_a, "z"_a,
        "Z-Y-X [roll, pitch, yaw] of the body-to-world unit quaternion (w, x, y, z) [rad].");
  m.def("yaw_frame_from_world", &f::yaw_frame_from_world, "v_world"_a, "psi"_a,
        "A world ENU velocity in the yaw frame (x forward, y left, z up) of yaw psi [m/s].");
  m.def("body_ned_from_flu", &f::body_ned_from_flu, "command_flu"_a,
        "u_c = [v_ax, v_ay, v_az, w_az] (FLU) -> MAV_FRAME_BODY_NED [vx, vy, vz, yaw rate] (its own inverse).");
  m.def(
      "geodetic_to_local_many",
      [](py::array_t<double, py::array::c_style | py::array::forcecast> lat,
         py::array_t<double, py::array::c_style | py::array::forcecast> lon,
         py::array_t<double, py::array::c_style | py::array::forcecast> lat0,
         py::array_t<double, py::array::c_style | py::array::forcecast> lon0) {
        const py::ssize_t n = lat.size();
        if (lon.size() != n || lat0.size() != n || lon0.size() != n || lat.ndim() != 1 || lon.ndim() != 1 ||
            lat0.ndim() != 1 || lon0.ndim() != 1) {
          throw std::invalid_argument("geodetic_to_local_many: four 1-D arrays of one length expected");
        }
        py::array_t<double> out({n, static_cast<py::ssize_t>(2)});
        auto o = out.mutable_unchecked<2>();
        const auto a = lat.unchecked<1>(), b = lon.unchecked<1>(), c = lat0.unchecked<1>(), d = lon0.unchecked<1>();
        {
          py::gil_scoped_release release;
          for (py::ssize_t i = 0; i < n; ++i) {
            const quadpath::Vector3d p = quadpath::geodetic_to_local(a(i), b(i), c(i), d(i));
            o(i, 0) = p.x();
            o(i, 1) = p.y();
          }
        }
        return out;
      },
      "lat_deg"_a, "lon_deg"_a, "lat0_deg"_a, "lon0_deg"_a,
      "(N, 2) east, north [m] of N fixes around their origins, by geodetic_to_local()'s WGS-84 tangent plane.");
}
