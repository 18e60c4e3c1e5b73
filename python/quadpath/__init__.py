"""quadpath: energy-aware path following for multirotors (Gandolfo et al., IEEE TCST 2017).

The C++ core (``quadpath._core``) is re-exported here; pure-Python conveniences live beside it.
"""
from ._core import (  # noqa: F401
    __version__,
    ControllerConfig,
    ControllerGains,
    ControllerOutput,
    Path,
    PathFollowingController,
    PathOptions,
    PathPoint,
    SpeedMode,
    SpeedProfile,
    SpeedProfileParams,
    Status,
    YawMode,
    body_to_world,
    closest_points,
    jacobian,
    jacobian_inverse,
    kinematic_step,
    path_curvature,
    simulate_kinematic,
    time_updates,
    ProgressTracker,
    speed_from_curvature,
    world_to_body,
    wrap_angle,
)
from . import paths  # noqa: F401
from .errors import QuadpathError  # noqa: F401

# ---- simulation (issue 3): vehicle, adaptation stage, power, battery, closed-loop simulator ----
from ._core import (  # noqa: F401,E402
    AttitudeCommand,
    Battery,
    BatteryParams,
    BatteryState,
    BatteryStatus,
    FlightMetrics,
    LevelFlightTrim,
    PidAdaptationParams,
    PidGains,
    PidVelocityAdaptation,
    PowerBreakdown,
    PowerModel,
    PowerParams,
    SimulatedVehicle,
    SimulatedVehicleConfig,
    SimulatedVehicleStatus,
    SimulationConfig,
    StopReason,
    Vehicle,
    VehicleParams,
    VehicleState,
    VehicleStatus,
    battery_from_spec,
    battery_preset,
    level_flight_trim,
    power_from_spec,
    power_preset,
    simulate_flight,
    spec_from_text,
    vehicle_from_spec,
    vehicle_preset,
)
from .sim import FlightResult, battery_discharge, power_from_speed, simulate  # noqa: F401,E402
