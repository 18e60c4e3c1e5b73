#include "quadpath/energy/energy_profile.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/validation.hpp"

namespace quadpath {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
/// Knots of the normal acceleration in the cost table (linear interpolation between them).
constexpr int kNormalKnots = 16;
/// Knots of the climb angle in the cost table of a 3-D path.
constexpr int kClimbKnots = 9;
/// Largest level step a decision byte holds.
constexpr int kMaxStep = 127;
/// A closed path's seam level is settled over this many distances from rest to V_max on each side...
constexpr double kWarmUp = 20.0;
/// ... and at least this far [m].
constexpr double kWarmUpMin = 20.0;
/// Relative slack of the floating-point comparisons with the bounds.
constexpr double kSlack = 1e-9;

/// The path's geometry per point and per segment, and the models, shared by the optimiser and the evaluation.
struct Problem {
  const Path& path;
  const VehicleParams& vehicle;
  const EnergyProfileParams& params;
  PowerModel power;
  BatteryParams battery;
  int n{0};
  int segments{0};
  std::vector<double> h;      // segment length [m]
  std::vector<double> kseg;   // mean |Gamma| of the segment's ends [1/m]
  std::vector<double> climb;  // climb angle of the segment [rad]
  double tilt_limit{0.0};
  double lateral_limit{0.0};
  double e_oc{0.0};  // pack OCV at initial_soc [V] (for the reported battery energy)

  Problem(const Path& p, const VehicleParams& v, const PowerParams& pw, const BatteryParams& b,
          const EnergyProfileParams& prm)
      : path(p), vehicle(v), params(prm), power(pw), battery(b) {
    v.validate();
    b.validate();
    prm.validate();
    n = p.size();
    segments = p.segments();
    h.resize(static_cast<std::size_t>(segments));
    kseg.resize(h.size());
    climb.resize(h.size());
    const Eigen::VectorXd& gamma = p.curvature();
    for (int i = 0; i < segments; ++i) {
      const int j = (i + 1) % n;
      const Vector3d d = p.points().col(j) - p.points().col(i);
      // The path's own arc length (its segments are spacing() long but where a stop splits one).
      const double len = (i + 1 < n ? p.arc_length()[j] : p.length()) - p.arc_length()[i];
      h[static_cast<std::size_t>(i)] = len;
      kseg[static_cast<std::size_t>(i)] = 0.5 * (std::abs(gamma[i]) + std::abs(gamma[j]));
      const double chord = d.norm();
      climb[static_cast<std::size_t>(i)] = chord > 0.0 ? std::asin(std::clamp(d.z() / chord, -1.0, 1.0)) : 0.0;
    }
    tilt_limit = prm.tilt_fraction * v.max_tilt;
    lateral_limit = std::min(prm.max_lateral_acceleration, v.gravity * std::tan(tilt_limit));
    e_oc = b.series_cells * cell_open_circuit_voltage(b, prm.initial_soc);
  }

  /// Power the cost counts for an electrical power p [W]: E I (Battery) or p (Electrical); inf if undeliverable.
  [[nodiscard]] double cost_power(double p) const noexcept {
    if (params.cost == EnergyCost::Electrical) return p;
    const SteadyDraw d = steady_draw(battery, params.initial_soc, p);
    return std::isfinite(d.chemical_power) ? d.chemical_power : kInf;
  }

  /// Time of a segment of length len between speeds vi, vj at constant acceleration; rest to rest: up and down at
  /// max_acceleration [s]. Also the mean speed len / time.
  void segment_time(double vi, double vj, double len, double& time, double& vbar) const noexcept {
    vbar = 0.5 * (vi + vj);
    if (vbar > 0.0) {
      time = len / vbar;
    } else {
      time = 2.0 * std::sqrt(len / params.max_acceleration);
      vbar = len / time;
    }
  }

  /// Largest normal acceleration the tilt limit leaves at mean speed vbar, tangential acceleration at and climb
  /// [m/s^2]; < 0 when even a_n = 0 tilts too much.
  [[nodiscard]] double tilt_normal_limit(double vbar, double at, double c) const noexcept {
    const double m = vehicle.mass;
    const double fx = m * at * std::cos(c) + horizontal_drag(vehicle, vbar * std::cos(c));
    const double fz = m * (at * std::sin(c) + vehicle.gravity);
    if (!(fz > 0.0)) return -1.0;
    const double room = std::pow(fz * std::tan(tilt_limit), 2) - fx * fx;
    return room < 0.0 ? -1.0 : std::sqrt(room) / m;
  }

  /// The point segment i ends at (i + 1, wrapping on a closed path).
  [[nodiscard]] int to_point(int i) const noexcept { return (i + 1) % n; }
};

/// The caps on b per point: V_max, the speed limits, a_lat / kappa, the steady tilt (a_t = 0), stops and ends.
std::vector<double> point_caps(const Problem& pb) {
  const Path& path = pb.path;
  const EnergyProfileParams& prm = pb.params;
  const Eigen::VectorXd& gamma = path.curvature();
  std::vector<double> cap(static_cast<std::size_t>(pb.n), prm.vmax * prm.vmax);
  for (int i = 0; i < pb.n; ++i) {
    double& c = cap[static_cast<std::size_t>(i)];
    if (path.has_speed_limit()) c = std::min(c, path.speed_limit()[i] * path.speed_limit()[i]);
    const double k = std::abs(gamma[i]);
    if (k > 0.0) c = std::min(c, pb.lateral_limit / k);
    const int seg = std::min(i, pb.segments - 1);
    const double cl = pb.climb[static_cast<std::size_t>(seg)];
    auto tilt_ok = [&](double b) { return pb.tilt_normal_limit(std::sqrt(b), 0.0, cl) >= b * k * (1.0 - kSlack); };
    if (!tilt_ok(c)) {
      double lo = 0.0, hi = c;  // tilt_ok(0): hover needs no tilt (drag 0)
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (tilt_ok(mid) ? lo : hi) = mid;
      }
      c = lo;
    }
  }
  for (int s : path.stops()) cap[static_cast<std::size_t>(s)] = 0.0;
  if (!path.closed()) {
    cap.front() = std::min(cap.front(), prm.start_speed * prm.start_speed);
    cap.back() = std::min(cap.back(), prm.end_speed * prm.end_speed);
  }
  return cap;
}

/// The time-optimal envelope: the caps with acceleration ramps forward and backward (two laps on a closed path).
std::vector<double> envelope(const Problem& pb, std::vector<double> b) {
  const double a2 = 2.0 * pb.params.max_acceleration;
  const int laps = pb.path.closed() ? 2 : 1;
  const int segs = pb.segments;
  for (int k = 0; k < laps * segs; ++k) {
    const int i = k % segs, j = pb.to_point(i);
    b[static_cast<std::size_t>(j)] =
        std::min(b[static_cast<std::size_t>(j)], b[static_cast<std::size_t>(i)] + a2 * pb.h[static_cast<std::size_t>(i)]);
  }
  for (int k = laps * segs - 1; k >= 0; --k) {
    const int i = k % segs, j = pb.to_point(i);
    b[static_cast<std::size_t>(i)] =
        std::min(b[static_cast<std::size_t>(i)], b[static_cast<std::size_t>(j)] + a2 * pb.h[static_cast<std::size_t>(i)]);
  }
  return b;
}

/// Exact evaluation of per-point speeds.
EnergyProfile evaluate(const Problem& pb, const Eigen::VectorXd& speed) {
  EnergyProfile out;
  const int segs = pb.segments;
  out.s = pb.path.arc_length();
  out.speed = speed;
  out.power.resize(segs);
  out.tilt.resize(segs);
  out.acceleration.resize(segs);
  out.lateral_acceleration.resize(segs);
  double chem = 0.0, elec = 0.0, charge = 0.0, cost = 0.0;
  for (int i = 0; i < segs; ++i) {
    const std::size_t u = static_cast<std::size_t>(i);
    const double vi = speed[i], vj = speed[pb.to_point(i)], len = pb.h[u];
    double t = 0.0, vbar = 0.0;
    pb.segment_time(vi, vj, len, t, vbar);
    const double at = (vj * vj - vi * vi) / (2.0 * len);
    const double an = vbar * vbar * pb.kseg[u];
    const PathFlightTrim trim = path_flight_trim(pb.vehicle, vbar, at, an, pb.climb[u]);
    const double p = pb.power.evaluate(trim.thrust, trim.axial_airspeed, trim.edgewise_airspeed).electrical;
    const SteadyDraw d = steady_draw(pb.battery, pb.params.initial_soc, p);
    out.power[i] = p;
    out.tilt[i] = trim.tilt;
    out.acceleration[i] = at;
    out.lateral_acceleration[i] = an;
    out.time += t;
    elec += p * t;
    chem += d.chemical_power * t;
    charge += d.current * t;
    cost += (pb.params.cost == EnergyCost::Electrical ? p : d.chemical_power) * t + pb.params.time_weight * t;
  }
  out.length = pb.path.length();
  out.closed_path = pb.path.closed();
  if (!pb.path.closed()) out.length = pb.path.arc_length()[pb.n - 1];
  out.electrical_energy = elec / 3600.0;
  out.battery_energy = chem / 3600.0;
  out.charge = charge / 3.6;
  out.cost = cost;
  out.lateral_limit = pb.lateral_limit;
  out.tilt_limit = pb.tilt_limit;
  return out;
}

/// The b grid of the dynamic programme.
struct Grid {
  double db{0.0};  // level step [m^2/s^2]
  int levels{0};   // M: levels 0..M-1, b_l = l db
  int step{0};     // K: most levels a nominal segment moves
};

Grid make_grid(const Problem& pb) {
  const EnergyProfileParams& prm = pb.params;
  const double top = prm.vmax * prm.vmax;
  const double reach = 2.0 * prm.max_acceleration * pb.path.spacing();  // b change over one spacing at a_max
  Grid g;
  g.db = std::min(reach / prm.levels_per_step, top / (prm.min_levels - 1));
  g.db = std::max(g.db, reach / kMaxStep);
  g.step = std::max(1, static_cast<int>(std::floor(reach / g.db + kSlack)));
  g.levels = static_cast<int>(std::floor(top / g.db + kSlack)) + 1;
  return g;
}

/// Transition costs of nominal segments, tabulated per (level, step) over the normal acceleration and climb knots:
/// per knot the value and the slope to the next, and per (level, step, climb knot) the largest mean |Gamma| the
/// lateral and tilt bounds allow.
class CostTable {
 public:
  CostTable(const Problem& pb, const Grid& g) : g_(g) {
    const auto [lo, hi] = std::minmax_element(pb.climb.begin(), pb.climb.end());
    climb_lo_ = *lo;
    climb_hi_ = *hi;
    climbs_ = climb_hi_ - climb_lo_ > 1e-9 ? kClimbKnots : 1;
    const double normal_top = std::min(pb.params.max_lateral_acceleration,
                                       (pb.vehicle.gravity + pb.params.max_acceleration) * std::tan(pb.tilt_limit));
    dq_ = normal_top / (kNormalKnots - 1);
    width_ = 2 * g.step + 1;
    const std::size_t pairs = static_cast<std::size_t>(g.levels) * static_cast<std::size_t>(width_);
    const std::size_t cells = pairs * static_cast<std::size_t>(climbs_);
    heads_.assign(cells, Head{-1.0, 0.0, kInf});
    knots_.assign(cells * 2 * kNormalKnots, kInf);
    const double len = pb.path.spacing();
    double value[kNormalKnots];
    for (int l = 0; l < g.levels; ++l) {
      for (int d = -g.step; d <= g.step; ++d) {
        const int to = l + d;
        if (to < 0 || to >= g.levels) continue;
        const double vi = std::sqrt(l * g.db), vj = std::sqrt(to * g.db);
        double t = 0.0, vbar = 0.0;
        pb.segment_time(vi, vj, len, t, vbar);
        const double at = d * g.db / (2.0 * len);
        const std::size_t pair = index(l, d);
        for (int c = 0; c < climbs_; ++c) {
          const double cl = climb_at(c);
          const std::size_t cell = pair * static_cast<std::size_t>(climbs_) + static_cast<std::size_t>(c);
          const double room = std::min({pb.tilt_normal_limit(vbar, at, cl), pb.lateral_limit, normal_top});
          Head& head = heads_[cell];
          head.kappa_max = room < 0.0 ? -1.0 : room * (1.0 + kSlack) / (vbar * vbar);
          head.vbar2 = vbar * vbar;
          for (int q = 0; q < kNormalKnots; ++q) {
            const double cp = pb.cost_power(pb.power.path_flight_power(pb.vehicle, vbar, at, q * dq_, cl));
            value[q] = std::isfinite(cp) ? (cp + pb.params.time_weight) * t : kInf;
          }
          head.straight = value[0];
          double* k = &knots_[cell * 2 * kNormalKnots];
          for (int q = 0; q < kNormalKnots; ++q) {
            k[2 * q] = value[q];
            k[2 * q + 1] = q + 1 < kNormalKnots ? value[q + 1] - value[q] : 0.0;
          }
        }
      }
    }
  }

  /// Cost of the nominal transition from level l by d levels on a segment of mean |Gamma| kappa (kappa_per_knot =
  /// kappa / knot step) and climb knot position (c0, wc); inf when a bound is violated.
  [[nodiscard]] double cost(int l, int d, double kappa, double kappa_per_knot, int c0, double wc) const noexcept {
    const std::size_t cell = index(l, d) * static_cast<std::size_t>(climbs_) + static_cast<std::size_t>(c0);
    const Head& head = heads_[cell];
    if (kappa > head.kappa_max) return kInf;
    if (climbs_ == 1) {
      if (kappa == 0.0) return head.straight;
      const double* k = &knots_[cell * 2 * kNormalKnots];
      const double x = head.vbar2 * kappa_per_knot;
      const int q = std::min(static_cast<int>(x), kNormalKnots - 2);
      return k[2 * q] + (x - q) * k[2 * q + 1];
    }
    const Head& up_head = heads_[cell + 1];
    if (kappa > up_head.kappa_max) return kInf;
    const double* k = &knots_[cell * 2 * kNormalKnots];
    const double* up = k + 2 * kNormalKnots;
    const double x = head.vbar2 * kappa_per_knot;  // the mean speed does not depend on the climb knot
    const int q = std::min(static_cast<int>(x), kNormalKnots - 2);
    const double w = x - q;
    const double lo = k[2 * q] + w * k[2 * q + 1];
    const double hi = up[2 * q] + w * up[2 * q + 1];
    return lo + wc * (hi - lo);
  }

  /// The step of the normal-acceleration knots [m/s^2].
  [[nodiscard]] double knot_step() const noexcept { return dq_; }

  /// Knot position of a climb angle: lower knot and weight.
  void climb_knot(double cl, int& c0, double& wc) const noexcept {
    if (climbs_ == 1) {
      c0 = 0;
      wc = 0.0;
      return;
    }
    const double x = (cl - climb_lo_) / (climb_hi_ - climb_lo_) * (climbs_ - 1);
    c0 = std::clamp(static_cast<int>(x), 0, climbs_ - 2);
    wc = std::clamp(x - c0, 0.0, 1.0);
  }

 private:
  [[nodiscard]] std::size_t index(int l, int d) const noexcept {
    return static_cast<std::size_t>(l) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(d + g_.step);
  }
  [[nodiscard]] double climb_at(int c) const noexcept {
    return climbs_ == 1 ? climb_lo_ : climb_lo_ + (climb_hi_ - climb_lo_) * c / (climbs_ - 1);
  }

  const Grid& g_;
  int climbs_{1};
  int width_{1};
  double climb_lo_{0.0}, climb_hi_{0.0};
  double dq_{1.0};
  // Per (level, step, climb knot): what every transition reads, kept small and contiguous ...
  struct Head {
    double kappa_max;  // largest mean |Gamma| the lateral and tilt bounds allow (< 0: none)
    double vbar2;      // mean speed squared [m^2/s^2]
    double straight;   // the cost at zero normal acceleration [J]
  };
  std::vector<Head> heads_;
  // ... and (value, slope) of each normal-acceleration knot, read on curved segments only.
  std::vector<double> knots_;
};

/// Exact cost of a transition on a segment that is not of nominal length (a stop splits one).
double exact_cost(const Problem& pb, const Grid& g, int seg, int l, int to) {
  const std::size_t u = static_cast<std::size_t>(seg);
  const double len = pb.h[u];
  const double vi = std::sqrt(l * g.db), vj = std::sqrt(to * g.db);
  double t = 0.0, vbar = 0.0;
  pb.segment_time(vi, vj, len, t, vbar);
  const double at = (to - l) * g.db / (2.0 * len);
  const double an = vbar * vbar * pb.kseg[u];
  if (an > pb.lateral_limit * (1.0 + kSlack)) return kInf;
  if (an > pb.tilt_normal_limit(vbar, at, pb.climb[u]) * (1.0 + kSlack) + 1e-12) return kInf;
  const double cp = pb.cost_power(pb.power.path_flight_power(pb.vehicle, vbar, at, an, pb.climb[u]));
  return std::isfinite(cp) ? (cp + pb.params.time_weight) * t : kInf;
}

/// The dynamic programme over `count` segments starting at path point `first` (wrapping), from level `start`
/// (-1: any level allowed there) to level `end` (-1: the cheapest). Returns the level at each of the count + 1
/// points; throws when no sequence satisfies the bounds.
std::vector<int> solve(const Problem& pb, const Grid& g, const CostTable& table, const std::vector<int>& cap,
                       int first, int count, int start, int end) {
  const int m = g.levels;
  const int n = pb.n;
  std::vector<double> cost(static_cast<std::size_t>(m), kInf), next(static_cast<std::size_t>(m), kInf);
  std::vector<std::int8_t> choice(static_cast<std::size_t>(count) * static_cast<std::size_t>(m), 0);
  const int cap0 = cap[static_cast<std::size_t>(first % n)];
  if (start >= 0) {
    cost[static_cast<std::size_t>(std::min(start, cap0))] = 0.0;
  } else {
    for (int l = 0; l <= cap0; ++l) cost[static_cast<std::size_t>(l)] = 0.0;
  }
  const double nominal = pb.path.spacing();
  const double reach = 2.0 * pb.params.max_acceleration;
  int cap_from = cap0;
  for (int k = 0; k < count; ++k) {
    const int seg = (first + k) % pb.segments;
    const int to_point = pb.to_point(seg);
    const std::size_t u = static_cast<std::size_t>(seg);
    int cap_to = cap[static_cast<std::size_t>(to_point)];
    int lo = 0;
    if (k == count - 1 && end >= 0) lo = cap_to = std::min(end, cap_to);
    const bool is_nominal = std::abs(pb.h[u] - nominal) <= 1e-6 * nominal;
    const int step = is_nominal ? g.step : std::min(g.step, static_cast<int>(std::floor(reach * pb.h[u] / g.db + kSlack)));
    int c0 = 0;
    double wc = 0.0;
    table.climb_knot(pb.climb[u], c0, wc);
    const double kappa = pb.kseg[u];
    const double kappa_per_knot = kappa / table.knot_step();
    std::fill(next.begin(), next.end(), kInf);
    std::int8_t* dec = &choice[static_cast<std::size_t>(k) * static_cast<std::size_t>(m)];
    if (is_nominal) {
      // Push from each reachable level: the steps d of one level are contiguous in the cost table.
      for (int from = 0; from <= cap_from; ++from) {
        const double c0st = cost[static_cast<std::size_t>(from)];
        if (!(c0st < kInf)) continue;
        const int d_lo = std::max(-step, lo - from), d_hi = std::min(step, cap_to - from);
        for (int d = d_lo; d <= d_hi; ++d) {
          const double total = c0st + table.cost(from, d, kappa, kappa_per_knot, c0, wc);
          double& slot = next[static_cast<std::size_t>(from + d)];
          if (total < slot) {
            slot = total;
            dec[from + d] = static_cast<std::int8_t>(d);
          }
        }
      }
    } else {
      for (int l = lo; l <= cap_to; ++l) {
        double best = kInf;
        int best_d = 0;
        const int d_lo = std::max(-step, l - cap_from), d_hi = std::min(step, l);
        for (int d = d_lo; d <= d_hi; ++d) {
          const int from = l - d;
          const double c0st = cost[static_cast<std::size_t>(from)];
          if (!(c0st < best)) continue;  // costs are positive: no cheaper through here (skips unreachable levels)
          const double c = exact_cost(pb, g, seg, from, l);
          if (c0st + c < best) {
            best = c0st + c;
            best_d = d;
          }
        }
        // A segment too short for one level (a stop split it) may join rest to rest, flown up and down at a_max.
        if (step == 0 && l == 0 && !(best < kInf) && cost[0] < kInf) {
          best = cost[0] + exact_cost(pb, g, seg, 0, 0);
          best_d = 0;
        }
        next[static_cast<std::size_t>(l)] = best;
        dec[l] = static_cast<std::int8_t>(best_d);
      }
    }
    cost.swap(next);
    cap_from = cap_to;
  }
  int l = -1;
  double best = kInf;
  for (int j = 0; j < m; ++j) {
    if (cost[static_cast<std::size_t>(j)] < best) {
      best = cost[static_cast<std::size_t>(j)];
      l = j;
    }
  }
  if (l < 0) {
    throw std::invalid_argument(
        "optimal_speed_profile: no speed profile satisfies the bounds (max_acceleration, tilt limit, lateral "
        "acceleration, speed limits) on this path");
  }
  std::vector<int> levels(static_cast<std::size_t>(count) + 1);
  levels[static_cast<std::size_t>(count)] = l;
  for (int k = count - 1; k >= 0; --k) {
    l -= choice[static_cast<std::size_t>(k) * static_cast<std::size_t>(m) + static_cast<std::size_t>(l)];
    levels[static_cast<std::size_t>(k)] = l;
  }
  return levels;
}

}  // namespace

void EnergyProfileParams::validate() const {
  using namespace detail;
  const char* o = "EnergyProfileParams";
  require_positive(o, "vmax", vmax, " [m/s]");
  require_positive(o, "max_acceleration", max_acceleration, " [m/s^2]");
  require_positive_or_inf(o, "max_lateral_acceleration", max_lateral_acceleration, " [m/s^2]");
  require(std::isfinite(tilt_fraction) && tilt_fraction > 0.0 && tilt_fraction <= 1.0, o, "tilt_fraction", "in (0, 1]",
          tilt_fraction);
  require_non_negative(o, "time_weight", time_weight, " [W]");
  if (cost != EnergyCost::Battery && cost != EnergyCost::Electrical) {
    invalid_field(o, "cost", "Battery or Electrical", static_cast<double>(static_cast<int>(cost)));
  }
  require_non_negative(o, "start_speed", start_speed, " [m/s]");
  require_non_negative(o, "end_speed", end_speed, " [m/s]");
  require_in(o, "initial_soc", initial_soc, 0.0, 1.0);
  require_at_least(o, "levels_per_step", levels_per_step, 1);
  require(levels_per_step <= kMaxStep, o, "levels_per_step", "<= 127", levels_per_step);
  require_at_least(o, "min_levels", min_levels, 2);
  require(min_levels <= 100000, o, "min_levels", "<= 100000", min_levels);
  require(max_decisions > 0, o, "max_decisions", "> 0", static_cast<double>(max_decisions));
}

SpeedProfileParams EnergyProfile::table(double min_speed) const {
  if (!(min_speed > 0.0) || !std::isfinite(min_speed)) {
    detail::invalid_field("EnergyProfile.table", "min_speed", "finite and > 0 [m/s]", min_speed);
  }
  std::vector<double> ts(s.data(), s.data() + s.size());
  const Eigen::Index n = speed.size();
  std::vector<double> tv(static_cast<std::size_t>(n));
  // At a stop or an end the speed is 0, and the controller's own ramp (stop_deceleration) brings V_d there: the
  // table holds its neighbours' speed at such a point so that the ramp, not a crawl at min_speed, governs.
  for (Eigen::Index i = 0; i < n; ++i) {
    double v = speed[i];
    if (v < min_speed) {
      const Eigen::Index before = i > 0 ? i - 1 : (closed_path ? n - 1 : i);
      const Eigen::Index after = i + 1 < n ? i + 1 : (closed_path ? 0 : i);
      v = std::max(speed[before], speed[after]);
    }
    tv[static_cast<std::size_t>(i)] = std::max(v, min_speed);
  }
  return SpeedProfileParams::table(std::move(ts), std::move(tv));
}

EnergyProfile optimal_speed_profile(const Path& path, const VehicleParams& vehicle, const PowerParams& power,
                                    const BatteryParams& battery, const EnergyProfileParams& params) {
  const Problem pb(path, vehicle, power, battery, params);
  const Grid g = make_grid(pb);
  const long long laps = path.closed() ? 2 : 1;
  if (static_cast<long long>(pb.segments) * laps * g.levels > params.max_decisions) {
    throw std::invalid_argument("optimal_speed_profile: " + std::to_string(pb.segments) + " segments x " +
                                std::to_string(g.levels) + " levels of b exceed EnergyProfileParams.max_decisions (" +
                                std::to_string(params.max_decisions) +
                                "); raise it, or use a coarser spacing or fewer levels");
  }
  const std::vector<double> env = envelope(pb, point_caps(pb));
  std::vector<int> cap(env.size());
  for (std::size_t i = 0; i < env.size(); ++i) {
    cap[i] = std::min(g.levels - 1, static_cast<int>(std::floor(env[i] / g.db + kSlack)));
  }
  const CostTable table(pb, g);
  std::vector<int> levels;
  if (path.closed()) {
    // Periodic: a stretch with free ends centred on the seam settles the level there (far enough from both ends
    // for them not to matter: kWarmUp accelerations from rest to V_max, at least kWarmUpMin, at most a lap), then
    // one lap from that level back to it.
    const double warm_m = std::max(kWarmUpMin, kWarmUp * params.vmax * params.vmax / (2.0 * params.max_acceleration));
    const int warm = std::min(pb.segments, static_cast<int>(std::ceil(warm_m / path.spacing())));
    const std::vector<int> around = solve(pb, g, table, cap, pb.segments - warm, 2 * warm, -1, -1);
    const int seam = around[static_cast<std::size_t>(warm)];
    levels = solve(pb, g, table, cap, 0, pb.segments, seam, seam);
  } else {
    const int start = static_cast<int>(std::floor(params.start_speed * params.start_speed / g.db + kSlack));
    const int end = static_cast<int>(std::floor(params.end_speed * params.end_speed / g.db + kSlack));
    levels = solve(pb, g, table, cap, 0, pb.segments, start, end);
  }
  Eigen::VectorXd speed(pb.n);
  for (int i = 0; i < pb.n; ++i) speed[i] = std::sqrt(levels[static_cast<std::size_t>(i)] * g.db);
  EnergyProfile out = evaluate(pb, speed);
  out.envelope.resize(pb.n);
  for (int i = 0; i < pb.n; ++i) out.envelope[i] = std::sqrt(env[static_cast<std::size_t>(i)]);
  out.level_step = g.db;
  out.levels = g.levels;
  return out;
}

EnergyProfile time_optimal_speed_profile(const Path& path, const VehicleParams& vehicle, const PowerParams& power,
                                         const BatteryParams& battery, const EnergyProfileParams& params) {
  const Problem pb(path, vehicle, power, battery, params);
  const std::vector<double> env = envelope(pb, point_caps(pb));
  Eigen::VectorXd speed(pb.n);
  for (int i = 0; i < pb.n; ++i) speed[i] = std::sqrt(env[static_cast<std::size_t>(i)]);
  EnergyProfile out = evaluate(pb, speed);
  out.envelope = speed;
  return out;
}

EnergyProfile evaluate_speed_profile(const Path& path, const Eigen::VectorXd& speed, const VehicleParams& vehicle,
                                     const PowerParams& power, const BatteryParams& battery,
                                     const EnergyProfileParams& params) {
  const Problem pb(path, vehicle, power, battery, params);
  if (speed.size() != pb.n) {
    throw std::invalid_argument("evaluate_speed_profile: " + std::to_string(speed.size()) + " speeds for a path of " +
                                std::to_string(pb.n) + " points");
  }
  for (int i = 0; i < pb.n; ++i) {
    if (!std::isfinite(speed[i]) || speed[i] < 0.0) {
      detail::invalid_field("evaluate_speed_profile", "speed[" + std::to_string(i) + "]", "finite and >= 0 [m/s]",
                            speed[i]);
    }
  }
  EnergyProfile out = evaluate(pb, speed);
  const std::vector<double> env = envelope(pb, point_caps(pb));
  out.envelope.resize(pb.n);
  for (int i = 0; i < pb.n; ++i) out.envelope[i] = std::sqrt(env[static_cast<std::size_t>(i)]);
  return out;
}

}  // namespace quadpath
