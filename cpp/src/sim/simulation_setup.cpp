#include "quadpath/sim/simulation_setup.hpp"

#include <stdexcept>

namespace quadpath {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Labels: [S] sourced (models.md, the paper, cvdrone, tum_ardrone); [E] engineering estimate; [C] estimate the
// paper does not publish, chosen once for all four tables by calibration/calibrate_paper.py (which prints how).
SimulationSetup paper_setup() {
  SimulationSetup s;
  SimulatedVehicleConfig& v = s.vehicle;
  SimulationConfig& c = s.simulation;

  // The AR.Drone 2.0 as the paper's group identified it: Santana et al. ICUAS 2014 [S], models.md section 2.
  // Chosen over the rigid-body and tum_ardrone models because it is the same group's identification of the same
  // vehicle flown through the same SDK commands.
  v.vehicle = vehicle_preset("ardrone2_identified");
  // Tilt clamp 0.21 rad: the low end of the SDK defaults (0.21-0.25 rad, models.md section 2) for the paper's
  // indoor flights [E]; the same clamp in the adaptation's PID (Fig. 4), whose gains are the PidGains defaults [E].
  v.vehicle.max_tilt = 0.21;
  v.adaptation.max_tilt = v.vehicle.max_tilt;
  v.power = power_preset("ardrone2");  // hover ~55 W, models.md section 3 [E]
  v.battery = battery_preset("3s1050");  // the paper's 3S 1050 mAh pack [S], Thevenin model [E]
  // Usable capacity of the paper's aged packs (they had flown Table I before) [C].
  v.battery.capacity = 1.05 * 0.73;  // 766 mAh

  // The navdata the controller received (Section V), navdata.hpp: rate, latency and units [S]; errors [E].
  v.navdata.enabled = true;
  v.navdata.rate = 100.0;                                    // cvdrone: one packet per 10 ms loop [S]
  v.navdata.latency = 0.04;                                  // tum_ardrone delayXYZ [S]
  v.navdata.velocity_noise_std = 0.03;                       // optical-flow velocity noise per sample [E]
  v.navdata.velocity_bias_std = 0.01;                        // per-flight bias of v_ax, v_ay [E]
  v.navdata.velocity_scale_std = 0.02;                       // per-flight scale error (altitude-scaled flow) [E]
  v.navdata.yaw_noise_std = 0.1 * kPi / 180.0;               // 0.1 deg per sample [E]
  v.navdata.yaw_offset_std = 0.0;                            // yaw counted from take-off: no offset by definition
  v.navdata.yaw_drift_std = 0.5 * kPi / 180.0 / 60.0;        // 0.5 deg/min per flight [E]
  v.navdata.seed = 1;

  // The loop of Fig. 3: MATLAB on a PC over WiFi.
  c.controller_rate = 30.0;  // [E] the MATLAB loop (navdata 15-200 Hz, models.md section 2)
  // tum_ardrone assumes 100 ms from a command to its effect on the navdata (delayControl) and 40 ms of it for the
  // navdata's way back (delayXYZ): 60 ms for the command's way out [S]; rounded to whole controller periods.
  c.command_delay = 0.06;
  c.pose_feedback = PoseFeedback::DeadReckoned;  // Section V: fed back and measured on the dead-reckoned pose [S]
  c.start_offset = 2.375;                        // [C]
  c.error_check_after_reaching_path = true;      // "once the quadrotor reaches the path" (Section VI) [E]
  c.max_tracking_error = 0.75;                   // forced landing [E]: the paper gives no threshold
  c.hover_overhead = 17.5;                       // take-off, positioning, landing [C]
  return s;
}

// The Crazyflie 2.0 presets (vehicle.hpp, power.hpp, battery.hpp, each figure labelled there); the simulation
// settings are SimulationConfig's defaults.
SimulationSetup crazyflie2_setup(const std::string& vehicle) {
  SimulationSetup s;
  s.vehicle.vehicle = vehicle_preset(vehicle);
  s.vehicle.adaptation.max_tilt = s.vehicle.vehicle.max_tilt;
  s.vehicle.power = power_preset(vehicle);
  s.vehicle.battery = battery_preset(vehicle);
  return s;
}

}  // namespace

SimulationSetup simulation_setup(const std::string& name) {
  if (name == "default") return SimulationSetup{};
  if (name == "paper") return paper_setup();
  if (name == "crazyflie2" || name == "crazyflie2_decks") return crazyflie2_setup(name);
  throw std::invalid_argument("simulation setup: unknown name '" + name +
                              "' (known: default, paper, crazyflie2, crazyflie2_decks)");
}

}  // namespace quadpath
