"""The figures of one analysed log (``quadpath-analyze --plot``): PNGs drawn with matplotlib (Agg backend) from the
analysis's own ``Flight``, in the analysis so that the per-file pipeline (``analyze_file``, in a worker process too)
draws them without importing ``quadpath.plotting``, which sits above it and re-exports ``plot_log_flight``.
"""
from __future__ import annotations

import os
import re

import numpy as np

__all__ = ["plot_log_flight", "pyplot", "safe_name", "FONT"]

#: matplotlib font sizes of every quadpath figure.
FONT = {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 9,
        "xtick.labelsize": 9, "ytick.labelsize": 9, "figure.titlesize": 12}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed) with quadpath's font sizes."""
    try:
        import matplotlib
    except ImportError:
        raise ImportError("--plot needs the matplotlib package: pip install matplotlib",
                          name="matplotlib") from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(FONT)
    return plt


def safe_name(name: str) -> str:
    """``name`` with every run of characters other than letters, digits, ``.``, ``-`` and ``_`` made one ``_``."""
    return re.sub(r"[^\w.-]+", "_", name)


def plot_log_flight(flight, path, energy_series, errors, out_dir: str, stem: str) -> list[str]:
    """quadpath-analyze --plot: the PNGs of one analysed log (XY and 3-D flown vs reference path, speed over time
    with the tracking error under it, SOC and voltage over time; each titled with the log's file name; time from the
    log's zero, as the analysis counts it). Writes the
    PNGs for one flight into ``out_dir`` (created); returns their paths. Never overwrites:
    an existing name (or a symlink) gets a numeric suffix."""
    plt = pyplot()
    from ..io.files import create_unique

    os.makedirs(out_dir, exist_ok=True)
    stem_title = stem  # the file name as the user knows it, on every plot
    stem = safe_name(stem)
    written = []

    def save(fig, kind):
        if fig._suptitle is None:
            fig.suptitle(f"{stem_title}: {kind}", fontsize=9)
        # created exclusively: never over an existing file, never through a symlink (dangling or not), and
        # two workers (-j) plotting inputs of the same name each get their own file
        name, f = create_unique(out_dir, f"{stem}_{kind}", ".png")
        with f:
            fig.savefig(f, format="png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(name)

    p = flight.position
    ref = np.asarray(path.points) if path is not None else None
    if ref is not None and ref.shape[1] != 3:
        ref = ref.T
    fig, ax = plt.subplots(figsize=(6, 5))
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference path")
    ax.plot(p[:, 0], p[:, 1], lw=1.2, label=f"flown ({flight.position_source.split(' ')[0]})")
    if flight.reconstructed is not None and flight.logged is not None:
        ax.plot(flight.reconstructed[:, 0], flight.reconstructed[:, 1], lw=0.8, alpha=0.7, label="dead-reckoned")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("XY: flown vs reference path" if ref is not None else "XY: flown path")
    save(fig, "xy")

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1, label="reference path")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.2, label="flown")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("3-D: flown vs reference path" if ref is not None else "3-D: flown path")
    save(fig, "3d")

    # speed and, under it on the same time axis, the tracking error (one figure: the two read together)
    has_err = errors is not None and len(errors) > 0
    if has_err:
        fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    else:
        fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(flight.t, flight.speed, lw=0.8, label="speed")
    if flight.desired_speed is not None:
        ax.plot(flight.desired_speed[0], flight.desired_speed[1], lw=0.8, label="V_d")
    ax.set_ylabel("speed [m/s]")
    ax.legend(loc="best", fontsize=8)
    if has_err:
        t_err = flight.t if flight.airborne.all() else flight.t[flight.airborne]
        ax_e.plot(t_err[:len(errors)], errors, lw=0.8, color="C3", label="distance to the path")
        ok = np.isfinite(errors)
        if np.any(ok):
            r = float(np.sqrt(np.mean(errors[ok] ** 2)))
            ax_e.axhline(r, color="k", ls="--", lw=0.8, label=f"RMSE {r:.3f} m")
        ax_e.set_ylabel("tracking error [m]")
        ax_e.legend(loc="best", fontsize=8)
        ax_e.set_xlabel("t [s]")
    else:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{stem_title}: speed" + (" and tracking error" if has_err else ""), fontsize=9)
    save(fig, "speed")

    if energy_series or "voltage" in flight.electrical or "soc" in flight.electrical:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax2 = ax.twinx()
        es = energy_series or {}
        # the log's own remaining, and the model's SOC started from it (the model alone starts from a full pack,
        # which the log may contradict: model_soc)
        from .energy import model_soc

        if "soc" in flight.electrical:
            ax.plot(*flight.electrical["soc"], color="C0", label="SOC (logged remaining)")
        model = model_soc(es, flight.electrical)
        if model is not None:
            ax.plot(model[0], model[1], color="C2", ls="--", label=f"SOC ({model[2]})")
        elif "soc" in es and "soc" not in flight.electrical:
            ax.plot(es["t"], es["soc"], color="C0", label="SOC")
        if "voltage" in flight.electrical:
            ax2.plot(*flight.electrical["voltage"], color="C1", lw=0.8, label="voltage (logged)")
        elif "model_voltage" in es:
            ax2.plot(es["model_t"], es["model_voltage"], color="C1", lw=0.8, label="voltage (model)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("SOC [%]")
        ax2.set_ylabel("voltage [V]")
        fig.legend(loc="upper right", fontsize=8)
        save(fig, "battery")
    return written
