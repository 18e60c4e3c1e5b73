// 04 - The energy-optimal speed profile (beyond the paper, Section VII's next step): on the paper's hyperellipse,
// with the paper's set-up's vehicle, power model and pack, the profile that minimises the battery energy under
// V_max, |dV/dt| <= a_max and the tilt limit, against eq. (22) (V_max = 2 m/s, k_sc = 2, k_c = 0.8) evaluated
// with the same models. Built against the installed library: find_package(quadpath), target quadpath::core.
// Exits non-zero unless the optimum keeps every bound and needs no more energy per metre than eq. (22).
#include <quadpath/energy/energy_profile.hpp>
#include <quadpath/core/path_spec.hpp>
#include <quadpath/sim/simulation_setup.hpp>
#include <quadpath/core/speed_profile.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace quadpath;
  const Path path = make_path("hyperellipse");
  const SimulatedVehicleConfig vcfg = simulation_setup("paper").vehicle;  // AR.Drone 2.0, its power model and pack
  EnergyProfileParams p;
  p.vmax = 2.0;               // [m/s], the paper's V_max
  p.max_acceleration = 1.0;   // [m/s^2]
  const EnergyProfile opt = optimal_speed_profile(path, vcfg.vehicle, vcfg.power, vcfg.battery, p);

  SpeedProfileParams eq22;  // eq. (22), the C++ defaults: V_max 2 m/s, k_sc 2, k_c 0.8
  const EnergyProfile ref =
      evaluate_speed_profile(path, SpeedProfile(path, eq22).table(), vcfg.vehicle, vcfg.power, vcfg.battery, p);

  bool bounds = opt.speed.maxCoeff() <= p.vmax + 1e-9;
  for (Eigen::Index i = 0; i < opt.tilt.size(); ++i) {
    bounds = bounds && opt.tilt[i] <= opt.tilt_limit + 1e-9 && std::fabs(opt.acceleration[i]) <= p.max_acceleration + 1e-9;
  }
  const double per_m_opt = opt.battery_energy / opt.length * 1000.0, per_m_ref = ref.battery_energy / ref.length * 1000.0;
  std::printf("04_energy_optimal_profile: one lap of the hyperellipse (%.1f m), the paper's vehicle and pack\n",
              opt.length);
  std::printf("  optimum : %6.1f s, %.4f Wh, %.3f mWh/m, speed %.2f-%.2f m/s, tilt <= %.3f rad (limit %.3f)\n",
              opt.time, opt.battery_energy, per_m_opt, opt.speed.minCoeff(), opt.speed.maxCoeff(), opt.tilt.maxCoeff(),
              opt.tilt_limit);
  std::printf("  eq. (22): %6.1f s, %.4f Wh, %.3f mWh/m\n", ref.time, ref.battery_energy, per_m_ref);
  std::printf("  the optimum saves %.1f %% of eq. (22)'s energy per metre; bounds kept: %s\n",
              100.0 * (1.0 - per_m_opt / per_m_ref), bounds ? "yes" : "NO");
  return bounds && per_m_opt <= per_m_ref * (1.0 + 1e-9) ? 0 : 1;
}
