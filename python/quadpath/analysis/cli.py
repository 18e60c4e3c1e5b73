"""``quadpath-analyze``: post-flight analysis of MCAP, ROS 1 / ROS 2 bag, LCM, PX4 ULog, ArduPilot
DataFlash and CSV logs.

    quadpath-analyze flight.mcap --path ellipse
    quadpath-analyze flight.ulg --battery 6s5000 --settle 5
    quadpath-analyze Real_path_1.csv --rate 100 --battery 1s240
    quadpath-analyze Real_path_1.csv --rate 100 --vehicle crazyflie2_decks --battery crazyflie2 --predict-voltage
    quadpath-analyze runs/*.bag --path hyperellipse --format markdown --jobs 4 --plot out/
    quadpath-analyze log.mcap --info
    quadpath-analyze odd.mcap --signal vx=/state:vel.fwd@mm/s --signal yaw=/state:heading@deg

Exit codes (the worst over all files):
  0  every file analysed
  1  internal error (a bug; rerun with --debug for the traceback)
  2  usage error (bad option, mapping or path spec)
  3  a file had warnings (truncated, corrupt parts) and --strict was given
  4  a file was read but holds no usable signal (or could not be decoded; or --predict-voltage could not be made)
  5  a file could not be read at all (missing, empty, special file, not a log)
  6  a figure no multirotor can have (a flight longer than a day, a mean speed over 100 m/s or above the max
     speed, more energy than any pack of the logged voltage holds, ...): the row is printed with the reasons;
     --allow-implausible shows it as a warning with exit 0
Inputs are only ever opened for reading (regular files only); plots never overwrite an existing file nor
follow a symlink. Warnings (damaged parts, limits hit, rejected samples) turn into exit 3 with --strict.
"""
from __future__ import annotations

import argparse
import os
import sys

from .. import _core
from ..parallel import ProgressBar, add_dask_arguments, dask_argument_error, run_isolated
from ..io.limits import DEFAULT_LIMITS, Limits, format_size

from .analyze import (
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_USAGE,
    EXIT_WARNINGS,
    AnalyzeOptions,
    analyze_file,
    load_reference_path,
)
from .batch import died_result
from .energy import EnergyOptions
from ..errors import MappingError
from .flight import FlightOptions
from .output import FORMATS, render, summary_text
from .signals import MAPPING_SYNTAX, SIGNAL_UNITS, UNITS, load_mapping_file, parse_mapping, parse_tf_frame


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="quadpath-analyze", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Post-flight analysis of quadrotor logs (MCAP, ROS 1 .bag, ROS 2 bag, LCM eventlog, PX4 "
                    "ULog, ArduPilot DataFlash .bin/.log, CSV): "
                    "dead-reckoned position (Section V), tracking error, distance and consumed energy "
                    "in the columns of the paper's Tables I-IV.",
        epilog="Exit codes" + __doc__.split("Exit codes", 1)[1].rstrip() + "\n\n--path SPEC, the one path grammar of "
               "every quadpath tool:\n" + _core.path_spec_help())
    p.add_argument("logs", nargs="+", help="log files or ROS 2 bag folders (format detected from content)")
    p.add_argument("--path", dest="path_spec", metavar="SPEC",
                   help="reference path: a path spec (a shape with parameters, e.g. ellipse:a=8,b=4,z=1, "
                        "polyline:points=..., a CSV waypoint file, a QGroundControl .plan; the grammar is below); "
                        "default: a path message in the log")
    p.add_argument("--format", choices=FORMATS, default="table", help="output format (default table)")
    p.add_argument("--info", action="store_true", help="print what each file holds (topics, types, counts, "
                                                       "rates, signals found, each topic's fields and their "
                                                       "types: what --signal can name) before the table")
    p.add_argument("--signal", action="append", default=[], metavar="SIG=TOPIC:FIELD[@UNIT][*SCALE]",
                   help="map a field to a signal: " + MAPPING_SYNTAX + "; signals: " + ", ".join(SIGNAL_UNITS)
                        + "; units: " + ", ".join(UNITS).replace("%", "%%") + "; repeatable (--info lists the fields)")
    p.add_argument("--mapping", metavar="FILE",
                   help="signal mapping file: one --signal string per line ('#' comments), or JSON / TOML "
                        "with a 'signals' table whose values are the strings after 'SIG=' "
                        '({"signals": {"vx": "/navdata:vx@mm/s", "vy": 0}}) or {topic, field, unit, scale, '
                        "offset} tables")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="logging rate of a CSV without a time column [Hz] (row n is at n / HZ s)")
    p.add_argument("--from", dest="t_from", type=float, metavar="S",
                   help="analyse from S seconds after the log's zero (where the format's own tools count from: "
                        "the ULog header's start, a bag's start; --info says what it is)")
    p.add_argument("--to", dest="t_to", type=float, metavar="S",
                   help="analyse up to S seconds after the log's zero")
    p.add_argument("--settle", type=float, metavar="S",
                   help="leave out the first S seconds after take-off (the first airborne sample)")
    p.add_argument("--lcm-types", action="append", default=[], metavar="DIR",
                   help="folder or .lcm file with LCM type definitions (repeatable)")
    p.add_argument("--yaw-sign", type=float, choices=[1.0, -1.0], default=1.0,
                   help="+1: yaw counter-clockwise positive (REP-103, default); -1: flip the logged yaw")
    p.add_argument("--position", choices=["auto", "logged", "reconstructed"], default="auto",
                   help="positions for the metrics: logged when present (auto), or dead-reckoned (Section V)")
    p.add_argument("--start", metavar="X,Y[,Z]",
                   help="dead-reckoning start position [m] (default: the first logged position, else 0,0,0)")
    p.add_argument("--airborne-altitude", type=float, default=0.2, metavar="M",
                   help="altitude above which the vehicle is airborne when no flying state is logged [m]")
    p.add_argument("--battery", default=None, metavar="SPEC",
                   help="battery model: a preset (e.g. ardrone2_3s1050, the paper's 3S 1050 mAh pack), "
                        "NsCAPACITY (4s5000: 4 cells, 5000 mAh), FIELD=VALUE items (4s5000,r0=0.004) or @FILE "
                        "(one item per line); the same specs as quadpath-sim-vehicle --battery. Default: the log's "
                        "own pack (PX4 BAT1_N_CELLS / BAT1_CAPACITY, ArduPilot BATT_CAPACITY, the cell count from "
                        "the voltage); no %% SOC where its capacity is unknown; ardrone2_3s1050 only where the "
                        "log states no pack and its voltage does not contradict it")
    p.add_argument("--capacity-mah", type=float, help="battery capacity override [mAh]")
    p.add_argument("--vehicle", default="ardrone2", metavar="SPEC",
                   help="vehicle and power model (energy without an electrical signal): a preset (default "
                        "ardrone2), FIELD=VALUE items (mass=1.5,max_thrust=30,rotor_radius=0.12) or @FILE")
    p.add_argument("--energy-source", choices=["auto", "current", "soc", "voltage", "model"], default="auto",
                   help="force the energy source (default: current, else SOC, else voltage, else model)")
    p.add_argument("--predict-voltage", action="store_true",
                   help="predict the voltage trace from the flown trajectory (power model of --vehicle) and the "
                        "resting voltage at take-off only (battery model of --battery), and print it against the "
                        "logged voltage: at landing, and the trace's MAE and max error (docs/battery.md: what it assumes)")
    p.add_argument("--start-voltage", type=float, metavar="V",
                   help="with --predict-voltage: the resting pack voltage at take-off [V] (default: the median of "
                        "the log's first 0.5 s, taken at rest with the motors off)")
    p.add_argument("--smoothing", type=float, metavar="S",
                   help="with --predict-voltage: standard deviation of the Gaussian smoothing of the positions "
                        "before they are differentiated [s] (default 0.2)")
    p.add_argument("--at", type=float, default=None, metavar="T",
                   help="with --predict-voltage: also the in-flight prediction T s after take-off (the core's "
                        "BatteryEstimator replayed on the log's voltage up to T, then the rest of the trajectory): "
                        "landing voltage, remaining time and distance, beside the before-flight one and the "
                        "straight-line baselines")
    p.add_argument("--plot", metavar="DIR", help="write PNG plots (XY, 3-D, speed with the tracking error, SOC/voltage), "
                                                 "titled with the file name, into DIR; an existing file is never "
                                                 "overwritten (a new name is taken) and every file written is listed")
    p.add_argument("--report", metavar="FILE.html",
                   help="write an interactive HTML report (one self-contained page: summary, path, altitude, speed, "
                        "tracking error, modes, battery, energy, messages, notes; several logs: the fleet report "
                        "with a sortable row per flight); never over an existing file. Analyses serially: not with "
                        "--jobs > 1 or --dask (the workers do not send the flight's arrays back)")
    p.add_argument("--tf", dest="tf_frame", metavar="CHILD[:PARENT]",
                   help="take the position and yaw from the /tf (tf2_msgs/TFMessage) transform of this child frame "
                        "(and parent frame, when given), e.g. --tf base_link:odom; without it /tf is not used")
    p.add_argument("--allow-implausible", action="store_true",
                   help="print figures no multirotor can have as warnings with exit 0 instead of exit 6")
    p.add_argument("--jobs", "-j", type=int, default=1, help="files analysed in parallel (0 = all cores)")
    add_dask_arguments(p, "analyse on Dask: local[:N] (a LocalCluster of N worker processes, default 2, on "
                          "127.0.0.1 over TLS with credentials made for this run, dashboard off), tcp://HOST:PORT (a "
                          "running scheduler, unauthenticated) or tls://HOST:PORT (with --dask-security); the "
                          "workers read the files")
    p.add_argument("--progress", choices=["auto", "on", "off"], default="auto",
                   help="progress bar on stderr (auto: on a terminal, for files > 20 MB)")
    p.add_argument("--strict", action="store_true", help="exit 3 when a file had warnings")
    p.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    p.add_argument("--no-fast", dest="fast", action="store_false",
                   help="decode every message with the generic decoders (slower; for checking)")
    d = DEFAULT_LIMITS
    p.add_argument("--limit", action="append", default=[], metavar="NAME=VALUE",
                   help="raise (or lower) a reading limit; VALUE may end in K, M, G. Limits and defaults: "
                        + ", ".join(f"{n}={format_size(getattr(d, n)) if n.endswith('bytes') else getattr(d, n)}"
                                    for n in Limits.names())
                        + " (what an untrusted log may make the analyzer spend: see docs/analysis.md, Untrusted logs)")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        a = parser.parse_args(argv)
    except SystemExit as e:  # argparse: 0 for --help, 2 for usage errors
        return int(e.code or 0)
    err = sys.stderr
    try:
        mapping = [parse_mapping(s) for s in a.signal]
        if a.mapping:
            mapping += load_mapping_file(a.mapping)
        start = None
        if a.start:
            try:
                start = tuple(float(v) for v in a.start.split(","))
            except ValueError:
                raise ValueError(f"--start {a.start!r}: expected X,Y or X,Y,Z in metres") from None
        flight_opt = FlightOptions(yaw_sign=a.yaw_sign, position=a.position,
                                   airborne_altitude=a.airborne_altitude, start=start, t_from=a.t_from,
                                   t_to=a.t_to, settle=a.settle)
        if a.rate is not None and not (a.rate > 0 and a.rate < 1e7):
            raise ValueError(f"--rate must be a positive rate in Hz, got {a.rate:g}")
        energy_opt = EnergyOptions(battery=a.battery, capacity_mah=a.capacity_mah, vehicle=a.vehicle,
                                   source=a.energy_source)
        if a.path_spec:
            load_reference_path(a.path_spec)  # fail early on a bad spec
        if (a.start_voltage is not None or a.smoothing is not None) and not a.predict_voltage:
            raise ValueError("--start-voltage and --smoothing go with --predict-voltage")
        if a.at is not None and not a.predict_voltage:
            raise ValueError("--at goes with --predict-voltage")
        if a.start_voltage is not None and not (a.start_voltage > 0 and a.start_voltage < 1e4):
            raise ValueError(f"--start-voltage must be a voltage > 0 V, got {a.start_voltage:g}")
        if a.smoothing is not None and not (a.smoothing >= 0 and a.smoothing < 60):
            raise ValueError(f"--smoothing must be in [0, 60) s, got {a.smoothing:g}")
        _check_presets(energy_opt)
        tf_frame = parse_tf_frame(a.tf_frame) if a.tf_frame else None
        if a.jobs < 0:
            raise ValueError(f"--jobs must be >= 0, got {a.jobs}")
        limits = DEFAULT_LIMITS.with_overrides(a.limit)
    except (MappingError, ValueError) as e:
        err.write(f"quadpath-analyze: error: {e}\n")
        return EXIT_USAGE
    opt = AnalyzeOptions(mapping=mapping, lcm_types=a.lcm_types, path_spec=a.path_spec, flight=flight_opt,
                         energy=energy_opt, plot_dir=a.plot, fast=a.fast, debug=a.debug, limits=limits,
                         rate_hz=a.rate, info=a.info, predict_voltage=a.predict_voltage,
                         start_voltage=a.start_voltage, smoothing=a.smoothing,
                         allow_implausible=a.allow_implausible, tf_frame=tf_frame, predict_at=a.at)
    jobs = a.jobs or os.cpu_count() or 1
    jobs = min(jobs, len(a.logs))
    results = []
    dask_error = dask_argument_error(a)
    if dask_error:
        err.write(f"quadpath-analyze: error: {dask_error}\n")
        return EXIT_USAGE
    if a.report and (a.dask or jobs > 1):
        err.write("quadpath-analyze: error: --report analyses the logs serially (it needs each flight's arrays, "
                  "which --jobs/--dask workers do not send back): drop --jobs/--dask\n")
        return EXIT_USAGE
    report = None
    if a.report:
        from ..io.files import check_new_output
        from ..report import FlightReport, FleetReport

        try:
            import bokeh  # noqa: F401
        except ImportError:
            err.write("quadpath-analyze: error: --report needs the bokeh package: pip install bokeh\n")
            return EXIT_USAGE

        try:
            check_new_output(a.report)  # fail now, not after the analysis
        except FileExistsError as e:
            err.write(f"quadpath-analyze: error: --report {e}\n")
            return EXIT_USAGE

        report = FleetReport() if len(a.logs) > 1 else None
    if a.dask:
        from .batch import analyze_dask

        results = analyze_dask(a.logs, opt, a.dask, a.progress, err, security=a.dask_security)
        if results is None:
            return EXIT_USAGE
    elif jobs <= 1:
        for f in a.logs:
            show = a.progress == "on" or (a.progress == "auto" and err.isatty() and _size(f) > 20e6)
            opt.progress = ProgressBar(os.path.basename(f.rstrip("/")), err) if show else None
            keep: dict | None = {} if a.report else None
            results.append(analyze_file(f, opt, keep=keep))
            if keep is not None:  # the figures are made now, so that the flight's arrays are not kept
                args = (results[-1], keep.get("flight"), keep.get("path"))
                if len(a.logs) > 1:
                    report.add(*args, options=opt)
                else:
                    report = FlightReport(*args, options=opt)
    else:
        from ..io import preload

        preload()  # the readers' libraries loaded once, before the workers are forked

        def one(f: str) -> dict:  # reaches the workers through the fork: nothing is pickled
            return analyze_file(f, opt)

        results = run_isolated(one, a.logs, jobs, died=died_result)
    out = sys.stdout
    if a.info:
        for r in results:
            out.write(summary_text(r) + "\n")
    out.write(render(results, a.format))
    if a.predict_voltage and a.format != "json":  # JSON holds it as each file's "voltage_prediction"
        from .voltage import in_flight_text, prediction_text

        for r in results:
            if "voltage_prediction" in r:
                out.write(prediction_text(r["file"], r["voltage_prediction"]))
            if "voltage_prediction_at" in r:
                out.write(in_flight_text({**r["voltage_prediction_at"], "file": r["file"]}))
    code = EXIT_OK
    if report is not None:
        try:
            err.write(f"wrote: {report.write(a.report)}\n")
        except OSError as e:
            err.write(f"quadpath-analyze: error: --report: {e}\n")
            code = EXIT_USAGE
    for r in results:
        if a.format != "json":
            for w in r.get("warnings", []):
                err.write(f"warning: {r['file']}: {w}\n")
            if not a.info:
                for n in r.get("notes", []):
                    err.write(f"note: {r['file']}: {n}\n")
        if r.get("plots"):  # what a run wrote (never over an existing file: a new name is taken instead)
            err.write(f"wrote: {', '.join(r['plots'])}\n")
        if r.get("traceback"):
            err.write(r["traceback"])
        c = r.get("exit_code", EXIT_OK)
        if c == EXIT_OK and a.strict and r.get("warnings"):
            c = EXIT_WARNINGS
        if c != EXIT_INTERNAL:
            code = max(code, c)
    if any(r.get("exit_code") == EXIT_INTERNAL for r in results):
        code = EXIT_INTERNAL
    return code


def _check_presets(energy_opt: EnergyOptions) -> None:
    """Fails early on a bad --battery / --vehicle spec (the core's parser names the item and the fields)."""
    from .energy import _sym, battery_params, vehicle_params

    if _sym("battery_from_spec") is None:
        return
    for fn, value, what in ((battery_params, energy_opt.battery, "--battery"),
                            (vehicle_params, energy_opt.vehicle, "--vehicle")):
        if value is None:  # --battery not given: the log's own pack
            continue
        try:
            fn(value)
        except ValueError as e:
            raise ValueError(f"{what} {value!r}: {e}") from None


def _size(f: str) -> int:
    try:
        return os.path.getsize(f)
    except OSError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
