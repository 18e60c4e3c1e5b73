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
    Table: "SpeedMode"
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
    Stalled: "Status"
    def __int__(self) -> int: ...

def jacobian(psi: float) -> NDArray: ...
def jacobian_inverse(psi: float) -> NDArray: ...
def body_to_world(velocity_body: ArrayLike, psi: float) -> NDArray: ...
def world_to_body(velocity_world: ArrayLike, psi: float) -> NDArray: ...
def wrap_angle(angle: ArrayLike) -> Any: ...
def kinematic_step(pose: ArrayLike, velocity_body: ArrayLike, dt: float) -> NDArray: ...

# Defaults are the C++ structs' (cpp/include/quadpath/*.hpp); the stubs do not repeat them.

class PathOptions:
    spacing: float
    closed: bool
    corner_radius: float
    corner_tolerance: float
    stop_angle: float
    max_points: int
    max_file_bytes: int
    def __init__(self, spacing: float = ..., closed: bool = ..., corner_radius: float = ...,
                 corner_tolerance: float = ..., stop_angle: float = ..., max_points: int = ...,
                 max_file_bytes: int = ...) -> None: ...
    def validate(self) -> None: ...

class CornerKind:
    Arc: "CornerKind"
    Stop: "CornerKind"
    Sharp: "CornerKind"
    def __int__(self) -> int: ...

class PathCorner:
    waypoint: int
    turn: float
    kind: CornerKind
    radius: float
    deviation: float
    s: float

def corner_radius_for(speed: float, lateral_acceleration: float) -> float: ...
MAX_SHARP_TURN: float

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
    def __init__(self, waypoints: ArrayLike, spacing: Optional[float] = None, closed: Optional[bool] = None,
                 yaw: Optional[Sequence[float]] = None, speed_limit: Optional[Sequence[float]] = None,
                 options: Optional[PathOptions] = None) -> None: ...
    @staticmethod
    def from_sampler(sampler: Callable[[float], ArrayLike], t0: float, t1: float, samples: int = 2000,
                     spacing: float = ..., closed: bool = ...) -> "Path": ...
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
    def has_speed_limit(self) -> bool: ...
    @property
    def waypoints(self) -> NDArray: ...
    @property
    def corners(self) -> list[PathCorner]: ...
    @property
    def max_corner_deviation(self) -> float: ...
    @property
    def stops(self) -> list[int]: ...
    @property
    def options(self) -> PathOptions: ...
    @property
    def arc_length(self) -> NDArray: ...
    @property
    def speed_limit(self) -> NDArray: ...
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
    def __init__(self, path: Path, window_back: float = ..., window_forward: float = ...,
                 reacquire_distance: float = ...) -> None: ...
    def locate(self, path: Path, position: ArrayLike) -> tuple[PathPoint, bool]: ...
    def reset(self) -> None: ...
    @property
    def last_index(self) -> int: ...

def path_curvature(points: ArrayLike, spacing: float, closed: bool = False) -> NDArray: ...
def closest_points(path: Path, positions: ArrayLike, sequential: bool = False, window_back: float = ...,
                   window_forward: float = ..., reacquire_distance: float = ...) -> dict[str, np.ndarray]: ...

# ---- path grammar and waypoint files: bindings/bind_paths.cpp ----

class PathSpecError(ValueError): ...

class PathSource:
    Shape: "PathSource"
    CsvFile: "PathSource"
    PlanFile: "PathSource"
    def __int__(self) -> int: ...

class PathSpec:
    source: PathSource
    name: str
    file: str
    @property
    def params(self) -> dict[str, list[float]]: ...

class Waypoints:
    xyz: NDArray
    yaw: list[float]
    speed_limit: list[float]
    closed: bool
    notes: list[str]

ReadFile = Callable[[str, int], str]

def parse_path_spec(spec: str) -> PathSpec: ...
def make_shape(name: str, params: dict[str, Any] = ..., options: PathOptions = ...) -> Path: ...
def make_path(spec: str, options: PathOptions = ..., read_file: Optional[ReadFile] = ...,
              closed: int = -1) -> Path: ...
def read_waypoints(spec: PathSpec, options: PathOptions, read_file: ReadFile) -> Waypoints: ...
def parse_waypoint_csv(text: str, source: str = "<text>", max_points: int = ...) -> Waypoints: ...
def parse_qgc_plan(text: str, source: str = "<text>", max_points: int = ...) -> Waypoints: ...
def path_from_waypoints(waypoints: Waypoints, options: PathOptions = ..., closed: int = -1,
                        source: str = "") -> Path: ...
def geodetic_to_local(lat_deg: float, lon_deg: float, lat0_deg: float, lon0_deg: float) -> NDArray: ...
def geodetic_to_local_many(lat_deg: ArrayLike, lon_deg: ArrayLike, lat0_deg: ArrayLike, lon0_deg: ArrayLike) -> NDArray: ...
# ---- frames (frames.hpp): NED/FRD <-> REP-103 ----
def enu_from_ned(ned: ArrayLike) -> NDArray: ...
def flu_from_frd(frd: ArrayLike) -> NDArray: ...
def yaw_enu_from_ned(yaw_ned: ArrayLike) -> Any: ...
def yaw_ned_from_enu(yaw_enu: ArrayLike) -> Any: ...
def attitude_enu_from_ned(rpy_ned: ArrayLike) -> NDArray: ...
def euler_from_quaternion(w: float, x: float, y: float, z: float) -> NDArray: ...
def yaw_frame_from_world(v_world: ArrayLike, psi: float) -> NDArray: ...
def body_ned_from_flu(command_flu: ArrayLike) -> NDArray: ...
def path_spec_help(indent: str = "  ") -> str: ...
def path_shapes() -> dict[str, dict[str, Any]]: ...

class SpeedProfileParams:
    mode: SpeedMode
    vmax: float
    ksc: float
    kc: float
    lookahead_points: int
    lookahead_window: bool
    table_s: list[float]
    table_speed: list[float]
    limit_deceleration: float
    def __init__(self, mode: SpeedMode = ..., vmax: float = ..., ksc: float = ..., kc: float = ...,
                 lookahead_points: int = ..., lookahead_window: bool = ..., table_s: Sequence[float] = ...,
                 table_speed: Sequence[float] = ..., limit_deceleration: float = ...) -> None: ...
    def validate(self) -> None: ...
    @staticmethod
    def constant(speed: float) -> "SpeedProfileParams": ...
    @staticmethod
    def table(s: ArrayLike, speed: ArrayLike) -> "SpeedProfileParams": ...

def parse_speed_table_csv(text: str, source: str = "speed table", max_rows: int = ...) -> tuple[NDArray, NDArray]: ...
def format_speed_table_csv(s: ArrayLike, speed: ArrayLike, comments: Sequence[str] = ...) -> str: ...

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
    def validate(self) -> None: ...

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
    stop_tolerance: float
    stall_timeout: float
    stall_distance: float
    def __init__(self, gains: ControllerGains = ..., profile: SpeedProfileParams = ...,
                 yaw_mode: YawMode = ..., fixed_yaw: float = ..., window_back: float = ...,
                 window_forward: float = ..., reacquire_distance: float = ..., stop_deceleration: float = ...,
                 end_tolerance: float = ..., stop_tolerance: float = ..., stall_timeout: float = ...,
                 stall_distance: float = ...) -> None: ...
    def validate(self) -> None: ...
    def validate_for(self, path: Path) -> None: ...

class ControllerOutput:
    command_body: NDArray
    error: NDArray
    reference: NDArray
    desired_velocity: NDArray
    desired_speed: float
    progress: float
    stall_time: float
    distance: float
    theta_r: float
    phi_r: float
    index: int
    reacquired: bool
    status: Status

class PathFollowingController:
    def __init__(self, path: Path, config: ControllerConfig = ...) -> None: ...
    def update(self, state: ArrayLike, time: Optional[float] = None) -> ControllerOutput: ...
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
def time_updates(controller: PathFollowingController, states: ArrayLike, dt: Optional[float] = None) -> NDArray: ...

# ---- simulation (issue 3): bindings/bind_sim.cpp ----

class AttitudeCommand:
    roll: float
    pitch: float
    vertical_speed: float
    yaw_rate: float
    def __init__(self, roll: float = ..., pitch: float = ..., vertical_speed: float = ...,
                 yaw_rate: float = ...) -> None: ...

class VehicleModel:
    RigidBody: "VehicleModel"
    Identified: "VehicleModel"
    TumArdrone: "VehicleModel"
    def __int__(self) -> int: ...
    @property
    def name(self) -> str: ...

class IdentifiedModelParams:
    ku: NDArray
    kv: NDArray
    command_per_unit: NDArray
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

class TumArdroneModelParams:
    drag: float
    force_gain: float
    attitude_rate: float
    tilt_per_unit: float
    tilt_command_limit: float
    yaw_rate_response: float
    yaw_rate_per_unit: float
    vertical_rate: float
    vertical_speed_per_unit: float
    descent_factor: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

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
    model: VehicleModel
    identified: IdentifiedModelParams
    tum_ardrone: TumArdroneModelParams
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

def vehicle_preset(name: str) -> VehicleParams: ...
def horizontal_drag(params: VehicleParams, speed: float) -> float: ...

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
    def validate(self) -> None: ...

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
    def path_flight_power(self, vehicle: VehicleParams, speed: ArrayLike, tangential_acceleration: ArrayLike = 0.0,
                          normal_acceleration: ArrayLike = 0.0, climb_angle: ArrayLike = 0.0) -> Any: ...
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
    ocv_table: list[float]
    ocv_table_points: int
    initial_soc: float
    cutoff_cell_voltage: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

def battery_preset(name: str) -> BatteryParams: ...
CRAZYFLIE_FIRMWARE_OCV_TABLE: list[float]
def soc_from_open_circuit_voltage(battery: BatteryParams, pack_voltage: float) -> float: ...
def cell_open_circuit_voltage_slope(battery: BatteryParams, soc: float) -> float: ...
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

class NavdataParams:
    enabled: bool
    rate: float
    latency: float
    velocity_resolution: float
    velocity_noise_std: float
    velocity_bias_std: float
    velocity_scale_std: float
    altitude_resolution: float
    altitude_noise_std: float
    yaw_resolution: float
    yaw_noise_std: float
    yaw_offset_std: float
    yaw_drift_std: float
    seed: int
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

class NavdataSample:
    sequence: int
    time: float
    arrival: float
    velocity_body: NDArray
    yaw_rate: float
    altitude: float
    yaw: float
    def __init__(self) -> None: ...

class NavdataSensor:
    def __init__(self, params: NavdataParams = ...) -> None: ...
    def reset(self, truth: VehicleState) -> None: ...
    def update(self, truth: VehicleState) -> int: ...
    @property
    def latest(self) -> NavdataSample: ...
    @property
    def velocity_bias(self) -> NDArray: ...
    @property
    def velocity_scale_error(self) -> float: ...
    @property
    def yaw_offset(self) -> float: ...
    @property
    def yaw_drift(self) -> float: ...
    @property
    def params(self) -> NavdataParams: ...

class DeadReckoning:
    def __init__(self) -> None: ...
    def reset(self, pose: ArrayLike) -> None: ...
    def update(self, sample: NavdataSample) -> bool: ...
    @property
    def pose(self) -> NDArray: ...
    @property
    def velocity_world(self) -> NDArray: ...
    @property
    def samples(self) -> int: ...

class SimulatedVehicleConfig:
    vehicle: VehicleParams
    adaptation: PidAdaptationParams
    power: PowerParams
    battery: BatteryParams
    navdata: NavdataParams
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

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
    def navdata(self) -> NavdataSensor: ...
    @property
    def measured_velocity_body(self) -> NDArray: ...
    def drain_hover(self, duration: float, dt: float) -> BatteryStatus: ...
    @property
    def power(self) -> float: ...
    @property
    def attitude_command(self) -> AttitudeCommand: ...

class PoseFeedback:
    Truth: "PoseFeedback"
    DeadReckoned: "PoseFeedback"
    def __int__(self) -> int: ...
    @property
    def name(self) -> str: ...

class StopReason:
    Duration: "StopReason"
    Distance: "StopReason"
    TrackingError: "StopReason"
    BatteryEmpty: "StopReason"
    BatteryOverload: "StopReason"
    EndOfPath: "StopReason"
    InvalidState: "StopReason"
    Stalled: "StopReason"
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
    pose_feedback: PoseFeedback
    start_offset: float
    error_check_after_reaching_path: bool
    hover_overhead: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

class FlightMetrics:
    time: float
    distance: float
    mean_speed: float
    rmse: float
    max_error: float
    max_error_on_path: float
    true_rmse: float
    true_max_error: float
    overhead_soc: float
    consumed_soc: float
    consumed_energy: float
    consumed_charge: float
    final_soc: float
    mean_power: float
    controller_rate: float
    stop_reason: StopReason

class SimulationSetup:
    vehicle: SimulatedVehicleConfig
    simulation: SimulationConfig
    def __init__(self, **kwargs: Any) -> None: ...

def simulation_setup(name: str) -> SimulationSetup: ...

RECORD_COLUMNS: tuple[str, ...]

def simulate_flight(controller: PathFollowingController, vehicle: SimulatedVehicle,
                    config: SimulationConfig = ...) -> tuple[NDArray, FlightMetrics]: ...


# ---- the energy-optimal speed profile (energy_profile.hpp) ----
class EnergyCost:
    Battery: "EnergyCost"
    Electrical: "EnergyCost"
    def __int__(self) -> int: ...

class EnergyProfileParams:
    vmax: float
    max_acceleration: float
    max_lateral_acceleration: float
    tilt_fraction: float
    time_weight: float
    cost: EnergyCost
    start_speed: float
    end_speed: float
    initial_soc: float
    levels_per_step: int
    min_levels: int
    max_decisions: int
    def __init__(self, vmax: float = ..., max_acceleration: float = ..., max_lateral_acceleration: float = ...,
                 tilt_fraction: float = ..., time_weight: float = ..., cost: EnergyCost = ..., start_speed: float = ...,
                 end_speed: float = ..., initial_soc: float = ..., levels_per_step: int = ..., min_levels: int = ...,
                 max_decisions: int = ...) -> None: ...
    def validate(self) -> None: ...

class EnergyProfile:
    @property
    def s(self) -> NDArray: ...
    @property
    def speed(self) -> NDArray: ...
    @property
    def envelope(self) -> NDArray: ...
    @property
    def power(self) -> NDArray: ...
    @property
    def tilt(self) -> NDArray: ...
    @property
    def acceleration(self) -> NDArray: ...
    @property
    def lateral_acceleration(self) -> NDArray: ...
    @property
    def time(self) -> float: ...
    @property
    def length(self) -> float: ...
    @property
    def electrical_energy(self) -> float: ...
    @property
    def battery_energy(self) -> float: ...
    @property
    def charge(self) -> float: ...
    @property
    def cost(self) -> float: ...
    @property
    def lateral_limit(self) -> float: ...
    @property
    def tilt_limit(self) -> float: ...
    @property
    def level_step(self) -> float: ...
    @property
    def levels(self) -> int: ...
    @property
    def closed_path(self) -> bool: ...
    def table(self, min_speed: float = 0.05) -> SpeedProfileParams: ...

def optimal_speed_profile(path: Path, vehicle: VehicleParams = ..., power: PowerParams = ...,
                          battery: BatteryParams = ..., params: EnergyProfileParams = ...) -> EnergyProfile: ...
def time_optimal_speed_profile(path: Path, vehicle: VehicleParams = ..., power: PowerParams = ...,
                               battery: BatteryParams = ..., params: EnergyProfileParams = ...) -> EnergyProfile: ...
def evaluate_speed_profile(path: Path, speed: ArrayLike, vehicle: VehicleParams = ..., power: PowerParams = ...,
                           battery: BatteryParams = ..., params: EnergyProfileParams = ...) -> EnergyProfile: ...

class SteadyDraw:
    @property
    def current(self) -> float: ...
    @property
    def voltage(self) -> float: ...
    @property
    def chemical_power(self) -> float: ...

def steady_draw(battery: BatteryParams, soc: float, power: float) -> SteadyDraw: ...
def cell_open_circuit_voltage(battery: BatteryParams, soc: float) -> float: ...

class PathFlightTrim:
    @property
    def tilt(self) -> float: ...
    @property
    def thrust(self) -> float: ...
    @property
    def axial_airspeed(self) -> float: ...
    @property
    def edgewise_airspeed(self) -> float: ...

def path_flight_trim(vehicle: VehicleParams, speed: float, tangential_acceleration: float = 0.0,
                     normal_acceleration: float = 0.0, climb_angle: float = 0.0) -> PathFlightTrim: ...


# ---- battery estimator (battery_estimator.hpp) ----
class EstimatorStatus:
    Ok: "EstimatorStatus"
    Empty: "EstimatorStatus"
    InvalidInput: "EstimatorStatus"
    def __int__(self) -> int: ...

class BatteryEstimatorParams:
    battery: BatteryParams
    soc_std: float
    r0_std: float
    rc_voltage_std: float
    soc_random_walk: float
    r0_random_walk: float
    rc_random_walk: float
    voltage_noise: float
    rest_current: float
    def __init__(self, **kwargs: Any) -> None: ...
    def validate(self) -> None: ...

class BatteryEstimate:
    time: float
    soc: float
    r0: float
    rc_voltage: float
    soc_std: float
    r0_std: float
    voltage: float
    innovation: float
    current: float
    updates: int
    status: EstimatorStatus

class BatteryForecast:
    final_voltage: float
    lowest_voltage: float
    final_soc: float
    empty: bool
    empty_after: float
    duration: float
    steps: int

class BatteryEstimator:
    def __init__(self, params: BatteryEstimatorParams = ...) -> None: ...
    def reset_from_rest(self, resting_voltage: float) -> None: ...
    def reset(self, soc: float, r0: float, rc_voltage: float = 0.0) -> None: ...
    def update_current(self, dt: float, voltage: float, current: float) -> EstimatorStatus: ...
    def update_power(self, dt: float, voltage: float, power: float) -> EstimatorStatus: ...
    def update_power_series(self, voltage: npt.ArrayLike, power: npt.ArrayLike, dt: float) -> EstimatorStatus: ...
    def forecast(self, power: npt.ArrayLike, dt: float) -> tuple[BatteryForecast, np.ndarray]: ...
    def remaining_time(self, power: float, dt: float = 0.1, horizon: float = 3600.0) -> float: ...
    @property
    def estimate(self) -> BatteryEstimate: ...
    @property
    def params(self) -> BatteryEstimatorParams: ...
    @property
    def covariance(self) -> np.ndarray: ...
