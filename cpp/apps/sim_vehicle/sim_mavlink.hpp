#pragma once
/// quadpath-sim-vehicle --mavlink: the simulator's vehicle behind the autopilot side of MAVLink 2, PX4 style, to
/// test quadpath-mavlink (and MAVSDK) against without a real autopilot.
#include <string>
#include <vector>

#include "common/event_loop.hpp"
#include "quadpath/core/kinematics.hpp"
#include "quadpath/sim/simulator.hpp"

namespace quadpath::apps {

/// Settings of the simulated PX4-style autopilot.
struct SimMavlinkOptions {
  std::vector<std::string> urls;  ///< Its links (telemetry to every one; commands taken from any).
  double rate_hz{100.0};          ///< Tick: adaptation stage, ATTITUDE (PX4 onboard: 100 Hz) [Hz].
  double physics_rate_hz{1000.0};
  Vector4d start{0.0, 0.0, 0.0, 0.0};  ///< x, y, z [m], yaw [rad] (ENU); z > 0: airborne, armed, in Hold.
  double duration_s{0.0};
  int system_id{1};
  /// Offboard loss: no setpoint for this long in OFFBOARD -> Hold (PX4 COM_OF_LOSS_T, default 1.0 s) [s].
  double offboard_loss_timeout_s{1.0};
  std::string stats_json;
  bool quiet{false};
};

/// Runs it until a stop signal or the duration; returns the exit code (0, or 3 when a link cannot be opened).
int run_sim_mavlink(const SimMavlinkOptions& o, const SimulatedVehicleConfig& config, StopSignals& signals);

}  // namespace quadpath::apps
