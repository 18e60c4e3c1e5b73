"""Output: one row per flight in the paper's columns (V_d, RMSE, TD, consumed energy) plus time and mean
speed, as a terminal table, Markdown, CSV or JSON; and an ``mcap info``-like summary per file."""
from __future__ import annotations

import csv
import io
import json
import math

FORMATS = ("table", "markdown", "csv", "json")

#: (key, header, format) of the table columns.
COLUMNS = [
    ("file", "file", "{}"),
    ("vd", "V_d [m/s]", "{}"),
    ("rmse_m", "RMSE [m]", "{:.3f}"),
    ("distance_m", "TD [m]", "{:.1f}"),
    ("energy_soc_pct", "Energy [%]", "{:.1f}"),
    ("energy_wh", "Energy [Wh]", "{:.2f}"),
    ("energy_mah", "Energy [mAh]", "{:.0f}"),
    ("airborne_s", "Time [s]", "{:.1f}"),
    ("mean_speed_mps", "Mean speed [m/s]", "{:.2f}"),
    ("max_error_m", "Max err [m]", "{:.3f}"),
    ("max_speed_mps", "Max speed [m/s]", "{:.2f}"),
    ("min_voltage_v", "Min V [V]", "{:.2f}"),
    ("mean_current_a", "Mean I [A]", "{:.1f}"),
    ("max_current_a", "Max I [A]", "{:.1f}"),
    ("logged_mah", "Logged [mAh]", "{:.0f}"),
    ("logged_soc_drop_pct", "Remaining drop [%]", "{:.0f}"),
    ("log_duration_s", "Log [s]", "{:.1f}"),
    ("log_logged_mah", "Log, autopilot [mAh]", "{:.0f}"),
    ("energy_source", "energy source", "{}"),
]

#: Columns shown only when some row has a finite value (what a PX4 / ArduPilot log adds).
OPTIONAL_COLUMNS = {"min_voltage_v", "mean_current_a", "max_current_a", "logged_mah", "logged_soc_drop_pct",
                    "log_duration_s", "log_logged_mah"}

#: What the table's window is, printed under it: TD, time and energy cover the airborne span (the paper's), the
#: "Log" columns the whole log (what the autopilot and pyulog report).
WINDOW_NOTE = ("TD, Time, Energy and speeds: the airborne span (the paper's); Log [s] and Log, autopilot [mAh]: "
               "the whole log from its zero (what the autopilot and pyulog report)")


def _has(row: dict, key: str) -> bool:
    v = row.get(key)
    if v is None:
        return False
    return not (key in OPTIONAL_COLUMNS and isinstance(v, float) and not math.isfinite(v))


def _cell(value, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def rows_for(results: list[dict]) -> list[dict]:
    """Flat rows (only the public keys) of the analysed flights; failed files keep their error."""
    rows = []
    for r in results:
        row = {"file": r["file"]}
        if r.get("error"):
            row["error"] = r["error"]
        row.update({k: v for k, v in r.get("metrics", {}).items() if not k.startswith("_")})
        rows.append(row)
    return rows


def render(results: list[dict], fmt: str = "table") -> str:
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    rows = rows_for(results)
    if fmt == "json":
        return json.dumps([_jsonable(r) for r in results], indent=2, allow_nan=False) + "\n"
    if fmt == "csv":
        keys = []
        for r in rows:
            keys += [k for k in r if k not in keys]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if (isinstance(v, float) and not math.isfinite(v)) or v is None else
                            json.dumps(v) if isinstance(v, dict) else v) for k, v in r.items()})
        return buf.getvalue()
    ok = [r for r in rows if "error" not in r]
    cols = [c for c in COLUMNS if any(_has(r, c[0]) for r in ok)] or COLUMNS[:1]
    table = [[h for _, h, _ in cols]] + [[_cell(r.get(k), f) for k, _, f in cols] for r in ok]
    out = []
    if fmt == "markdown":
        out.append("| " + " | ".join(table[0]) + " |")
        out.append("|" + "|".join("---" for _ in cols) + "|")
        out += ["| " + " | ".join(row) + " |" for row in table[1:]]
    else:
        widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
        line = "  ".join("-" * w for w in widths)
        out.append("  ".join(h.ljust(w) for h, w in zip(table[0], widths)))
        out.append(line)
        out += ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths)))
                for row in table[1:]]
    if ok and any(_has(r, "log_duration_s") for r in ok):
        out.append(WINDOW_NOTE)
    for r in results:
        for why in r.get("implausible", []):
            out.append(f"{r['file']}: implausible, not a result (exit 6; --allow-implausible to accept): {why}")
    for r in rows:
        if "error" in r:
            e = r["error"]
            out.append(e if e.startswith(r["file"]) else f"{r['file']}: {e}")
    return "\n".join(out) + "\n"


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if hasattr(obj, "item"):  # numpy scalar
        return _jsonable(obj.item())
    return obj


#: Log messages and parameters --info prints (the JSON output holds them all).
MAX_PRINTED_MESSAGES = 200
MAX_PRINTED_PARAMS = 2000


def summary_text(result: dict) -> str:
    """What was in one file, like ``mcap info``: format, duration, channels with type, count, rate and the
    signals taken from each; then the sources used, warnings and notes."""
    s = result.get("summary", {})
    lines = [f"file:      {result['file']}"]

    def add(label: str, value) -> None:
        """A line 'label: value', the values aligned, where there is a value."""
        if value:
            lines.append(f"{label + ':':<11}{value}")

    if s:
        lines.append(f"format:    {s.get('format', '?')}" + (f" (profile {s['profile']})" if s.get("profile") else ""))
        lines.append(f"messages:  {s.get('messages', 0)}")
        if s.get("duration_s") is not None:
            lines.append(f"duration:  {s['duration_s']:.3f} s (from t = 0: {s.get('zero', 'the log start')})")
        chans = s.get("channels", [])
        if chans:
            w_topic = max(len(c["topic"]) for c in chans)
            w_type = max(len(c["type"] or "?") for c in chans)
            lines.append("channels:")
            for c in chans:
                sig = ", ".join(c["signals"]) if c["signals"] else "-"
                lines.append(f"  {c['topic'].ljust(w_topic)}  {(c['type'] or '?').ljust(w_type)}  "
                             f"{c['count']:>8} msgs  {c['rate_hz']:8.2f} Hz  {c['encoding'] or '?':<8} -> {sig}")
                if c.get("fields"):
                    lines.append("      fields: " + ", ".join(f"{n} ({t})" for n, t in c["fields"]))
                elif c.get("fields_omitted"):
                    lines.append("      fields: not listed (--info lists at most 20000 in all)")
    src = result.get("sources")
    if src:
        lines.append("signals:   " + ", ".join(f"{k} <- {v}" for k, v in src.items()))
    add("position", result.get("position_source"))
    add("airborne", result.get("airborne_source"))
    d = result.get("drift")
    if d:
        lines.append(f"drift:     reconstructed vs logged position: final {d['final_m']:.3f} m, "
                     f"max {d['max_m']:.3f} m, rms {d['rms_m']:.3f} m")
    if result.get("time_sources"):
        lines.append("times:     " + "; ".join(f"{k}: {v}" for k, v in result["time_sources"].items()))
    add("window", result.get("window"))
    add("path", result.get("path"))
    m = result.get("metrics", {})
    add("pack", m.get("pack"))
    add("soc", m.get("soc_note"))
    if "logged_soc_drop_pct" in m:
        lines.append(f"remaining: the autopilot's own estimate {m['logged_soc_start_pct']:.0f} % -> "
                     f"{m['logged_soc_end_pct']:.0f} % over the airborne span"
                     + (f"; {m['logged_soc_note']}" if m.get("logged_soc_note") else ""))
    if m.get("distance_method"):
        from .metrics import describe_motion

        add("TD", describe_motion(m["distance_method"]))
    if m.get("airborne_from_s") is not None:
        lines.append(f"windows:   airborne {m['airborne_from_s']:.2f} - {m['airborne_to_s']:.2f} s (TD, time, energy); "
                     f"whole log {m.get('log_duration_s') or 0:.2f} s"
                     + (f", {m['log_distance_m']:.1f} m" if m.get("log_distance_m") is not None else "")
                     + (f", {m['log_energy_mah']:.0f} mAh counted" if m.get("log_energy_mah") is not None else "")
                     + (f", {m['log_logged_mah']:.0f} mAh by the autopilot" if m.get("log_logged_mah") is not None
                        else ""))
    if m.get("time_by_mode_s"):
        lines.append("modes:     " + ", ".join(f"{k} {v:.1f} s" for k, v in m["time_by_mode_s"].items())
                     + " (airborne, in the window)")
    for a, b, name in result.get("mode_segments", [])[:50]:
        lines.append(f"  {a:9.2f} - {b:9.2f} s  {name}")
    add("distance", m.get("distance_note"))
    if "logged_mah" in m:
        lines.append(f"battery:   {m.get('energy_mah', float('nan')):.0f} mAh counted from the current, "
                     f"{m['logged_mah']:.0f} mAh by the autopilot's own count"
                     + (f" ({m['mah_difference_pct']:+.1f} %)" if "mah_difference_pct" in m else ""))
    add("energy", m.get("energy_source"))
    msgs = s.get("log_messages") if s else None
    if msgs:
        lines.append(f"log messages ({len(msgs)}" + (f", {s['log_messages_dropped']} more not kept"
                                                   if s.get("log_messages_dropped") else "") + "):")
        for mm in msgs[:MAX_PRINTED_MESSAGES]:
            lines.append(f"  {mm['t_s']:9.2f} s  {mm['level']:<8} {mm['text']}")
        if len(msgs) > MAX_PRINTED_MESSAGES:
            lines.append(f"  ... {len(msgs) - MAX_PRINTED_MESSAGES} more (--format json lists them all)")
    params = s.get("params") if s else None
    if params:
        changed = [p for p in params if p.get("changed")]
        lines.append(f"parameters ({len(params)}, {len(changed)} changed during the log, marked *):")
        for p in params[:MAX_PRINTED_PARAMS]:
            mark = "*" if p.get("changed") else " "
            extra = ""
            if p.get("changed"):
                extra = "  -> " + ", ".join(f"{c['value']} at {c['t_s']:.1f} s" for c in p["changed"][:5])
            if "default" in p:
                extra += f"  (default {p['default']})"
            lines.append(f" {mark}{p['name']} = {p['value']}{extra}")
        if len(params) > MAX_PRINTED_PARAMS:
            lines.append(f"  ... {len(params) - MAX_PRINTED_PARAMS} more (--format json lists them all)")
    for w in result.get("warnings", []):
        lines.append(f"warning:   {w}")
    for why in result.get("implausible", []):
        lines.append(f"implausible: {why}")
    for n in result.get("notes", []):
        lines.append(f"note:      {n}")
    add("error", result.get("error"))
    return "\n".join(lines) + "\n"
