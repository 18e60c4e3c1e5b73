"""The per-file pipeline: open (by content) -> extract (one streaming pass) -> flight (these three in
:mod:`quadpath.analysis.reading`) -> metrics -> energy -> the voltage prediction and the figures when asked.

:func:`analyze_file` never raises for a bad input file: it returns a result dict with ``error`` and an
``exit_code`` (see :mod:`quadpath.analysis.cli`), so many files can be analysed in parallel and one bad
file never stops the others. Results are plain data (picklable, JSON-able).
"""
from __future__ import annotations

import os

from .energy import EnergyOptions, consumed_energy  # noqa: F401 (EnergyOptions: re-exported)
from .flight import FlightOptions  # noqa: F401 (re-exported)
from .metrics import flight_metrics
from .reading import (  # noqa: F401 (the options, exit codes and reading step, re-exported where they were)
    EXIT_IMPLAUSIBLE,
    EXIT_INTERNAL,
    EXIT_NO_SIGNAL,
    EXIT_OK,
    EXIT_UNREADABLE,
    EXIT_USAGE,
    EXIT_WARNINGS,
    MAX_INFO_FIELDS,
    AnalyzeOptions,
    log_summary,
    failure,
    open_analysis_log,
    read_flight,
)


def load_reference_path(spec: str):
    """A quadpath.Path from a built-in spec ("ellipse", "hyperellipse:n=4", ...) or a CSV file."""
    from .. import paths

    return paths.from_spec(spec)


def _path_from_log(ref):
    import numpy as np

    from .. import paths

    pts = np.ascontiguousarray(ref.points, dtype=float)
    return paths.from_points(pts, closed=bool(ref.closed))


def analyze_file(path: str, options: AnalyzeOptions | None = None, reference_path=None,
                 keep: dict | None = None) -> dict:
    """Analyses one log; returns a result dict (never raises for a bad input). ``keep``, when given, receives
    the assembled ``Flight`` (``keep["flight"]``) and the reference path used (``keep["path"]``), for
    callers that compute more from the same arrays (``quadpath-fly``'s node checks)."""
    opt = options or AnalyzeOptions()
    res: dict = {"file": str(path), "warnings": [], "notes": [], "exit_code": EXIT_OK}
    log = None
    try:
        log = open_analysis_log(path, opt)
        flight = read_flight(log, opt, res, keep_reconstructed=bool(opt.plot_dir) or keep is not None)
        from .metrics import mode_segments

        if flight.modes is not None:
            res["mode_segments"] = mode_segments(flight)
        ref = reference_path
        if ref is None and opt.path_spec:
            ref = load_reference_path(opt.path_spec)
        if ref is not None:
            res["path"] = opt.path_spec or "given"
        elif flight.path is not None:
            try:
                ref = _path_from_log(flight.path)
                what = "position setpoints" if flight.path.name == "setpoints" else "path message"
                res["path"] = f"from the log ({what} on {flight.path.topic}, {len(flight.path.points)} points)"
            except ValueError as e:
                res["notes"].append(f"the log's reference ({flight.path.topic}) is no usable path ({e}): "
                                    "RMSE not computed")
        else:
            res["notes"].append("no reference path (--path or a path message in the log): RMSE not computed")
        metrics = flight_metrics(flight, ref)
        if keep is not None:
            keep.update(flight=flight, path=ref)
        energy = consumed_energy(flight, opt.energy, want_series=bool(opt.plot_dir))
        series = energy.pop("_series", None) if opt.plot_dir else None
        energy.pop("_series", None)
        errors = metrics.pop("_errors", None)
        metrics.update(energy)
        _windows(flight, metrics, res)
        res["metrics"] = metrics
        _plausibility(metrics, opt, res)
        if opt.predict_voltage:
            _predict(flight, opt, res)
        if opt.plot_dir:
            from .figures import plot_log_flight

            res["plots"] = plot_log_flight(flight, ref, series, errors, opt.plot_dir, os.path.basename(str(path)))
    except Exception as e:  # noqa: BLE001 (a bad file, or a bug: said in the result, never raised)
        res.update(failure(e, opt.debug))
    if log is not None:
        res.setdefault("warnings", [])
        for w in log.warnings:
            if w not in res["warnings"]:
                res["warnings"].append(w)
        if "summary" not in res and log.channels:
            res["summary"] = log_summary(log, None)
    return res


def _windows(flight, metrics: dict, res: dict) -> None:
    """The two windows, labelled: the whole log (what the autopilot reports) and the airborne span (the paper's,
    which the table's TD, time and energy cover)."""
    import numpy as np

    from .metrics import airborne_intervals, track_motion

    metrics["log_duration_s"] = res.get("summary", {}).get("duration_s")
    if np.any(flight.airborne):
        ta = flight.t[flight.airborne]
        metrics["airborne_from_s"], metrics["airborne_to_s"] = float(ta[0]), float(ta[-1])
    if not flight.no_position and len(flight.t) > 1 and not np.all(flight.airborne):
        whole = airborne_intervals(flight.t, np.ones(len(flight.t), dtype=bool))
        metrics["log_distance_m"] = track_motion(flight.t, flight.position, whole).distance_m
    elif not flight.no_position:
        metrics["log_distance_m"] = metrics.get("distance_m")
    metrics["windows"] = {
        "log": "the whole log, from its zero (" + (flight.zero or "its start") + "): log_duration_s, "
               "log_distance_m, log_energy_mah, log_logged_mah (the autopilot's own count at the log's end)",
        "airborne": f"the airborne span ({flight.airborne_source}"
                    + (f"; {res['window']}" if res.get("window") else "")
                    + "): airborne_s, distance_m, energy_*, mean/max speed, RMSE"}


def _plausibility(metrics: dict, opt: AnalyzeOptions, res: dict) -> None:
    """Figures no multirotor can have are not printed as a success (plausibility.py)."""
    from .plausibility import implausible

    cells = metrics.get("pack_cells")
    reasons = implausible(metrics, cells)
    if reasons:
        if opt.allow_implausible:
            res["warnings"] += [f"implausible (shown with --allow-implausible): {r}" for r in reasons]
        else:
            res["implausible"] = reasons
            res["exit_code"] = max(res["exit_code"], EXIT_IMPLAUSIBLE)


def _predict(flight, opt: AnalyzeOptions, res: dict) -> None:
    """--predict-voltage: the voltage trace from the trajectory (voltage.py) with --vehicle/--battery; a flight it
    cannot be made for says why, and the file's exit code becomes EXIT_NO_SIGNAL."""
    from ..errors import PredictionError
    from .energy import _battery_params
    from .voltage import SMOOTHING_S, predict_voltage

    try:
        p = predict_voltage(flight, vehicle=opt.energy.vehicle,
                            battery=(_battery_params(opt.energy), opt.energy.battery),
                            start_voltage=opt.start_voltage,
                            smoothing=SMOOTHING_S if opt.smoothing is None else opt.smoothing)
        res["voltage_prediction"] = p.summary()
    except PredictionError as e:
        res["voltage_prediction"] = {"error": str(e)}
        res["exit_code"] = max(res["exit_code"], EXIT_NO_SIGNAL)
    if opt.predict_at is not None:
        from .voltage import predict_voltage_at

        try:
            res["voltage_prediction_at"] = predict_voltage_at(
                flight, opt.predict_at, vehicle=opt.energy.vehicle, battery=opt.energy.battery or "crazyflie2_fw",
                start_voltage=opt.start_voltage, smoothing=SMOOTHING_S if opt.smoothing is None else opt.smoothing)
        except PredictionError as e:
            res["voltage_prediction_at"] = {"error": str(e)}
            res["exit_code"] = max(res["exit_code"], EXIT_NO_SIGNAL)


