// Bindings of the core: kinematics, path, speed profile, controller. Thin: no logic beyond conversion.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>

#include "pickle.hpp"
#include "quadpath/core/controller.hpp"
#include "quadpath/core/kinematics.hpp"
#include "quadpath/core/path.hpp"
#include "quadpath/core/speed_profile.hpp"

namespace py = pybind11;
using namespace pybind11::literals;
using namespace quadpath;

namespace {

using RowMatrixX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX4 = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

std::string vec_str(const Eigen::Ref<const Eigen::VectorXd>& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + fmt(v[i]);
  return s + "]";
}

const char* status_name(Status s) {
  switch (s) {
    case Status::Tracking: return "Tracking";
    case Status::EndReached: return "EndReached";
    case Status::InvalidState: return "InvalidState";
    case Status::Stalled: return "Stalled";
  }
  return "?";
}

RowMatrixX3 as_rows(const Eigen::Matrix3Xd& m) { return m.transpose(); }

// An (N, 3) array of numbers, or a ValueError that names the shape it got.
RowMatrixX3 as_waypoints(const py::object& obj) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (const py::error_already_set&) {
  }
  if (!a) throw py::value_error("Path: waypoints must be an (N, 3) array of numbers");
  if (a.ndim() != 2 || a.shape(1) != 3) {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
    throw py::value_error("Path: waypoints must be an (N, 3) array, got shape " + shape + (a.ndim() == 1 ? ",)" : ")"));
  }
  RowMatrixX3 m(a.shape(0), 3);
  std::copy(a.data(), a.data() + a.size(), m.data());
  return m;
}

}  // namespace

void bind_core(py::module_& m) {
  py::enum_<SpeedMode>(m, "SpeedMode",
                       "Constant speed (the paper's baselines), the curvature profile of eq. (22), or a V_d(s) table.")
      .value("Constant", SpeedMode::Constant)
      .value("Curvature", SpeedMode::Curvature)
      .value("Table", SpeedMode::Table);
  py::enum_<YawMode>(m, "YawMode", "Source of the yaw reference psi_r.")
      .value("PathTangent", YawMode::PathTangent)
      .value("Fixed", YawMode::Fixed)
      .value("Waypoint", YawMode::Waypoint);
  py::enum_<Status>(m, "Status", "Result of PathFollowingController.update().")
      .value("Tracking", Status::Tracking)
      .value("EndReached", Status::EndReached)
      .value("InvalidState", Status::InvalidState)
      .value("Stalled", Status::Stalled);

  // ---- kinematics, eq. (1) ----
  m.def("jacobian", &jacobian, "psi"_a, "J(psi) of eq. (1).");
  m.def("jacobian_inverse", &jacobian_inverse, "psi"_a, "J^-1(psi) of eq. (1).");
  m.def("body_to_world", &body_to_world, "velocity_body"_a, "psi"_a, "x' = J(psi) u, eq. (1).");
  m.def("world_to_body", &world_to_body, "velocity_world"_a, "psi"_a, "u = J^-1(psi) x', eq. (1).");
  m.def("wrap_angle", py::vectorize(&wrap_angle), "angle"_a, "Wraps angles to (-pi, pi] [rad].");
  m.def("kinematic_step", &kinematic_step, "pose"_a, "velocity_body"_a, "dt"_a,
        "Exact step of eq. (1) for a body velocity held constant over dt [s]; returns [x, y, z, psi].");

  // ---- path ----
  const PathOptions dp{};
  py::class_<PathOptions> options_cls(m, "PathOptions", "How a Path is built (defaults: the C++ struct's).");
  quadpath::bindings::def_field_pickle(options_cls);
  options_cls
      .def(py::init([](double spacing, bool closed, double corner_radius, double corner_tolerance, double stop_angle,
                       int max_points, std::size_t max_file_bytes) {
             return PathOptions{spacing, closed, corner_radius, corner_tolerance, stop_angle, max_points, max_file_bytes};
           }),
           "spacing"_a = dp.spacing, "closed"_a = dp.closed, "corner_radius"_a = dp.corner_radius,
           "corner_tolerance"_a = dp.corner_tolerance, "stop_angle"_a = dp.stop_angle, "max_points"_a = dp.max_points,
           "max_file_bytes"_a = dp.max_file_bytes)
      .def_readwrite("spacing", &PathOptions::spacing, "Requested spacing Delta_l [m].")
      .def_readwrite("closed", &PathOptions::closed, "Closed path: progress wraps.")
      .def_readwrite("corner_radius", &PathOptions::corner_radius,
                     "Radius rounding each waypoint corner [m] (e.g. corner_radius_for(V, a_lat)); 0 = no rounding.")
      .def_readwrite("corner_tolerance", &PathOptions::corner_tolerance,
                     "Largest distance from a waypoint to its rounded corner [m].")
      .def_readwrite("stop_angle", &PathOptions::stop_angle, "Corners turning this much or more: stop-and-turn [rad].")
      .def_readwrite("max_points", &PathOptions::max_points, "Most input / resampled points; checked before allocating.")
      .def_readwrite("max_file_bytes", &PathOptions::max_file_bytes, "Largest path file read [bytes].")
      .def("validate", &PathOptions::validate, "Raises ValueError naming the first bad field.")
      .def("__repr__", [](const PathOptions& o) {
        return "PathOptions(spacing=" + fmt(o.spacing) + ", closed=" + (o.closed ? "True" : "False") +
               ", corner_radius=" + fmt(o.corner_radius) + ", corner_tolerance=" + fmt(o.corner_tolerance) +
               ", stop_angle=" + fmt(o.stop_angle) + ", max_points=" + std::to_string(o.max_points) + ")";
      });

  py::enum_<CornerKind>(m, "CornerKind", "How a corner of the user's polyline was built.")
      .value("Arc", CornerKind::Arc)
      .value("Stop", CornerKind::Stop)
      .value("Sharp", CornerKind::Sharp);
  py::class_<PathCorner>(m, "PathCorner", "What the path did with one corner of the user's waypoints.")
      .def_readonly("waypoint", &PathCorner::waypoint, "Index of the waypoint at the corner.")
      .def_readonly("turn", &PathCorner::turn, "Angle between the legs [rad] (pi = reversal).")
      .def_readonly("kind", &PathCorner::kind)
      .def_readonly("radius", &PathCorner::radius, "Arc radius [m] (0 unless Arc).")
      .def_readonly("deviation", &PathCorner::deviation, "Distance from the waypoint to the path [m].")
      .def_readonly("s", &PathCorner::s, "Arc length of the corner on the path [m].")
      .def("__repr__", [](const PathCorner& c) {
        const char* kind = c.kind == CornerKind::Arc ? "Arc" : c.kind == CornerKind::Stop ? "Stop" : "Sharp";
        return "PathCorner(waypoint=" + std::to_string(c.waypoint) + ", turn=" + fmt(c.turn) + ", kind=" + kind +
               ", radius=" + fmt(c.radius) + ", deviation=" + fmt(c.deviation) + ", s=" + fmt(c.s) + ")";
      });
  m.def("corner_radius_for", &corner_radius_for, "speed"_a, "lateral_acceleration"_a,
        "Corner radius V^2 / a_lat [m] for a speed [m/s] and a lateral-acceleration limit [m/s^2].");
  m.attr("MAX_SHARP_TURN") = kMaxSharpTurn;

  py::class_<PathPoint>(m, "PathPoint", "Point of minimum distance on the path, eq. (3).")
      .def(py::init<>())
      .def_readonly("point", &PathPoint::point, "x_r, y_r, z_r [m].")
      .def_readonly("tangent", &PathPoint::tangent, "Unit tangent.")
      .def_readonly("s", &PathPoint::s, "Arc length [m].")
      .def_readonly("index", &PathPoint::index, "Segment index.")
      .def_readonly("fraction", &PathPoint::fraction, "Position along the segment in [0, 1].")
      .def_readonly("theta_r", &PathPoint::theta_r, "Tangent direction in XY, eq. (3) [rad].")
      .def_readonly("phi_r", &PathPoint::phi_r, "Tangent elevation, eq. (3) [rad].")
      .def_readonly("psi_r", &PathPoint::psi_r, "Per-point yaw at the point [rad].")
      .def_readonly("distance", &PathPoint::distance, "Distance from the query [m].")
      .def("__repr__", [](const PathPoint& p) {
        return "PathPoint(point=" + vec_str(p.point) + ", s=" + fmt(p.s) + ", index=" + std::to_string(p.index) +
               ", theta_r=" + fmt(p.theta_r) + ", phi_r=" + fmt(p.phi_r) + ", distance=" + fmt(p.distance) + ")";
      });

  py::class_<Path>(m, "Path", "Reference path resampled to equidistant points (Sections III, IV-A).")
      .def(py::init([](const py::object& waypoints, std::optional<double> spacing, std::optional<bool> closed,
                       std::optional<std::vector<double>> yaw, std::optional<std::vector<double>> speed_limit,
                       std::optional<PathOptions> options) {
             if (options && (spacing || closed)) {
               throw py::value_error("Path: give spacing= and closed= or options=, not both (options has them)");
             }
             PathOptions o = options.value_or(PathOptions{});
             if (spacing) o.spacing = *spacing;
             if (closed) o.closed = *closed;
             return Path(as_waypoints(waypoints), o, yaw.value_or(std::vector<double>{}),
                         speed_limit.value_or(std::vector<double>{}));
           }),
           "waypoints"_a, "spacing"_a = py::none(), "closed"_a = py::none(), "yaw"_a = py::none(),
           "speed_limit"_a = py::none(), "options"_a = py::none(),
           "Builds from an (N, 3) array of waypoints [m], with an optional per-waypoint yaw [rad] and speed limit\n"
           "[m/s] (from that waypoint on; inf = none). spacing= and closed= default to PathOptions'; options= (a\n"
           "PathOptions, with every corner setting) instead of them.")
      .def_static(
          "from_sampler",
          [](const std::function<Vector3d(double)>& f, double t0, double t1, int samples, double spacing, bool closed) {
            PathOptions o;
            o.spacing = spacing;
            o.closed = closed;
            return Path::from_sampler(f, t0, t1, samples, o);
          },
          "sampler"_a, "t0"_a, "t1"_a, "samples"_a = 2000, "spacing"_a = dp.spacing, "closed"_a = dp.closed,
          "Builds from p(t) sampled at `samples` values of t over [t0, t1] (t1 excluded when closed).")
      .def("__len__", &Path::size)
      .def_property_readonly("size", &Path::size, "Number of equidistant points.")
      .def_property_readonly("segments", &Path::segments, "Number of segments.")
      .def_property_readonly("spacing", &Path::spacing, "Actual spacing Delta_l [m].")
      .def_property_readonly("length", &Path::length, "Total length [m].")
      .def_property_readonly("closed", &Path::closed)
      .def_property_readonly("has_yaw", &Path::has_yaw)
      .def_property_readonly("has_speed_limit", &Path::has_speed_limit)
      .def_property_readonly("waypoints", [](const Path& p) { return PointRows(p.waypoints()); },
                             "The waypoints as given (N, 3) [m].")
      .def_property_readonly("corners", &Path::corners, "What was done with each corner (list of PathCorner).")
      .def_property_readonly("max_corner_deviation", &Path::max_corner_deviation,
                             "Largest distance from a waypoint to the path [m].")
      .def_property_readonly("stops", &Path::stops, "Indices of the stop points (flown stop-and-turn).")
      .def_property_readonly("options", &Path::options)
      .def_property_readonly("arc_length", [](const Path& p) { return Eigen::VectorXd(p.arc_length()); },
                             "Arc length s of each point [m].")
      .def_property_readonly("speed_limit", [](const Path& p) { return Eigen::VectorXd(p.speed_limit()); },
                             "Per-point speed limit [m/s] (inf = none).")
      .def_property_readonly("points", [](const Path& p) { return as_rows(p.points()); }, "(N, 3) points [m].")
      .def_property_readonly("yaw", [](const Path& p) { return Eigen::VectorXd(p.yaw()); }, "Per-point yaw [rad].")
      .def_property_readonly("curvature", [](const Path& p) { return Eigen::VectorXd(p.curvature()); },
                             "Curvature Gamma per point, Section IV-A [1/m].")
      .def("closest_point", &Path::closest_point, "position"_a, "Minimum-distance point over the whole path.")
      .def(
          "closest_point_in_window",
          [](const Path& p, const Vector3d& pos, int center, int back, int forward) {
            bool edge = false;
            PathPoint r = p.closest_point_in_window(pos, center, back, forward, &edge);
            return py::make_tuple(r, edge);
          },
          "position"_a, "center"_a, "back"_a, "forward"_a,
          "Minimum-distance point over segments [center-back, center+forward]; returns (point, at_window_edge).")
      .def("point_at", &Path::point_at, "s"_a, "The point at arc length s [m].")
      .def(py::pickle(
          [](const Path& p) {  // what built it: the same path, point for point, when rebuilt
            return py::make_tuple(PointRows(p.waypoints()), p.options(), p.given_yaw(), p.given_speed_limit(),
                                  p.sampled());
          },
          [](const py::tuple& t) {
            if (t.size() != 5) throw std::runtime_error("Path: bad pickled state");
            const PointRows w = t[0].cast<PointRows>();
            const PathOptions o = t[1].cast<PathOptions>();
            if (t[4].cast<bool>()) return Path::from_samples(w, o);
            return Path(w, o, t[2].cast<std::vector<double>>(), t[3].cast<std::vector<double>>());
          }))
      .def("__repr__", [](const Path& p) {
        return "Path(size=" + std::to_string(p.size()) + ", length=" + fmt(p.length()) + " m, spacing=" +
               fmt(p.spacing()) + " m, closed=" + (p.closed() ? "True" : "False") + ")";
      });

  const ControllerConfig dc{};
  py::class_<ProgressTracker>(m, "ProgressTracker", "Windowed closest-point search with global re-acquisition.")
      .def(py::init<const Path&, double, double, double>(), "path"_a, "window_back"_a = dc.window_back,
           "window_forward"_a = dc.window_forward, "reacquire_distance"_a = dc.reacquire_distance)
      .def(
          "locate",
          [](ProgressTracker& t, const Path& p, const Vector3d& pos) {
            bool re = false;
            PathPoint r = t.locate(p, pos, re);
            return py::make_tuple(r, re);
          },
          "path"_a, "position"_a, "Returns (point, reacquired).")
      .def("reset", &ProgressTracker::reset)
      .def_property_readonly("last_index", &ProgressTracker::last_index);

  m.def(
      "path_curvature",
      [](const RowMatrixX3& points, double spacing, bool closed) {
        return path_curvature(points.transpose(), spacing, closed);
      },
      "points"_a, "spacing"_a, "closed"_a = false,
      "Section IV-A curvature Gamma = atan2(|v1 x v2|, <v1, v2>) / Delta_l of an equidistant (N, 3) polyline.");

  m.def(
      "closest_points",
      [](const Path& path, const RowMatrixX3& positions, bool sequential, double window_back, double window_forward,
         double reacquire_distance) {
        const Eigen::Index n = positions.rows();
        RowMatrixX3 pts(n, 3);
        Eigen::VectorXd s(n), dist(n), theta(n), phi(n), psi(n);
        Eigen::VectorXi idx(n);
        ProgressTracker tracker(path, window_back, window_forward, reacquire_distance);
        {
          py::gil_scoped_release release;
          for (Eigen::Index i = 0; i < n; ++i) {
            const Vector3d q = positions.row(i).transpose();
            PathPoint r;
            if (!q.allFinite()) {
              r.point.setConstant(std::nan(""));
              r.s = r.distance = r.theta_r = r.phi_r = r.psi_r = std::nan("");
              r.index = -1;
            } else if (sequential) {
              bool re = false;
              r = tracker.locate(path, q, re);
            } else {
              r = path.closest_point(q);
            }
            pts.row(i) = r.point.transpose();
            s[i] = r.s;
            dist[i] = r.distance;
            theta[i] = r.theta_r;
            phi[i] = r.phi_r;
            psi[i] = r.psi_r;
            idx[i] = r.index;
          }
        }
        py::dict d;
        d["point"] = pts;
        d["s"] = s;
        d["distance"] = dist;
        d["index"] = idx;
        d["theta_r"] = theta;
        d["phi_r"] = phi;
        d["psi_r"] = psi;
        return d;
      },
      "path"_a, "positions"_a, "sequential"_a = false, "window_back"_a = dc.window_back,
      "window_forward"_a = dc.window_forward, "reacquire_distance"_a = dc.reacquire_distance,
      "Closest points for an (M, 3) array of positions. sequential=True treats them as a time series and tracks\n"
      "progress (windowed search, as the controller does); otherwise each is a global search. NaN rows give NaN.\n"
      "Returns a dict of arrays: point, s, distance, index, theta_r, phi_r, psi_r.");

  // ---- speed profile, eq. (22) ----
  const SpeedProfileParams dsp{};
  py::class_<SpeedProfileParams> profile_cls(m, "SpeedProfileParams",
                                              "Parameters of the speed profile: eq. (22), constant, or a V_d(s) table.");
  quadpath::bindings::def_field_pickle(profile_cls);
  profile_cls
      .def(py::init([](SpeedMode mode, double vmax, double ksc, double kc, int n, bool window, std::vector<double> ts,
                       std::vector<double> tv, double limit_deceleration) {
             return SpeedProfileParams{mode, vmax, ksc, kc, n, window, std::move(ts), std::move(tv), limit_deceleration};
           }),
           "mode"_a = dsp.mode, "vmax"_a = dsp.vmax, "ksc"_a = dsp.ksc, "kc"_a = dsp.kc,
           "lookahead_points"_a = dsp.lookahead_points, "lookahead_window"_a = dsp.lookahead_window,
           "table_s"_a = dsp.table_s, "table_speed"_a = dsp.table_speed,
           "limit_deceleration"_a = dsp.limit_deceleration)
      .def("validate", &SpeedProfileParams::validate, "Raises ValueError naming the first bad field.")
      .def_readwrite("mode", &SpeedProfileParams::mode)
      .def_readwrite("vmax", &SpeedProfileParams::vmax, "V_max (or the constant speed) [m/s].")
      .def_readwrite("ksc", &SpeedProfileParams::ksc, "k_sc of eq. (22).")
      .def_readwrite("kc", &SpeedProfileParams::kc, "k_c of eq. (22) [m].")
      .def_readwrite("lookahead_points", &SpeedProfileParams::lookahead_points, "N of eq. (22).")
      .def_readwrite("lookahead_window", &SpeedProfileParams::lookahead_window,
                     "Largest |Gamma| over i..i+N instead of Gamma(i+N): slow before a corner and until it is passed.")
      .def_readwrite("table_s", &SpeedProfileParams::table_s, "SpeedMode.Table: knot arc lengths, increasing [m].")
      .def_readwrite("table_speed", &SpeedProfileParams::table_speed, "SpeedMode.Table: V_d at each knot [m/s].")
      .def_readwrite("limit_deceleration", &SpeedProfileParams::limit_deceleration,
                     "Deceleration ahead of a lower per-waypoint speed limit [m/s^2] (0 = a step at the limit).")
      .def_static("constant", [](double v) { return SpeedProfileParams{SpeedMode::Constant, v, 0.0, 0.0, 0}; },
                  "speed"_a, "Constant speed V_d [m/s].")
      .def_static(
          "table",
          [](const Eigen::VectorXd& s, const Eigen::VectorXd& v) {
            return SpeedProfileParams::table(std::vector<double>(s.data(), s.data() + s.size()),
                                             std::vector<double>(v.data(), v.data() + v.size()));
          },
          "s"_a, "speed"_a, "SpeedMode.Table from knots: arc lengths [m] (increasing) and V_d [m/s] (> 0).")
      .def("__repr__", [](const SpeedProfileParams& p) {
        if (p.mode == SpeedMode::Table) {
          std::string r = "SpeedProfileParams(mode=Table, knots=" + std::to_string(p.table_s.size());
          if (!p.table_s.empty()) {
            r += ", s=" + fmt(p.table_s.front()) + ".." + fmt(p.table_s.back()) + " m, speed=" +
                 fmt(*std::min_element(p.table_speed.begin(), p.table_speed.end())) + ".." +
                 fmt(*std::max_element(p.table_speed.begin(), p.table_speed.end())) + " m/s";
          }
          return r + (p.limit_deceleration > 0.0 ? ", limit_deceleration=" + fmt(p.limit_deceleration) : "") + ")";
        }
        return std::string("SpeedProfileParams(mode=") + (p.mode == SpeedMode::Constant ? "Constant" : "Curvature") +
               ", vmax=" + fmt(p.vmax) + ", ksc=" + fmt(p.ksc) + ", kc=" + fmt(p.kc) +
               ", lookahead_points=" + std::to_string(p.lookahead_points) +
               (p.lookahead_window ? ", lookahead_window=True" : "") +
               (p.limit_deceleration > 0.0 ? ", limit_deceleration=" + fmt(p.limit_deceleration) : "") + ")";
      });
  m.def(
      "parse_speed_table_csv",
      [](const std::string& text, const std::string& source, std::size_t max_rows) {
        SpeedTable t = parse_speed_table_csv(text, source, max_rows);
        return py::make_tuple(Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(t.s.data(), static_cast<Eigen::Index>(t.s.size()))),
                              Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(t.speed.data(), static_cast<Eigen::Index>(t.speed.size()))));
      },
      "text"_a, "source"_a = "speed table", "max_rows"_a = 10000000,
      "Knots (s [m], v [m/s]) of a CSV 's,v' text (header optional, '#' comments); ValueError naming the line.");
  m.def(
      "format_speed_table_csv",
      [](const Eigen::VectorXd& s, const Eigen::VectorXd& v, const std::vector<std::string>& comments) {
        return format_speed_table_csv(std::vector<double>(s.data(), s.data() + s.size()),
                                      std::vector<double>(v.data(), v.data() + v.size()), comments);
      },
      "s"_a, "speed"_a, "comments"_a = std::vector<std::string>{},
      "CSV text 's,v' of knots, read back exactly by parse_speed_table_csv.");

  py::class_<SpeedProfile>(m, "SpeedProfile", "V_d along a path, eq. (22), bounded by eq. (23).")
      .def(py::init<const Path&, const SpeedProfileParams&>(), "path"_a, "params"_a)
      .def("at_index", &SpeedProfile::at_index, "i"_a, "V_d at point i [m/s].")
      .def("at", &SpeedProfile::at, "point"_a, "V_d at a PathPoint [m/s].")
      .def_property_readonly("min_speed", &SpeedProfile::min_speed, "Lower bound of eq. (23) [m/s].")
      .def_property_readonly("max_speed", &SpeedProfile::max_speed, "Upper bound of eq. (23) [m/s].")
      .def_property_readonly("params", &SpeedProfile::params)
      .def_property_readonly("table", [](const SpeedProfile& p) { return Eigen::VectorXd(p.table()); },
                             "V_d per path point [m/s].")
      .def("__repr__", [](const SpeedProfile& p) {
        return "SpeedProfile(points=" + std::to_string(p.table().size()) + ", min=" + fmt(p.min_speed()) +
               " m/s, max=" + fmt(p.max_speed()) + " m/s)";
      });
  m.def("speed_from_curvature", py::vectorize(&speed_from_curvature), "curvature"_a, "vmax"_a, "ksc"_a, "kc"_a,
        "Eq. (22): V_max / (1 + k_sc tanh(k_c |Gamma|)) [m/s].");

  // ---- controller, eqs. (2)-(3) ----
  py::class_<ControllerGains> gains_cls(m, "ControllerGains", "Gains of eq. (2); defaults are the paper's.");
  quadpath::bindings::def_field_pickle(gains_cls);
  gains_cls
      .def(py::init([](const Vector4d& k, const Vector4d& ks) { return ControllerGains{k, ks}; }),
           "k"_a = ControllerGains{}.k, "ks"_a = ControllerGains{}.ks)
      .def("validate", &ControllerGains::validate, "Raises ValueError naming the first bad gain.")
      .def_readwrite("k", &ControllerGains::k, "K = diag(k_x, k_y, k_z, k_psi).")
      .def_readwrite("ks", &ControllerGains::ks, "K_s = diag(k_sx, k_sy, k_sz, k_spsi).")
      .def("__repr__", [](const ControllerGains& g) {
        return "ControllerGains(k=" + vec_str(g.k) + ", ks=" + vec_str(g.ks) + ")";
      });

  py::class_<ControllerConfig> controller_cls(m, "ControllerConfig", "Configuration of PathFollowingController.");
  quadpath::bindings::def_field_pickle(controller_cls);
  controller_cls
      .def(py::init([](const ControllerGains& gains, const SpeedProfileParams& profile, YawMode yaw_mode,
                       double fixed_yaw, double window_back, double window_forward, double reacquire_distance,
                       double stop_deceleration, double end_tolerance, double stop_tolerance, double stall_timeout,
                       double stall_distance) {
             return ControllerConfig{gains,          profile,        yaw_mode,          fixed_yaw,
                                     window_back,    window_forward, reacquire_distance, stop_deceleration,
                                     end_tolerance,  stop_tolerance, stall_timeout,      stall_distance};
           }),
           "gains"_a = dc.gains, "profile"_a = dc.profile, "yaw_mode"_a = dc.yaw_mode, "fixed_yaw"_a = dc.fixed_yaw,
           "window_back"_a = dc.window_back, "window_forward"_a = dc.window_forward,
           "reacquire_distance"_a = dc.reacquire_distance, "stop_deceleration"_a = dc.stop_deceleration,
           "end_tolerance"_a = dc.end_tolerance, "stop_tolerance"_a = dc.stop_tolerance,
           "stall_timeout"_a = dc.stall_timeout,
           "stall_distance"_a = dc.stall_distance)
      .def_readwrite("gains", &ControllerConfig::gains)
      .def_readwrite("profile", &ControllerConfig::profile)
      .def_readwrite("yaw_mode", &ControllerConfig::yaw_mode)
      .def_readwrite("fixed_yaw", &ControllerConfig::fixed_yaw, "[rad]")
      .def_readwrite("window_back", &ControllerConfig::window_back, "[m]")
      .def_readwrite("window_forward", &ControllerConfig::window_forward, "[m]")
      .def_readwrite("reacquire_distance", &ControllerConfig::reacquire_distance, "[m]")
      .def_readwrite("stop_deceleration", &ControllerConfig::stop_deceleration, "[m/s^2]; 0 disables")
      .def_readwrite("end_tolerance", &ControllerConfig::end_tolerance, "[m]")
      .def_readwrite("stop_tolerance", &ControllerConfig::stop_tolerance, "Progress this close to a stop reaches it [m]")
      .def_readwrite("stall_timeout", &ControllerConfig::stall_timeout, "No progress this long -> Stalled [s]; 0 disables")
      .def_readwrite("stall_distance", &ControllerConfig::stall_distance, "Progress that is not a stall [m]")
      .def("validate", &ControllerConfig::validate, "Raises ValueError naming the first bad field.")
      .def("validate_for", &ControllerConfig::validate_for, "path"_a, "validate() plus the checks against a path.")
      .def("__repr__", [](const ControllerConfig& c) {
        return "ControllerConfig(gains=ControllerGains(k=" + vec_str(c.gains.k) + ", ks=" + vec_str(c.gains.ks) +
               "), vmax=" + fmt(c.profile.vmax) + ", mode=" +
               (c.profile.mode == SpeedMode::Constant ? "Constant"
                : c.profile.mode == SpeedMode::Curvature ? "Curvature" : "Table") + ")";
      });

  py::class_<ControllerOutput>(m, "ControllerOutput", "Command and diagnostics of one update.")
      .def(py::init<>())
      .def_readonly("command_body", &ControllerOutput::command_body, "u_c = [v_axc, v_ayc, v_azc, w_azc], eq. (2).")
      .def_readonly("error", &ControllerOutput::error, "x~ = x_r - x, yaw wrapped [m, rad].")
      .def_readonly("reference", &ControllerOutput::reference, "x_r [m, rad].")
      .def_readonly("desired_velocity", &ControllerOutput::desired_velocity, "v_d of eq. (3) [m/s].")
      .def_readonly("desired_speed", &ControllerOutput::desired_speed, "V_d [m/s].")
      .def_readonly("progress", &ControllerOutput::progress, "Arc length of x_r [m].")
      .def_readonly("stall_time", &ControllerOutput::stall_time, "Time since the progress last advanced [s].")
      .def_readonly("distance", &ControllerOutput::distance, "Distance to x_r [m].")
      .def_readonly("theta_r", &ControllerOutput::theta_r)
      .def_readonly("phi_r", &ControllerOutput::phi_r)
      .def_readonly("index", &ControllerOutput::index)
      .def_readonly("reacquired", &ControllerOutput::reacquired)
      .def_readonly("status", &ControllerOutput::status)
      .def("__repr__", [](const ControllerOutput& o) {
        return std::string("ControllerOutput(status=") + status_name(o.status) + ", command_body=" +
               vec_str(o.command_body) + ", desired_speed=" + fmt(o.desired_speed) + ", progress=" + fmt(o.progress) +
               ", distance=" + fmt(o.distance) + ")";
      });

  py::class_<PathFollowingController>(m, "PathFollowingController",
                                      "Kinematic path-following controller, eqs. (2)-(3).")
      .def(py::init<Path, const ControllerConfig&>(), "path"_a, "config"_a = ControllerConfig{})
      .def(
          "update",
          [](PathFollowingController& c, const Vector4d& state, std::optional<double> time) {
            ControllerOutput out;
            (void)(time ? c.update(state, *time, out) : c.update(state, out));
            return out;
          },
          "state"_a, "time"_a = py::none(),
          "One step for x = [x, y, z, psi] [m, rad] at `time` [s] (any clock of yours; without it, no stall\n"
          "check: never Status.Stalled); returns a ControllerOutput.")
      .def("reset", &PathFollowingController::reset, "Forget the progress.")
      .def_property_readonly("path", &PathFollowingController::path, py::return_value_policy::reference_internal)
      .def_property_readonly("profile", &PathFollowingController::profile, py::return_value_policy::reference_internal)
      .def_property_readonly("config", &PathFollowingController::config)
      .def_property_readonly("progress", &PathFollowingController::progress, "Last progress [m].")
      .def("__repr__", [](const PathFollowingController& c) {
        return "PathFollowingController(path=Path(size=" + std::to_string(c.path().size()) + ", length=" +
               fmt(c.path().length()) + " m), vmax=" + fmt(c.config().profile.vmax) + " m/s)";
      });

  m.def(
      "simulate_kinematic",
      [](PathFollowingController& c, const Vector4d& x0, double dt, int steps) {
        RowMatrixX4 poses, errors, commands;
        Eigen::VectorXd vd, progress;
        Eigen::VectorXi status;
        {
          py::gil_scoped_release release;
          simulate_kinematic(c, x0, dt, steps, poses, errors, commands, vd, status, &progress);
        }
        py::dict d;
        d["time"] = Eigen::VectorXd(Eigen::VectorXd::LinSpaced(steps + 1, 0.0, steps * dt));
        d["pose"] = poses;
        d["error"] = errors;
        d["command"] = commands;
        d["desired_speed"] = vd;
        d["status"] = status;
        d["progress"] = progress;
        return d;
      },
      "controller"_a, "x0"_a, "dt"_a, "steps"_a,
      "Flies the controller against eq. (1) with perfect velocity tracking (Theorem 1). Returns a dict of arrays:\n"
      "time (steps+1), pose (steps+1, 4), error, command (steps, 4), desired_speed, status, progress (steps).");
}
