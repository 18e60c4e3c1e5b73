"""CSV flight logs: a header of column names, then one row of numbers per sample.

Detected by content (a header line of names, then a row of numbers with as many fields), never by the
``.csv`` name. The file is one channel, ``csv``, whose fields are the columns (``--signal
x=csv:x_estimate``). Time: a column named ``time``, ``t``, ``time_s``, ``timestamp`` or ``seconds`` [s],
``time_ms``/``timestamp_ms`` [ms], ``time_us``/``timestamp_us``/``TimeUS`` [us] or ``time_ns``/
``timestamp_ns`` [ns]; else the row number at ``--rate HZ`` (the Crazyflie flights of the shared samples
have no time column and were logged at 100 Hz). The log's zero (``start_ns``) is the first row's time; a file
without a time column has none (its rows count from 0). A cell that is not a number is NaN; a row with another
number of fields is damage (counted, warned, skipped). Separators: comma, semicolon or tab (from the header).
"""
from __future__ import annotations

import math
import re

from ..errors import UnreadableLogError
from .base import Channel, LogReader, register_reader
from .files import open_regular

#: time column name (lower case) -> factor to ns
TIME_COLUMNS = {"time": 1e9, "t": 1e9, "time_s": 1e9, "timestamp": 1e9, "seconds": 1e9, "time_ms": 1e6,
                "timestamp_ms": 1e6, "time_us": 1e3, "timestamp_us": 1e3, "timeus": 1e3, "time_ns": 1.0,
                "timestamp_ns": 1.0}
#: Bytes of the file read to recognise it.
SNIFF_BYTES = 8192
#: Longest line accepted [bytes].
MAX_LINE = 1 << 16
#: Columns of one file.
MAX_COLUMNS = 1000
_NAME = re.compile(r"^\s*[A-Za-z_][\w.\[\]()/% -]*\s*$")
_NUM = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$|^\s*(nan|NaN|inf|-inf)?\s*$")
MAX_DAMAGE_WARNINGS = 20


def _split_header(line: str):
    for sep in (",", ";", "\t"):
        if sep in line:
            return sep, [c.strip() for c in line.split(sep)]
    return None, []


def sniff(text: str) -> tuple[str, list[str]] | None:
    """(separator, columns) when ``text`` (the file's start) is a CSV flight log, else None."""
    lines = text.splitlines()
    if len(lines) < 2:
        return None
    sep, cols = _split_header(lines[0].lstrip("\ufeff"))
    if sep is None or len(cols) < 2 or len(cols) > MAX_COLUMNS or not all(_NAME.match(c) for c in cols):
        return None
    row = lines[1].split(sep)
    if len(row) != len(cols) or not all(_NUM.match(v) for v in row):
        return None
    return sep, cols


@register_reader
class CsvLogReader(LogReader):
    """A CSV of named columns; one channel ``csv``; time from a time column or ``--rate``."""

    format = "csv"
    extensions = (".csv", ".txt")

    @classmethod
    def detect(cls, path, head):
        if head is None or b"\x00" in head:
            return False
        try:
            with open_regular(path, "log") as f:
                text = f.read(SNIFF_BYTES).decode("utf-8")
        except (OSError, UnicodeDecodeError, UnreadableLogError):
            return False
        if len(text) >= SNIFF_BYTES:  # the last line may be cut: judge the whole ones
            text = text[:text.rfind("\n") + 1] or text
        return sniff(text) is not None

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        self.columns: list[str] = []
        self.time_label = "log time"

    def decoder_for(self, channel: Channel):
        return lambda data: data

    def fields_of(self, channel: Channel) -> list[tuple[str, str]]:
        return [(c, "number") for c in self.columns]

    def _messages(self):
        rate = self.options.get("rate_hz")
        with open_regular(self.path, "log") as f:
            first = f.readline(MAX_LINE + 1).decode("utf-8", "replace").lstrip("\ufeff")
            sep, cols = _split_header(first.rstrip("\r\n"))
            if sep is None or len(cols) < 2:
                raise UnreadableLogError(f"{self.path}: no CSV header of column names")
            self.columns = cols
            tcol = next((i for i, c in enumerate(cols) if c.lower() in TIME_COLUMNS), None)
            if tcol is not None:
                factor = TIME_COLUMNS[cols[tcol].lower()]
                self.time_label = f"time column {cols[tcol]!r}"
            elif rate:
                factor = None
                self.time_label = f"row number at --rate {rate:g} Hz (no time column)"
            else:
                raise UnreadableLogError(
                    f"{self.path}: CSV with no time column (one of {', '.join(sorted(set(TIME_COLUMNS)))}): "
                    "give the logging rate with --rate HZ (e.g. --rate 100 for the Crazyflie flights)")
            self.budget.keep_schema(len(first), "CSV header")
            ch = self.add_channel("csv", Channel(topic="csv", type_name="csv", encoding="csv",
                                                 schema_encoding="csv", schema_data=",".join(cols).encode()))
            n = len(cols)
            row = 0
            damaged = 0
            pos = len(first)
            step = 1e9 / rate if factor is None else 0.0
            while True:
                raw = f.readline(MAX_LINE + 1)  # bounded: a line of gigabytes is never held whole
                if not raw:
                    break
                pos += len(raw)
                if len(raw) > MAX_LINE:
                    while raw and not raw.endswith(b"\n"):
                        raw = f.readline(MAX_LINE + 1)
                        pos += len(raw)
                    damaged += 1
                    self.warn(f"a line longer than {MAX_LINE} bytes after row {row}: skipped")
                    continue
                line = raw.decode("utf-8", "replace").strip()
                if not line:
                    continue
                vals = line.split(sep)
                if len(vals) != n:
                    damaged += 1
                    if damaged <= MAX_DAMAGE_WARNINGS:
                        self.warn(f"line {row + 2}: {len(vals)} fields where the header has {n}: skipped")
                    continue
                nums = [_num(v) for v in vals]
                if factor is None:
                    t = int(row * step)
                else:
                    tv = nums[tcol] * factor
                    if not math.isfinite(tv) or abs(tv) >= 9.2e18:
                        damaged += 1
                        continue
                    t = int(tv)
                    if self.start_ns is None:  # the log's zero: its first row's time
                        self.start_ns, self.start_label = t, f"first row's time column {cols[tcol]!r}"
                row += 1
                if row % 4096 == 0:
                    self.bytes_read = pos
                yield ch, t, (dict(zip(cols, nums)) if ch.wanted else None)
            if damaged > MAX_DAMAGE_WARNINGS:
                self.warn(f"{damaged} damaged lines skipped in all", summary=True)


def _num(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return math.nan
