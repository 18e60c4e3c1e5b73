"""PNG figures (matplotlib, Agg backend): simulated flights, named after the paper's Figs. 5-8, and analysed logs
(``plot_log_flight``, what ``quadpath-analyze --plot`` writes).

Each figure says which of the paper's figures it stands beside. Colours follow the paper (Section VI: the
reference in red, the quadrotor in black); the position the controller was fed and measured on (dead-reckoned
under the paper's set-up, as the paper plotted it) is black, the true position grey and dashed.
"""
from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from .analysis.figures import plot_log_flight  # noqa: F401 (the analysed log's figures, drawn by analysis)
from .analysis.figures import pyplot as _plt

if TYPE_CHECKING:  # pragma: no cover
    from .sim import FlightResult
    from .sim.results import TableResult

__all__ = ["plot_paths", "plot_speeds", "plot_energy", "table_figures", "TABLE_FIGURES", "plot_log_flight"]

#: Smallest y span of a speed axis [m/s or rad/s]: a signal that is ~0 (v_az on a level path) is shown flat
#: instead of magnifying rounding noise of 1e-16.
MIN_SPEED_SPAN = 0.2


def _reference(flight: "FlightResult") -> np.ndarray:
    return np.asarray(flight.path.points)  # (N, 3)


def _fed_back(rec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The position the controller was fed (x_est...) when recorded, else the true one."""
    if "x_est" in rec:
        return rec["x_est"].to_numpy(), rec["y_est"].to_numpy(), rec["z_est"].to_numpy()
    return rec["x"].to_numpy(), rec["y"].to_numpy(), rec["z"].to_numpy()


def _dead_reckoned(flight: "FlightResult") -> bool:
    return flight.metrics.get("pose_feedback") == "DeadReckoned"


def _floor_span(ax, values: list[np.ndarray], span: float = MIN_SPEED_SPAN) -> None:
    """y limits covering the data with at least `span`, centred on the data; no offset notation."""
    data = np.concatenate([np.asarray(v, dtype=float)[np.isfinite(v)] for v in values])
    if data.size == 0:
        return
    lo, hi = float(data.min()), float(data.max())
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - span / 2, mid + span / 2
    pad = 0.05 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")


def _save(plt, fig, filename: str) -> None:
    """The figure as a PNG file created exclusively (io.files.create_exclusive): never over an existing file, never
    through a symlink (FileExistsError naming it, the target untouched); a file left half-written is removed."""
    from .io.files import create_exclusive

    try:
        with create_exclusive(filename) as f:
            try:
                fig.savefig(f, format="png", dpi=100)
            except BaseException:
                f.close()
                os.unlink(filename)
                raise
    finally:
        plt.close(fig)


def plot_paths(flights: dict[str, "FlightResult"], filename: str, title: str = "") -> str:
    """3-D (top row) and XY (bottom row) views of the reference (red) and the flown path (black; grey dashed the
    true position when the controller was fed a dead-reckoned one), one column per flight, like Figs. 5 and 7.
    The keys of ``flights`` are the column titles."""
    plt = _plt()
    n = len(flights)
    fig = plt.figure(figsize=(3.8 * n, 8.0))
    handles = None
    for i, (label, f) in enumerate(flights.items()):
        ref = _reference(f)
        rec = f.record
        x, y, z = _fed_back(rec)
        dr = _dead_reckoned(f)
        flown = "dead-reckoned (as the paper measured)" if dr else "flown"
        ax = fig.add_subplot(2, n, i + 1, projection="3d")
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], color="tab:red", lw=1.2)
        ax.plot(x, y, z, color="k", lw=0.9)
        if dr:
            ax.plot(rec["x"], rec["y"], rec["z"], color="0.55", lw=0.8, ls="--")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        zs = np.concatenate([ref[:, 2], z])
        zmid, zspan = 0.5 * (zs.min() + zs.max()), max(1.0, zs.max() - zs.min())
        ax.set_zlim(zmid - 0.55 * zspan, zmid + 0.55 * zspan)  # a level path is drawn level, not magnified
        m = f.metrics
        sub = f"RMSE {m['rmse']:.2f} m" + (f" (true {m['true_rmse']:.2f} m)" if dr else "")
        stop = {"Duration": "", "Distance": ""}.get(m["stop_reason"], f", {m['stop_reason']} at {m['time']:.1f} s")
        ax.set_title(f"{label}\n{sub}{stop}")
        ax2 = fig.add_subplot(2, n, n + i + 1)
        h_ref, = ax2.plot(ref[:, 0], ref[:, 1], color="tab:red", lw=1.2, label="reference")
        h_fl, = ax2.plot(x, y, color="k", lw=0.9, label=flown)
        hs = [h_ref, h_fl]
        if dr:
            h_tr, = ax2.plot(rec["x"], rec["y"], color="0.55", lw=0.8, ls="--", label="true position")
            hs.append(h_tr)
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("y [m]")
        ax2.grid(True, lw=0.3)
        if handles is None or len(hs) > len(handles):
            handles = hs
    # One legend for the figure, below the plots: it never covers a trajectory.
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    _save(plt, fig, filename)
    return filename


def plot_speeds(flight: "FlightResult", filename: str, title: str = "") -> str:
    """Commanded (red) and measured (black: the navdata under the paper's set-up) body speeds v_ax, v_ay, v_az,
    w_az, and V_d against the speed V_a, like Figs. 6 and 8. Each axis spans at least MIN_SPEED_SPAN."""
    plt = _plt()
    rec = flight.record
    t = rec["time"]
    fig, axes = plt.subplots(5, 1, figsize=(9.0, 10.5), sharex=True)
    pairs = [("v_axc", "v_ax", "v_ax [m/s]"), ("v_ayc", "v_ay", "v_ay [m/s]"), ("v_azc", "v_az", "v_az [m/s]"),
             ("w_azc", "w_az", "w_az [rad/s]")]
    measured = "measured (navdata)" if _dead_reckoned(flight) else "actual"
    for ax, (c, a, lab) in zip(axes, pairs):
        ax.plot(t, rec[c], color="tab:red", lw=0.9, label="command")
        ax.plot(t, rec[a], color="k", lw=0.7, label=measured)
        ax.set_ylabel(lab)
        ax.grid(True, lw=0.3)
        _floor_span(ax, [rec[c].to_numpy(), rec[a].to_numpy()])
    speed = np.hypot(np.hypot(rec["vx_world"], rec["vy_world"]), rec["vz_world"])
    axes[4].plot(t, rec["desired_speed"], color="tab:red", lw=0.9, label="V_d")
    axes[4].plot(t, speed, color="k", lw=0.7, label="V_a (true)")
    axes[4].set_ylabel("speed [m/s]")
    axes[4].set_xlabel("time [s]")
    axes[4].grid(True, lw=0.3)
    _floor_span(axes[4], [rec["desired_speed"].to_numpy(), speed.to_numpy()])
    # Legends above the first and last axes, outside the data.
    axes[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=2, frameon=False)
    axes[4].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=2, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    _save(plt, fig, filename)
    return filename


def plot_energy(flights: dict[str, "FlightResult"], filename: str, title: str = "", x: str = "time") -> str:
    """SOC [%], terminal voltage [V] and power [W] of each flight against time or travelled distance."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 8.5), sharex=True)
    for label, f in flights.items():
        rec = f.record
        xs = rec["time"] if x == "time" else rec["travelled"]
        axes[0].plot(xs, 100.0 * rec["soc"], lw=1.1, label=label)
        axes[1].plot(xs, rec["voltage_v"], lw=0.9, label=label)
        axes[2].plot(xs, rec["power_w"], lw=0.6, label=label)
    axes[0].set_ylabel("SOC [%]")
    axes[1].set_ylabel("voltage [V]")
    axes[2].set_ylabel("power [W]")
    axes[2].set_xlabel("time [s]" if x == "time" else "travelled distance [m]")
    for ax in axes:
        ax.grid(True, lw=0.3)
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=min(3, len(flights)), frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    _save(plt, fig, filename)
    return filename


def _vd(label: str) -> str:
    return label.split(" (")[0]


def plot_energy_vs_rmse(result: "TableResult", filename: str) -> str:
    """Table V's figure: energy against RMSE of every flight of its searches, one panel per case: eq. (22) over
    its (k_sc, k_c) grid, the optimal profile over its bounds, constant speeds; the rows chosen at equal RMSE
    circled, the RMSE target dashed."""
    plt = _plt()
    cases = list(result.scan)
    fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 4.4), squeeze=False)
    for ax, case in zip(axes[0], cases):
        sc = result.scan[case]
        e22 = [(r, e) for *_k, r, e, failed in sc["eq22"] if not failed]
        opt = [(r, e) for *_k, r, e, failed in sc["optimal"] if not failed]
        const = [(r, e) for _v, r, e, failed in sc["constant"] if not failed]
        for pts, style, label in ((e22, dict(marker="s", color="tab:blue", alpha=0.5), "eq. (22), (k_sc, k_c) grid"),
                                  (opt, dict(marker="o", color="tab:green", alpha=0.6), "energy-optimal, bounds swept"),
                                  (const, dict(marker="^", color="tab:gray", alpha=0.6), "constant speed")):
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, s=22, label=label, **style)
        rows = [r for r in result.rows if r["case"] == case]
        for r in rows:
            ax.scatter([r["rmse"]], [r["energy"]], s=120, facecolors="none", edgecolors="black", linewidths=1.2)
            ax.annotate({"eq22_paper": "eq. (22) paper", "eq22_best": "eq. (22) best"}.get(r["kind"], r["kind"]),
                        (r["rmse"], r["energy"]), textcoords="offset points",
                        xytext=(6, 4), fontsize=7)
        if rows:
            ax.axvline(rows[0]["target_rmse"], color="black", linestyle="--", linewidth=0.8,
                       label="RMSE of eq. (22), (2, 0.8)")
        ax.set_xlabel("RMSE [m]")
        ax.set_ylabel("consumed energy [% SOC]")
        ax.set_title(case)
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle("Table V (simulated, beyond the paper): energy against RMSE at the paper's V_max")
    fig.tight_layout()
    _save(plt, fig, filename)
    return filename


#: The PNG files each table writes (table_figures), by table name: what ``quadpath-experiments --out`` creates.
TABLE_FIGURES: dict[str, tuple[str, ...]] = {
    "table1": ("table1_energy.png",),
    "table2": ("fig5_ellipse_paths.png", "fig6_ellipse_speeds.png"),
    "table3": ("fig7_hyperellipse_paths.png", "fig8_hyperellipse_speeds.png"),
    "table4": ("table4_energy.png",),
    "table5": ("table5_energy_vs_rmse.png",),
}


def table_figures(result: "TableResult", out_dir: str) -> list[str]:
    """The figures of one reproduced table (the files of TABLE_FIGURES), written into out_dir; returns the file
    names. Each title names the paper's figure it stands beside. Each file is created exclusively: a name already
    taken (a file, a symlink) raises FileExistsError naming it and nothing is written there."""
    fl = result.flights
    files: list[str] = []
    j = lambda k: os.path.join(out_dir, TABLE_FIGURES[result.name][k])  # noqa: E731
    if result.name == "table1":
        files.append(plot_energy({f"{k} m/s": v for k, v in fl.items()}, j(0),
                                 f"Table I (simulated): {result.title.split(' - ')[-1]}, SOC along the way",
                                 x="distance"))
    elif result.name == "table2":
        v_eq = _vd(result.rows[0]["vd"])
        dur = result.title.split(" and ")[-1].replace(" of navigation", "")
        files.append(plot_paths({"(left) V_d = f(V_max = 2 m/s, Γ)": fl["profile"],
                                 f"(right) V_d = {v_eq} m/s, the equal-RMSE constant": fl["constant"]},
                                j(0), f"Simulated, beside the paper's Fig. 5: ellipse, {dur}"))
        files.append(plot_speeds(fl["profile"], j(1),
                                 "Simulated, beside the paper's Fig. 6: ellipse, V_d = f(V_max = 2 m/s, Γ)"
                                 " (Fig. 6's caption says V_max = 3)"))
    elif result.name == "table3":
        chosen: dict[str, "FlightResult"] = {}
        for k, tag in (("1", "a"), ("2", "b"), ("3", "c")):  # the paper's panel letters (XY views: e-h)
            if k in fl:
                f = fl[k]
                extra = f": forced landing at {f.metrics['time']:.1f} s" if f.failed else ""
                chosen[f"({tag}) V_d = {k} m/s{extra}"] = f
        chosen["(d) V_d = f(V_max = 3 m/s, Γ)"] = fl["profile"]
        if "3_unlimited" in fl:
            chosen["(not in the paper) V_d = 3 m/s, no forced landing"] = fl["3_unlimited"]
        dur = result.title.split(" and ")[-1].replace(" of navigation", "")
        files.append(plot_paths(chosen, j(0),
                                f"Simulated, beside the paper's Fig. 7: hyperellipse, {dur}"))
        files.append(plot_speeds(fl["profile"], j(1),
                                 "Simulated, beside the paper's Fig. 8: hyperellipse, V_d = f(V_max = 3 m/s, Γ)"))
    elif result.name == "table5":
        files.append(plot_energy_vs_rmse(result, j(0)))
    elif result.name == "table4":
        v_eq = _vd(result.rows[0]["vd"])
        files.append(plot_energy({"V_d = f(V_max = 2 m/s, Γ)": fl["profile"],
                                  f"V_d = {v_eq} m/s (equal RMSE)": fl["constant"],
                                  "V_d = 1.5 m/s (the paper's)": fl["paper_constant"]}, j(0),
                                 f"Table IV (simulated): {result.title.split(' - ')[-1]}, SOC along the way",
                                 x="distance"))
    return files
