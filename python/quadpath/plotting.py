"""PNG figures of simulated flights, like Figs. 5-8 of the paper (matplotlib, Agg backend)."""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Iterable, Optional

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .experiments import TableResult
    from .sim import FlightResult

__all__ = ["plot_paths", "plot_speeds", "plot_energy", "table_figures"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _reference(flight: "FlightResult") -> np.ndarray:
    return np.asarray(flight.path.points)  # (N, 3)


def plot_paths(flights: dict[str, "FlightResult"], filename: str, title: str = "") -> str:
    """3-D (top row) and XY (bottom row) views of the reference (red) and the flown path (black), one column per
    flight, like Figs. 5 and 7."""
    plt = _plt()
    n = len(flights)
    fig = plt.figure(figsize=(4.2 * n, 8.0))
    for i, (label, f) in enumerate(flights.items()):
        ref = _reference(f)
        rec = f.record
        ax = fig.add_subplot(2, n, i + 1, projection="3d")
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], color="tab:red", lw=1.0, label="reference")
        ax.plot(rec["x"], rec["y"], rec["z"], color="k", lw=0.8, label="flown")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"{label}\nRMSE {f.metrics['rmse']:.3f} m, {f.metrics['stop_reason']}", fontsize=9)
        ax2 = fig.add_subplot(2, n, n + i + 1)
        ax2.plot(ref[:, 0], ref[:, 1], color="tab:red", lw=1.0, label="reference")
        ax2.plot(rec["x"], rec["y"], color="k", lw=0.8, label="flown")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("y [m]")
        ax2.grid(True, lw=0.3)
        if i == 0:
            ax2.legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(filename, dpi=90)
    plt.close(fig)
    return filename


def plot_speeds(flight: "FlightResult", filename: str, title: str = "") -> str:
    """Commanded (red) and actual (black) body speeds v_ax, v_ay, v_az, w_az and V_d vs the actual speed V_a,
    like Figs. 6 and 8."""
    plt = _plt()
    rec = flight.record
    t = rec["time"]
    fig, axes = plt.subplots(5, 1, figsize=(9.0, 10.0), sharex=True)
    pairs = [("v_axc", "v_ax", "v_ax [m/s]"), ("v_ayc", "v_ay", "v_ay [m/s]"), ("v_azc", "v_az", "v_az [m/s]"),
             ("w_azc", "w_az", "w_az [rad/s]")]
    for ax, (c, a, lab) in zip(axes, pairs):
        ax.plot(t, rec[c], color="tab:red", lw=0.8, label="command")
        ax.plot(t, rec[a], color="k", lw=0.8, label="actual")
        ax.set_ylabel(lab)
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    speed = np.hypot(np.hypot(rec["vx_world"], rec["vy_world"]), rec["vz_world"])
    axes[4].plot(t, rec["desired_speed"], color="tab:red", lw=0.8, label="V_d")
    axes[4].plot(t, speed, color="k", lw=0.8, label="V_a")
    axes[4].set_ylabel("speed [m/s]")
    axes[4].set_xlabel("time [s]")
    axes[4].legend(fontsize=8, loc="upper right")
    axes[4].grid(True, lw=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(filename, dpi=90)
    plt.close(fig)
    return filename


def plot_energy(flights: dict[str, "FlightResult"], filename: str, title: str = "", x: str = "time") -> str:
    """SOC [%], terminal voltage [V] and power [W] of each flight against time or travelled distance."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.0), sharex=True)
    for label, f in flights.items():
        rec = f.record
        xs = rec["time"] if x == "time" else rec["travelled"]
        axes[0].plot(xs, 100.0 * rec["soc"], lw=1.0, label=label)
        axes[1].plot(xs, rec["voltage_v"], lw=0.8, label=label)
        axes[2].plot(xs, rec["power_w"], lw=0.6, label=label)
    axes[0].set_ylabel("SOC [%]")
    axes[1].set_ylabel("voltage [V]")
    axes[2].set_ylabel("power [W]")
    axes[2].set_xlabel("time [s]" if x == "time" else "travelled distance [m]")
    for ax in axes:
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(filename, dpi=90)
    plt.close(fig)
    return filename


def table_figures(result: "TableResult", out_dir: str) -> list[str]:
    """The figures of one reproduced table, written into out_dir; returns the file names."""
    fl = result.flights
    files: list[str] = []
    j = lambda name: os.path.join(out_dir, name)  # noqa: E731
    if result.name == "table1":
        files.append(plot_energy({f"{k} m/s": v for k, v in fl.items()}, j("table1_energy.png"),
                                 "Table I: 500 m straight path", x="distance"))
    elif result.name == "table2":
        files.append(plot_paths({"V_d = f(V_max, Gamma)": fl["profile"],
                                 f"V_d = {result.rows[0]['vd']}": fl["constant"]},
                                j("fig5_ellipse_paths.png"), "Fig. 5 (simulated): ellipse, 80 s"))
        files.append(plot_speeds(fl["profile"], j("fig6_ellipse_speeds.png"),
                                 "Fig. 6 (simulated): ellipse, V_d = f(V_max, Gamma)"))
    elif result.name == "table3":
        chosen = {f"V_d = {k} m/s": fl[k] for k in fl if k not in ("profile", "equal_rmse")}
        chosen["V_d = f(V_max, Gamma)"] = fl["profile"]
        files.append(plot_paths(chosen, j("fig7_hyperellipse_paths.png"), "Fig. 7 (simulated): hyperellipse, 180 s"))
        files.append(plot_speeds(fl["profile"], j("fig8_hyperellipse_speeds.png"),
                                 "Fig. 8 (simulated): hyperellipse, V_d = f(V_max = 3, Gamma)"))
    elif result.name == "table4":
        files.append(plot_energy({"V_d = f(V_max, Gamma)": fl["profile"], f"V_d = {result.rows[0]['vd']}": fl["constant"],
                                  "V_d = 1.5 m/s": fl["paper_constant"]}, j("table4_energy.png"),
                                 "Table IV: ellipse, 500 m", x="distance"))
    return files
