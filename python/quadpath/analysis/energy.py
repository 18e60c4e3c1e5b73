"""Consumed energy of a flight: % SOC, Wh and mAh, and which source gave them.

Sources, first available wins (the output names the one used):

1. ``current``: the logged discharge current drives the battery model (``quadpath.Battery``, the sim's
   Thevenin LiPo model, models.md section 4): SOC by coulomb counting dSOC/dt = -I / (3600 Q), mAh = ∫I dt,
   Wh = ∫V I dt with the logged voltage when there is one, else the model's terminal voltage.
2. ``soc``: a logged state of charge (AR.Drone ``batteryPercent``, a BMS estimate): ΔSOC between the
   first and last airborne seconds; mAh = ΔSOC Q; Wh through the model's OCV (∫ N_s OCV dQ).
3. ``voltage``: a logged pack voltage only: SOC at the start and end from the inverted OCV(SOC) polynomial
   (an estimate: a loaded pack reads low by about I R0).
4. ``power model``: no electrical signal: electrical power from the flown speed (``quadpath.PowerModel``,
   level flight at the measured horizontal speed, models.md section 3) drawn from the battery model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .flight import Flight

#: Samples used at each end to read a start/end SOC or voltage (median) [s].
END_WINDOW_S = 2.0
#: Battery-model step when driving it from a series [s] (the load is averaged over each step).
MODEL_STEP_S = 0.05


@dataclass
class EnergyOptions:
    battery: str = "ardrone2_3s1050"  #: quadpath battery preset (models.md section 4: 3S 1050 mAh)
    capacity_mah: float | None = None  #: overrides the preset's capacity
    vehicle: str = "ardrone2"          #: vehicle / power preset for source 4
    source: str = "auto"               #: auto | current | soc | voltage | model

    def __post_init__(self):
        if self.source not in ("auto", "current", "soc", "voltage", "model"):
            raise ValueError(f"energy source must be auto, current, soc, voltage or model, got {self.source!r}")
        if self.capacity_mah is not None and not (self.capacity_mah > 0 and np.isfinite(self.capacity_mah)):
            raise ValueError(f"capacity_mah must be > 0, got {self.capacity_mah!r}")


def _battery_params(opt: EnergyOptions):
    import quadpath

    if not hasattr(quadpath, "battery_preset"):
        return None
    p = quadpath.battery_preset(opt.battery)
    if opt.capacity_mah is not None:
        p.capacity = opt.capacity_mah / 1000.0
    return p


def _capacity_mah(opt: EnergyOptions, params) -> float:
    if opt.capacity_mah is not None:
        return opt.capacity_mah
    if params is not None:
        return params.capacity * 1000.0
    return 1050.0  # the paper's pack (Section II), used when the battery model is not available


def _window(t: np.ndarray, t_start: float, t_end: float):
    return (t >= t_start) & (t <= t_end)


def _binned(t: np.ndarray, v: np.ndarray, step: float, t0: float, t1: float):
    """Means of a series over bins of ``step`` [s] (zero-order hold in between); NaN bins hold the last value."""
    n = max(1, int(np.ceil((t1 - t0) / step)))
    edges = t0 + step * np.arange(n + 1)
    edges[-1] = t1
    # integrate the ZOH series exactly over each bin
    cum = np.concatenate([[0.0], np.cumsum(v[:-1] * np.diff(t))]) if len(t) > 1 else np.zeros(1)
    at = np.interp(edges, t, cum) if len(t) > 1 else np.zeros(n + 1)
    widths = np.diff(edges)
    mean = np.divide(np.diff(at), widths, out=np.full(n, v[0] if len(v) else 0.0), where=widths > 0)
    return edges, mean


def _run_model(params, edges: np.ndarray, load: np.ndarray, kind: str):
    """Steps quadpath.Battery over the bins; returns (t, soc %, voltage, status note)."""
    import quadpath

    b = quadpath.Battery(params)
    soc = np.empty(len(load) + 1)
    volt = np.empty(len(load) + 1)
    soc[0] = b.state.soc * 100.0
    volt[0] = b.state.open_circuit_voltage if hasattr(b.state, "open_circuit_voltage") else np.nan
    note = ""
    step = b.step_current if kind == "current" else b.step_power
    for i, (dt, x) in enumerate(zip(np.diff(edges), load)):
        if dt <= 0:
            soc[i + 1], volt[i + 1] = soc[i], volt[i]
            continue
        st = step(float(x), float(dt))
        if str(st).endswith("Overload") and not note:
            note = f"battery model cannot deliver {x:.1f} W at t = {edges[i]:.1f} s (voltage collapse)"
        if str(st).endswith("Empty") and not note:
            note = f"battery model empty at t = {edges[i]:.1f} s"
        soc[i + 1] = b.state.soc * 100.0
        volt[i + 1] = b.state.voltage
    return soc, volt, b.state, note


def consumed_energy(flight: Flight, opt: EnergyOptions | None = None) -> dict:
    """{'energy_soc_pct', 'energy_wh', 'energy_mah', 'energy_source', '_series'} for the airborne span."""
    opt = opt or EnergyOptions()
    params = _battery_params(opt)
    cap = _capacity_mah(opt, params)
    el = flight.electrical
    if np.any(flight.airborne):
        ta = flight.t[flight.airborne]
        t_start, t_end = float(ta[0]), float(ta[-1])
    else:
        t_start, t_end = float(flight.t[0]), float(flight.t[-1])
    out = {"energy_soc_pct": float("nan"), "energy_wh": float("nan"), "energy_mah": float("nan"),
           "energy_source": "none"}
    order = ["current", "soc", "voltage", "model"] if opt.source == "auto" else [opt.source]
    for src in order:
        if src != "model" and src not in el:
            continue
        if src == "current":
            t, i = el["current"]
            m = _window(t, t_start, t_end)
            if np.count_nonzero(m) < 2:
                continue
            t, i = t[m], i[m]
            mah = float(np.trapezoid(i, t) / 3.6)
            out.update(energy_mah=mah, energy_soc_pct=100.0 * mah / cap)
            series = {"t": t}
            if "voltage" in el:
                tv, v = el["voltage"]
                vi = np.interp(t, tv, v)
                out["energy_wh"] = float(np.trapezoid(vi * i, t) / 3600.0)
                series["voltage"] = vi
                detail = "logged current (coulomb count) and logged voltage"
            else:
                detail = "logged current (coulomb count)"
            if params is not None:
                edges, load = _binned(t, i, MODEL_STEP_S, t[0], t[-1])
                soc, volt, state, note = _run_model(params, edges, load, "current")
                series.update(model_t=edges, soc=soc, model_voltage=volt)
                if "voltage" not in el:
                    out["energy_wh"] = float(state.consumed_energy)
                    detail = "logged current through the battery model (voltage from the model)"
                out["energy_soc_pct"] = float(state.consumed_soc * 100.0)
                if note:
                    detail += "; " + note
            elif "voltage" not in el:
                detail += "; Wh needs a voltage or the battery model (quadpath.Battery unavailable)"
            out["energy_source"] = detail
            out["_series"] = series
            return out
        if src == "soc":
            t, s = el["soc"]
            a = s[_window(t, t_start, min(t_end, t_start + END_WINDOW_S))]
            b = s[_window(t, max(t_start, t_end - END_WINDOW_S), t_end)]
            if len(a) == 0 or len(b) == 0:
                continue
            d = float(np.median(a) - np.median(b))
            out.update(energy_soc_pct=d, energy_mah=d / 100.0 * cap)
            if params is not None:
                out["energy_wh"] = _ocv_energy_wh(params, np.median(a) / 100.0, np.median(b) / 100.0)
            out["energy_source"] = "logged state of charge" + ("" if params is not None else "; Wh needs the battery model")
            out["_series"] = {"t": t, "soc": s}
            return out
        if src == "voltage":
            if params is None:
                continue
            t, v = el["voltage"]
            a = v[_window(t, t_start, min(t_end, t_start + END_WINDOW_S))]
            b = v[_window(t, max(t_start, t_end - END_WINDOW_S), t_end)]
            if len(a) == 0 or len(b) == 0:
                continue
            s0 = _soc_from_voltage(params, float(np.median(a)))
            s1 = _soc_from_voltage(params, float(np.median(b)))
            d = 100.0 * (s0 - s1)
            out.update(energy_soc_pct=d, energy_mah=d / 100.0 * cap,
                       energy_wh=_ocv_energy_wh(params, s0, s1),
                       energy_source="logged voltage through the inverted OCV(SOC) (estimate: reads high under load)")
            out["_series"] = {"t": t, "voltage": v}
            return out
        if src == "model":
            res = _power_model_energy(flight, opt, params, t_start, t_end)
            if res is not None:
                out.update(res)
                return out
    if out["energy_source"] == "none" and params is None:
        out["energy_source"] = "none (no current/SOC signal and the battery/power model is not available)"
    return out


def _ocv(params, soc: np.ndarray) -> np.ndarray:
    c = np.asarray(params.ocv_coefficients, dtype=float)
    return np.polynomial.polynomial.polyval(np.clip(soc, 0.0, 1.0), c)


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
    import quadpath

    if params is None or not hasattr(quadpath, "PowerModel"):
        return None
    pm = quadpath.PowerModel(quadpath.power_preset(opt.vehicle))
    vehicle = quadpath.vehicle_preset(opt.vehicle)
    m = _window(flight.t, t_start, t_end)
    t = flight.t[m]
    if len(t) < 2:
        return None
    p = flight.position[m]
    dt = np.diff(t)
    vh = np.divide(np.hypot(*np.diff(p[:, :2], axis=0).T), dt, out=np.zeros(len(dt)), where=dt > 0)
    edges, speed = _binned(t, np.concatenate([vh, vh[-1:]]), MODEL_STEP_S, t[0], t[-1])
    table_v = np.linspace(0.0, max(1.0, float(np.nanmax(speed)) * 1.01), 64)
    table_p = np.array([pm.level_flight_power(vehicle, float(v)) for v in table_v])
    power = np.interp(speed, table_v, table_p)
    soc, volt, state, note = _run_model(params, edges, power, "power")
    return {"energy_soc_pct": float(state.consumed_soc * 100.0), "energy_wh": float(state.consumed_energy),
            "energy_mah": float(state.consumed_charge),
            "energy_source": f"power model ({opt.vehicle}, level flight at the flown speed) through the battery model"
            + (f"; {note}" if note else ""),
            "_series": {"t": edges, "soc": soc, "model_voltage": volt, "power": power}}
