"""Type stubs of quadpath._core (the C++ core). Kept in step with bindings/ by tests/python/test_stubs.py."""
from typing import Any, Callable, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
NDArray = npt.NDArray[np.float64]

class SpeedMode:
    Constant: "SpeedMode"
    Curvature: "SpeedMode"
    def __int__(self) -> int: ...

class YawMode:
    PathTangent: "YawMode"
    Fixed: "YawMode"
    Waypoint: "YawMode"
    def __int__(self) -> int: ...

class Status:
    Tracking: "Status"
    EndReached: "Status"
    InvalidState: "Status"
    def __int__(self) -> int: ...

def jacobian(psi: float) -> NDArray: ...
def jacobian_inverse(psi: float) -> NDArray: ...
def body_to_world(velocity_body: ArrayLike, psi: float) -> NDArray: ...
def world_to_body(velocity_world: ArrayLike, psi: float) -> NDArray: ...
def wrap_angle(angle: ArrayLike) -> Any: ...
def kinematic_step(pose: ArrayLike, velocity_body: ArrayLike, dt: float) -> NDArray: ...

class PathOptions:
    spacing: float
    closed: bool
    def __init__(self, spacing: float = 0.05, closed: bool = False) -> None: ...

class PathPoint:
    point: NDArray
    tangent: NDArray
    s: float
    index: int
    fraction: float
    theta_r: float
    phi_r: float
    psi_r: float
    distance: float

class Path:
    def __init__(self, waypoints: ArrayLike, spacing: float = 0.05, closed: bool = False,
                 yaw: Optional[Sequence[float]] = None) -> None: ...
    @staticmethod
    def from_sampler(sampler: Callable[[float], ArrayLike], t0: float, t1: float, samples: int = 2000,
                     spacing: float = 0.05, closed: bool = False) -> "Path": ...
    def __len__(self) -> int: ...
    @property
    def size(self) -> int: ...
    @property
    def segments(self) -> int: ...
    @property
    def spacing(self) -> float: ...
    @property
    def length(self) -> float: ...
    @property
    def closed(self) -> bool: ...
    @property
    def has_yaw(self) -> bool: ...
    @property
    def points(self) -> NDArray: ...
    @property
    def yaw(self) -> NDArray: ...
    @property
    def curvature(self) -> NDArray: ...
    def closest_point(self, position: ArrayLike) -> PathPoint: ...
    def closest_point_in_window(self, position: ArrayLike, center: int, back: int,
                                forward: int) -> tuple[PathPoint, bool]: ...
    def point_at(self, s: float) -> PathPoint: ...

class ProgressTracker:
    def __init__(self, path: Path, window_back: float = 0.5, window_forward: float = 1.0,
                 reacquire_distance: float = 1.0) -> None: ...
    def locate(self, path: Path, position: ArrayLike) -> tuple[PathPoint, bool]: ...
    def reset(self) -> None: ...
    @property
    def last_index(self) -> int: ...

def path_curvature(points: ArrayLike, spacing: float, closed: bool = False) -> NDArray: ...
def closest_points(path: Path, positions: ArrayLike, sequential: bool = False, window_back: float = 0.5,
                   window_forward: float = 1.0, reacquire_distance: float = 1.0) -> dict[str, np.ndarray]: ...

class SpeedProfileParams:
    mode: SpeedMode
    vmax: float
    ksc: float
    kc: float
    lookahead_points: int
    def __init__(self, mode: SpeedMode = ..., vmax: float = 2.0, ksc: float = 2.0, kc: float = 0.8,
                 lookahead_points: int = 0) -> None: ...
    @staticmethod
    def constant(speed: float) -> "SpeedProfileParams": ...

class SpeedProfile:
    def __init__(self, path: Path, params: SpeedProfileParams) -> None: ...
    def at_index(self, i: int) -> float: ...
    def at(self, point: PathPoint) -> float: ...
    @property
    def min_speed(self) -> float: ...
    @property
    def max_speed(self) -> float: ...
    @property
    def params(self) -> SpeedProfileParams: ...
    @property
    def table(self) -> NDArray: ...

def speed_from_curvature(curvature: ArrayLike, vmax: float, ksc: float, kc: float) -> Any: ...

class ControllerGains:
    k: NDArray
    ks: NDArray
    def __init__(self, k: ArrayLike = ..., ks: ArrayLike = ...) -> None: ...

class ControllerConfig:
    gains: ControllerGains
    profile: SpeedProfileParams
    yaw_mode: YawMode
    fixed_yaw: float
    window_back: float
    window_forward: float
    reacquire_distance: float
    stop_deceleration: float
    end_tolerance: float
    def __init__(self, gains: ControllerGains = ..., profile: SpeedProfileParams = ...,
                 yaw_mode: YawMode = ..., fixed_yaw: float = 0.0, window_back: float = 0.5,
                 window_forward: float = 1.0, reacquire_distance: float = 1.0, stop_deceleration: float = 1.0,
                 end_tolerance: float = 0.05) -> None: ...

class ControllerOutput:
    command_body: NDArray
    error: NDArray
    reference: NDArray
    desired_velocity: NDArray
    desired_speed: float
    progress: float
    distance: float
    theta_r: float
    phi_r: float
    index: int
    reacquired: bool
    status: Status

class PathFollowingController:
    def __init__(self, path: Path, config: ControllerConfig = ...) -> None: ...
    def update(self, state: ArrayLike) -> ControllerOutput: ...
    def reset(self) -> None: ...
    @property
    def path(self) -> Path: ...
    @property
    def profile(self) -> SpeedProfile: ...
    @property
    def config(self) -> ControllerConfig: ...
    @property
    def progress(self) -> float: ...

def simulate_kinematic(controller: PathFollowingController, x0: ArrayLike, dt: float,
                       steps: int) -> dict[str, np.ndarray]: ...
def time_updates(controller: PathFollowingController, states: ArrayLike) -> NDArray: ...

# ---- simulation (issue 3): bindings/bind_sim.cpp ----

class AttitudeCommand:
    roll: float
    pitch: float
    vertical_speed: float
    yaw_rate: float
    def __init__(self, roll: float = 0.0, pitch: float = 0.0, vertical_speed: float = 0.0,
                 yaw_rate: float = 0.0) -> None: ...

class VehicleParams:
    mass: float
    gravity: float
    air_density: float
    rotor_drag: float
    body_drag_area: float
    max_thrust: float
    attitude_time_constant: float
    max_tilt: float
    max_tilt_rate: float
    vertical_time_constant: float
    max_vertical_speed: float
    yaw_time_constant: float
    max_yaw_rate: float
    wind_world: NDArray
    velocity_noise_std: float
    seed: int
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

def vehicle_preset(name: str) -> VehicleParams: ...

class VehicleState:
    time: float
    position_world: NDArray
    velocity_world: NDArray
    roll: float
    pitch: float
    yaw: float
    yaw_rate: float
    thrust: float
    thrust_direction_world: NDArray
    airspeed_world: NDArray
    thrust_saturated: bool
    on_ground: bool
    def __init__(self) -> None: ...

class VehicleStatus:
    Ok: "VehicleStatus"
    ThrustSaturated: "VehicleStatus"
    InvalidCommand: "VehicleStatus"
    def __int__(self) -> int: ...

class Vehicle:
    def __init__(self, params: VehicleParams = ..., initial: VehicleState = ...) -> None: ...
    def step(self, command: AttitudeCommand, dt: float) -> VehicleStatus: ...
    @property
    def state(self) -> VehicleState: ...
    @property
    def pose(self) -> NDArray: ...
    @property
    def velocity_body(self) -> NDArray: ...
    @property
    def measured_velocity_body(self) -> NDArray: ...
    @property
    def params(self) -> VehicleParams: ...
    def steady_tilt(self, speed: ArrayLike) -> Any: ...
    def drag_force(self, speed: ArrayLike) -> Any: ...
    def reset(self, initial: VehicleState) -> None: ...
    def reset_hover(self, pose: ArrayLike) -> None: ...

class PidGains:
    kp: float
    ki: float
    kd: float
    integral_limit: float
    def __init__(self, **kwargs: Any) -> None: ...

class PidAdaptationParams:
    x: PidGains
    y: PidGains
    max_tilt: float
    derivative_time_constant: float
    drag_feedforward: float
    gravity: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

class PidVelocityAdaptation:
    def __init__(self, params: PidAdaptationParams = ...) -> None: ...
    def update(self, command_body: ArrayLike, measured_body: ArrayLike, dt: float) -> AttitudeCommand: ...
    def reset(self) -> None: ...
    @property
    def params(self) -> PidAdaptationParams: ...

class PowerParams:
    rotor_count: int
    rotor_radius: float
    air_density: float
    induced_power_factor: float
    profile_power_hover: float
    tip_speed: float
    profile_advance_factor: float
    motor_efficiency: float
    esc_efficiency: float
    avionics_power: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

def power_preset(name: str) -> PowerParams: ...

class PowerBreakdown:
    induced_velocity: float
    induced: float
    parasitic: float
    profile: float
    shaft: float
    electrical: float

class LevelFlightTrim:
    tilt: float
    thrust: float

def level_flight_trim(vehicle: VehicleParams, speed: float) -> LevelFlightTrim: ...

class PowerModel:
    def __init__(self, params: PowerParams = ...) -> None: ...
    def evaluate(self, thrust: float, axial_airspeed: float, edgewise_airspeed: float) -> PowerBreakdown: ...
    def electrical_power(self, thrust: ArrayLike, axial_airspeed: ArrayLike, edgewise_airspeed: ArrayLike) -> Any: ...
    def hover_power(self, vehicle: VehicleParams = ...) -> float: ...
    def level_flight_power(self, speed: ArrayLike, tilt: Optional[ArrayLike] = None,
                           vehicle: VehicleParams = ...) -> Any: ...
    @property
    def disk_area(self) -> float: ...
    @property
    def params(self) -> PowerParams: ...

class BatteryStatus:
    Ok: "BatteryStatus"
    Empty: "BatteryStatus"
    Overload: "BatteryStatus"
    InvalidInput: "BatteryStatus"
    def __int__(self) -> int: ...

class BatteryParams:
    series_cells: int
    capacity: float
    r0: float
    rc_resistance: list[float]
    rc_time_constant: list[float]
    ocv_coefficients: list[float]
    initial_soc: float
    cutoff_cell_voltage: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

def battery_preset(name: str) -> BatteryParams: ...
def battery_from_spec(spec: str) -> BatteryParams: ...
def vehicle_from_spec(spec: str) -> VehicleParams: ...
def power_from_spec(spec: str) -> PowerParams: ...
def spec_from_text(text: str) -> str: ...

class BatteryState:
    time: float
    soc: float
    voltage: float
    open_circuit_voltage: float
    current: float
    power: float
    rc_voltage: list[float]
    consumed_soc: float
    consumed_energy: float
    consumed_charge: float
    status: BatteryStatus

class Battery:
    def __init__(self, params: BatteryParams | str = ...) -> None: ...
    def step_power(self, power: float, dt: float) -> BatteryStatus: ...
    def step_current(self, current: float, dt: float) -> BatteryStatus: ...
    @property
    def state(self) -> BatteryState: ...
    def reset(self, soc: float = ...) -> None: ...
    def cell_ocv(self, soc: ArrayLike) -> Any: ...
    def current_for_power(self, power: float) -> float: ...
    def max_power(self) -> float: ...
    @property
    def params(self) -> BatteryParams: ...
    def discharge_current(self, time: ArrayLike, current: ArrayLike, reset: bool = True) -> dict[str, np.ndarray]: ...
    def discharge_power(self, time: ArrayLike, power: ArrayLike, reset: bool = True) -> dict[str, np.ndarray]: ...

class SimulatedVehicleConfig:
    vehicle: VehicleParams
    adaptation: PidAdaptationParams
    power: PowerParams
    battery: BatteryParams
    def __init__(self, **kwargs: Any) -> None: ...

class SimulatedVehicleStatus:
    vehicle: VehicleStatus
    battery: BatteryStatus

class SimulatedVehicle:
    def __init__(self, config: SimulatedVehicleConfig = ...) -> None: ...
    def step(self, command_body: ArrayLike, dt: float) -> SimulatedVehicleStatus: ...
    def reset(self, pose: ArrayLike) -> None: ...
    @property
    def vehicle(self) -> Vehicle: ...
    @property
    def battery(self) -> Battery: ...
    @property
    def power(self) -> float: ...
    @property
    def attitude_command(self) -> AttitudeCommand: ...

class StopReason:
    Duration: "StopReason"
    Distance: "StopReason"
    TrackingError: "StopReason"
    BatteryEmpty: "StopReason"
    BatteryOverload: "StopReason"
    EndOfPath: "StopReason"
    InvalidState: "StopReason"
    def __int__(self) -> int: ...
    @property
    def name(self) -> str: ...

class SimulationConfig:
    dynamics_rate: float
    controller_rate: float
    command_delay: float
    duration: float
    max_distance: float
    max_tracking_error: float
    error_check_delay: float
    stop_when_battery_empty: bool
    start_on_path: bool
    initial_pose: NDArray
    record_every: int
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

class FlightMetrics:
    time: float
    distance: float
    mean_speed: float
    rmse: float
    max_error: float
    consumed_soc: float
    consumed_energy: float
    consumed_charge: float
    final_soc: float
    mean_power: float
    controller_rate: float
    stop_reason: StopReason

RECORD_COLUMNS: tuple[str, ...]

def simulate_flight(controller: PathFollowingController, vehicle: SimulatedVehicle,
                    config: SimulationConfig = ...) -> tuple[NDArray, FlightMetrics]: ...
