"""Consumed energy of a flight: % SOC, Wh and mAh, and which source gave them.

Sources, first available wins (the output names the one used):

1. ``current``: the logged discharge current drives the battery model (``quadpath.Battery``, the sim's
   Thevenin LiPo model, models.md section 4): SOC by coulomb counting dSOC/dt = -I / (3600 Q), mAh = ∫I dt,
   Wh = ∫V I dt with the logged voltage when there is one, else the model's terminal voltage.
2. ``soc``: a logged state of charge (AR.Drone ``batteryPercent``, a BMS estimate): ΔSOC between the
   first and last airborne seconds; mAh = ΔSOC Q; Wh through the model's OCV (∫ N_s OCV dQ).
3. ``voltage``: a logged pack voltage only: the start SOC from the first sample through the inverted
   OCV(SOC) polynomial, then the steady power whose battery-model voltage best fits the log (an estimate).
4. ``power model``: no electrical signal: electrical power from the flown speed (``quadpath.PowerModel``,
   level flight at the measured horizontal speed, models.md section 3) drawn from the battery model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .flight import Flight

#: Samples used at each end to read a start/end SOC or voltage (median) [s].
END_WINDOW_S = 2.0


#: quadpath's default pack where a log says nothing of its own: the paper's 3S 1050 mAh AR.Drone pack
#: (models.md section 4). It is never used where the log contradicts it (another cell count, or a pack the
#: log's parameters describe).
DEFAULT_BATTERY = "ardrone2_3s1050"


@dataclass
class EnergyOptions:
    #: battery spec: preset, NsCAPACITY (4s5000), FIELD=VALUE items or @FILE; None: the log's own pack
    #: (:func:`log_pack`), or DEFAULT_BATTERY where the log says nothing of its pack
    battery: str | None = None
    capacity_mah: float | None = None  #: overrides the preset's capacity
    vehicle: str = "ardrone2"          #: vehicle spec for source 4: preset, FIELD=VALUE items or @FILE
    source: str = "auto"               #: auto | current | soc | voltage | model

    def __post_init__(self):
        if self.source not in ("auto", "current", "soc", "voltage", "model"):
            raise ValueError(f"energy source must be auto, current, soc, voltage or model, got {self.source!r}")
        if self.capacity_mah is not None and not (self.capacity_mah > 0 and np.isfinite(self.capacity_mah)):
            raise ValueError(f"capacity_mah must be > 0, got {self.capacity_mah!r}")


def _sym(name: str):
    """A name of the C++ core (quadpath._core, which quadpath re-exports), or None."""
    try:
        from .. import _core
    except ImportError:
        return None
    return getattr(_core, name, None)


def resolve_spec(spec: str, what: str) -> str:
    """A --battery/--vehicle value as a spec string: ``@FILE`` is read (a regular file, bounded) and its
    lines joined by the core's ``spec_from_text``; anything else is the spec itself."""
    if not spec.startswith("@"):
        return spec
    from ..errors import LimitExceeded, UnreadableLogError
    from ..io.files import read_limited

    try:
        text = read_limited(spec[1:], 64 * 1024, f"{what} spec file").decode("utf-8", "replace")
    except (UnreadableLogError, LimitExceeded) as e:
        raise ValueError(f"{what} {spec!r}: {e}") from None
    return _sym("spec_from_text")(text)


def battery_params(spec: str):
    """BatteryParams from a --battery value (preset, NsCAPACITY, FIELD=VALUE items, @FILE): the core's one
    parser (quadpath.battery_from_spec), shared with quadpath-sim-vehicle. ValueError naming the problem."""
    return _sym("battery_from_spec")(resolve_spec(spec, "--battery"))


def vehicle_params(spec: str):
    """(VehicleParams, PowerParams) from a --vehicle value, through the core's parser."""
    s = resolve_spec(spec, "--vehicle")
    return _sym("vehicle_from_spec")(s), _sym("power_from_spec")(s)


def _battery_params(opt: EnergyOptions, spec: str | None = None):
    """BatteryParams of ``spec`` (default: --battery, else DEFAULT_BATTERY), with --capacity-mah applied."""
    if _sym("battery_from_spec") is None or _sym("Battery") is None:
        return None
    p = battery_params(spec or opt.battery or DEFAULT_BATTERY)
    if opt.capacity_mah is not None:
        p.capacity = opt.capacity_mah / 1000.0
    return p


# ---- the pack: from --battery, else from the log ----
#: A LiPo cell's voltage range over a flight, at rest full (4.35 V for HV cells) down to under load near empty
#: (3.3 V) [V] (models.md section 4: 4.2 V full, 3.0 V cut-off; an estimate of the usual span).
CELL_VOLTAGE_SPAN = (3.3, 4.35)
#: A cell at the top of a flight (the 95th percentile of the logged voltage: near rest, before the flight): where a
#: cell count is ambiguous from the voltage, the count nearest to it wins [V] (an estimate).
CELL_NOMINAL_V = 4.0
#: Parameters that state the pack: PX4 (BAT1_*, BAT_* before PX4 1.11), ArduPilot (BATT_CAPACITY [mAh]).
CELL_PARAMS = ("BAT1_N_CELLS", "BAT_N_CELLS")
CAPACITY_PARAMS = ("BAT1_CAPACITY", "BAT_CAPACITY", "BATT_CAPACITY")


def cells_from_voltage(v: float) -> int | None:
    """The cell count of a LiPo pack that reads ``v`` [V] at its fullest (an estimate; None below one cell)."""
    if not (np.isfinite(v) and v >= CELL_VOLTAGE_SPAN[0] * 0.9):
        return None
    lo = max(1, int(np.ceil(v / CELL_VOLTAGE_SPAN[1])))
    hi = max(lo, int(np.floor(v / CELL_VOLTAGE_SPAN[0])))
    return min(range(lo, hi + 1), key=lambda n: abs(v / n - CELL_NOMINAL_V))


@dataclass
class Pack:
    """The pack the energy figures are taken against."""

    spec: str | None  #: a battery spec for the model (None: no model, the capacity is unknown)
    cells: int | None
    capacity_mah: float | None  #: None: unknown, so no % SOC
    source: str  #: where it comes from, in words


def log_pack(opt: EnergyOptions, params: dict, electrical: dict) -> Pack:
    """The pack: --battery where given; else what the log's parameters say (PX4 BAT1_N_CELLS, BAT1_CAPACITY with
    -1 for unknown; ArduPilot BATT_CAPACITY) with the cell count from the voltage where no parameter gives it;
    else, where the log says nothing of its pack, DEFAULT_BATTERY unless the logged voltage contradicts it."""
    v_top = float("nan")
    if "voltage" in electrical:
        v = electrical["voltage"][1]
        v = v[np.isfinite(v)]
        if len(v):
            v_top = float(np.percentile(v, 95))
    if opt.battery:
        p = _battery_params(opt)
        cells = int(p.series_cells) if p is not None else None
        cap = opt.capacity_mah if opt.capacity_mah else (p.capacity * 1000.0 if p is not None else None)
        return Pack(opt.battery, cells, cap, f"--battery {opt.battery}")
    cells_par = next(((k, params[k]) for k in CELL_PARAMS if k in params), None)
    cap_par = next(((k, params[k]) for k in CAPACITY_PARAMS if k in params), None)
    v_cells = cells_from_voltage(v_top)
    if cells_par is not None or cap_par is not None:
        said = []
        cells = None
        if cells_par is not None and _positive(cells_par[1]):
            cells = int(round(float(cells_par[1])))
            said.append(f"{cells_par[0]} = {cells}")
        elif v_cells is not None:
            cells = v_cells
            said.append(f"{cells}S from the {v_top:.1f} V it reads (an estimate)")
        cap = None
        if opt.capacity_mah:
            cap = opt.capacity_mah
            said.append(f"--capacity-mah {cap:g}")
        elif cap_par is not None:
            said.append(f"{cap_par[0]} = {_fmt(cap_par[1])}")
            if _positive(cap_par[1]):
                cap = float(cap_par[1])
        spec = f"{cells}s{cap:g}" if (cells and cap) else None
        what = (f"{cells}S " if cells else "") + (f"{cap:.0f} mAh" if cap else "capacity unknown")
        return Pack(spec, cells, cap, f"{what}, from the log ({', '.join(said)})")
    default = _battery_params(opt, DEFAULT_BATTERY)
    d_cells = int(default.series_cells) if default is not None else 3
    if v_cells is not None and v_cells != d_cells and not _within(v_top, d_cells):
        cap = opt.capacity_mah
        spec = f"{v_cells}s{cap:g}" if cap else None
        return Pack(spec, v_cells, cap, f"{v_cells}S from the {v_top:.1f} V the log reads (an estimate), "
                    + (f"--capacity-mah {cap:g}" if cap else "capacity unknown: the log states no pack "
                       f"(quadpath's default {DEFAULT_BATTERY} is {d_cells}S, which the voltage contradicts)"))
    cap = opt.capacity_mah or (default.capacity * 1000.0 if default is not None else 1050.0)
    return Pack(DEFAULT_BATTERY, d_cells, cap, f"{DEFAULT_BATTERY}, quadpath's default (the paper's pack): the log "
                "states no pack of its own" + ("" if np.isfinite(v_top) else " and no voltage"))


def _positive(v) -> bool:
    try:
        return float(v) > 0 and np.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _fmt(v) -> str:
    try:
        f = float(v)
        return f"{f:g}"
    except (TypeError, ValueError):
        return str(v)


def _within(v: float, cells: int) -> bool:
    lo, hi = (cells * c for c in PACK_CELL_VOLTAGE_RANGE)
    return lo <= v <= hi


def _capacity_mah(opt: EnergyOptions, params) -> float:
    if opt.capacity_mah is not None:
        return opt.capacity_mah
    if params is not None:
        return params.capacity * 1000.0
    return 1050.0  # the paper's pack (Section II), used when the battery model is not available


#: The resting voltage at take-off is read over the log's first seconds [s] (motors off: before take-off).
REST_WINDOW_S = 0.5


def first_window_voltage(t: np.ndarray, v: np.ndarray, t_log: float) -> float:
    """The median of the finite voltage samples of the log's first REST_WINDOW_S seconds, NaN when there is none
    [V]: the pack at rest when the motors start later than that."""
    first = v[(t <= t_log + REST_WINDOW_S) & np.isfinite(v)]
    return float(np.median(first)) if len(first) else float("nan")


def resting_voltage(t: np.ndarray, v: np.ndarray, t_log: float, t_takeoff: float) -> tuple[float, bool]:
    """The pack's voltage at rest before take-off: first_window_voltage() when that window comes before take-off,
    else the first finite sample from take-off on (already under load: the returned flag is False). NaN when
    there is none. [V]"""
    if t_takeoff >= t_log + REST_WINDOW_S:
        rest = first_window_voltage(t, v, t_log)
        if np.isfinite(rest):
            return rest, True
    later = v[(t >= t_takeoff) & np.isfinite(v)]
    return (float(later[0]) if len(later) else float("nan")), False


def _window(t: np.ndarray, t_start: float, t_end: float):
    return (t >= t_start) & (t <= t_end)


def _span(t: np.ndarray, v: np.ndarray, t_start: float, t_end: float):
    """The (finite) series over [t_start, t_end] with its values at the window's ends interpolated where the series
    covers them, so that an integral counts the whole window, not only the part between its inner samples (a
    0.5 Hz battery message would otherwise lose up to 2 s at each end)."""
    a, b = max(t_start, float(t[0])), min(t_end, float(t[-1]))
    m = (t > a) & (t < b)
    if b <= a:
        return t[_window(t, t_start, t_end)], v[_window(t, t_start, t_end)]
    return (np.concatenate([[a], t[m], [b]]),
            np.concatenate([[np.interp(a, t, v)], v[m], [np.interp(b, t, v)]]))


#: Step of the battery-model input [s]: a denser series is averaged over bins this long first (the
#: charge of a zero-order-hold series is kept exactly; the RC branches' tau of 10-30 s makes 50 ms bins
#: invisible), so a long 200 Hz log needs no 200 Hz model output.
MODEL_STEP_S = 0.05


def _binned(t: np.ndarray, v: np.ndarray, step: float):
    """(bin edges, mean of the zero-order-hold series over each bin); the series itself when not denser."""
    if len(t) < 3 or (t[-1] - t[0]) / (len(t) - 1) >= step:
        return t, v
    n = max(1, int(np.ceil((t[-1] - t[0]) / step)))
    edges = t[0] + step * np.arange(n + 1)
    edges[-1] = t[-1]
    cum = np.diff(t)  # running integral of the zero-order hold, in place: one temporary
    cum *= v[:-1]
    np.cumsum(cum, out=cum)
    at = np.interp(edges[1:], t[1:], cum)
    at = np.concatenate([[0.0], at])
    mean = np.diff(at) / np.diff(edges)
    return edges, np.concatenate([mean, mean[-1:]])


def _run_model(params, t: np.ndarray, load: np.ndarray, kind: str):
    """Drives quadpath.Battery with a series (zero-order hold, the sim's batch helpers)."""
    t, load = _binned(t, load, MODEL_STEP_S)
    b = _sym("Battery")(params)
    r = b.discharge_current(t, load) if kind == "current" else b.discharge_power(t, load)
    status = np.asarray(r["status"])
    note = ""
    bad = np.flatnonzero(status != 0)
    if len(bad):
        names = {1: "empty (SOC 0 or cut-off voltage)", 2: "overloaded (cannot deliver the power)",
                 3: "given an invalid load"}
        k = int(status[bad[0]])
        note = f"battery model {names.get(k, f'status {k}')} from t = {t[bad[0]]:.1f} s ({len(bad)} samples)"
    return r, note


def consumed_energy(flight: Flight, opt: EnergyOptions | None = None, want_series: bool = True) -> dict:
    """{'energy_soc_pct', 'energy_wh', 'energy_mah', 'energy_source', '_series'} for the airborne span
    (``_series``: the time series for the plots; skip the copies with want_series=False)."""
    opt = opt or EnergyOptions()
    el = flight.electrical
    pack = log_pack(opt, getattr(flight, "params", {}) or {}, el)
    params = _battery_params(opt, pack.spec) if pack.spec else None
    cap = pack.capacity_mah if pack.capacity_mah else float("nan")  # NaN: no % against an unknown pack
    if np.any(flight.airborne):
        ta = flight.t[flight.airborne]
        t_start, t_end = float(ta[0]), float(ta[-1])
    else:
        t_start, t_end = float(flight.t[0]), float(flight.t[-1])
    out = {"energy_soc_pct": float("nan"), "energy_wh": float("nan"), "energy_mah": float("nan"),
           "energy_source": "none", "pack": pack.source, "pack_cells": pack.cells,
           "pack_capacity_mah": pack.capacity_mah}
    if not pack.capacity_mah:
        out["soc_note"] = (f"no % SOC: the pack's capacity is unknown ({pack.source}); pass --battery NsCAPACITY "
                           "(e.g. --battery 6s5000) or --capacity-mah for it")
    _autopilot_soc(el, t_start, t_end, out)
    _whole_log(el, out)
    bad = flight.battery_issue
    if bad and opt.source != "model":  # a battery signal that is not physical gives no energy figure
        out["energy_source"] = f"none: {bad}"
        return out
    order = ["current", "soc", "voltage", "model"] if opt.source == "auto" else [opt.source]
    for src in order:
        if src != "model" and src not in el:
            continue
        if src == "current":
            t, i = el["current"]
            if np.count_nonzero(_window(t, t_start, t_end)) < 2:
                continue
            t, i = _span(t, i, t_start, t_end)
            mah = float(np.trapezoid(i, t) / 3.6)  # the coulomb count of the log itself
            out.update(energy_mah=mah, energy_soc_pct=100.0 * mah / cap)
            series = {"t": t}
            if "voltage" in el:
                tv, v = el["voltage"]
                p = np.interp(t, tv, v)
                series["voltage"] = p.copy() if want_series else None
                p *= i  # electrical power V I, in place
                out["energy_wh"] = float(np.trapezoid(p, t) / 3600.0)
                del p
                detail = "logged current (coulomb count) and logged voltage"
            else:
                detail = "logged current (coulomb count)"
            mismatch = _pack_mismatch(params, el, t_start, t_end)
            if params is not None and mismatch:
                detail += f"; battery model not used: {mismatch}"
            elif params is not None:
                r, note = _run_model(params, t, i, "current")
                series.update(model_t=r["time"], soc=r["soc"] * 100.0, model_voltage=r["voltage"])
                if "voltage" not in el:
                    out["energy_wh"] = float(r["energy_wh"][-1])
                    detail = "logged current through the battery model (voltage from the model)"
                else:
                    detail = "logged current through the battery model, Wh from the logged voltage"
                if not note:  # an empty model stops counting: the log's own count stands then
                    out["energy_soc_pct"] = float(r["consumed_soc"][-1] * 100.0)
                    out["energy_mah"] = float(r["charge_mah"][-1])
                else:
                    detail += "; " + note + ": mAh and % from the log's coulomb count"
            elif "voltage" not in el:
                detail += "; Wh needs a voltage or the battery model (quadpath.Battery unavailable)"
            out["energy_source"] = detail
            out["_series"] = series
            _logged_totals(el, t_start, t_end, out)
            return out
        if src == "soc":
            t, s = el["soc"]
            a = s[_window(t, t_start, min(t_end, t_start + END_WINDOW_S))]
            b = s[_window(t, max(t_start, t_end - END_WINDOW_S), t_end)]
            if len(a) == 0 or len(b) == 0:
                continue
            jumps = soc_jumps(t, s, t_start, t_end)
            if jumps:
                out["energy_source"] = (f"none: the logged state of charge ({flight.sources.get('soc')}) {jumps}: "
                                        "an estimate, not a count of the charge drawn")
                return out
            d = float(np.median(a) - np.median(b))
            out.update(energy_soc_pct=d, energy_mah=d / 100.0 * cap)
            if params is not None:
                out["energy_wh"] = _ocv_energy_wh(params, np.median(a) / 100.0, np.median(b) / 100.0)
            out["energy_source"] = "logged state of charge" + ("" if params is not None else "; Wh needs the battery model")
            out["_series"] = {"t": t, "soc": s}
            return out
        if src == "voltage":
            if params is None:
                if opt.source == "voltage" or not any(k in el for k in ("current", "soc")):
                    out["energy_source"] = (f"none: a voltage alone needs the battery model of the pack, and the "
                                            f"pack's capacity is unknown ({pack.source}): pass --battery")
                continue
            mismatch = _pack_mismatch(params, el, t_start, t_end)
            if mismatch:
                out["energy_source"] = f"none: a voltage alone needs the battery model of the pack, but {mismatch}"
                return out
            t, v = el["voltage"]
            m = _window(t, t_start, t_end)
            if np.count_nonzero(m) < 2:
                continue
            v_rest, at_rest = resting_voltage(t, v, float(flight.t[0]), t_start)
            res = _voltage_fit(params, t[m], v[m], v_rest, at_rest)
            out.update(res)
            return out
        if src == "model":
            if flight.no_position:  # the model needs the flown speed
                continue
            res = _power_model_energy(flight, opt, params, t_start, t_end)
            if res is not None:
                out.update(res)
                return out
    if out["energy_source"] == "none" and params is None and not pack.capacity_mah:
        out["energy_source"] = f"none: no electrical signal, and the pack is unknown ({pack.source})"
    elif out["energy_source"] == "none" and params is None:
        out["energy_source"] = "none (no current/SOC signal and the battery/power model is not available)"
    elif out["energy_source"] == "none" and flight.no_position:
        out["energy_source"] = ("none: no electrical signal in the log, and no position for the power model "
                                f"({flight.no_position.split(':')[0]} never valid)")
    return out


#: Pack voltage per cell outside which a battery preset is not the logged pack [V] (LiPo: 3.0 V cut-off
#: to 4.35 V for HV cells, models.md section 4, with margins for sag under load).
PACK_CELL_VOLTAGE_RANGE = (2.8, 4.45)


def _pack_mismatch(params, el, t_start: float, t_end: float) -> str:
    """Why the battery preset is not the logged pack ("" when it may be): its cell count cannot give the
    logged voltage."""
    if params is None or "voltage" not in el:
        return ""
    t, v = el["voltage"]
    v = v[_window(t, t_start, t_end)]
    if not len(v):
        return ""
    med = float(np.median(v))
    lo, hi = (params.series_cells * c for c in PACK_CELL_VOLTAGE_RANGE)
    if lo <= med <= hi:
        return ""
    cells = med / 3.7
    return (f"the logged pack reads {med:.1f} V (about {max(1, round(cells))}S), the battery preset is "
            f"{params.series_cells}S {params.capacity * 1000:.0f} mAh: pass --battery NsCAPACITY (e.g. "
            f"--battery {max(1, round(cells))}s5000) for the % and the model")


#: A logged state of charge that moves by more than this between two samples jumps [percentage points]: PX4's
#: ``remaining`` re-estimates from the voltage (at arming, under a load step), it does not count charge.
SOC_JUMP_PCT = 3.0
#: ... and faster than this [%/s]: 2 %/s empties a pack in under a minute (72C), faster than any multirotor pack
#: is discharged (an estimate; 10-30C is usual), so a slower change is a low logging rate, not a jump.
SOC_MAX_RATE_PCT_S = 2.0


def soc_jumps(t: np.ndarray, soc: np.ndarray, t_start: float, t_end: float) -> str:
    """How a logged SOC [%] jumps in the window ("" when it moves smoothly)."""
    m = _window(t, t_start, t_end) & np.isfinite(soc)
    s = soc[m]
    if len(s) < 2:
        return ""
    d = np.diff(s)
    dt = np.diff(t[m])
    with np.errstate(divide="ignore", invalid="ignore"):
        fast = np.abs(d) > SOC_MAX_RATE_PCT_S * np.maximum(dt, 0.0)
    big = np.flatnonzero((np.abs(d) > SOC_JUMP_PCT) & fast)
    if not len(big):
        return ""
    k = int(big[np.argmax(np.abs(d[big]))])
    return (f"jumps {len(big)} time(s) by more than {SOC_JUMP_PCT:g} % between two samples (the largest "
            f"{d[k]:+.1f} % at t = {t[m][k + 1]:.1f} s)")


def _autopilot_soc(el, t_start: float, t_end: float, out: dict) -> None:
    """The autopilot's own remaining-based figure (PX4 ``remaining``, ArduPilot RemPct) over the window, checked
    for jumps: printed beside the count, never turned into mAh when it jumps."""
    if "soc" not in el:
        return
    t, s = el["soc"]
    m = _window(t, t_start, t_end) & np.isfinite(s)
    if np.count_nonzero(m) < 2:
        return
    v = s[m]
    out["logged_soc_start_pct"] = float(v[0])
    out["logged_soc_end_pct"] = float(v[-1])
    out["logged_soc_drop_pct"] = float(v[0] - v[-1])
    j = soc_jumps(t, s, t_start, t_end)
    if j:
        out["logged_soc_note"] = f"the autopilot's remaining {j}"


def _whole_log(el, out: dict) -> None:
    """The whole log's figures, which the autopilot reports (beside the airborne window's): the coulomb count of
    the whole current series and the autopilot's own consumed charge over the log (its count at the end less its
    count at the start)."""
    if "current" in el:
        t, i = el["current"]
        if len(t) >= 2:
            out["log_energy_mah"] = float(np.trapezoid(i, t) / 3.6)
            if "voltage" in el:
                tv, v = el["voltage"]
                out["log_energy_wh"] = float(np.trapezoid(np.interp(t, tv, v) * i, t) / 3600.0)
    if "charge_mah" in el:  # PX4 discharged_mah may count from before the log (49921 -> 50537): its change
        t, c = el["charge_mah"]
        c = c[np.isfinite(c)]
        if len(c) >= 2:
            out["log_logged_mah"] = float(c[-1] - c[0])


def _logged_totals(el, t_start: float, t_end: float, out: dict) -> None:
    """The autopilot's own consumed totals over the same span (PX4 discharged_mah, ArduPilot CurrTot and
    EnrgTot), beside the coulomb count: the cross-check."""
    for sig, key in (("charge_mah", "logged_mah"), ("energy_wh", "logged_wh")):
        if sig not in el:
            continue
        t, v = el[sig]
        ok = np.isfinite(v)
        t, v = t[ok], v[ok]
        if np.count_nonzero(_window(t, t_start, t_end)) >= 2:
            _tt, vv = _span(t, v, t_start, t_end)  # the counter at the window's ends, as the coulomb count
            out[key] = float(vv[-1] - vv[0])
    if "logged_mah" in out and np.isfinite(out.get("energy_mah", np.nan)) and out["logged_mah"] > 0:
        out["mah_difference_pct"] = 100.0 * (out["energy_mah"] - out["logged_mah"]) / out["logged_mah"]


def _voltage_fit(params, t: np.ndarray, v: np.ndarray, v_first: float, at_rest: bool = True) -> dict:
    """Energy from a logged voltage alone: the initial SOC from the resting voltage before take-off (else the
    first sample airborne, under load, which reads the SOC low) through the inverted OCV, then the constant electrical power whose battery-model voltage best fits the logged
    voltage over the flight (least squares, golden-section search). An estimate: it assumes a steady load."""
    p = params  # a fresh preset object per call of consumed_energy: safe to change
    p.initial_soc = min(1.0, max(0.0, _soc_from_voltage(params, v_first)))
    grid = np.linspace(t[0], t[-1], min(len(t), 2000))
    vg = np.interp(grid, t, v)
    Battery = _sym("Battery")

    def cost(power):
        r = Battery(p).discharge_power(grid, np.full(len(grid), power))
        return float(np.mean((np.asarray(r["voltage"]) - vg) ** 2)), r

    lo, hi = 0.0, float(Battery(p).max_power()) * 0.95
    g = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = cost(a)[0], cost(b)[0]
    for _ in range(60):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = cost(a)[0]
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = cost(b)[0]
        if hi - lo < 1e-3:
            break
    power = 0.5 * (lo + hi)
    rms, r = cost(power)
    return {"energy_soc_pct": float(r["consumed_soc"][-1] * 100.0), "energy_wh": float(r["energy_wh"][-1]),
            "energy_mah": float(r["charge_mah"][-1]),
            "energy_source": (f"logged voltage fitted by the battery model (estimate: steady {power:.1f} W load, "
                              f"start SOC {100 * p.initial_soc:.0f} % from the inverted OCV of the "
                              f"{'resting voltage before take-off' if at_rest else 'first voltage airborne, under load'}"
                              f", fit rms "
                              f"{np.sqrt(rms) * 1000:.0f} mV)"),
            "_series": {"t": t, "voltage": v, "model_t": grid, "soc": r["soc"] * 100.0,
                        "model_voltage": r["voltage"]}}


def _ocv(params, soc: np.ndarray) -> np.ndarray:
    """The cell's OCV at ``soc`` [V]: the core's (its table where the pack has one, else its polynomial)."""
    f = _sym("cell_open_circuit_voltage")
    s = np.clip(np.asarray(soc, dtype=float), 0.0, 1.0)
    if f is not None:
        return np.vectorize(lambda x: f(params, float(x)))(s)
    return np.polynomial.polynomial.polyval(s, np.asarray(params.ocv_coefficients, dtype=float))


def _soc_from_voltage(params, pack_voltage: float) -> float:
    grid = np.linspace(0.0, 1.0, 2001)
    ocv = _ocv(params, grid) * params.series_cells
    ocv = np.maximum.accumulate(ocv)  # monotone for the inversion
    return float(np.interp(pack_voltage, ocv, grid))


def _ocv_energy_wh(params, soc0: float, soc1: float) -> float:
    """∫ N_s OCV(SOC) dQ from soc1 to soc0 [Wh] (open-circuit energy of the charge drawn)."""
    s = np.linspace(soc1, soc0, 201)
    return float(np.trapezoid(_ocv(params, s) * params.series_cells, s) * params.capacity)


def _power_model_energy(flight: Flight, opt: EnergyOptions, params, t_start: float, t_end: float):
    PowerModel = _sym("PowerModel")
    if params is None or PowerModel is None:
        return None
    vehicle, power = vehicle_params(opt.vehicle)
    pm = PowerModel(power)
    m = _window(flight.t, t_start, t_end)
    t = flight.t[m]
    if len(t) < 2:
        return None
    p = flight.position[m]
    dt = np.diff(t)
    vh = np.divide(np.hypot(*np.diff(p[:, :2], axis=0).T), dt, out=np.zeros(len(dt)), where=dt > 0)
    vh = np.concatenate([vh, vh[-1:]])
    power = np.asarray(pm.level_flight_power(np.ascontiguousarray(vh), vehicle=vehicle), dtype=float)
    r, note = _run_model(params, t, power, "power")
    return {"energy_soc_pct": float(r["consumed_soc"][-1] * 100.0), "energy_wh": float(r["energy_wh"][-1]),
            "energy_mah": float(r["charge_mah"][-1]),
            "energy_source": f"power model ({opt.vehicle}, level flight at the flown horizontal speed) "
                             "through the battery model" + (f"; {note}" if note else ""),
            "_series": {"t": t, "model_t": r["time"], "soc": r["soc"] * 100.0, "model_voltage": r["voltage"],
                        "power": power}}


def model_soc(es: dict, el: dict):
    """(t, SOC [%], label) of the battery model, started from the logged remaining at the model's start when the
    log states one (the model's own start is a full pack, which the log may contradict), or None."""
    if "soc" not in es or "model_t" not in es:
        return None
    t = np.asarray(es["model_t"], dtype=float)
    s = np.asarray(es["soc"], dtype=float)
    if not len(t):
        return None
    if "soc" in el and len(el["soc"][0]):
        lt, ls = (np.asarray(a, dtype=float) for a in el["soc"])
        ok = np.isfinite(ls)
        if ok.any():
            start = float(np.interp(t[0], lt[ok], ls[ok]))
            return t, s - s[0] + start, f"battery model, from the logged {start:.0f} % at take-off"
    return t, s, f"battery model (starts full: {s[0]:.0f} %; the log states no remaining)"
