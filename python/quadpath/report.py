"""Interactive HTML flight reports (Bokeh): one self-contained page per flight, or per fleet of flights.

    from quadpath.analysis import analyze_file
    from quadpath.report import FlightReport

    keep = {}
    result = analyze_file("flight.ulg", keep=keep)
    report = FlightReport(result, keep["flight"], keep["path"])
    report.layout          # the Bokeh figures, for a notebook: bokeh.io.show(report.layout)
    report.write("flight.html")

The page inlines Bokeh's scripts and styles (``bokeh.resources.INLINE``): nothing is fetched when it is viewed.
Every time plot shares one x range (zoom one, all follow), shows values on hover and shades the flight modes.
Long logs are decimated for the page without losing their extremes: each series keeps the minimum and the maximum
of every pixel column (``DEFAULT_COLUMNS`` columns a plot), so a 1 h log at 200 Hz stays a few MB.

The summary table's numbers are the analysis result's own (``quadpath-analyze --format json``): each cell carries
the raw value in ``data-value`` (JSON), its key in ``data-key``, and says where the figure comes from and over
which window.
"""
from __future__ import annotations

import html
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .analysis.energy import model_soc  # noqa: F401 (defined with the energy series it reads; used here)

__all__ = ["FlightReport", "FleetReport", "plan_report", "decimate", "decimate_path", "DEFAULT_COLUMNS"]

#: Pixel columns a plot is decimated to (the min and the max of each kept): about one per pixel of a plot on a
#: 1280 px wide page. The browser's time to draw the page grows with it (a 1 h page at 2000 columns took about
#: twice as long as at 1200).
DEFAULT_COLUMNS = 1200
#: Height of a time plot [px].
PLOT_HEIGHT = 240
_REF = "#d62728"  # the paper's colours: the reference in red, the quadrotor in black
_FLOWN = "#111111"
_MODE_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
                 "#17becf", "#d62728")
_TOOLS = "pan,wheel_zoom,box_zoom,reset,save"


# ---- decimation -----------------------------------------------------------------------------------------------
def decimate(t, y, columns: int = DEFAULT_COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to the minimum and the maximum of y in each of ``columns`` equal time bins (in time order
    within the bin), so that a line drawn at that many pixel columns looks the same as the full one; a series of
    no more than 2 * columns samples is returned as is. Non-finite samples are left out."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(t) & np.isfinite(y)
    if not ok.all():
        t, y = t[ok], y[ok]
    n = len(t)
    if n <= 2 * columns:
        return t, y
    if np.any(np.diff(t) < 0):
        o = np.argsort(t, kind="stable")
        t, y = t[o], y[o]
    span = t[-1] - t[0]
    b = np.minimum(((t - t[0]) / span * columns).astype(np.int64), columns - 1) if span > 0 else \
        np.minimum(np.arange(n) * columns // n, columns - 1)
    return _extremes(t, y, b)


def _extremes(t: np.ndarray, y: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.lexsort((y, b))  # by bin, then by value: each bin's first is its min, its last its max
    sb = b[order]
    first = np.flatnonzero(np.r_[True, sb[1:] != sb[:-1]])
    last = np.r_[first[1:] - 1, len(sb) - 1]
    keep = np.unique(np.concatenate([order[first], order[last]]))  # sample indices, in time order
    return t[keep], y[keep]


def decimate_path(points, columns: int = DEFAULT_COLUMNS) -> np.ndarray:
    """An (N, k) trajectory reduced to the samples holding each coordinate's min and max in each of ``columns``
    bins of the sample index (in sample order): the drawn path keeps its corners and its extent."""
    p = np.asarray(points, dtype=float)
    n = len(p)
    if n <= 2 * columns:
        return p
    b = np.arange(n) * columns // n
    keep = [np.array([0, n - 1])]
    for k in range(p.shape[1]):
        c = p[:, k]
        fin = np.isfinite(c)
        cc = np.where(fin, c, np.nanmedian(c) if fin.any() else 0.0)
        order = np.lexsort((cc, b))
        sb = b[order]
        first = np.flatnonzero(np.r_[True, sb[1:] != sb[:-1]])
        last = np.r_[first[1:] - 1, len(sb) - 1]
        keep += [order[first], order[last]]
    return p[np.unique(np.concatenate(keep))]


# ---- the summary ------------------------------------------------------------------------------------------------
#: Rows of the summary beside the table's columns (quadpath.analysis.output.COLUMNS): what PX4 users read first
#: in Flight Review.
EXTRA_ROWS = [
    ("log_distance_m", "Log distance [m]", "{:.1f}"),
    ("logged_soc_start_pct", "Remaining at take-off [%]", "{:.1f}"),
    ("logged_soc_end_pct", "Remaining at landing [%]", "{:.1f}"),
    ("drift_final_m", "Dead-reckoning drift at the end [m]", "{:.2f}"),
    ("pack", "Battery pack", "{}"),
]

#: Rows of the energy table (keys of the metrics).
ENERGY_ROWS = [
    ("energy_soc_pct", "Energy [% SOC]", "{:.1f}"),
    ("energy_wh", "Energy [Wh]", "{:.2f}"),
    ("energy_mah", "Charge [mAh]", "{:.0f}"),
    ("logged_mah", "Charge, the autopilot's count [mAh]", "{:.0f}"),
    ("mah_difference_pct", "Difference to the autopilot's count [%]", "{:.1f}"),
    ("logged_soc_drop_pct", "Remaining drop [%]", "{:.1f}"),
    ("log_energy_mah", "Whole log: charge [mAh]", "{:.0f}"),
    ("log_energy_wh", "Whole log: energy [Wh]", "{:.2f}"),
    ("log_logged_mah", "Whole log: the autopilot's count [mAh]", "{:.0f}"),
    ("energy_source", "Source", "{}"),
    ("pack", "Pack", "{}"),
    ("soc_note", "Note", "{}"),
]


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _raw(v) -> str:
    """The value as --format json writes it (NaN as null)."""
    from .analysis.output import _jsonable

    return json.dumps(_jsonable(v))


def _fmt(v, f: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    try:
        return f.format(v)
    except (TypeError, ValueError):
        return str(v)


def _source_and_window(key: str, result: dict) -> tuple[str, str]:
    m = result.get("metrics", {})
    src = result.get("sources", {}) or {}
    pos = result.get("position_source", "")
    if key.startswith("log_"):
        window = "whole log, from its zero (" + str(result.get("summary", {}).get("zero", "its start")) + ")"
    elif "airborne_from_s" in m:
        window = f"airborne {m['airborne_from_s']:.1f}-{m['airborne_to_s']:.1f} s ({result.get('airborne_source', '')})"
    else:
        window = "airborne span"
    dm = m.get("distance_method") or {}
    how = {
        "vd": f"V_d: {src['desired_speed']}" if "desired_speed" in src else "no V_d logged",
        "rmse_m": "distance to the reference path: " + str(result.get("path", "none")),
        "max_error_m": "distance to the reference path: " + str(result.get("path", "none")),
        "distance_m": f"{pos}; {dm.get('method', '')}",
        "log_distance_m": f"{pos}; {dm.get('method', '')}",
        "mean_speed_mps": pos, "max_speed_mps": pos,
        "airborne_s": str(result.get("airborne_source", "")),
        "energy_soc_pct": str(m.get("energy_source", "")),
        "energy_wh": str(m.get("energy_source", "")),
        "energy_mah": str(m.get("energy_source", "")),
        "min_voltage_v": src.get("voltage", "no voltage logged"),
        "mean_current_a": src.get("current", "no current logged"),
        "max_current_a": src.get("current", "no current logged"),
        "logged_mah": src.get("charge_mah", "") + " (the autopilot's own count)",
        "log_logged_mah": src.get("charge_mah", "") + " (the autopilot's own count at the log's end)",
        "logged_soc_drop_pct": src.get("soc", ""), "logged_soc_start_pct": src.get("soc", ""),
        "logged_soc_end_pct": src.get("soc", ""),
        "log_duration_s": "the last stamp of any channel",
        "drift_final_m": "dead-reckoned (Section V) against the logged position",
        "pack": "--battery, else the log's parameters",
        "energy_source": "",
    }.get(key, "")
    if key in ("energy_source", "pack"):
        window = "airborne span" if key == "energy_source" else ""
    return how, window


def _rows_html(result: dict, rows, table_class: str) -> str:
    m = result.get("metrics", {})
    out = [f'<table class="{table_class}"><thead><tr><th>figure</th><th>value</th><th>source</th><th>window</th>'
           "</tr></thead><tbody>"]
    for key, label, f in rows:
        if key not in m or m[key] is None or (key == "vd" and m[key] == "-" and not m.get("vd_mean_mps")):
            continue
        v = m[key]
        if isinstance(v, float) and not math.isfinite(v) and key not in ("energy_soc_pct", "energy_wh", "energy_mah"):
            continue
        how, window = _source_and_window(key, result)
        out.append(f'<tr><th>{html.escape(label)}</th><td class="qp-value" data-key="{html.escape(key)}" '
                   f'data-value="{html.escape(_raw(v))}">{html.escape(_fmt(v, f))}</td>'
                   f"<td>{html.escape(str(how))}</td><td>{html.escape(window)}</td></tr>")
    out.append("</tbody></table>")
    return "".join(out)


def summary_html(result: dict) -> str:
    """The summary table: the paper's columns and the autopilot's (quadpath-analyze's table), then what PX4 users
    read first; each row with its source and window; each value cell with its raw value in data-value."""
    from .analysis.output import COLUMNS

    rows = [c for c in COLUMNS if c[0] not in ("file", "energy_source")] + EXTRA_ROWS
    m = result.get("metrics", {})
    out = [_rows_html(result, rows, "qp-summary")]
    tbm = m.get("time_by_mode_s") or {}
    if tbm:
        out.append("<p>Time by flight mode: " + ", ".join(
            f'{html.escape(k)} <span class="qp-mode-time" data-mode="{html.escape(k)}" data-value="{_raw(v)}">'
            f"{v:.1f} s</span>" for k, v in tbm.items()) + "</p>")
    return "".join(out)


# ---- figures ----------------------------------------------------------------------------------------------------
def _bk():
    try:
        from bokeh import models, plotting
    except ImportError:
        raise ImportError("--report needs the bokeh package: pip install bokeh",
                          name="bokeh") from None

    return plotting, models


def _line(fig, x, y, *, columns: int, legend: str, color: str, width: float = 1.2, dash="solid", time=True):
    from bokeh.models import ColumnDataSource

    if time:
        x, y = decimate(x, y, columns)
    src = ColumnDataSource({"x": np.asarray(x, dtype=float), "y": np.asarray(y, dtype=float)})
    return fig.line("x", "y", source=src, legend_label=legend, color=color, line_width=width, line_dash=dash)


def _hover(fig, xlabel: str, ylabel: str) -> None:
    from bokeh.models import HoverTool

    fig.add_tools(HoverTool(tooltips=[(xlabel, "@x{0.000}"), (ylabel, "@y{0.000}")], mode="vline"))


def _finish(fig) -> None:
    if fig.legend:
        fig.legend.location = "top_left"
        fig.legend.click_policy = "hide"
        fig.legend.label_text_font_size = "9pt"
        fig.legend.background_fill_alpha = 0.6


@dataclass
class FlightReport:
    """The interactive report of one analysed flight.

    ``result``: ``analyze_file``'s result; ``flight``: its ``Flight`` (``keep["flight"]``); ``path``: the reference
    ``quadpath.Path`` or None (``keep["path"]``); ``options``: the ``AnalyzeOptions`` of the run (the model's SOC
    and, with ``predict_voltage``, the predicted voltage are drawn from them); ``energy_series`` /
    ``prediction``: the model's series and a ``VoltagePrediction`` when the caller has them already.
    ``figures`` maps a plot's name to its Bokeh figure; ``layout`` stacks them (for a notebook)."""

    result: dict
    flight: object = None
    path: object = None
    options: object = None
    energy_series: dict | None = None
    prediction: object = None
    columns: int = DEFAULT_COLUMNS
    prefix: str = ""
    title: str = ""
    kind: str = "logged"  #: what the flight's signals are: "logged" (a log) or "simulated" (quadpath-plan)
    cutoff: tuple | None = None  #: (voltage [V], what it is) of the cut-off line; default: the pack's model
    figures: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)  #: what the report itself could not draw, and why

    def __post_init__(self):
        self.title = self.title or os.path.basename(str(self.result.get("file", "flight")).rstrip("/"))
        if self.flight is not None:
            self._series()
            try:
                self._build()
            except Exception as ex:  # noqa: BLE001 (a page that says what failed beats no page after the analysis)
                self.notes.append(f"the plots could not be made ({type(ex).__name__}: {ex}); please report it")

    # the model's SOC and the predicted voltage, from the same options as the analysis
    def _series(self) -> None:
        from .analysis.energy import EnergyOptions, consumed_energy

        opt = self.options
        if self.energy_series is None:
            try:
                e = consumed_energy(self.flight, getattr(opt, "energy", None) or EnergyOptions(), want_series=True)
                self.energy_series = e.get("_series") or {}
            except Exception as ex:  # noqa: BLE001 (the page is still made; it says what is missing)
                self.energy_series = {}
                self.notes.append(f"the battery model's series could not be made: {ex}")
        vp = self.result.get("voltage_prediction")
        if self.prediction is None and vp and "error" not in vp and opt is not None:
            from .analysis.energy import _battery_params
            from .analysis.voltage import SMOOTHING_S, predict_voltage

            try:
                self.prediction = predict_voltage(
                    self.flight, vehicle=opt.energy.vehicle, battery=(_battery_params(opt.energy), opt.energy.battery),
                    start_voltage=opt.start_voltage, smoothing=SMOOTHING_S if opt.smoothing is None else opt.smoothing)
            except Exception as ex:  # noqa: BLE001
                self.notes.append(f"the predicted voltage could not be drawn: {ex}")

    def _time_fig(self, name: str, title: str, ylabel: str):
        plotting, _ = _bk()
        first = next((f for k, f in self.figures.items() if getattr(f, "_qp_time", False)), None)
        kw = {"x_range": first.x_range} if first is not None else {}
        fig = plotting.figure(title=title, height=PLOT_HEIGHT, sizing_mode="stretch_width", tools=_TOOLS,
                              x_axis_label="time since the log's zero [s]", y_axis_label=ylabel,
                              name=self.prefix + name, **kw)
        fig._qp_time = True
        for a, b, mode in self.result.get("mode_segments") or []:
            _, models = _bk()
            fig.add_layout(models.BoxAnnotation(left=a, right=b, fill_color=self._mode_colour(mode),
                                                fill_alpha=0.12, line_alpha=0))
        self.figures[name] = fig
        return fig

    def _mode_colour(self, mode: str) -> str:
        names = []
        for _, _, m in self.result.get("mode_segments") or []:
            if m not in names:
                names.append(m)
        return _MODE_COLOURS[names.index(mode) % len(_MODE_COLOURS)] if mode in names else "#cccccc"

    def _build(self) -> None:
        plotting, models = _bk()
        fl, cols = self.flight, self.columns
        p = np.asarray(fl.position, dtype=float)
        t = np.asarray(fl.t, dtype=float)
        ref = np.asarray(self.path.points, dtype=float) if self.path is not None else None
        if ref is not None and ref.ndim == 2 and ref.shape[1] != 3 and ref.shape[0] == 3:
            ref = ref.T
        src = str(getattr(fl, "position_source", "")).split(" (")[0]
        have_pos = len(p) > 0 and not getattr(fl, "no_position", "")

        if have_pos:
            # the path: XY, and the 3-D path as its XZ and YZ projections (Bokeh draws no 3-D)
            xy = plotting.figure(title="XY: flown" + (" and reference path" if ref is not None else " path"),
                                 height=460, sizing_mode="stretch_width", match_aspect=True, tools=_TOOLS,
                                 x_axis_label="x (east) [m]", y_axis_label="y (north) [m]", name=self.prefix + "xy")
            pc = max(1, cols // 2)  # a path: index bins keeping each drawn coordinate's min and max (4 samples)
            if ref is not None:
                r = decimate_path(ref[:, :2], pc)
                _line(xy, r[:, 0], r[:, 1], columns=cols, legend="reference", color=_REF, time=False)
            d = decimate_path(p[:, :2], pc)
            _line(xy, d[:, 0], d[:, 1], columns=cols, legend=f"flown ({src})", color=_FLOWN, time=False)
            rec = getattr(fl, "reconstructed", None)
            if rec is not None and getattr(fl, "logged", None) is not None:
                rr = decimate_path(np.asarray(rec)[:, :2], pc)
                _line(xy, rr[:, 0], rr[:, 1], columns=cols, legend="dead-reckoned (Section V)", color="#888888",
                      dash="dashed", time=False)
            elif getattr(fl, "logged", None) is not None:
                self.notes.append("the dead-reckoned estimate is not drawn: the analysis did not keep it")
            _hover(xy, "x", "y")
            _finish(xy)
            self.figures["xy"] = xy
            for i, lab in ((0, "x (east) [m]"), (1, "y (north) [m]")):
                name = "xz" if i == 0 else "yz"
                f = plotting.figure(title=f"3-D path, {name.upper()} projection", height=300,
                                    sizing_mode="stretch_width", tools=_TOOLS, x_axis_label=lab,
                                    y_axis_label="z (up) [m]", name=self.prefix + name)
                if ref is not None:
                    rp = decimate_path(ref[:, [i, 2]], pc)
                    _line(f, rp[:, 0], rp[:, 1], columns=cols, legend="reference", color=_REF, time=False)
                dp = decimate_path(p[:, [i, 2]], pc)
                _line(f, dp[:, 0], dp[:, 1], columns=cols, legend="flown", color=_FLOWN, time=False)
                _hover(f, name[0], "z")
                _finish(f)
                self.figures[name] = f

            alt = self._time_fig("altitude", "Altitude", "z (up) [m]")
            _line(alt, t, p[:, 2], columns=cols, legend=f"z ({src})", color=_FLOWN)
            _hover(alt, "t", "z")
            _finish(alt)

            vel = self._time_fig("speed", "Speed and its setpoint", "speed [m/s]")
            _line(vel, t, fl.speed, columns=cols, legend="speed", color=_FLOWN)
            if fl.desired_speed is not None:
                _line(vel, fl.desired_speed[0], fl.desired_speed[1], columns=cols, legend="V_d (setpoint)",
                      color=_REF)
            _hover(vel, "t", "m/s")
            _finish(vel)

            if ref is not None:
                self._tracking(ref, t, p)

        self._battery()

    def _tracking(self, ref, t, p) -> None:
        from . import _core

        plotting, _ = _bk()
        air = np.asarray(self.flight.airborne, dtype=bool)
        if not air.any():
            return
        ta, pa = t[air], np.ascontiguousarray(p[air])
        cp = _core.closest_points(self.path, pa)
        dist, s = np.asarray(cp["distance"], dtype=float), np.asarray(cp["s"], dtype=float)
        et = self._time_fig("error_t", "Tracking error over time (distance to the path, airborne)", "error [m]")
        _line(et, ta, dist, columns=self.columns, legend="distance to the path", color=_REF)
        _hover(et, "t", "m")
        _finish(et)
        es = plotting.figure(title="Tracking error along the path (s = arc length of the closest point)",
                             height=PLOT_HEIGHT, sizing_mode="stretch_width", tools=_TOOLS,
                             x_axis_label="s [m]", y_axis_label="error [m]", name=self.prefix + "error_s")
        from bokeh.models import ColumnDataSource

        # the min and the max error of each column of s (the laps together)
        ds, de = decimate(s, dist, self.columns)
        es.scatter("x", "y", source=ColumnDataSource({"x": ds, "y": de}), size=3, color=_REF,
                   legend_label="distance to the path")
        _hover(es, "s", "m")
        _finish(es)
        self.figures["error_s"] = es

    def _battery(self) -> None:
        el = getattr(self.flight, "electrical", {}) or {}
        es = self.energy_series or {}
        pred = self.prediction
        cols = self.columns
        srcs = getattr(self.flight, "sources", {}) or {}
        if "voltage" in el or pred is not None or "model_voltage" in es:
            v = self._time_fig("voltage", "Battery voltage", "voltage [V]")
            if "voltage" in el:
                _line(v, *el["voltage"], columns=cols, legend=f"{self.kind} ({srcs.get('voltage', '')})", color=_FLOWN)
            if "model_voltage" in es and "model_t" in es:
                _line(v, es["model_t"], es["model_voltage"], columns=cols, legend="battery model (from the current)",
                      color="#1f77b4", dash="dashed")
            if pred is not None:
                _line(v, pred.t, pred.predicted, columns=cols, legend="predicted from the trajectory", color=_REF)
            cut = self.cutoff or self._cutoff()
            if cut is not None:
                from bokeh.models import Span

                v.add_layout(Span(location=cut[0], dimension="width", line_color="#d62728", line_dash="dotted",
                                  line_width=1.5))
                _line(v, [float(self.flight.t[0]), float(self.flight.t[-1])], [cut[0], cut[0]], columns=cols,
                      legend=f"cut-off {cut[0]:.2f} V ({cut[1]})", color="#d62728", dash="dotted", width=1.0)
            _hover(v, "t", "V")
            _finish(v)
        if "current" in el:
            c = self._time_fig("current", "Battery current", "current [A]")
            _line(c, *el["current"], columns=cols, legend=f"{self.kind} ({srcs.get('current', '')})", color=_FLOWN)
            _hover(c, "t", "A")
            _finish(c)
        model = model_soc(es, el)
        if "soc" in el or model is not None:
            s = self._time_fig("soc", "State of charge", "SOC [%]")
            if "soc" in el:
                _line(s, *el["soc"], columns=cols, legend=f"{self.kind} remaining ({srcs.get('soc', '')})",
                      color=_FLOWN)
            if model is not None:
                _line(s, model[0], model[1], columns=cols, legend=model[2], color="#1f77b4", dash="dashed")
            _hover(s, "t", "%")
            _finish(s)

    def _cutoff(self):
        """(the pack's cut-off voltage [V], what it is) from the battery model of the pack, or None."""
        try:
            from .analysis.energy import EnergyOptions, _battery_params, log_pack

            opt = getattr(self.options, "energy", None) or EnergyOptions()
            pack = log_pack(opt, getattr(self.flight, "params", {}) or {}, self.flight.electrical)
            if not pack.spec:
                return None
            b = _battery_params(opt, pack.spec)
            if b is None:
                return None
            return b.series_cells * b.cutoff_cell_voltage, f"{b.series_cells} x {b.cutoff_cell_voltage:.2f} V"
        except Exception:  # noqa: BLE001 (no cut-off line rather than no page)
            return None

    # ---- HTML ----
    @property
    def layout(self):
        """The figures in one Bokeh column (``bokeh.io.show(report.layout)`` in a notebook)."""
        from bokeh.layouts import column

        return column(list(self.figures.values()), sizing_mode="stretch_width")

    def section_parts(self, anchor: str = "") -> list[tuple[str, object]]:
        """The page section of this flight: ("html", text) and ("plot", figure) parts in order."""
        r = self.result
        e = html.escape
        parts: list[tuple[str, object]] = []
        h = [f'<section class="qp-flight" id="{e(anchor or "flight")}"><h2>{e(self.title)}</h2>']
        if r.get("error"):
            h.append(f'<p class="qp-error">{e(r["error"])}</p>')
        s = r.get("summary", {})
        h.append(f'<p class="qp-meta">{e(str(s.get("format", "")))} {e(str(s.get("profile", "") or ""))}; '
                 f"t = 0 at {e(str(s.get('zero', '')))}; position: {e(str(r.get('position_source', '')))}; "
                 f"reference: {e(str(r.get('path', 'none')))}</p>")
        for why in r.get("implausible", []):
            h.append(f'<p class="qp-error">implausible, not a result: {e(why)}</p>')
        h.append("<h3>Summary</h3>" + summary_html(r))
        segs = r.get("mode_segments") or []
        if segs:
            seen = []
            for _, _, m in segs:
                if m not in seen:
                    seen.append(m)
            h.append('<p class="qp-modes">Flight modes (shaded on every time plot): ' + " ".join(
                f'<span class="qp-chip" style="background:{self._mode_colour(m)}33;border-color:'
                f'{self._mode_colour(m)}">{e(m)}</span>' for m in seen) + "</p>")
        parts.append(("html", "".join(h)))
        # three plot groups, each one Bokeh root with one toolbar (each root and each toolbar costs the browser
        # time to lay out: a page of a dozen separate plots renders about twice as slowly)
        groups = [("path", "Path: XY, and the 3-D path as its XZ and YZ projections (Bokeh has no 3-D view)",
                   ["xy", "xz", "yz"]),
                  ("time", "Over time: altitude, speed, tracking error and battery (one time axis: zoom or pan one, "
                           "all follow; the flight modes shaded)",
                   ["altitude", "speed", "error_t", "voltage", "current", "soc"]),
                  ("error_s", "Tracking error along the path", ["error_s"])]
        for name, head, names in groups:
            figs = [self.figures[n] for n in names if n in self.figures]
            if figs:
                parts.append(("html", f"<h3>{e(head)}</h3>"))
                parts.append(("plot", _group(figs, self.prefix + name)))
        if r.get("metrics"):
            parts.append(("html", "<h3>Energy</h3>" + _rows_html(r, ENERGY_ROWS, "qp-energy") + _prediction_html(r)))
        parts.append(("html", _messages_html(r) + _notes_html(r, self.notes) + "</section>"))
        return parts

    def html(self) -> str:
        """The page as one self-contained HTML string."""
        return render_page(f"quadpath flight report: {self.title}", [], self.section_parts())

    def write(self, filename: str) -> str:
        """Writes the page into ``filename``, created exclusively (never over an existing file or through a
        symlink: FileExistsError naming it); returns the file name."""
        return write_page(filename, self.html())


def _group(figs: list, name: str):
    """The figures stacked in one Bokeh root with one merged toolbar."""
    from bokeh.layouts import gridplot

    if len(figs) == 1:
        return figs[0]
    g = gridplot(figs, ncols=1, merge_tools=True, sizing_mode="stretch_width", toolbar_location="right")
    g.name = name
    return g


def plan_report(plan) -> FlightReport:
    """The report of a ``quadpath-plan`` mission (a ``MissionPlan``): the simulated flight's trajectory against the
    mission path, its speed against V_d, its battery (voltage down to the plan's floor, current, SOC) and the
    plan's figures."""
    from .analysis.flight import Flight

    rec = plan.flight.record
    t = rec["time"].to_numpy(dtype=float)
    pos = rec[["x", "y", "z"]].to_numpy(dtype=float)
    speed = np.linalg.norm(rec[["vx_world", "vy_world", "vz_world"]].to_numpy(dtype=float), axis=1)
    model = "the simulated battery model"
    el = {"voltage": (t, rec["voltage_v"].to_numpy(dtype=float)),
          "current": (t, rec["current_a"].to_numpy(dtype=float)),
          "soc": (t, 100.0 * rec["soc"].to_numpy(dtype=float))}
    fl = Flight(t0_ns=0, t=t, position=pos, position_source="simulated (quadpath.simulate)",
                airborne=np.ones(len(t), dtype=bool), airborne_source="the simulated flight", speed=speed,
                electrical=el, desired_speed=(t, rec["desired_speed"].to_numpy(dtype=float)),
                sources={"voltage": model, "current": model, "soc": model, "desired_speed": "the plan's profile"})
    m = plan.flight.metrics
    cur = el["current"][1]
    metrics = {"vd": plan.profile_kind, "rmse_m": m.get("rmse"), "distance_m": plan.distance,
               "energy_soc_pct": 100.0 * plan.consumed_soc, "energy_wh": plan.energy_wh, "energy_mah": plan.charge_mah,
               "airborne_s": plan.time, "mean_speed_mps": m.get("mean_speed"),
               "max_error_m": m.get("max_error"), "max_speed_mps": float(speed.max()) if len(speed) else None,
               "min_voltage_v": plan.lowest_voltage, "mean_current_a": float(cur.mean()) if len(cur) else None,
               "max_current_a": float(cur.max()) if len(cur) else None, "energy_source": model,
               "airborne_from_s": float(t[0]) if len(t) else 0.0, "airborne_to_s": float(t[-1]) if len(t) else 0.0}
    result = {"file": plan.mission, "metrics": metrics, "warnings": [], "notes": [plan.verdict] + list(plan.notes),
              "position_source": fl.position_source, "airborne_source": fl.airborne_source, "sources": fl.sources,
              "path": plan.mission, "summary": {"format": "quadpath-plan", "profile": f"set-up {plan.setup}",
                                                "zero": "the simulated take-off"}}
    floor = (plan.min_voltage, "the plan's voltage floor") if plan.min_voltage else None
    return FlightReport(result, fl, plan.path, energy_series={}, kind="simulated", cutoff=floor,
                        title=f"quadpath-plan {plan.mission}")


def _prediction_html(r: dict) -> str:
    vp = r.get("voltage_prediction")
    if not vp:
        return ""
    if "error" in vp:
        return f'<p class="qp-error">Predicted voltage: {html.escape(vp["error"])}</p>'
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td data-key=\"{html.escape(str(k))}\" "
                   f"data-value=\"{html.escape(_raw(v))}\">{html.escape(_fmt(v, '{:.3f}') if _finite(v) else str(v))}"
                   "</td></tr>" for k, v in vp.items() if not isinstance(v, (list, dict)))
    return f'<h4>Predicted voltage (--predict-voltage)</h4><table class="qp-prediction">{rows}</table>'


def _messages_html(r: dict) -> str:
    e = html.escape
    s = r.get("summary", {})
    out = []
    msgs = s.get("log_messages")
    if msgs is not None:
        body = "".join(f"<tr><td>{m['t_s']:.3f}</td><td>{e(str(m['level']))}</td><td>{e(str(m['text']))}</td></tr>"
                       for m in msgs)
        out.append(f"<details><summary>Log messages ({len(msgs)})</summary><table class=\"qp-messages\">"
                   f"<thead><tr><th>t [s]</th><th>level</th><th>text</th></tr></thead><tbody>{body}</tbody></table>"
                   "</details>")
    params = s.get("params")
    if params is not None:
        body = "".join(
            f"<tr><td>{e(str(p['name']))}</td><td>{e(str(p['value']))}</td>"
            f"<td>{e(str(p.get('default', '')))}</td><td>"
            + e(", ".join(f"{c['value']} at {c['t_s']:.1f} s" for c in p.get("changed", []))) + "</td></tr>"
            for p in params)
        out.append(f"<details><summary>Parameters ({len(params)})</summary><table class=\"qp-params\"><thead><tr>"
                   f"<th>name</th><th>value</th><th>default (where it differs)</th><th>changed in flight</th></tr>"
                   f"</thead><tbody>{body}</tbody></table></details>")
    if msgs is None and params is None:
        out.append("<p>Log messages and parameters: run the analysis with --info (AnalyzeOptions(info=True)).</p>")
    chans = s.get("channels") or []
    if chans:
        body = "".join(f"<tr><td>{e(str(c['topic']))}</td><td>{e(str(c['type']))}</td><td>{c['count']}</td>"
                       f"<td>{_fmt(c.get('rate_hz'), '{:.1f}')}</td><td>{e(', '.join(c.get('signals', [])))}</td></tr>"
                       for c in chans)
        out.append(f"<details><summary>Channels ({len(chans)})</summary><table class=\"qp-channels\"><thead><tr>"
                   "<th>topic</th><th>type</th><th>messages</th><th>rate [Hz]</th><th>signals taken</th></tr>"
                   f"</thead><tbody>{body}</tbody></table></details>")
    return "<h3>Log messages and parameters</h3>" + "".join(out)


def _notes_html(r: dict, extra: list) -> str:
    e = html.escape
    w = r.get("warnings", []) or []
    n = list(r.get("notes", []) or []) + [f"report: {x}" for x in extra]
    out = ["<h3>Notes and warnings</h3>"]
    out.append('<ul class="qp-warnings">' + "".join(f"<li>{e(str(x))}</li>" for x in w) + "</ul>" if w
               else "<p>No warnings.</p>")
    if n:
        out.append('<ul class="qp-notes">' + "".join(f"<li>{e(str(x))}</li>" for x in n) + "</ul>")
    return "".join(out)


# ---- the fleet ---------------------------------------------------------------------------------------------------
#: Columns of the fleet table: (metrics key, header, format).
FLEET_COLUMNS = [
    ("airborne_s", "time [s]", "{:.1f}"),
    ("distance_m", "TD [m]", "{:.1f}"),
    ("mean_speed_mps", "mean speed [m/s]", "{:.2f}"),
    ("max_speed_mps", "max speed [m/s]", "{:.2f}"),
    ("rmse_m", "RMSE [m]", "{:.3f}"),
    ("energy_wh", "energy [Wh]", "{:.2f}"),
    ("energy_mah", "charge [mAh]", "{:.0f}"),
    ("wh_per_m", "energy per metre [Wh/m]", "{:.4f}"),
    ("min_voltage_v", "min V [V]", "{:.2f}"),
]


def _per_metre(m: dict) -> float:
    e, d = m.get("energy_wh"), m.get("distance_m")
    return float(e) / float(d) if _finite(e) and _finite(d) and d > 0 else float("nan")


@dataclass
class FleetReport:
    """A report of many flights: a sortable table (one row per flight, linked to its section below), energy per
    metre against mean speed over the fleet, then each flight's section. Add flights one at a time (``add``): each
    flight's figures are made then, so its arrays need not be kept."""

    title: str = "quadpath fleet report"
    columns: int = DEFAULT_COLUMNS
    flights: list = field(default_factory=list)

    def add(self, result: dict, flight=None, path=None, options=None) -> FlightReport:
        i = len(self.flights)
        rep = FlightReport(result, flight, path, options=options, columns=self.columns, prefix=f"f{i}-")
        self.flights.append(rep)
        return rep

    def scatter(self):
        """Energy per metre against mean speed, one point per flight (hover: the file)."""
        from bokeh.models import ColumnDataSource, HoverTool
        from bokeh.plotting import figure

        xs, ys, names = [], [], []
        for rep in self.flights:
            m = rep.result.get("metrics", {})
            y = _per_metre(m)
            if _finite(m.get("mean_speed_mps")) and _finite(y):
                xs.append(float(m["mean_speed_mps"]))
                ys.append(y)
                names.append(rep.title)
        f = figure(title="Energy per metre against mean speed (airborne span)", height=360,
                   sizing_mode="stretch_width", tools=_TOOLS, x_axis_label="mean speed [m/s]",
                   y_axis_label="energy per metre [Wh/m]", name="fleet-scatter")
        f.scatter("x", "y", source=ColumnDataSource({"x": xs, "y": ys, "file": names}), size=9, color=_FLOWN)
        f.add_tools(HoverTool(tooltips=[("file", "@file"), ("mean speed", "@x{0.00} m/s"),
                                        ("energy per metre", "@y{0.0000} Wh/m")]))
        return f

    def table_html(self) -> str:
        e = html.escape
        head = "".join(f'<th data-col="{i + 1}" data-key="{k}">{e(h)}</th>'
                       for i, (k, h, _) in enumerate(FLEET_COLUMNS))
        rows = []
        for i, rep in enumerate(self.flights):
            m = dict(rep.result.get("metrics", {}))
            m["wh_per_m"] = _per_metre(m)
            cells = "".join(
                f'<td data-key="{k}" data-value="{e(_raw(m.get(k)))}">{e(_fmt(m.get(k), f))}</td>'
                for k, _, f in FLEET_COLUMNS)
            rows.append(f'<tr><td data-value="{e(json.dumps(rep.title))}"><a href="#flight-{i}">{e(rep.title)}</a>'
                        f"{' (' + e(rep.result['error']) + ')' if rep.result.get('error') else ''}</td>{cells}</tr>")
        return (f'<table class="qp-fleet sortable"><thead><tr><th data-col="0">flight</th>{head}</tr></thead>'
                f"<tbody>{''.join(rows)}</tbody></table><p class=\"qp-hint\">Click a column's header to sort by it "
                "(again: the other way).</p>")

    def html(self) -> str:
        parts: list = [("html", f"<h2>Fleet: {len(self.flights)} flights</h2>" + self.table_html())]
        if self.flights:
            parts.append(("plot", self.scatter()))
        for i, rep in enumerate(self.flights):
            parts += rep.section_parts(f"flight-{i}")
        return render_page(self.title, [], parts)

    def write(self, filename: str) -> str:
        return write_page(filename, self.html())


# ---- the page ---------------------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1280px;
  padding:0 16px 40px;color:#222;height:auto}
h1{font-size:1.5em;margin:.6em 0 .2em}
h2{font-size:1.25em;border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:1.4em}
h3{font-size:1.05em;margin:1.2em 0 .4em;color:#333}
table{border-collapse:collapse;font-size:13px;margin:.3em 0}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:left;vertical-align:top}
thead th{background:#f3f3f3}
td.qp-value{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
table.sortable thead th{cursor:pointer}
table.sortable thead th:hover{background:#e6eefc}
.qp-error{color:#a00}
.qp-meta,.qp-hint{color:#555;font-size:13px}
.qp-chip{border:1px solid;border-radius:3px;padding:1px 6px;margin-right:4px;font-size:12px}
details{margin:.4em 0}
summary{cursor:pointer;font-weight:600}
.qp-plot{margin:6px 0 10px}
table.qp-summary td:nth-child(3),table.qp-summary td:nth-child(4),
  table.qp-energy td:nth-child(3),table.qp-energy td:nth-child(4){font-size:11px;color:#555}
table.qp-summary th,table.qp-summary td{padding:2px 6px}
"""

_SORT_JS = """
document.querySelectorAll('table.sortable').forEach(function(table){
  table.querySelectorAll('thead th').forEach(function(th, col){
    th.addEventListener('click', function(){
      var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
      var dir = th.getAttribute('data-dir') === 'asc' ? -1 : 1;
      table.querySelectorAll('thead th').forEach(function(h){ h.removeAttribute('data-dir'); });
      th.setAttribute('data-dir', dir === 1 ? 'asc' : 'desc');
      function key(r){ var v = JSON.parse(r.cells[col].getAttribute('data-value') || 'null'); return v; }
      rows.sort(function(a, b){
        var x = key(a), y = key(b);
        if (x === null && y === null) return 0; if (x === null) return 1; if (y === null) return -1;
        return (x < y ? -1 : x > y ? 1 : 0) * dir;
      });
      rows.forEach(function(r){ body.appendChild(r); });
    });
  });
});
"""


def render_page(title: str, head_parts: list, parts: list) -> str:
    """One self-contained page (bokeh.embed.file_html with INLINE resources and quadpath's template): the
    ("html", text) parts as they are, each ("plot", figure) part embedded where it stands."""
    try:
        from bokeh.core.templates import FILE
    except ImportError:
        raise ImportError("--report needs the bokeh package: pip install bokeh",
                          name="bokeh") from None
    from bokeh.embed import file_html
    from bokeh.resources import INLINE
    from jinja2 import Template

    plots = [p for kind, p in parts if kind == "plot"]
    for k, f in enumerate(plots):
        if not f.name:
            f.name = f"plot-{k}"
    items = [(kind, p if kind == "html" else p.name) for kind, p in parts]
    tmpl = Template(
        "{% extends base %}"
        "{% block postamble %}<style>" + _CSS + "</style>{% endblock %}"
        "{% block contents %}<h1>{{ page_title | e }}</h1>"
        "{% for kind, value in items %}{% if kind == 'html' %}{{ value }}"
        "{% else %}<div class=\"qp-plot\" data-plot=\"{{ value | e }}\">{{ embed(roots[value]) }}</div>{% endif %}"
        "{% endfor %}<script>" + _SORT_JS + "</script>{% endblock %}")
    tmpl.globals["base"] = FILE
    from bokeh.core.templates import MACROS

    tmpl.globals["embed"] = MACROS.module.embed
    return file_html(plots, INLINE, title=title, template=tmpl,
                     template_variables={"items": items, "page_title": title})


def write_page(filename: str, text: str) -> str:
    """``text`` into ``filename``, created exclusively (io.files.create_exclusive); a half-written file is removed."""
    from .io.files import create_exclusive

    with create_exclusive(filename) as f:
        try:
            f.write(text.encode("utf-8"))
        except BaseException:
            f.close()
            os.unlink(filename)
            raise
    return filename
