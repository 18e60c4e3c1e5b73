"""Hostile input, round two (issue 21 items 1 and 8) for the ULog and DataFlash readers: small files whose cost
grew with something no limit counted.

A corpus generator builds one file of every shape: a ULog format-definition fan-out onto a zero-byte type,
subscription spam (a 4,600-field topic subscribed 300,000 times), zero-size arrays for ``--info``, more
subscriptions than the ``channels`` limit, a 9 MB ULog and a 9 MB DataFlash damage train and text DataFlash
rows with ``nan``/``inf`` in integer columns. Each file is analysed by ``analyze_file`` in a child process, plain, with
``info=True`` and with ``fast=False``: every run must end within 10 s and the child's peak RSS stay under
500 MB, and what the file holds besides the damage must still be read. A scaling test doubles the hostile
count of four shapes: the time may at most double (the best of three runs, 2.5x allowed for noise).

The ULog records are assembled from PX4's "ULog File Format" page (hostile_corpus.py's helpers); the clean
DataFlash parts are written by quadpath's DataFlash writer, which pymavlink reads back (test_analyze_dataflash).
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hostile_corpus import ULOG_HEADER, dataflash_damage_train, ulog_add, ulog_data, ulog_format

pytest.importorskip("pymavlink")

#: What one run of one file may take [s] and the child's peak resident memory [bytes] (issue 21).
TIME_LIMIT_S = 10.0
RSS_LIMIT = 500 << 20
#: Doubling the hostile count may at most double the time; the slack is for a shared machine's noise.
SCALING_SLACK = 2.5


# ---- the corpus ----
def _good_topic(msg_id: int = 0, n: int = 100) -> bytes:
    """A topic ``good`` with ``n`` samples of x = i (the part of the file that must still be read)."""
    return (ulog_format("good:uint64_t timestamp;float x;") + ulog_add(msg_id, "good")
            + b"".join(ulog_data(msg_id, struct.pack("<Qf", 1_000_000 + 10_000 * i, float(i))) for i in range(n)))


def ulog_fanout(topics: int = 20, k: int = 250, depth: int = 4) -> bytes:
    """Formats that fan out onto an empty, zero-byte format: z_d has k fields of z_{d-1} (k^depth fields of
    nothing, 0 bytes by a plain size sum), ``topics`` topics name z_depth; then a good topic."""
    out = ULOG_HEADER + ulog_format("z0:")
    for d in range(1, depth + 1):
        out += ulog_format(f"z{d}:" + "".join(f"z{d - 1} f{i};" for i in range(k)))
    for j in range(topics):
        out += ulog_format(f"bomb{j}:uint64_t timestamp;z{depth} x;") + ulog_add(100 + j, f"bomb{j}")
    return out + _good_topic()


def ulog_wide_fanout(subscriptions: int = 2000) -> bytes:
    """A fan-out that fits: 250 x 250 zero-byte fields (62,500, under the 65,535 counted) subscribed over and
    over, with data; its ``--info`` listing walks the nested arrays."""
    out = (ULOG_HEADER + ulog_format("e:") + ulog_format("w1:" + "".join(f"e f{i};" for i in range(250)))
           + ulog_format("wide:uint64_t timestamp;" + "".join(f"w1 g{i};" for i in range(250)) + "float x;"))
    out += b"".join(ulog_add(1000 + i % 200, "wide", i % 256) for i in range(subscriptions))
    out += ulog_add(1, "wide")  # instance 0 on msg id 1, for the data
    out += b"".join(ulog_data(1, struct.pack("<Qf", 1_000_000 + 10_000 * i, float(i))) for i in range(50))
    return out + _good_topic()


def ulog_subscription_spam(subscriptions: int = 300_000, fields: int = 4600) -> bytes:
    """A 4,600-field topic subscribed ``subscriptions`` times (7-byte records over 256 instances and every
    msg id), then a good topic (about 3 MB at the default count)."""
    big = ulog_format("big:uint64_t timestamp;" + "".join(f"float f{i};" for i in range(fields)))
    spam = b"".join(ulog_add(1 + i % 60000, "big", i % 256) for i in range(subscriptions))
    return ULOG_HEADER + big + spam + _good_topic()


def ulog_format_flood(formats: int = 200, fields: int = 4600) -> bytes:
    """A good topic, then ``formats`` formats of ``fields`` fields each (about 55 KB a record, 11 MB in all,
    under schema_total_bytes), every one subscribed: laid out, they would take over a gigabyte."""
    return ULOG_HEADER + _good_topic(0, 50) + b"".join(
        ulog_format(f"big{j}:uint64_t timestamp;" + "".join(f"float f{i};" for i in range(fields)))
        + ulog_add(1 + j, f"big{j}") for j in range(formats)) + _good_topic(0, 50)[-50 * 17:]


def ulog_zero_size_arrays() -> bytes:
    """Arrays of an empty type: one that multiplies past the limit (60,000 x 60,000 elements of nothing, the
    ``--info`` blow-up) and one that fits (63,000 elements of nothing beside real fields), with data."""
    return (ULOG_HEADER + ulog_format("z:") + ulog_format("y:z[60000] b;")
            + ulog_format("huge:uint64_t timestamp;y[60000] a;float x;") + ulog_add(1, "huge")
            + ulog_format("fits:uint64_t timestamp;z[3000] a;y b;float x;") + ulog_add(2, "fits")
            + b"".join(ulog_data(2, struct.pack("<Qf", 1_000_000 + 10_000 * i, float(i))) for i in range(50))
            + _good_topic())


def ulog_over_channels(topics: int = 41) -> bytes:
    """``topics`` x 256 instances = 10,496 subscriptions, more than the default ``channels`` limit (10,000):
    the good topic first, data for a kept and for a skipped instance."""
    out = ULOG_HEADER + _good_topic(0, 10)
    for j in range(topics):
        out += ulog_format(f"t{j}:uint64_t timestamp;float x;")
        out += b"".join(ulog_add(1 + j * 256 + m, f"t{j}", m) for m in range(256))
    last = topics * 256  # msg id of the very last subscription: over the limit
    out += b"".join(ulog_data(1, struct.pack("<Qf", 2_000_000 + i, 1.0)) + ulog_data(last, struct.pack("<Qf", 2_000_000 + i, 2.0))
                    for i in range(20))
    return out + b"".join(ulog_data(0, struct.pack("<Qf", 3_000_000 + 10_000 * i, float(i))) for i in range(10))


def ulog_damage_train(train_bytes: int = 9_000_000) -> bytes:
    """Good data, ``train_bytes`` of data-record headers of no subscription (every third byte a 'D', no sync
    record), the same data again, then a header claiming bytes past the end."""
    good = ulog_format("good:uint64_t timestamp;float x;") + ulog_add(0, "good")
    block = b"".join(ulog_data(0, struct.pack("<Qf", 1_000_000 + 10_000 * i, float(i))) for i in range(50))
    return ULOG_HEADER + good + block + b"\xff\xff\x44" * (train_bytes // 3) + block + b"\xff\xff\x44\x00\x00" * 4


def _clean_dataflash(path: Path, text: bool = False, n: int = 300) -> bytes:
    from quadpath.io.autopilot_writers import write_dataflash

    msgs = [("BAT", dict(TimeUS=1_000_000 + 10_000 * i, Inst=0, Volt=16.0 - 0.001 * i, Curr=2.0, CurrTot=0.0,
                         EnrgTot=0.0, RemPct=100)) for i in range(n)]
    write_dataflash(path, msgs, text=text)
    return path.read_bytes()


def dataflash_damage_train(tmp: Path, train_bytes: int = 9_000_000) -> bytes:
    """Good BAT messages, ``train_bytes`` of message headers of a type no FMT defines (pymavlink steps over
    them one byte per Python step), the same messages again."""
    clean = _clean_dataflash(tmp / f"clean_train_{train_bytes}.bin")
    first = clean.find(b"\xa3\x95" + bytes([147]))  # the first BAT
    return clean + b"\xa3\x95\x81" * (train_bytes // 3) + clean[first:]


def dataflash_bad_text_rows(tmp: Path, every: int = 10) -> bytes:
    """A text log whose every ``every``-th BAT row has nan or inf in an integer column (TimeUS, Inst, RemPct),
    a row that is not UTF-8 and a line that does not even start with UTF-8 (pymavlink's indexer decodes the
    first four bytes of every line)."""
    lines = _clean_dataflash(tmp / "clean_text.log", text=True).decode().splitlines(True)
    bat = [i for i, ln in enumerate(lines) if ln.startswith("BAT, ")]
    for j, i in enumerate(bat[::every]):
        parts = lines[i].split(", ")
        parts[(1, 2, 10)[j % 3]] = ("nan", "inf", "-inf")[j % 3]
        lines[i] = ", ".join(parts)
    return ("".join(lines).encode() + b"BAT, \xff\xfe\n" + b"\xff\xfe\xfd\xfc, 1, 2\n" + b"BA\xc3, 1\n"
            + "".join(lines[bat[-3]:]).encode())


def dataflash_text_train(tmp: Path, lines: int = 100_000) -> bytes:
    """A text log with ``lines`` lines of a type no FMT line defines between its rows (pymavlink recursed
    once per such line: a RecursionError lost the file)."""
    text = _clean_dataflash(tmp / f"clean_text_train_{lines}.log", text=True).decode().splitlines(True)
    first = next(i for i, ln in enumerate(text) if ln.startswith("BAT, "))
    return "".join(text[:first + 150] + ["ZZZ, 1, 2, 3\n"] * lines + text[first + 150:]).encode()


# ---- running a file in a child, measured ----
_CHILD = r"""
import json, resource, sys, time
from quadpath.analysis import AnalyzeOptions, analyze_file
out = []
for name, opt in (("plain", AnalyzeOptions()), ("info", AnalyzeOptions(info=True)), ("no-fast", AnalyzeOptions(fast=False))):
    t = time.perf_counter()
    r = analyze_file(sys.argv[1], opt)
    dt = time.perf_counter() - t
    chans = {c["topic"]: {"count": c["count"], "fields": c.get("fields")} for c in r.get("summary", {}).get("channels", [])}
    out.append({"run": name, "s": dt, "exit": r["exit_code"], "error": r.get("error", ""), "warnings": r["warnings"],
                "channels": chans if len(chans) < 50 else {k: v for k, v in chans.items() if "[" not in k},
                "n_channels": len(chans)})
print(json.dumps({"runs": out, "maxrss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def analyse_measured(path: Path) -> dict:
    """The three analyses of ``path`` in one child process: per run its time, result and channels, and the
    child's peak RSS [bytes]."""
    import quadpath

    env = dict(os.environ)  # the child imports the quadpath this test imports (installed or not)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(quadpath.__file__).resolve().parents[1]),
                                         env.get("PYTHONPATH", "")])
    r = subprocess.run([sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True,
                       timeout=3 * TIME_LIMIT_S + 60, env=env, stdin=subprocess.DEVNULL, cwd=path.parent)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    for run in got["runs"]:
        assert run["s"] < TIME_LIMIT_S, f"{path.name} {run['run']}: {run['s']:.1f} s"
        assert run["exit"] in (0, 3, 4, 5), run  # documented exit codes, never an internal error
    assert got["maxrss"] < RSS_LIMIT, f"{path.name}: peak RSS {got['maxrss'] / 2**20:.0f} MB"
    return got


def _good_read(got: dict, n: int = 100) -> None:
    for run in got["runs"]:
        assert run["channels"].get("good", {}).get("count") == n, (run["run"], run)


def _warned(got: dict, text: str) -> bool:
    return all(any(text in w for w in run["warnings"]) for run in got["runs"])


# ---- every shape within 10 s and 500 MB, the rest of the file read ----
def test_ulog_definition_fanout_is_refused_by_its_counted_size_and_the_good_topic_read(tmp_path):
    f = tmp_path / "fanout.ulg"
    f.write_bytes(ulog_fanout())
    assert len(f.read_bytes()) < 40_000  # the 6-35 KB
    got = analyse_measured(f)
    _good_read(got)
    assert _warned(got, "larger than 65535 bytes (every field counted as at least one byte)")


def test_ulog_wide_fanout_that_fits_is_laid_out_once_and_listed_bounded(tmp_path):
    from quadpath.io import open_log

    f = tmp_path / "wide.ulg"
    f.write_bytes(ulog_wide_fanout())
    got = analyse_measured(f)
    _good_read(got)
    info = next(r for r in got["runs"] if r["run"] == "info")
    wide = info["channels"]["wide"]
    assert wide["count"] == 50
    assert [n for n, _ in wide["fields"]] == ["timestamp", "x"]  # 62,500 fields of nothing list nothing
    log = open_log(f)
    for _ in log.iter_messages():
        pass
    assert log.subscriptions == 2000 + 2 and len(log.types._done) == 4  # e, w1, wide, good: once each


def test_ulog_subscription_spam_costs_a_look_up_each(tmp_path):
    f = tmp_path / "spam.ulg"
    f.write_bytes(ulog_subscription_spam())
    assert 2_500_000 < f.stat().st_size < 3_500_000
    got = analyse_measured(f)
    _good_read(got)
    for run in got["runs"]:
        assert run["n_channels"] == 256 + 1  # big over 256 instances, and good


def test_ulog_format_flood_is_bounded_by_the_fields_kept(tmp_path):
    from quadpath.io.ulog import MAX_FORMAT_FIELDS

    f = tmp_path / "flood.ulg"
    f.write_bytes(ulog_format_flood())
    got = analyse_measured(f)
    _good_read(got)
    assert _warned(got, f"formats over {MAX_FORMAT_FIELDS} fields in all")
    for run in got["runs"]:
        assert run["n_channels"] == 1 + MAX_FORMAT_FIELDS // 4601  # good, and the formats that fit


def test_ulog_zero_size_arrays_are_refused_past_the_limit_and_listed_bounded(tmp_path):
    f = tmp_path / "zero.ulg"
    f.write_bytes(ulog_zero_size_arrays())
    assert f.stat().st_size < 4000
    got = analyse_measured(f)
    _good_read(got)
    assert _warned(got, "format huge: larger than 65535 bytes")
    info = next(r for r in got["runs"] if r["run"] == "info")
    assert info["channels"]["fits"]["count"] == 50
    assert [n for n, _ in info["channels"]["fits"]["fields"]] == ["timestamp", "x"]


def test_ulog_more_subscriptions_than_channels_skips_the_extra_ones_not_the_file(tmp_path):
    from quadpath.io import open_log

    f = tmp_path / "channels.ulg"
    f.write_bytes(ulog_over_channels())
    got = analyse_measured(f)
    for run in got["runs"]:
        assert run["n_channels"] == 10_000
        assert run["channels"]["good"]["count"] == 20
    assert _warned(got, "channels over the limit channels=10000 skipped")
    log = open_log(f)
    n = sum(1 for _ in log.iter_messages())
    assert log.channels_skipped == 41 * 256 + 1 - 10_000
    assert log.channels[("t0", 0)].count == 20  # a kept instance's data read
    assert n == 20 + 20 and log.message_total == n + 20  # the skipped instance's data counted, never yielded
    assert not any(ch.topic == "t40[255]" for ch, _, _ in open_log(f).iter_messages())


def test_ulog_subscriptions_count_against_the_records_limit(tmp_path):
    from quadpath.io import Limits, open_log

    f = tmp_path / "records.ulg"
    f.write_bytes(ulog_subscription_spam(5000, 10))
    log = open_log(f, Limits(records=1000))
    assert sum(1 for _ in log.iter_messages()) == 0
    assert log.subscriptions == 999  # after the one format record: 1000 records, the next one stops the read
    assert any("limit records=1000" in w and "999 subscriptions" in w for w in log.warnings)


def test_ulog_damage_train_is_stepped_over_in_seconds_and_the_rest_read(tmp_path):
    f = tmp_path / "train.ulg"
    f.write_bytes(ulog_damage_train())
    got = analyse_measured(f)
    _good_read(got)  # before and after the train
    assert _warned(got, "damaged record at byte") and _warned(got, "truncated")


def test_dataflash_damage_train_is_stepped_over_in_seconds_and_the_rest_read(tmp_path):
    f = tmp_path / "train.bin"
    f.write_bytes(dataflash_damage_train(tmp_path))
    assert f.stat().st_size > 9_000_000
    got = analyse_measured(f)
    for run in got["runs"]:
        assert run["channels"]["BAT"]["count"] == 600, run  # before and after the train
    assert _warned(got, "damaged stretches (9000000 bytes) stepped over")


def test_dataflash_text_train_of_unknown_lines_is_stepped_over_and_the_rest_read(tmp_path):
    f = tmp_path / "text_train.log"
    f.write_bytes(dataflash_text_train(tmp_path))
    got = analyse_measured(f)
    for run in got["runs"]:
        assert run["channels"]["BAT"]["count"] == 300, run
    assert _warned(got, "100000 lines with no known message type")


def test_dataflash_bad_text_rows_lose_those_rows_not_the_file(tmp_path):
    f = tmp_path / "rows.log"
    f.write_bytes(dataflash_bad_text_rows(tmp_path))
    got = analyse_measured(f)
    for run in got["runs"]:
        assert run["channels"]["BAT"]["count"] == 300 - 30 + 3, run  # 30 bad rows lost, 3 rows repeated after
        assert not run["error"] or "not a readable" not in run["error"]
    assert _warned(got, "nan") and _warned(got, "inf")


# ---- doubling the hostile count at most doubles the time ----
def _best_read_s(paths: list, runs: int = 3) -> list:
    """The fastest of ``runs`` analyses of each path [s], the paths taken in turn: a shared machine only ever
    adds time, so the minimum is the figure least disturbed by it, and turns spread its bursts over both."""
    from quadpath.analysis import analyze_file

    best = [float("inf")] * len(paths)
    for _ in range(runs):
        for i, p in enumerate(paths):
            t = time.perf_counter()
            analyze_file(str(p))
            best[i] = min(best[i], time.perf_counter() - t)
    return best


#: shape -> (the file of hostile count n, its name's extension, n)
SCALED = {
    "subscription spam": (lambda tmp, n: ulog_subscription_spam(n), "ulg", 60_000),
    "definition fan-out": (lambda tmp, n: ulog_fanout(topics=n, k=60, depth=3), "ulg", 3000),
    "ULog damage train": (lambda tmp, n: ulog_damage_train(n), "ulg", 3_000_000),
    "DataFlash damage train": (lambda tmp, n: dataflash_damage_train(tmp, n), "bin", 3_000_000),
}


@pytest.mark.parametrize("shape", list(SCALED))
def test_doubling_the_hostile_count_at_most_doubles_the_time(tmp_path, shape):
    make, ext, n = SCALED[shape]
    small, large = tmp_path / f"small.{ext}", tmp_path / f"large.{ext}"
    small.write_bytes(make(tmp_path, n))
    large.write_bytes(make(tmp_path, 2 * n))
    _best_read_s([small], 1)  # warm: imports, caches
    t1, t2 = _best_read_s([small, large])
    assert t2 <= SCALING_SLACK * t1 + 0.05, f"{shape}: {t1:.3f} s for {n}, {t2:.3f} s for {2 * n}"
