"""The battery model against a real flight: the voltage trace predicted from the flown trajectory and the voltage at
take-off only (issue 13, item 5; ``quadpath-analyze FLIGHT --predict-voltage``).

What it assumes, in order:

1. **Airborne span.** Take-off and landing are the first and last airborne samples of the analysed flight (the
   analyzer's own mask: a logged flying state, else altitude or z above ``--airborne-altitude``, 0.2 m by
   default). The prediction covers that span only; the motors' spin-up on the ground before it is not counted.
2. **Voltage at take-off.** The resting (open-circuit) voltage before the motors start: ``start_voltage`` when
   given, else the median of the logged voltage over the log's first :data:`REST_WINDOW_S` seconds, which must
   then be a vehicle at rest with its motors off. It gives the start SOC through the inverted OCV(SOC) of the
   battery model, with the RC branches relaxed. No other logged voltage enters the prediction.
3. **Power from the trajectory.** The positions are resampled onto a uniform grid, smoothed by a Gaussian of
   standard deviation ``smoothing`` (:data:`SMOOTHING_S`; an on-board estimate at 1 cm resolution differenced twice
   is noise otherwise) and differentiated twice. The thrust is T n = m (a + g e_z) + D, D the horizontal drag of the
   vehicle's model at the horizontal ground speed (still air, vertical drag neglected, as ``path_flight_trim``), and
   the electrical power the core's ``PowerModel`` at that thrust, direction and airspeed.
4. **Battery.** The core's ``Battery`` (Thevenin model) draws that power from the start SOC, binned to
   ``quadpath.analysis.energy.MODEL_STEP_S``; its terminal voltage is the prediction.

The landing voltage, predicted and logged, is the mean over the last :data:`LANDING_WINDOW_S` seconds airborne
(one 10 ms sample of a motor-loaded cell is noise of +-50 mV). The trace errors compare the prediction with the
logged voltage averaged over the same model steps.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import PredictionError
from .energy import (MODEL_STEP_S, REST_WINDOW_S, _run_model, _sym, battery_params, first_window_voltage,
                     vehicle_params)
from .flight import Flight

#: Standard deviation of the Gaussian that smooths the positions before they are differentiated [s].
SMOOTHING_S = 0.2
#: The voltage "at landing" is the mean over the last seconds airborne [s].
LANDING_WINDOW_S = 1.0
#: Shortest airborne span a prediction is made for [s].
MIN_FLIGHT_S = 5.0
#: Most samples of the uniform grid the trajectory is resampled onto (a longer log is resampled coarser).
_MAX_GRID = 2_000_000


@dataclass
class VoltagePrediction:
    """The predicted voltage trace of one flight beside the logged one."""

    t: np.ndarray                 #: model step times since the log start [s]
    predicted: np.ndarray         #: predicted terminal voltage [V]
    logged: np.ndarray            #: logged voltage averaged over each model step [V] (NaN where none)
    power: np.ndarray             #: electrical power drawn over each step [W]
    soc: np.ndarray               #: predicted state of charge [0-1]
    takeoff_s: float              #: first airborne sample [s]
    landing_s: float              #: last airborne sample [s]
    start_voltage: float          #: resting voltage at take-off [V]
    start_voltage_source: str
    start_soc: float              #: [0-1]
    predicted_landing_v: float    #: [V]
    logged_landing_v: float       #: [V]
    mae_v: float                  #: mean |predicted - logged| over the trace [V]
    max_error_v: float            #: largest |predicted - logged| [V]
    mean_power_w: float
    vehicle: str
    battery: str
    mass_kg: float
    smoothing_s: float
    notes: list = field(default_factory=list)

    @property
    def landing_error_v(self) -> float:
        """Predicted minus logged voltage at landing [V]."""
        return self.predicted_landing_v - self.logged_landing_v

    def summary(self) -> dict:
        """The figures as plain data (what ``--format json`` prints)."""
        return {"takeoff_s": self.takeoff_s, "landing_s": self.landing_s,
                "airborne_s": self.landing_s - self.takeoff_s, "start_voltage_v": self.start_voltage,
                "start_voltage_source": self.start_voltage_source, "start_soc": self.start_soc,
                "predicted_landing_v": self.predicted_landing_v, "logged_landing_v": self.logged_landing_v,
                "landing_error_v": self.landing_error_v, "mae_v": self.mae_v, "max_error_v": self.max_error_v,
                "mean_power_w": self.mean_power_w, "final_soc": float(self.soc[-1]), "steps": int(len(self.t)),
                "vehicle": self.vehicle, "battery": self.battery, "mass_kg": self.mass_kg,
                "smoothing_s": self.smoothing_s, "notes": list(self.notes)}


def _gaussian_smooth(x: np.ndarray, sigma_samples: float) -> np.ndarray:
    """x (N,) or (N, k) smoothed along axis 0 by a Gaussian of ``sigma_samples``; the ends held (edge padding)."""
    if sigma_samples <= 0.0:
        return x.copy()
    half = max(1, int(math.ceil(3.0 * sigma_samples)))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_samples) ** 2)
    k /= k.sum()
    pad = np.pad(x, [(half, half)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    if x.ndim == 1:
        return np.convolve(pad, k, mode="valid")
    return np.column_stack([np.convolve(pad[:, j], k, mode="valid") for j in range(x.shape[1])])


def trajectory_power(t: np.ndarray, position: np.ndarray, vehicle, power, smoothing: float = SMOOTHING_S):
    """(uniform times [s], electrical power [W]) along a flown trajectory ``position`` (N, 3) [m] at times ``t``
    [s] (increasing): the positions resampled at their median step, smoothed (Gaussian, sigma ``smoothing`` [s]),
    differentiated twice; thrust T n = m (a + g e_z) + horizontal drag; the core's PowerModel at that thrust,
    direction and airspeed (still air). ``vehicle``/``power``: VehicleParams / PowerParams."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(position, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) != len(t):
        raise PredictionError(f"trajectory: expected (N, 3) positions at N times, got {p.shape} and {t.shape}")
    if len(t) < 3 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise PredictionError("trajectory: need at least 3 samples at finite, increasing times")
    if not np.all(np.isfinite(p)):
        raise PredictionError("trajectory: positions must be finite (NaN or inf in the flown trajectory)")
    if not (math.isfinite(smoothing) and smoothing >= 0.0):
        raise PredictionError(f"smoothing must be a finite time >= 0 s, got {smoothing!r}")
    dt = float(np.median(np.diff(t)))
    n = int(round((t[-1] - t[0]) / dt)) + 1
    if n > _MAX_GRID:
        dt = (t[-1] - t[0]) / (_MAX_GRID - 1)
        n = _MAX_GRID
    tu = t[0] + dt * np.arange(n)
    tu[-1] = min(tu[-1], t[-1])
    pu = np.column_stack([np.interp(tu, t, p[:, j]) for j in range(3)])
    ps = _gaussian_smooth(pu, smoothing / dt)
    vel = np.gradient(ps, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    m, g = vehicle.mass, vehicle.gravity
    force = m * acc
    force[:, 2] += m * g
    vh = np.hypot(vel[:, 0], vel[:, 1])
    drag = np.vectorize(lambda s: _sym("horizontal_drag")(vehicle, float(s)), otypes=[float])(vh)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(vh > 1e-9, drag / vh, 0.0)
    force[:, 0] += unit * vel[:, 0]
    force[:, 1] += unit * vel[:, 1]
    thrust = np.linalg.norm(force, axis=1)
    nrm = force / np.maximum(thrust, 1e-12)[:, None]
    va = np.einsum("ij,ij->i", vel, nrm)
    ve = np.linalg.norm(vel - va[:, None] * nrm, axis=1)
    pm = _sym("PowerModel")(power)
    watts = np.asarray(pm.electrical_power(thrust, va, ve), dtype=float)
    return tu, watts


def _params(vehicle, battery):
    """(VehicleParams, PowerParams, BatteryParams, vehicle label, battery label) from specs or parameter objects."""
    if isinstance(battery, tuple):  # (BatteryParams, label)
        battery, blabel = battery
        v, pw, b, vlabel, _ = _params(vehicle, battery)
        return v, pw, b, vlabel, blabel
    if isinstance(vehicle, str):
        v, pw = vehicle_params(vehicle)
        vlabel = vehicle
    else:
        v, pw = vehicle
        vlabel = "given"
    if isinstance(battery, str):
        b = battery_params(battery)
        blabel = battery
    else:
        b = battery
        blabel = "given"
    return v, pw, b, vlabel, blabel


def _bin_means(t: np.ndarray, v: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of the samples (t, v) in each [edges[k], edges[k+1]) (NaN where none); one value per edge (the last
    bin closed)."""
    idx = np.searchsorted(edges, t, side="right") - 1
    idx = np.clip(idx, 0, len(edges) - 1)
    ok = (t >= edges[0]) & (t <= edges[-1]) & np.isfinite(v)
    s = np.bincount(idx[ok], weights=v[ok], minlength=len(edges))
    c = np.bincount(idx[ok], minlength=len(edges))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 0, s / np.maximum(c, 1), np.nan)


def _flight_from_file(path, rate_hz, airborne_altitude):
    """The Flight of a log file, read as quadpath-analyze reads it (quadpath.analysis.reading); PredictionError
    with the analyzer's own message when it cannot be read."""
    from .flight import FlightOptions
    from .reading import AnalyzeOptions, failure, open_analysis_log, read_flight

    opt = AnalyzeOptions(rate_hz=rate_hz, flight=FlightOptions(airborne_altitude=airborne_altitude))
    try:
        return read_flight(open_analysis_log(os.fspath(path), opt), opt, {}, keep_reconstructed=True)
    except Exception as e:  # noqa: BLE001 (what analyze_file would say of this file)
        raise PredictionError(f"{path}: {failure(e)['error']}") from None


def predict_voltage(flight, *, vehicle="ardrone2", battery="ardrone2_3s1050", start_voltage: float | None = None,
                    smoothing: float = SMOOTHING_S, rate_hz: float | None = None,
                    airborne_altitude: float = 0.2) -> VoltagePrediction:
    """Predicts the voltage trace of a flight from its trajectory and the voltage at take-off (module docstring).

    ``flight``: a ``Flight`` (``quadpath.analysis.assemble``) or a log file (read by ``quadpath-analyze``'s
    pipeline; ``rate_hz`` for a CSV without a time column, ``airborne_altitude`` [m] for its airborne mask).
    ``vehicle`` / ``battery``: specs as ``--vehicle`` / ``--battery`` take them (presets such as
    ``"crazyflie2_decks"`` and ``"crazyflie2"``, FIELD=VALUE items, @FILE) or (VehicleParams, PowerParams) /
    BatteryParams. ``start_voltage``: the resting pack voltage at take-off [V]; default: the log's first
    REST_WINDOW_S seconds. Raises PredictionError (a ValueError) naming the problem: no voltage signal, a voltage
    at take-off that is missing or NaN, a flight too short, a pack that cannot be the logged one."""
    v, pw, b, vlabel, blabel = _params(vehicle, battery)
    inputs = flight_inputs(flight, v, pw, start_voltage=start_voltage, smoothing=smoothing, rate_hz=rate_hz,
                           airborne_altitude=airborne_altitude)
    return predict_from_inputs(inputs, b, vehicle_label=vlabel, battery_label=blabel)


@dataclass
class FlightInputs:
    """What a prediction takes from a flight (flight_inputs()): the power along the airborne span and the logged
    voltage to compare with; reused when only the battery model changes (calibration/calibrate_crazyflie.py)."""

    t: np.ndarray            #: uniform times over the airborne span [s]
    power: np.ndarray        #: electrical power from the trajectory at those times [W]
    voltage_t: np.ndarray    #: logged voltage times [s]
    voltage: np.ndarray      #: logged voltage [V]
    takeoff_s: float
    landing_s: float
    start_voltage: float     #: resting voltage at take-off [V]
    start_voltage_source: str
    mass_kg: float
    smoothing_s: float
    notes: list = field(default_factory=list)
    travelled: np.ndarray | None = None  #: distance flown along the trajectory at ``t`` since take-off [m]
    current_t: np.ndarray | None = None  #: logged current times [s] (None: the log has no current)
    current: np.ndarray | None = None    #: logged current [A]
    log_start_s: float = math.nan        #: the log's first sample [s]


def flight_inputs(flight, vehicle, power, *, start_voltage: float | None = None, smoothing: float = SMOOTHING_S,
                  rate_hz: float | None = None, airborne_altitude: float = 0.2) -> FlightInputs:
    """The checked inputs of a prediction (predict_voltage's arguments; ``vehicle``/``power``: VehicleParams /
    PowerParams). Raises PredictionError naming the problem."""
    if not isinstance(flight, Flight):
        flight = _flight_from_file(flight, rate_hz, airborne_altitude)
    notes: list[str] = []
    if flight.no_position or not np.all(np.isfinite(flight.position[flight.airborne])):
        raise PredictionError("no flown trajectory: the log gives no position"
                              + (f" ({flight.no_position})" if flight.no_position else " while airborne"))
    if not np.any(flight.airborne):
        raise PredictionError("the vehicle is never airborne in this log (no take-off): nothing to predict")
    air = np.flatnonzero(flight.airborne)
    i0, i1 = int(air[0]), int(air[-1])
    t_off, t_land = float(flight.t[i0]), float(flight.t[i1])
    if t_land - t_off < MIN_FLIGHT_S:
        raise PredictionError(f"the flight is too short: airborne for {t_land - t_off:.2f} s (take-off at "
                              f"{t_off:.2f} s, landing at {t_land:.2f} s); a voltage prediction needs at least "
                              f"{MIN_FLIGHT_S:g} s")
    if "voltage" not in flight.electrical:
        raise PredictionError("the log has no battery voltage signal (or none that is a finite number): the "
                              "prediction is compared with it, and takes its take-off value unless start_voltage / "
                              "--start-voltage is given (map one with --signal voltage=TOPIC:FIELD)")
    tv, vv = flight.electrical["voltage"]
    if flight.battery_issue:
        raise PredictionError(f"the logged voltage is not a battery's: {flight.battery_issue}")
    if start_voltage is None:
        start_voltage = first_window_voltage(tv, vv, float(flight.t[0]))
        if not math.isfinite(start_voltage):
            raise PredictionError(f"no finite voltage in the log's first {REST_WINDOW_S:g} s (NaN or missing): the "
                                  "resting voltage at take-off is unknown; give it with --start-voltage V")
        source = f"median of the log's first {REST_WINDOW_S:g} s"
        if t_off < float(flight.t[0]) + REST_WINDOW_S:
            notes.append(f"the log is airborne within its first {REST_WINDOW_S:g} s ({flight.airborne_source}): its "
                         "first voltage is taken as the resting voltage at take-off; pass --start-voltage if the "
                         "motors were running")
    else:
        source = "given"
    if not (isinstance(start_voltage, (int, float)) and math.isfinite(start_voltage) and start_voltage > 0):
        raise PredictionError(f"the voltage at take-off must be a finite voltage > 0 V, got {start_voltage!r}")
    lv = vv[(tv >= t_land - LANDING_WINDOW_S) & (tv <= t_land)]
    if not np.any(np.isfinite(lv)):
        raise PredictionError(f"no finite logged voltage in the last {LANDING_WINDOW_S:g} s before landing "
                              f"({t_land:.2f} s): the landing voltage cannot be compared")
    # The power over the airborne span, from the trajectory of the whole flight (the smoothing needs the samples
    # on both sides of take-off and landing).
    tu, watts = trajectory_power(flight.t, flight.position, vehicle, power, smoothing)
    span = (tu >= t_off) & (tu <= t_land)
    pos = np.column_stack([np.interp(tu[span], flight.t, flight.position[:, j]) for j in range(3)])
    if len(pos) > 1:  # the distance of the smoothed trajectory (the estimate's 1 cm jitter would add to it)
        pos = _gaussian_smooth(pos, smoothing / float(np.median(np.diff(tu[span]))))
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    ct = cv = None
    if "current" in flight.electrical:
        ct, cv = (np.asarray(x, dtype=float) for x in flight.electrical["current"])
    return FlightInputs(t=tu[span], power=watts[span], voltage_t=tv, voltage=vv, takeoff_s=t_off, landing_s=t_land,
                        start_voltage=float(start_voltage), start_voltage_source=source, mass_kg=float(vehicle.mass),
                        smoothing_s=float(smoothing), notes=notes, travelled=travelled, current_t=ct, current=cv,
                        log_start_s=float(flight.t[0]))


def predict_from_inputs(inputs: FlightInputs, battery, *, vehicle_label: str = "given",
                        battery_label: str = "given") -> VoltagePrediction:
    """The battery model (BatteryParams ``battery``) driven by a flight's inputs from its resting voltage at
    take-off. Raises PredictionError when that voltage cannot be the model's pack."""
    b = battery
    v0 = inputs.start_voltage
    full = b.series_cells * float(_sym("cell_open_circuit_voltage")(b, 1.0))
    empty = b.series_cells * float(_sym("cell_open_circuit_voltage")(b, 0.0))
    if not (empty - 0.3 * b.series_cells <= v0 <= full + 0.15 * b.series_cells):
        raise PredictionError(f"the resting voltage at take-off, {v0:.3f} V, cannot be the battery model's pack "
                              f"({battery_label}: {b.series_cells}S, OCV {empty:.2f}-{full:.2f} V): pass the logged "
                              "pack with --battery (e.g. NsCAPACITY)")
    soc0 = min(1.0, max(0.0, float(_sym("soc_from_open_circuit_voltage")(b, v0))))
    notes = list(inputs.notes)
    kept = b.initial_soc  # a caller's BatteryParams is given back as it came
    b.initial_soc = soc0
    try:
        r, note = _run_model(b, inputs.t, inputs.power, "power")
    finally:
        b.initial_soc = kept
    if note:
        notes.append(note)
    mt = np.asarray(r["time"], dtype=float)
    pred = np.asarray(r["voltage"], dtype=float)
    soc = np.asarray(r["soc"], dtype=float)
    pbin = _bin_means(inputs.t, inputs.power, mt)
    logged = _bin_means(inputs.voltage_t, inputs.voltage, mt)
    ok = np.isfinite(logged) & np.isfinite(pred)
    ok[0] = False  # the model's first sample is the pack at rest, before the first step's load
    if np.count_nonzero(ok) < 2:
        raise PredictionError(f"the logged voltage has fewer than 2 finite samples between take-off "
                              f"({inputs.takeoff_s:.2f} s) and landing ({inputs.landing_s:.2f} s)")
    err = pred[ok] - logged[ok]
    t_land = inputs.landing_s
    land = mt >= t_land - LANDING_WINDOW_S
    land[0] = False
    tv, vv = inputs.voltage_t, inputs.voltage
    lv = vv[(tv >= t_land - LANDING_WINDOW_S) & (tv <= t_land) & np.isfinite(vv)]
    return VoltagePrediction(
        t=mt, predicted=pred, logged=logged, power=pbin, soc=soc, takeoff_s=inputs.takeoff_s, landing_s=t_land,
        start_voltage=v0, start_voltage_source=inputs.start_voltage_source, start_soc=soc0,
        predicted_landing_v=float(np.mean(pred[land])), logged_landing_v=float(np.mean(lv)),
        mae_v=float(np.mean(np.abs(err))), max_error_v=float(np.max(np.abs(err))),
        mean_power_w=float(np.mean(inputs.power)), vehicle=vehicle_label, battery=battery_label,
        mass_kg=inputs.mass_kg, smoothing_s=inputs.smoothing_s, notes=notes)


def prediction_text(file: str, s: dict) -> str:
    """The lines ``quadpath-analyze --predict-voltage`` prints for one file (``s``: VoltagePrediction.summary(), or
    {"error": ...})."""
    if "error" in s:
        return f"voltage prediction: {file}: {s['error']}\n"
    lines = [f"voltage prediction: {file} (vehicle {s['vehicle']}, {1000 * s['mass_kg']:.1f} g; battery {s['battery']})",
             f"  take-off {s['takeoff_s']:.2f} s, landing {s['landing_s']:.2f} s ({s['airborne_s']:.1f} s airborne)",
             f"  resting voltage at take-off {s['start_voltage_v']:.3f} V ({s['start_voltage_source']}) -> SOC "
             f"{100 * s['start_soc']:.1f} %",
             f"  mean power {s['mean_power_w']:.2f} W (power model on the positions smoothed over "
             f"{s['smoothing_s']:g} s); final SOC {100 * s['final_soc']:.1f} %",
             f"  at landing (mean of the last {LANDING_WINDOW_S:g} s): predicted {s['predicted_landing_v']:.3f} V, "
             f"logged {s['logged_landing_v']:.3f} V, error {s['landing_error_v']:+.3f} V",
             f"  trace: MAE {s['mae_v']:.3f} V, max error {s['max_error_v']:.3f} V over {s['steps']} steps of "
             f"{MODEL_STEP_S:g} s"]
    lines += [f"  note: {n}" for n in s.get("notes", [])]
    return "\n".join(lines) + "\n"


# ---- the two prediction modes of issue 20: before flight (prior on R0) and in flight (the core's estimator) ----

#: The voltage seen over the first seconds airborne gives the take-off sag, hence R0 [s].
TAKEOFF_WINDOW_S = 1.0
#: In flight, after the trajectory's end the forecast holds the mean power of the rest of the flight, for at most
#: this long, to say how long the pack would last [s].
ENDURANCE_HORIZON_S = 1800.0


@dataclass
class ResistancePrior:
    """The before-flight prior on a pack's series resistance R0 per cell [Ohm]: the mean over calibration flights of
    each flight's R0 from its take-off sag (take_off_resistance()), and their spread."""

    mean: float   #: [Ohm]
    std: float    #: standard deviation between flights [Ohm]
    low: float    #: 10th percentile [Ohm]: the lower end of the before-flight interval
    high: float   #: 90th percentile [Ohm]: the upper end
    source: str = "stated"

    @classmethod
    def from_flights(cls, r0: np.ndarray, source: str) -> "ResistancePrior":
        r = np.asarray(r0, dtype=float)
        return cls(float(np.mean(r)), float(np.std(r, ddof=1)) if len(r) > 1 else 0.0,
                   float(np.percentile(r, 10)), float(np.percentile(r, 90)), source)

    @classmethod
    def from_battery(cls, battery) -> "ResistancePrior":
        """No calibration flights: the pack's own r0, +-25 % (an estimate [E])."""
        r = float(battery.r0)
        return cls(r, 0.25 * r, 0.75 * r, 1.25 * r, "the battery's r0 +-25 % [E]: no calibration flights")


#: The Crazyflie 2.0 pack "crazyflie2_fw" (battery.hpp crazyflie2_fw_battery_params): the mean, spread and 10-90 %
#: range of R0 identified from the take-off sag of each of the shared flights (19 of 20: one log starts airborne), as
#: calibration/predict_crazyflie.py prints them [C]; the preset's r0 is the mean.
CRAZYFLIE2_R0_PRIOR = ResistancePrior(0.214, 0.033, 0.176, 0.264,
                                      "take-off sag of the 20 shared Crazyflie flights (calibration/predict_crazyflie.py)")
#: The before-flight baseline of the Crazyflie: V_landing = V_rest - a - b x airborne time, (a [V], b [V/s]) by
#: least squares on the 20 shared flights (calibration/predict_crazyflie.py) [C].
CRAZYFLIE2_LINE = (0.637, 0.00121)


def _is_crazyflie_fw(battery) -> bool:
    fw = _sym("battery_preset")("crazyflie2_fw")
    return (battery.ocv_table_points == fw.ocv_table_points and list(battery.ocv_table) == list(fw.ocv_table)
            and battery.series_cells == 1)


def default_prior(battery) -> ResistancePrior:
    """The calibrated prior for the Crazyflie firmware-OCV pack, else ResistancePrior.from_battery()."""
    return CRAZYFLIE2_R0_PRIOR if _is_crazyflie_fw(battery) else ResistancePrior.from_battery(battery)


def rest_current(inputs: FlightInputs, avionics_power: float) -> float:
    """The current drawn while the resting voltage is read: the avionics' power (motors off) over it [A]."""
    return float(avionics_power) / inputs.start_voltage if avionics_power > 0 else 0.0


@dataclass
class ModelGrid:
    """A flight's inputs on the model's steps (MODEL_STEP_S) from take-off: step k covers [t[k], t[k] + dt)."""

    t: np.ndarray          #: step start times [s]
    dt: float
    power: np.ndarray      #: mean electrical power from the trajectory [W]
    voltage: np.ndarray    #: mean logged voltage [V] (NaN where none)
    current: np.ndarray | None  #: mean logged current [A] (None: not logged; NaN where none)
    travelled: np.ndarray  #: distance along the trajectory at each step's start [m]

    def landing_mask(self, landing_s: float) -> np.ndarray:
        """The steps of the last LANDING_WINDOW_S before landing."""
        end = self.t + self.dt
        return end >= landing_s - LANDING_WINDOW_S


def model_grid(inputs: FlightInputs, step: float = MODEL_STEP_S) -> ModelGrid:
    """The power, logged voltage (and current) of ``inputs`` averaged over steps of ``step`` [s]."""
    n = max(1, int(math.floor((inputs.landing_s - inputs.takeoff_s) / step)))
    edges = inputs.takeoff_s + step * np.arange(n + 1)

    def means(t, v):
        idx = np.searchsorted(edges, t, side="right") - 1
        ok = (idx >= 0) & (idx < n) & np.isfinite(v)
        s = np.bincount(idx[ok], weights=v[ok], minlength=n)[:n]
        c = np.bincount(idx[ok], minlength=n)[:n]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(c > 0, s / np.maximum(c, 1), np.nan)

    power = means(inputs.t, inputs.power)
    # a step with no trajectory sample (a coarse trajectory) takes the power interpolated at its middle
    gap = ~np.isfinite(power)
    if gap.any():
        power[gap] = np.interp(edges[:-1][gap] + 0.5 * step, inputs.t, inputs.power)
    voltage = means(inputs.voltage_t, inputs.voltage)
    current = None
    if inputs.current is not None:
        current = means(inputs.current_t, inputs.current)
    trav = (np.interp(edges[:-1], inputs.t, inputs.travelled) if inputs.travelled is not None
            else np.full(n, np.nan))
    return ModelGrid(t=edges[:-1], dt=step, power=power, voltage=voltage, current=current, travelled=trav)


def estimator_params(battery, prior: ResistancePrior, rest_current_a: float = 0.0, **noise):
    """BatteryEstimatorParams for ``battery`` (BatteryParams) with R0 = the prior's mean and its spread as the
    prior standard deviation; ``noise``: other BatteryEstimatorParams fields."""
    b = _sym("BatteryParams")(**{k: getattr(battery, k) for k in (
        "series_cells", "capacity", "rc_resistance", "rc_time_constant", "ocv_coefficients", "ocv_table",
        "ocv_table_points", "initial_soc", "cutoff_cell_voltage")})
    b.r0 = float(prior.mean)
    p = _sym("BatteryEstimatorParams")(battery=b, r0_std=max(float(prior.std), 1e-3),
                                       rest_current=float(rest_current_a), **noise)
    p.validate()
    return p


def take_off_resistance(inputs: FlightInputs, battery, rest_current_a: float = 0.0,
                        window: float = TAKEOFF_WINDOW_S) -> float:
    """R0 per cell [Ohm] from the sag when the power steps from (almost) zero to hover at take-off: the pack's OCV
    at rest (the resting voltage plus the drop of the avionics' current through R0 + R_1), minus the polarisation
    V_1, minus the mean voltage over the first ``window`` s airborne, over the mean current then (the trajectory's
    power over that voltage). Solved by a few fixed-point steps (the rest correction needs R0 itself). Raises
    PredictionError when the log shows no step: airborne within its first REST_WINDOW_S, or no sag."""
    if inputs.takeoff_s < inputs.log_start_s + REST_WINDOW_S:
        raise PredictionError(f"the log is airborne within its first {REST_WINDOW_S:g} s: no resting voltage before "
                              "the take-off, so no take-off sag")
    m = (inputs.voltage_t >= inputs.takeoff_s) & (inputs.voltage_t < inputs.takeoff_s + window)
    v = inputs.voltage[m]
    v = v[np.isfinite(v)]
    if len(v) == 0:
        raise PredictionError(f"no logged voltage in the first {window:g} s airborne: the take-off sag is unknown")
    pm = (inputs.t >= inputs.takeoff_s) & (inputs.t < inputs.takeoff_s + window)
    p_air = float(np.mean(inputs.power[pm])) if np.any(pm) else float(inputs.power[0])
    v_air = float(np.mean(v))
    ns = battery.series_cells
    r1 = float(battery.rc_resistance[0])
    r0 = float(battery.r0)
    i_air = p_air / v_air
    for _ in range(5):
        ocv = inputs.start_voltage + ns * (r0 + r1) * rest_current_a
        v1 = r1 * rest_current_a
        r0 = ((ocv - v_air) / ns - v1) / i_air
        if not r0 > 0.0:
            raise PredictionError(f"no sag at take-off: {v_air:.3f} V over the first {window:g} s airborne against "
                                  f"{inputs.start_voltage:.3f} V at rest")
    return r0


def _forecast(est, power: np.ndarray, dt: float):
    f, trace = est.forecast(np.ascontiguousarray(power, dtype=float), dt)
    return f, np.asarray(trace, dtype=float)


def _landing(trace: np.ndarray, land: np.ndarray) -> float:
    """Mean forecast voltage over the landing window; NaN when the cut-off comes first."""
    v = trace[land]
    return float(np.mean(v)) if len(v) and np.all(np.isfinite(v)) else math.nan


@dataclass
class BeforeFlight:
    """Before flight: the trajectory and the resting voltage only (prior R0, with its spread as an interval)."""

    t: np.ndarray               #: model step end times [s]
    predicted: np.ndarray       #: forecast terminal voltage [V] (NaN from the cut-off on)
    landing_v: float            #: forecast landing voltage [V] (NaN: empty before landing)
    interval_v: tuple           #: landing voltage at the prior's high and low R0 [V] (NaN where empty)
    empty_at_s: float           #: time at which the cut-off is reached [s] (NaN: not before landing)
    start_soc: float
    r0: float
    logged_landing_v: float


@dataclass
class InFlight:
    """In flight at ``at_s``: the estimator fed the voltage so far, the rest of the trajectory forecast."""

    at_s: float
    landing_v: float            #: forecast landing voltage [V] (NaN: empty before landing)
    empty_at_s: float           #: time at which the cut-off is reached [s] (NaN: beyond the horizon)
    remaining_time_s: float     #: from at_s to the cut-off, the trajectory then its mean power held [s] (inf: beyond)
    remaining_distance_m: float  #: along the trajectory from at_s to its end or the cut-off [m]
    soc: float                  #: estimated SOC at at_s
    soc_std: float
    r0: float                   #: estimated R0 per cell [Ohm]
    r0_std: float
    line_landing_v: float       #: the baseline: the straight line through the voltage so far, at landing [V]
    logged_landing_v: float
    used_current: bool          #: the logged current was used (else the trajectory's power over the voltage)


def _logged_landing(inputs: FlightInputs) -> float:
    tv, vv = inputs.voltage_t, inputs.voltage
    m = (tv >= inputs.landing_s - LANDING_WINDOW_S) & (tv <= inputs.landing_s) & np.isfinite(vv)
    return float(np.mean(vv[m])) if np.any(m) else math.nan


def _check_pack(inputs: FlightInputs, battery) -> None:
    full = battery.series_cells * float(_sym("cell_open_circuit_voltage")(battery, 1.0))
    empty = battery.series_cells * float(_sym("cell_open_circuit_voltage")(battery, 0.0))
    v0 = inputs.start_voltage
    if not (empty - 0.3 * battery.series_cells <= v0 <= full + 0.15 * battery.series_cells):
        raise PredictionError(f"the resting voltage at take-off, {v0:.3f} V, cannot be the battery model's pack "
                              f"({battery.series_cells}S, OCV {empty:.2f}-{full:.2f} V): pass the logged pack with "
                              "--battery (e.g. NsCAPACITY)")


def before_flight(inputs: FlightInputs, battery, prior: ResistancePrior | None = None, *,
                  avionics_power: float = 0.0, grid: ModelGrid | None = None, **noise) -> BeforeFlight:
    """The before-flight prediction: the pack from its resting voltage (avionics current counted), R0 the prior's
    mean, the RC branch of ``battery``, drawn the trajectory's power; the interval from the prior's 10-90 % R0."""
    _check_pack(inputs, battery)
    prior = prior or default_prior(battery)
    g = grid or model_grid(inputs)
    i_rest = rest_current(inputs, avionics_power)
    est = _sym("BatteryEstimator")(estimator_params(battery, prior, i_rest, **noise))
    land = g.landing_mask(inputs.landing_s)
    out = []
    for r0 in (prior.mean, prior.high, prior.low):
        est.reset_from_rest(inputs.start_voltage)
        e = est.estimate
        est.reset(e.soc, float(r0), e.rc_voltage)
        f, trace = _forecast(est, g.power, g.dt)
        out.append((f, trace))
    (f, trace), (_, hi_r), (_, lo_r) = out
    est.reset_from_rest(inputs.start_voltage)
    empty = inputs.takeoff_s + f.empty_after if f.empty else math.nan
    return BeforeFlight(t=g.t + g.dt, predicted=trace, landing_v=_landing(trace, land),
                        interval_v=(_landing(hi_r, land), _landing(lo_r, land)), empty_at_s=empty,
                        start_soc=float(est.estimate.soc), r0=float(prior.mean),
                        logged_landing_v=_logged_landing(inputs))


def in_flight(inputs: FlightInputs, battery, at_s: float, prior: ResistancePrior | None = None, *,
              avionics_power: float = 0.0, grid: ModelGrid | None = None, **noise) -> InFlight:
    """The in-flight prediction at ``at_s`` (log time [s], between take-off and landing): the core's
    BatteryEstimator from the resting voltage, fed each model step's logged voltage up to at_s with the logged
    current where there is one (else the trajectory's power), then its forecast over the rest of the trajectory;
    beside it the straight line through the airborne voltage logged so far."""
    _check_pack(inputs, battery)
    if not (math.isfinite(at_s) and inputs.takeoff_s <= at_s <= inputs.landing_s):
        raise PredictionError(f"--at {at_s!r} s is not within the flight (take-off {inputs.takeoff_s:.2f} s, landing "
                              f"{inputs.landing_s:.2f} s)")
    prior = prior or default_prior(battery)
    g = grid or model_grid(inputs)
    est = _sym("BatteryEstimator")(estimator_params(battery, prior, rest_current(inputs, avionics_power), **noise))
    est.reset_from_rest(inputs.start_voltage)
    k = int(np.searchsorted(g.t + g.dt, at_s, side="right"))  # steps that ended by at_s
    used_current = False
    if k:
        if g.current is not None and np.any(np.isfinite(g.current[:k])):
            used_current = True
            for j in range(k):
                if np.isfinite(g.current[j]) and np.isfinite(g.voltage[j]):
                    est.update_current(g.dt, float(g.voltage[j]), float(g.current[j]))
                else:
                    est.update_power(g.dt, float(g.voltage[j]) if np.isfinite(g.voltage[j]) else math.nan,
                                     float(g.power[j]))
        else:
            est.update_power_series(np.ascontiguousarray(g.voltage[:k]), np.ascontiguousarray(g.power[:k]), g.dt)
    rest = g.power[k:]
    hold = float(np.mean(rest)) if len(rest) else float(g.power[-1])
    tail = np.full(int(ENDURANCE_HORIZON_S / g.dt), hold)
    f, trace = _forecast(est, np.concatenate([rest, tail]), g.dt)
    land = g.landing_mask(inputs.landing_s)[k:]
    landing_v = _landing(trace[:len(rest)], land) if len(rest) else float(est.estimate.voltage)
    t_now = g.t[k] if k < len(g.t) else inputs.landing_s
    empty_at = t_now + f.empty_after if f.empty else math.nan
    if f.empty and f.empty_after < len(rest) * g.dt:  # the cut-off comes before the trajectory's end
        dist = float(np.interp(t_now + f.empty_after, g.t, g.travelled) - np.interp(t_now, g.t, g.travelled))
    else:
        dist = float(inputs.travelled[-1] - np.interp(t_now, g.t, g.travelled))
    e = est.estimate
    return InFlight(at_s=float(at_s), landing_v=landing_v, empty_at_s=empty_at,
                    remaining_time_s=float(f.empty_after) if f.empty else math.inf,
                    remaining_distance_m=dist, soc=float(e.soc), soc_std=float(e.soc_std), r0=float(e.r0),
                    r0_std=float(e.r0_std), line_landing_v=line_extrapolation(inputs, at_s),
                    logged_landing_v=_logged_landing(inputs), used_current=used_current)


def line_extrapolation(inputs: FlightInputs, at_s: float) -> float:
    """The in-flight baseline: the least-squares straight line in time through the voltage logged from take-off to
    ``at_s``, at the middle of the landing window [V] (NaN with fewer than 2 samples)."""
    tv, vv = inputs.voltage_t, inputs.voltage
    m = (tv >= inputs.takeoff_s) & (tv <= at_s) & np.isfinite(vv)
    if np.count_nonzero(m) < 2 or np.ptp(tv[m]) <= 0:
        return math.nan
    b, a = np.polyfit(tv[m] - inputs.takeoff_s, vv[m], 1)
    return float(a + b * (inputs.landing_s - 0.5 * LANDING_WINDOW_S - inputs.takeoff_s))


def line_before_flight(inputs: FlightInputs, line: tuple) -> float:
    """The before-flight baseline: V_rest - a - b x airborne time [V] (``line`` = (a, b), fitted on calibration
    flights)."""
    a, b = line
    return float(inputs.start_voltage - a - b * (inputs.landing_s - inputs.takeoff_s))


def predict_voltage_at(flight, at: float, *, vehicle="crazyflie2_decks", battery="crazyflie2_fw",
                       start_voltage: float | None = None, smoothing: float = SMOOTHING_S,
                       rate_hz: float | None = None, airborne_altitude: float = 0.2,
                       prior: ResistancePrior | None = None, line: tuple | None = None) -> dict:
    """``quadpath-analyze --predict-voltage --at T``: the in-flight prediction at ``at`` s after take-off (a replay of
    the core's estimator on the log), the before-flight one, and the baselines beside them, as plain data
    (in_flight_text() prints it). Raises PredictionError naming the problem."""
    v, pw, b, vlabel, blabel = _params(vehicle, battery)
    inputs = flight_inputs(flight, v, pw, start_voltage=start_voltage, smoothing=smoothing, rate_hz=rate_hz,
                           airborne_altitude=airborne_altitude)
    if not (isinstance(at, (int, float)) and math.isfinite(at) and at >= 0):
        raise PredictionError(f"--at must be a time >= 0 s after take-off, got {at!r}")
    airborne = inputs.landing_s - inputs.takeoff_s
    if at > airborne:
        raise PredictionError(f"--at {at:g} s is after landing: the flight is airborne for {airborne:.1f} s")
    prior = prior or default_prior(b)
    if line is None and _is_crazyflie_fw(b):
        line = CRAZYFLIE2_LINE
    g = model_grid(inputs)
    bf = before_flight(inputs, b, prior, avionics_power=pw.avionics_power, grid=g)
    inf = in_flight(inputs, b, inputs.takeoff_s + at, prior, avionics_power=pw.avionics_power, grid=g)
    return {"file": str(flight) if not isinstance(flight, Flight) else "flight", "vehicle": vlabel, "battery": blabel,
            "takeoff_s": inputs.takeoff_s, "landing_s": inputs.landing_s, "at_s": float(at),
            "start_voltage_v": inputs.start_voltage, "start_voltage_source": inputs.start_voltage_source,
            "cutoff_v": b.series_cells * b.cutoff_cell_voltage, "prior": vars(prior).copy(),
            "before_flight": {"landing_v": bf.landing_v, "interval_v": list(bf.interval_v),
                              "empty_at_s": bf.empty_at_s, "start_soc": bf.start_soc, "r0": bf.r0,
                              "line_landing_v": line_before_flight(inputs, line) if line else math.nan},
            "in_flight": {k: getattr(inf, k) for k in inf.__dataclass_fields__},
            "logged_landing_v": bf.logged_landing_v, "notes": list(inputs.notes)}


def _volts_or_verdict(v: float, empty_at: float, cutoff: float) -> str:
    if math.isfinite(v):
        return f"{v:.3f} V"
    if math.isfinite(empty_at):
        return f"empty at t = {empty_at:.1f} s, below cut-off ({cutoff:.2f} V)"
    return "n/a"


def in_flight_text(s: dict) -> str:
    """The lines ``quadpath-analyze --predict-voltage --at T`` prints (``s``: predict_voltage_at(), or
    {"file": ..., "error": ...})."""
    if "error" in s:
        return f"voltage prediction at T: {s.get('file', '?')}: {s['error']}\n"
    bf, inf, cut = s["before_flight"], s["in_flight"], s["cutoff_v"]
    lo, hi = bf["interval_v"]
    def end(v):
        return f"{v:.3f} V" if math.isfinite(v) else "empty before landing"
    # interval_v holds the landing at the prior's high R0 first (the low end), then at its low R0
    iv = f" (R0 {s['prior']['high']:.3f} to {s['prior']['low']:.3f} Ohm: {end(lo)} to {end(hi)})"
    lines = [f"voltage prediction: {s['file']} (vehicle {s['vehicle']}; battery {s['battery']})",
             f"  take-off {s['takeoff_s']:.2f} s, landing {s['landing_s']:.2f} s; resting voltage "
             f"{s['start_voltage_v']:.3f} V ({s['start_voltage_source']})",
             f"  before flight (R0 {bf['r0']:.3f} Ohm, the prior): landing "
             f"{_volts_or_verdict(bf['landing_v'], bf['empty_at_s'], cut)}{iv}",
             "  before-flight baseline (straight line in time): "
             + (f"{bf['line_landing_v']:.3f} V" if math.isfinite(bf["line_landing_v"])
                else "none (no calibration flights for this pack)"),
             f"  in flight at {s['at_s']:g} s after take-off (estimator on the voltage so far"
             + (", with the logged current" if inf["used_current"] else ", current = power / voltage") + f"): SOC "
             f"{100 * inf['soc']:.1f} +- {100 * inf['soc_std']:.1f} %, R0 {inf['r0']:.3f} +- {inf['r0_std']:.3f} Ohm",
             f"    landing {_volts_or_verdict(inf['landing_v'], inf['empty_at_s'], cut)}; remaining "
             + (f"{inf['remaining_time_s']:.0f} s" if math.isfinite(inf["remaining_time_s"])
                else f"> {ENDURANCE_HORIZON_S:g} s")
             + f" to the cut-off, {inf['remaining_distance_m']:.1f} m of the trajectory",
             "    in-flight baseline (straight line through the voltage so far): "
             + (f"{inf['line_landing_v']:.3f} V" if math.isfinite(inf["line_landing_v"]) else "n/a (< 2 samples)"),
             f"  logged landing voltage (mean of the last {LANDING_WINDOW_S:g} s): {s['logged_landing_v']:.3f} V"]
    lines += [f"  note: {n}" for n in s.get("notes", [])]
    return "\n".join(lines) + "\n"
