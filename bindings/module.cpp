// The _core extension module: one bind_<area>() per area; no logic here.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_core(py::module_& m);
void bind_paths(py::module_& m);
void bind_timing(py::module_& m);
void bind_sim(py::module_& m);
void bind_energy(py::module_& m);
void bind_frames(py::module_& m);
void bind_battery_estimator(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "quadpath C++ core: path-following control (Gandolfo et al. 2017)";
  m.attr("__version__") = QUADPATH_VERSION;
  bind_core(m);
  bind_paths(m);
  bind_timing(m);
  bind_sim(m);
  bind_energy(m);
  bind_frames(m);
  bind_battery_estimator(m);
}
