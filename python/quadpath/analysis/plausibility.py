"""Figures no multirotor can have: found, named with their reason, and never printed as a success.

:func:`implausible` looks at one analysed flight's metrics and returns the reasons (empty when every figure is
one a vehicle can have). The analyzer then gives the file the exit code ``EXIT_IMPLAUSIBLE`` (6) unless
``--allow-implausible`` asks to see the figures anyway; the row is still printed, with the reasons.

The bounds are generous on purpose: they catch a log that is broken (a clock jump, a block of positions a
thousand kilometres away, mixed frames), not a fast or a long flight. Each is an estimate, stated here:

- a flight (or a log) longer than a day: no multirotor flies a day on a battery (the longest multirotor flights
  on record are a few hours, tethered ones aside);
- a mean speed over 100 m/s, or a max speed over 150 m/s: racing quadrotors top out near 50 m/s (the fastest
  on record, about 90 m/s);
- a mean speed above the max speed (beyond 10 %, for the two come from different signals): the track and the
  velocity disagree, e.g. a position stream mixing frames;
- a mean current over 1000 A, a charge over 200 Ah, or an energy beyond what 200 Ah at the logged voltage
  holds: no multirotor pack (the heavy-lift packs are up to about 30-44 Ah);
- a pack voltage below 2.0 V per cell where the pack is believed (a LiPo cell is damaged below about 2.5 V;
  models.md section 4 puts the cut-off at 3.0 V).
"""
from __future__ import annotations

import math

#: The longest flight or log that is plausible [s] (one day).
MAX_FLIGHT_S = 86400.0
#: The highest plausible mean speed [m/s].
MAX_MEAN_SPEED_MPS = 100.0
#: The highest plausible max speed [m/s].
MAX_SPEED_MPS = 150.0
#: How far the mean speed may exceed the max speed (they come from different signals) [fraction].
MEAN_OVER_MAX_TOLERANCE = 0.10
#: The largest plausible mean current [A].
MAX_MEAN_CURRENT_A = 1000.0
#: The largest plausible pack charge drawn in one flight [mAh].
MAX_CHARGE_MAH = 200_000.0
#: A believed pack voltage below this per cell is no working LiPo [V].
MIN_CELL_VOLTAGE_V = 2.0


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def implausible(metrics: dict, cells: int | None = None) -> list[str]:
    """Reasons the figures of one flight are impossible (empty when they are plausible). ``cells``: the pack's
    cell count where it is known (for the voltage floor)."""
    out = []
    for key, what in (("duration_s", "log duration"), ("airborne_s", "airborne time")):
        v = metrics.get(key)
        if _finite(v) and v > MAX_FLIGHT_S:
            out.append(f"{what} {v:.4g} s is longer than a day ({MAX_FLIGHT_S:g} s): a clock jump in the log?")
    mean, top = metrics.get("mean_speed_mps"), metrics.get("max_speed_mps")
    if _finite(mean) and mean > MAX_MEAN_SPEED_MPS:
        out.append(f"mean speed {mean:.4g} m/s is over {MAX_MEAN_SPEED_MPS:g} m/s, faster than any multirotor")
    if _finite(top) and top > MAX_SPEED_MPS:
        out.append(f"max speed {top:.4g} m/s is over {MAX_SPEED_MPS:g} m/s, faster than any multirotor")
    if _finite(mean) and _finite(top) and top > 0 and mean > top * (1.0 + MEAN_OVER_MAX_TOLERANCE):
        out.append(f"mean speed {mean:.3g} m/s is above the max speed {top:.3g} m/s: the positions (TD / time) and "
                   "the velocities disagree (positions from mixed frames, or jumps in the track?)")
    cur = metrics.get("mean_current_a")
    if _finite(cur) and abs(cur) > MAX_MEAN_CURRENT_A:
        out.append(f"mean current {cur:.4g} A is over {MAX_MEAN_CURRENT_A:g} A, more than any multirotor pack gives")
    mah = metrics.get("energy_mah")
    if _finite(mah) and abs(mah) > MAX_CHARGE_MAH:
        out.append(f"charge {mah:.4g} mAh is over {MAX_CHARGE_MAH:g} mAh, more than any multirotor pack holds")
    wh, vmin = metrics.get("energy_wh"), metrics.get("min_voltage_v")
    vmax = metrics.get("max_voltage_v", vmin)
    if _finite(wh) and _finite(vmax) and vmax > 0 and abs(wh) > MAX_CHARGE_MAH / 1000.0 * vmax * 1.05:
        out.append(f"energy {wh:.4g} Wh is more than {MAX_CHARGE_MAH / 1000:g} Ah at the logged {vmax:.1f} V "
                   "holds: no pack of that voltage has it")
    if cells and _finite(vmin) and vmin < MIN_CELL_VOLTAGE_V * cells:
        out.append(f"min voltage {vmin:.2f} V is below {MIN_CELL_VOLTAGE_V:g} V per cell for a {cells}S pack: "
                   "no working LiPo reads that")
    return out
