"""The power model fitted from a vehicle's own logs (issue 20, item 4): ``quadpath-fit LOG... --out vehicle.spec``.

What a log gives: the electrical power V x I the pack delivered (PX4 ``battery_status``, ArduPilot ``BAT``, a tlog's
``BATTERY_STATUS`` / ``SYS_STATUS``: any format the analyzer reads, through ``analyze_file(..., keep=...)``), and the
trajectory flown (``vehicle_local_position``, ``XKF1``, ...). The power the model predicts along that trajectory is
``analysis.voltage.trajectory_power`` (positions smoothed and differentiated twice, T n = m (a + g e_z) + D, the
core's PowerModel), compared with the logged power at the logged power's samples, airborne only.

What it can identify, and how: the model is P = (kappa T v_i + T V_a + P_0 (1 + k mu^2)) / eta + P_avionics with
T = m |a + g| + drag. Along a flight the f^1.5 term (induced, f the specific thrust) and the climb term m g v_z / eta
separate the mass (hover power) from the drive efficiency; the constant is P_0 / eta + P_avionics; the V^2 terms are
drag and the profile's advance term. Which of the candidates (:data:`FITTABLE`) a set of logs identifies is decided
by the fit itself: a Levenberg-Marquardt least squares over all of them, then the least identified one (largest
relative standard error, above ``max_rel_stderr``) is fixed at the base's value and the rest refitted, until every
one left is identified. The rest (rotor count and radius, kappa, tip speed, ...) are the base spec's (``--base``,
default the ardrone2 preset): give a foreign vehicle's rotors there (``--base "rotor_count=6,rotor_radius=0.19"``).

``quadpath-fit`` exit codes: 0 fitted and written; 1 the logs hold no usable power and trajectory (or the fit is not
physical); 2 bad command line, unreadable input, or an existing --out file without --force.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import sys
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..errors import PredictionError, QuadpathError

__all__ = ["FITTABLE", "PowerSamples", "FitResult", "samples_from_flight", "read_samples", "predict_power",
           "fit_power_model", "format_fit", "main"]

#: The parameters a fit may identify: (name, owner struct, what it is). The first is the hover power's (the mass).
FITTABLE = (("mass", "vehicle", "take-off mass [kg] (hover power)"),
            ("profile_power_hover", "power", "rotor profile power in hover [W] (the induced/profile split)"),
            ("rotor_drag", "vehicle", "linear drag per unit mass [1/s]"),
            ("motor_efficiency", "power", "drive efficiency (motor; the ESC's is kept) [-]"),
            ("avionics_power", "power", "constant electronics load [W]"))
_NAMES = tuple(n for n, _, _ in FITTABLE)
_OWNER = {n: o for n, o, _ in FITTABLE}
#: A parameter whose relative standard error exceeds this after a fit is not identified by the logs: fixed.
MAX_REL_STDERR = 0.05
#: Fewest electrical samples (airborne, finite, V > 0, I > 0) a fit needs.
MIN_SAMPLES = 8
#: Electrical samples are kept this far inside the trajectory's span [s] (the smoothing's edge effects).
EDGE_S = 0.5
#: The trajectory is thinned to about this step [s] before the fit (finer is below the smoothing's reach).
TRAJECTORY_STEP_S = 0.05


@dataclass
class PowerSamples:
    """One flight's logged electrical power at its own samples, and the trajectory to predict it from."""

    name: str
    t_position: np.ndarray   #: times of the positions [s]
    position: np.ndarray     #: (N, 3) world ENU [m]
    t_power: np.ndarray      #: times of the electrical samples [s] (inside the positions' airborne span)
    power_w: np.ndarray      #: logged V x I [W]
    notes: list = field(default_factory=list)

    def window(self, t0: float, t1: float) -> "PowerSamples":
        """The samples of [t0, t1] (the trajectory kept whole around them, for the smoothing)."""
        k = (self.t_power >= t0) & (self.t_power <= t1)
        return PowerSamples(f"{self.name}[{t0:.1f}-{t1:.1f} s]", self.t_position, self.position, self.t_power[k],
                            self.power_w[k], list(self.notes))

    @property
    def duration(self) -> float:
        return float(self.t_power[-1] - self.t_power[0]) if len(self.t_power) > 1 else 0.0


@dataclass
class FitResult:
    """What ``fit_power_model`` found: the fitted vehicle and power parameters (the base's for every field not
    fitted), which were fitted (value, relative standard error) and which fixed (value, why), and the fit's quality
    over the samples used: R^2, the rms residual [W], the sample count, the mean logged power [W]."""

    vehicle: object                  #: VehicleParams
    power: object                    #: PowerParams
    base: str
    fitted: dict                     #: name -> (value, relative standard error)
    fixed: dict                      #: name -> (value, reason)
    r2: float
    rms_w: float
    samples: int
    mean_power_w: float
    flights: list                    #: names of the flights used
    smoothing_s: float = 0.2         #: sigma of the position smoothing used [s]
    notes: list = field(default_factory=list)

    def spec_lines(self) -> list[str]:
        """The spec file: the base, then FIELD=VALUE for every fitted field (``--vehicle @FILE`` of quadpath-plan,
        quadpath-analyze and quadpath-sim-vehicle; ``quadpath.vehicle_from_spec`` / ``power_from_spec``)."""
        out = [f"# quadpath-fit: the power model fitted from {len(self.flights)} flight(s), {self.samples} samples, "
               f"R^2 {self.r2:.3f}, rms residual {self.rms_w:.2f} W over a mean of {self.mean_power_w:.1f} W "
               f"(positions smoothed by {self.smoothing_s:g} s)"]
        out += [f"# flight: {f}" for f in self.flights]
        out += [f"# fixed at the base's value: {n} = {v:.6g} ({why})" for n, (v, why) in self.fixed.items()]
        out.append(self.base)
        for n, (v, err) in self.fitted.items():
            out.append(f"{n}={v:.6g}  # fitted, +-{100 * err:.1f} %")
        return out

    def to_dict(self) -> dict:
        return {"base": self.base, "smoothing_s": self.smoothing_s,
                "fitted": {n: {"value": v, "rel_stderr": e} for n, (v, e) in self.fitted.items()},
                "fixed": {n: {"value": v, "reason": r} for n, (v, r) in self.fixed.items()}, "r2": self.r2,
                "rms_w": self.rms_w, "samples": self.samples, "mean_power_w": self.mean_power_w,
                "hover_power_w": hover_power(self.vehicle, self.power), "flights": list(self.flights),
                "notes": list(self.notes)}


def _core():
    from .. import _core as core

    return core


def hover_power(vehicle, power) -> float:
    """Electrical hover power [W] of the vehicle with the power model."""
    return float(_core().PowerModel(power).hover_power(vehicle))


def samples_from_flight(flight, name: str = "flight") -> PowerSamples:
    """The airborne electrical power V x I and the trajectory of an assembled analysis Flight
    (``analyze_file(..., keep=...)["flight"]``). PredictionError when the log has no usable power or positions."""
    if getattr(flight, "battery_issue", ""):
        raise PredictionError(f"{name}: the logged battery signals are not physical ({flight.battery_issue})")
    if getattr(flight, "no_position", ""):
        raise PredictionError(f"{name}: no trajectory ({flight.no_position})")
    el = flight.electrical or {}
    if "voltage" not in el or "current" not in el:
        have = ", ".join(sorted(el)) or "none"
        raise PredictionError(f"{name}: needs a logged voltage and current (electrical signals: {have})")
    tv, v = (np.asarray(x, dtype=float) for x in el["voltage"])
    ti, i = (np.asarray(x, dtype=float) for x in el["current"])
    if len(ti) < 2 or len(tv) < 2:
        raise PredictionError(f"{name}: fewer than 2 voltage/current samples")
    ok_i = np.isfinite(i) & (i > 0.0)  # a current of -1 (PX4: not measured) or 0 is no measurement
    if not ok_i.any():
        raise PredictionError(f"{name}: the logged current is never positive (no current sensor)")
    volts = np.interp(ti, tv, v) if not np.array_equal(ti, tv) else v
    t = np.asarray(flight.t, dtype=float)
    p = np.asarray(flight.position, dtype=float)
    air = np.asarray(flight.airborne, dtype=bool) & np.all(np.isfinite(p), axis=1)
    if air.sum() < 3:
        raise PredictionError(f"{name}: fewer than 3 airborne positions")
    first, last = np.flatnonzero(air)[[0, -1]]
    tp, pp = t[first:last + 1], p[first:last + 1]
    keep = np.all(np.isfinite(pp), axis=1)
    tp, pp = tp[keep], pp[keep]
    order = np.concatenate([[True], np.diff(tp) > 0])
    tp, pp = tp[order], pp[order]
    step = max(1, int(TRAJECTORY_STEP_S / max(float(np.median(np.diff(tp))), 1e-9))) if len(tp) > 1 else 1
    if step > 1:  # a denser log is thinned: the smoothing keeps nothing finer, and each fit step costs less
        tp, pp = np.append(tp[:-1:step], tp[-1]), np.vstack([pp[:-1:step], pp[-1:]])
    k = ok_i & np.isfinite(volts) & (volts > 0.0) & (ti >= tp[0] + EDGE_S) & (ti <= tp[-1] - EDGE_S)
    notes = []
    dropped = int(np.count_nonzero(~k & (ti >= tp[0]) & (ti <= tp[-1])))
    if dropped:
        notes.append(f"{name}: {dropped} electrical samples in the airborne span not used (current <= 0, NaN, or "
                     f"within {EDGE_S:g} s of its ends)")
    return PowerSamples(name, tp, pp, ti[k], (volts * i)[k], notes)


def read_samples(filename: str, options=None) -> PowerSamples:
    """PowerSamples of one log, any format the analyzer reads. PredictionError / QuadpathError naming the problem."""
    from .analyze import analyze_file

    keep: dict = {}
    res = analyze_file(filename, options, keep=keep)
    flight = keep.get("flight")
    if flight is None:
        raise PredictionError(f"{filename}: {res.get('error') or 'no flight assembled'}")
    return samples_from_flight(flight, os.path.basename(str(filename)))


def _smoothing(smoothing: Optional[float]) -> float:
    from .voltage import SMOOTHING_S

    return SMOOTHING_S if smoothing is None else float(smoothing)


def predict_power(samples: PowerSamples, vehicle, power, smoothing: Optional[float] = None) -> np.ndarray:
    """The model's electrical power [W] at ``samples.t_power`` along the flown trajectory
    (``analysis.voltage.trajectory_power``, still air)."""
    from .voltage import trajectory_power

    tu, watts = trajectory_power(samples.t_position, samples.position, vehicle, power, _smoothing(smoothing))
    return np.interp(samples.t_power, tu, watts)


# ------------------------------------------------------------------------------------------------ the fit
def _copy(obj):
    """A copy of a bound parameter struct: every bound struct with read-write fields serialises its state from
    those fields (the bindings' shared state helper), so copy.copy is a field-by-field copy."""
    return copy.copy(obj)


def _to_u(name: str, value: float) -> float:
    if name == "motor_efficiency":  # in (0, 1): logit
        x = min(max(value, 1e-6), 1.0 - 1e-6)
        return math.log(x / (1.0 - x))
    return math.log(max(value, 1e-9))


def _from_u(name: str, u: float) -> float:
    if name == "motor_efficiency":
        return 1.0 / (1.0 + math.exp(-u))
    return math.exp(min(u, 700.0))


def _apply(vehicle, power, names, u):
    v, pw = _copy(vehicle), _copy(power)
    for n, x in zip(names, u):
        setattr(v if _OWNER[n] == "vehicle" else pw, n, _from_u(n, float(x)))
    return v, pw


def _residuals(samples, vehicle, power, names, u, smoothing):
    v, pw = _apply(vehicle, power, names, u)
    return np.concatenate([predict_power(s, v, pw, smoothing) - s.power_w for s in samples])


def _levenberg_marquardt(f, u0, iterations: int = 40):
    """Minimises |f(u)|^2 (f: residual vector), forward-difference Jacobian. Returns (u, J at u, r at u)."""
    u = np.asarray(u0, dtype=float).copy()
    r = f(u)
    lam = 1e-3
    cost = float(r @ r)
    jac = None
    for _ in range(iterations):
        h = 1e-6 * np.maximum(1.0, np.abs(u))
        jac = np.column_stack([(f(u + h[j] * np.eye(len(u))[j]) - r) / h[j] for j in range(len(u))])
        g = jac.T @ r
        a = jac.T @ jac
        improved = False
        for _ in range(12):
            step = np.linalg.solve(a + lam * np.diag(np.maximum(np.diag(a), 1e-12)), -g)
            un = u + step
            rn = f(un)
            cn = float(rn @ rn)
            if np.isfinite(cn) and cn < cost:
                u, r, lam = un, rn, max(lam / 3.0, 1e-9)
                improved = cost - cn > 1e-12 * max(cost, 1e-300)
                cost = cn
                break
            lam *= 4.0
        if not improved or np.max(np.abs(step)) < 1e-9:
            break
    h = 1e-6 * np.maximum(1.0, np.abs(u))
    jac = np.column_stack([(f(u + h[j] * np.eye(len(u))[j]) - r) / h[j] for j in range(len(u))])
    return u, jac, r


def _rel_stderr(names, u, jac, r) -> np.ndarray:
    """Relative standard errors of the parameters (from the covariance sigma^2 (J^T J)^-1 in u), inflated for
    residuals correlated in time (what a model that misses a little of the physics leaves): by (1 + rho) / (1 - rho),
    rho their lag-1 autocorrelation (the AR(1) effective sample size)."""
    dof = max(len(r) - len(u), 1)
    sigma2 = float(r @ r) / dof
    if len(r) > 2 and float(r @ r) > 0.0:
        rho = float(np.clip((r[1:] @ r[:-1]) / (r @ r), 0.0, 0.99))
        sigma2 *= (1.0 + rho) / (1.0 - rho)
    try:
        cov = sigma2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return np.full(len(u), math.inf)
    sd_u = np.sqrt(np.maximum(np.diag(cov), 0.0))
    out = []
    for n, x, s in zip(names, u, sd_u):
        if n == "motor_efficiency":  # d eta / d u = eta (1 - eta)
            eta = _from_u(n, x)
            out.append(s * (1.0 - eta))
        else:
            out.append(s)  # d x / x = d u in log space
    return np.where(np.isfinite(out), out, math.inf)


def _base_params(base: str):
    from .energy import vehicle_params

    try:
        return vehicle_params(base)
    except ValueError as e:
        raise ValueError(f"base {base!r}: {e}") from None


def _hover_mass(samples, vehicle, power, smoothing) -> float:
    """The mass whose model power along the flights has the logged mean (bisection on log m): the start."""
    target = float(np.mean(np.concatenate([s.power_w for s in samples])))

    def mean_power(m):
        v = _copy(vehicle)
        v.mass = m
        return float(np.mean(np.concatenate([predict_power(s, v, power, smoothing) for s in samples])))

    lo, hi = math.log(1e-3), math.log(200.0)
    if mean_power(math.exp(lo)) > target:
        return math.exp(lo)
    if mean_power(math.exp(hi)) < target:
        return math.exp(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if mean_power(math.exp(mid)) < target:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


def fit_power_model(flights: Sequence, base: str = "ardrone2", fit: Sequence[str] = _NAMES,
                    max_rel_stderr: float = MAX_REL_STDERR, smoothing: Optional[float] = None) -> FitResult:
    """Fits the power model to logged flights: ``flights`` = PowerSamples, analysis Flights or log file names.
    ``base``: the vehicle spec whose fields are kept where not fitted (preset, FIELD=VALUE items or @FILE);
    ``fit``: the candidates (a subset of FITTABLE's names); a candidate whose relative standard error stays above
    ``max_rel_stderr`` is fixed at the base's value (see the module doc). Returns a FitResult; PredictionError
    when there are too few samples or the fit is not physical, ValueError for bad arguments."""
    names = list(dict.fromkeys(fit))
    unknown = [n for n in names if n not in _NAMES]
    if unknown:
        raise ValueError(f"fit: unknown parameter(s) {', '.join(unknown)} (fittable: {', '.join(_NAMES)})")
    if not (math.isfinite(max_rel_stderr) and max_rel_stderr > 0.0):
        raise ValueError(f"max_rel_stderr: expected > 0, got {max_rel_stderr!r}")
    samples: list[PowerSamples] = []
    notes: list[str] = []
    for f in flights:
        if isinstance(f, PowerSamples):
            s = f
        elif isinstance(f, (str, os.PathLike)):
            s = read_samples(os.fspath(f))
        else:
            s = samples_from_flight(f)
        notes += s.notes
        if len(s.t_power) == 0:
            notes.append(f"{s.name}: no electrical sample in the airborne span: not used")
            continue
        samples.append(s)
    total = sum(len(s.t_power) for s in samples)
    if total < MIN_SAMPLES:
        raise PredictionError(f"too few airborne power samples to fit ({total}, need {MIN_SAMPLES}): the logs need "
                              "a voltage and a current (a current sensor) while flying")
    vehicle, power = _base_params(base)
    base_v, base_p = _copy(vehicle), _copy(power)
    fixed: dict = {}
    measured = np.concatenate([s.power_w for s in samples])
    if "mass" in names:  # start from the mass that gives the mean power: the rest of the fit is local
        vehicle.mass = _hover_mass(samples, vehicle, power, smoothing)
    start_v, start_p = _copy(vehicle), _copy(power)
    free = list(names)
    while True:
        if not free:
            u, r = np.zeros(0), _residuals(samples, vehicle, power, [], [], smoothing)
            errs = np.zeros(0)
            break
        u0 = [_to_u(n, getattr(start_v if _OWNER[n] == "vehicle" else start_p, n)) for n in free]
        with np.errstate(over="ignore", invalid="ignore"):  # a trial step far out is only rejected
            u, jac, r = _levenberg_marquardt(lambda x: _residuals(samples, start_v, start_p, free, x, smoothing), u0)
            errs = _rel_stderr(free, u, jac, r)
        if np.max(errs) <= max_rel_stderr:
            break
        # The least identified goes first; the mass (the hover power, which any airborne log pins down given the
        # rest) only when nothing else is left unidentified.
        rank = [(-1.0 if (n == "mass" and np.sum(errs > max_rel_stderr) > 1) else e) for n, e in zip(free, errs)]
        worst = int(np.argmax(rank))
        # The others restart from the fit so far; the least identified one goes back to the base's value.
        start_v, start_p = _apply(start_v, start_p, free, u)
        n = free.pop(worst)
        value = float(getattr(base_v if _OWNER[n] == "vehicle" else base_p, n))
        why = ("the fit is singular in it (no effect, or one the others give as well)"
               if not math.isfinite(errs[worst]) else
               "+-more than 1000 % when fitted" if errs[worst] > 10.0 else f"+-{100 * errs[worst]:.0f} % when fitted")
        fixed[n] = (value, f"not identified by these logs: {why}")
        setattr(start_v if _OWNER[n] == "vehicle" else start_p, n, value)
    v_fit, p_fit = _apply(start_v, start_p, free, u)
    for n in _NAMES:
        if n not in names and n not in fixed:
            fixed[n] = (float(getattr(v_fit if _OWNER[n] == "vehicle" else p_fit, n)), "not asked to fit")
    try:
        v_fit.validate()
        p_fit.validate()
    except ValueError as e:
        raise PredictionError(f"the fit is not physical with the base {base!r}: {e} (fitted "
                              + ", ".join(f"{n} = {getattr(v_fit if _OWNER[n] == 'vehicle' else p_fit, n):.4g}"
                                          for n in free) + "; a base field such as max_thrust may need the real "
                              "vehicle's value)") from None
    resid = np.concatenate([predict_power(s, v_fit, p_fit, smoothing) - s.power_w for s in samples])
    ss_tot = float(np.sum((measured - measured.mean()) ** 2))
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else math.nan
    fitted = {n: (float(getattr(v_fit if _OWNER[n] == "vehicle" else p_fit, n)), float(e)) for n, e in zip(free, errs)}
    return FitResult(vehicle=v_fit, power=p_fit, base=base, fitted=fitted, fixed=fixed, r2=r2,
                     rms_w=float(np.sqrt(np.mean(resid ** 2))), samples=int(total),
                     mean_power_w=float(measured.mean()), flights=[s.name for s in samples],
                     smoothing_s=_smoothing(smoothing), notes=notes)


def electrical_energy_wh(samples: PowerSamples, power_w: Optional[np.ndarray] = None) -> float:
    """Energy [Wh] of a power series at ``samples.t_power`` (trapezoid; the logged one unless ``power_w``)."""
    p = samples.power_w if power_w is None else power_w
    if len(p) < 2:
        return 0.0
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(samples.t_power))) / 3600.0


def format_fit(res: FitResult) -> str:
    """The fit as text: parameters fitted and fixed, hover power, quality."""
    out = [f"quadpath-fit: {len(res.flights)} flight(s), {res.samples} airborne power samples, mean "
           f"{res.mean_power_w:.1f} W",
           f"  fit quality: R^2 {res.r2:.3f}, rms residual {res.rms_w:.2f} W "
           f"({100 * res.rms_w / max(res.mean_power_w, 1e-12):.1f} % of the mean), {res.samples} samples",
           f"  hover power: {hover_power(res.vehicle, res.power):.1f} W at {res.vehicle.mass:.4g} kg",
           "  fitted:"]
    out += [f"    {n:20s} {v:10.5g}  +-{100 * e:.1f} %" for n, (v, e) in res.fitted.items()] or ["    (none)"]
    out.append(f"  fixed (base {res.base}):")
    out += [f"    {n:20s} {v:10.5g}  {why}" for n, (v, why) in res.fixed.items()] or ["    (none)"]
    out += [f"  note: {n}" for n in res.notes]
    return "\n".join(out)


def _write_new(filename: str, text: str, force: bool) -> None:
    flags = os.O_WRONLY | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | (os.O_TRUNC if force else os.O_EXCL)
    try:
        fd = os.open(filename, flags, 0o644)
    except FileExistsError:
        raise QuadpathError(f"{filename!r} exists: not overwritten (--force to replace it)") from None
    except OSError as e:
        raise QuadpathError(f"cannot write {filename!r}: {e.strerror}") from None
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog="quadpath-fit",
        description="Fits the power model (hover power/mass, induced/profile split, drag, drive efficiency, "
                    "avionics power: those the logs identify) to logged voltage x current against the flown "
                    "trajectory, prints the fit's quality and writes a vehicle spec for --vehicle @FILE "
                    "(quadpath-plan, quadpath-analyze, quadpath-sim-vehicle). Exit codes: 0 fitted, 1 no usable "
                    "data or not physical, 2 bad command line or input.")
    parser.add_argument("logs", nargs="+",
                        help="flight logs (ULog, DataFlash, tlog, MCAP, ...: any the analyzer reads)")
    parser.add_argument("--out", default=None, help="write the fitted vehicle spec here")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file")
    parser.add_argument("--base", default="ardrone2",
                        help="vehicle spec kept where not fitted: preset, FIELD=VALUE items or @FILE (default "
                             "%(default)s); give the rotors of your vehicle here (rotor_count=6,rotor_radius=0.19)")
    parser.add_argument("--fit", default=",".join(_NAMES),
                        help="parameters to try to fit, comma-separated (default: %(default)s)")
    parser.add_argument("--max-rel-stderr", type=float, default=MAX_REL_STDERR,
                        help="fix a parameter whose relative standard error is above this (default %(default)g)")
    parser.add_argument("--smoothing", type=float, default=None,
                        help="sigma of the position smoothing before differentiation [s] (default: the voltage "
                             "prediction's, 0.2 s)")
    parser.add_argument("--format", choices=["text", "json"], default="text")
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    names = [n.strip() for n in args.fit.split(",") if n.strip()]
    if args.out and os.path.lexists(args.out) and not args.force:  # refused before any work
        print(f"quadpath-fit: {args.out!r} exists: not overwritten (--force to replace it)", file=sys.stderr)
        return 2
    samples = []
    try:
        for f in args.logs:
            if not os.path.isfile(f):
                print(f"quadpath-fit: {f}: not a readable file", file=sys.stderr)
                return 2
            try:
                samples.append(read_samples(f))
            except PredictionError as e:
                print(f"quadpath-fit: {e}: skipped", file=sys.stderr)
        if not samples:
            print("quadpath-fit: no log gives an airborne power and trajectory", file=sys.stderr)
            return 1
        res = fit_power_model(samples, base=args.base, fit=names, max_rel_stderr=args.max_rel_stderr,
                              smoothing=args.smoothing)
    except PredictionError as e:
        print(f"quadpath-fit: {e}", file=sys.stderr)
        return 1
    except (ValueError, QuadpathError) as e:
        print(f"quadpath-fit: {e}", file=sys.stderr)
        return 2
    if args.out:
        try:
            _write_new(args.out, "\n".join(res.spec_lines()) + "\n", args.force)
        except QuadpathError as e:
            print(f"quadpath-fit: {e}", file=sys.stderr)
            return 2
    if args.format == "json":
        d = res.to_dict()
        d["out"] = args.out
        print(json.dumps(d, indent=2))
    else:
        print(format_fit(res))
        if args.out:
            print(f"wrote {args.out} (use it as --vehicle @{args.out})")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
