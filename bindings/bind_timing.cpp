// Timing of PathFollowingController::update() on the user's hardware (the edge owns the clock, not the core).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include <chrono>
#include <optional>

#include <pybind11/stl.h>

#include "quadpath/core/controller.hpp"

namespace py = pybind11;
using namespace pybind11::literals;

void bind_timing(py::module_& m) {
  m.def(
      "time_updates",
      [](quadpath::PathFollowingController& c,
         const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>& states,
         std::optional<double> dt) {
        Eigen::VectorXd ns(states.rows());
        quadpath::ControllerOutput out;
        {
          py::gil_scoped_release release;
          for (Eigen::Index i = 0; i < states.rows(); ++i) {
            const quadpath::Vector4d x = states.row(i).transpose();
            const auto t0 = std::chrono::steady_clock::now();
            if (dt) {
              (void)c.update(x, static_cast<double>(i) * *dt, out);  // the timed update: stall check included
            } else {
              (void)c.update(x, out);
            }
            const auto t1 = std::chrono::steady_clock::now();
            ns[i] = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
          }
        }
        return ns;
      },
      "controller"_a, "states"_a, "dt"_a = py::none(),
      "Runs update() on each row of an (M, 4) array of states and returns the wall time of each call [ns]\n"
      "(steady_clock, including its own ~20 ns overhead). With dt [s], the timed update at t = i dt.");
}
