// 02 - Compare speed profiles and their energy: the paper's Table II in the C++ simulator. The ellipse is flown
// for 80 s at a constant 1.5 m/s and with the curvature profile of eq. (22) (V_max = 2 m/s, k_sc = 2, k_c = 0.8),
// against the paper's set-up (simulation_setup("paper"): the AR.Drone as its authors identified it, 30 Hz over
// a delayed link, dead-reckoned navdata, the LiPo model). Exits non-zero unless eq. (22) covers more distance.
#include <quadpath/core/path_spec.hpp>
#include <quadpath/sim/simulation_setup.hpp>
#include <quadpath/sim/simulator.hpp>

#include <cstdio>

namespace {

quadpath::FlightMetrics fly(const quadpath::SpeedProfileParams& profile) {
  using namespace quadpath;
  SimulationSetup setup = simulation_setup("paper");
  setup.simulation.duration = 80.0;  // Table II
  ControllerConfig config;
  config.profile = profile;
  PathFollowingController controller(make_path("ellipse"), config);
  SimulatedVehicle vehicle(setup.vehicle);
  return simulate(controller, vehicle, setup.simulation).metrics;  // the loop allocates nothing
}

}  // namespace

int main() {
  using namespace quadpath;
  SpeedProfileParams constant;
  constant.mode = SpeedMode::Constant;
  constant.vmax = 1.5;
  const SpeedProfileParams eq22;  // the struct's defaults are the paper's: V_max 2, k_sc 2, k_c 0.8
  const FlightMetrics c = fly(constant);
  const FlightMetrics p = fly(eq22);
  std::printf("02_profiles_and_energy: ellipse, 80 s, the paper's set-up\n");
  std::printf("  %-24s %8s %8s %10s %9s\n", "profile", "RMSE m", "TD m", "energy %", "Wh");
  std::printf("  %-24s %8.3f %8.1f %10.2f %9.2f\n", "constant 1.5 m/s", c.rmse, c.distance, 100.0 * c.consumed_soc,
              c.consumed_energy);
  std::printf("  %-24s %8.3f %8.1f %10.2f %9.2f\n", "eq. (22), V_max 2 m/s", p.rmse, p.distance, 100.0 * p.consumed_soc,
              p.consumed_energy);
  return p.distance > c.distance ? 0 : 1;
}
