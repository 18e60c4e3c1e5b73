"""The power model fitted from a real PX4 log, checked on what it did not see (issue 20, item 4).

    python calibration/fit_px4_power.py [SAMPLES_DIR]

For each PX4 log of shared/samples/px4 (or SAMPLES_DIR/px4) that has a current sensor (an airborne V x I and a
trajectory: ``quadpath.analysis.fit.read_samples``; the others are listed with the reason they are skipped):

1. the fit on the whole flight (``fit_power_model``): what it fitted and fixed, R^2, rms residual, samples;
2. the hold-out: the fit on the first half of the airborne power samples (by time), then the electrical energy of
   the second half predicted from the second half's trajectory alone, against the logged energy (V x I, trapezoid
   over the same samples) and against the naive baseline, the first half's mean power x the second half's duration.

The base vehicle (the fields not fitted) is ``BASE``: the shared flights do not state their rotors; the log's own
``BAT_N_CELLS`` etc. are not needed (power is measured at the pack). Prints a markdown table; exit code 0 when at
least one log was evaluated, 1 otherwise.
"""
from __future__ import annotations

import glob
import os
import sys

import numpy as np

from quadpath.analysis import fit  # noqa: E402  (the installed quadpath, as the other calibration scripts)
from quadpath.errors import PredictionError  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))

#: The vehicle the fit starts from, per log (fields not fitted stay at these values): motor_failure.ulg is a
#: hexacopter (MANIFEST.md) of ~1.2 kW on 6S; its propellers are not in the log: 10-inch (R = 0.127 m) [E].
BASE = {"motor_failure.ulg": "ardrone2,rotor_count=6,rotor_radius=0.127,body_drag_area=0.05,max_thrust=200"}
DEFAULT_BASE = "ardrone2"


def samples_dir() -> str:
    if len(sys.argv) > 1:
        return sys.argv[1]
    return os.environ.get("QUADPATH_SAMPLES", os.path.normpath(os.path.join(HERE, "..", "..", "shared", "samples")))


def holdout(s: fit.PowerSamples, base: str) -> dict:
    t0, t1 = float(s.t_power[0]), float(s.t_power[-1])
    mid = 0.5 * (t0 + t1)
    first, second = s.window(t0, mid), s.window(mid, t1)
    res = fit.fit_power_model([first], base=base)
    logged = fit.electrical_energy_wh(second)
    model = fit.electrical_energy_wh(second, fit.predict_power(second, res.vehicle, res.power))
    naive = float(np.mean(first.power_w)) * second.duration / 3600.0
    return {"fit": res, "split_s": mid, "logged_wh": logged, "model_wh": model, "naive_wh": naive,
            "model_err": 100.0 * (model / logged - 1.0), "naive_err": 100.0 * (naive / logged - 1.0),
            "first_samples": len(first.t_power), "second_samples": len(second.t_power),
            "second_s": second.duration}


def main() -> int:
    root = samples_dir()
    logs = sorted(glob.glob(os.path.join(root, "px4", "*.ulg")))
    if not logs:
        print(f"fit_px4_power: no PX4 logs under {root}/px4", file=sys.stderr)
        return 1
    rows, evaluated = [], 0
    print(f"# The power model fitted from the PX4 logs of {root}/px4 (quadpath.analysis.fit)\n")
    for f in logs:
        name = os.path.basename(f)
        try:
            s = fit.read_samples(f)
            if len(s.t_power) < 2 * fit.MIN_SAMPLES:
                raise PredictionError(f"{name}: {len(s.t_power)} airborne power samples (need {2 * fit.MIN_SAMPLES} "
                                      "for a hold-out)")
        except PredictionError as e:
            print(f"- skipped {name}: {e}")
            continue
        base = BASE.get(name, DEFAULT_BASE)
        whole = fit.fit_power_model([s], base=base)
        print(f"\n## {name} (base {base})\n")
        print("```")
        print(fit.format_fit(whole))
        print("```")
        h = holdout(s, base)
        evaluated += 1
        rows.append((name, whole, h))
        print(f"\nhold-out: fitted on {h['first_samples']} samples before t = {h['split_s']:.1f} s "
              f"(R^2 {h['fit'].r2:.3f}, rms {h['fit'].rms_w:.1f} W; fitted "
              f"{', '.join(h['fit'].fitted) or 'none'}), second half {h['second_s']:.1f} s, "
              f"{h['second_samples']} samples")
    if rows:
        print("\n| log | whole flight: R^2 | rms [W] | samples | mean [W] | 2nd half logged [Wh] | model [Wh] | "
              "model error | naive (1st-half mean x time) [Wh] | naive error |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name, whole, h in rows:
            print(f"| {name} | {whole.r2:.3f} | {whole.rms_w:.1f} | {whole.samples} | {whole.mean_power_w:.0f} | "
                  f"{h['logged_wh']:.3f} | {h['model_wh']:.3f} | {h['model_err']:+.1f} % | {h['naive_wh']:.3f} | "
                  f"{h['naive_err']:+.1f} % |")
        wins = sum(abs(h["model_err"]) < abs(h["naive_err"]) for _, _, h in rows)
        print(f"\nthe model beats the naive baseline on {wins} of {len(rows)} log(s)")
    return 0 if evaluated else 1


if __name__ == "__main__":
    sys.exit(main())
