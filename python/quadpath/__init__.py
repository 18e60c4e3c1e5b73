"""quadpath: energy-aware path following for multirotors (Gandolfo et al., IEEE TCST 2017).

The C++ core (``quadpath._core``) is re-exported here; pure-Python conveniences live beside it.
"""
from ._core import (  # noqa: F401
    __version__,
    ControllerConfig,
    ControllerGains,
    ControllerOutput,
    CornerKind,
    Path,
    PathCorner,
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
    corner_radius_for,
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

# ---- the battery estimator (issue 20): SOC and R0 from the voltage observed so far, the forecast to landing ----
from ._core import (  # noqa: F401,E402
    CRAZYFLIE_FIRMWARE_OCV_TABLE,
    BatteryEstimate,
    BatteryEstimator,
    BatteryEstimatorParams,
    BatteryForecast,
    EstimatorStatus,
    cell_open_circuit_voltage_slope,
    soc_from_open_circuit_voltage,
)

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
# ---- the paper's vehicle and measurement (issue 14): identified models, navdata, dead reckoning, set-ups ----
from ._core import (  # noqa: F401,E402
    DeadReckoning,
    IdentifiedModelParams,
    NavdataParams,
    NavdataSample,
    NavdataSensor,
    PoseFeedback,
    SimulationSetup,
    TumArdroneModelParams,
    VehicleModel,
    horizontal_drag,
    simulation_setup,
)
from .sim import FlightResult, battery_discharge, power_from_speed, simulate, sweep  # noqa: F401,E402
# ---- beyond the paper (issue 13): V_d(s) tables, the energy-optimal profile, the mission energy planner ----
from ._core import (  # noqa: F401,E402
    EnergyCost,
    EnergyProfile,
    EnergyProfileParams,
    PathFlightTrim,
    SteadyDraw,
    cell_open_circuit_voltage,
    evaluate_speed_profile,
    format_speed_table_csv,
    optimal_speed_profile,
    parse_speed_table_csv,
    path_flight_trim,
    steady_draw,
    time_optimal_speed_profile,
)
from . import energy  # noqa: F401,E402
from .energy import read_speed_table, speed_table, write_speed_table  # noqa: F401,E402
from .sim.planner import MissionPlan, plan  # noqa: F401,E402


def cmake_prefix() -> str:
    """The CMake prefix of the installed C++ library (headers, ``libquadpath_core.a``, ``quadpathConfig.cmake``)
    that a wheel carries: ``cmake -DCMAKE_PREFIX_PATH=$(python -c "import quadpath; print(quadpath.cmake_prefix())")``
    then ``find_package(quadpath)`` (docs/install.md). FileNotFoundError when this install has none (a source
    checkout: use ``cmake --install`` there)."""
    import os

    prefix = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cmake_prefix")
    if not os.path.isfile(os.path.join(prefix, "lib", "cmake", "quadpath", "quadpathConfig.cmake")):
        raise FileNotFoundError(f"{prefix}: no CMake package for quadpath in this install (a wheel has one; from a "
                                "source checkout, `cmake --install BUILD --prefix DIR --component devel`)")
    return prefix
