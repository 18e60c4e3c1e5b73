"""ROS 2 bags: a rosbag2 folder, or one of its storage files.

- ``.db3`` (sqlite3) storage files are read with Python's sqlite3, read-only (sqlite checks the file's
  structure; there is no compression inside a storage file); message sizes are checked in the query.
  When every channel read takes blocks, the rows are fetched a page at a time and handed over as blocks.
- ``.mcap`` storage files are MCAP (:mod:`quadpath.io.mcapfile`).
- A folder's storage files are read one by one: opening the folder itself with rosbags can yield nothing
  when metadata.yaml's QoS disagrees with the storage file (log-formats.md). The files metadata.yaml names
  must be regular files inside the folder; any other is ignored with a warning and never opened (the
  first few are named, all are counted). metadata.yaml is loaded without YAML aliases (rosbag2 writes
  none; an alias bomb expands exponentially), and nothing from it is ever turned into text whole.

The zero (:attr:`start_ns`) is rosbags' start time: metadata.yaml's ``starting_time`` for a folder, the
earliest message timestamp of a ``.db3`` storage file, the MCAP's message start for an ``.mcap`` one; all
in rosbag2's receive time (Unix epoch), the clock the publishers' ``header.stamp`` normally shares.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import LimitExceeded, UnreadableLogError
from .base import Channel, LogReader, _detect, register_reader
from .files import confined, read_limited

SQLITE_MAGIC = b"SQLite format 3\x00"
#: Rows of the messages query fetched at a time when the channels read take blocks.
BATCH_ROWS = 4096
#: Runs of equal-length messages of one channel in a batch above which its messages go one by one.
MAX_RUNS = 64
#: Files of metadata.yaml that are no regular file in the folder, named one by one; the rest are counted.
MAX_MISSING_WARNINGS = 20


def _first_line(e: Exception) -> str:
    lines = [ln for ln in str(e).splitlines() if ln.strip()]
    return lines[0] if lines else type(e).__name__


@register_reader
class Ros2Db3Reader(LogReader):
    """A rosbag2 sqlite3 storage file, read with Python's sqlite3 (read-only, ``immutable``: nothing is
    ever written beside the input) in time order. Embedded definitions (``message_definitions``) become
    the channels' schemas; without them the standard types decode the messages."""

    format = "ros2-db3"
    extensions = (".db3",)

    magic = SQLITE_MAGIC

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        con = self._connect()
        if con is None:
            return
        try:
            kinds = dict(con.execute("SELECT name, type FROM sqlite_master WHERE name IN ('messages', 'topics')"))
            if kinds.get("messages") != "table":  # a view could compute without end: only a table is read
                return
            (t0,) = con.execute("SELECT min(timestamp) FROM messages").fetchone()
            if t0 is not None:
                self.start_ns = int(t0)
                self.start_label = "the storage file's earliest message timestamp (rosbags' start time)"
        except Exception:  # not a rosbag2 file (or damaged): _messages says why
            pass
        finally:
            con.close()

    def _connect(self):
        import sqlite3
        import urllib.parse

        uri = "file:" + urllib.parse.quote(str(self.path.resolve())) + "?mode=ro&immutable=1"
        try:
            return sqlite3.connect(uri, uri=True)
        except sqlite3.Error:
            return None

    def _messages(self):
        import sqlite3
        import urllib.parse

        uri = "file:" + urllib.parse.quote(str(self.path.resolve())) + "?mode=ro&immutable=1"
        try:
            con = sqlite3.connect(uri, uri=True)
        except sqlite3.Error as e:
            raise UnreadableLogError(f"{self.path}: sqlite cannot open it: {e}") from None
        try:
            try:
                tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
                if not {"topics", "messages"} <= tables:
                    raise UnreadableLogError(f"{self.path}: an sqlite file without the rosbag2 tables "
                                             "(topics, messages): not a ROS 2 bag")
                defs = {}
                if "message_definitions" in tables:
                    for ttype, enc, text in con.execute(
                            "SELECT topic_type, encoding, substr(encoded_message_definition, 1, ?) "
                            "FROM message_definitions", (self.limits.schema_bytes,)):
                        if enc == "ros2msg" and text:
                            defs[ttype] = text.encode() if isinstance(text, str) else bytes(text)
                by_id = {}
                for tid, name, ttype, fmt in con.execute(
                        "SELECT id, name, type, serialization_format FROM topics"):
                    ch = self.add_channel(name, Channel(
                        topic=str(name), type_name=str(ttype), encoding="cdr" if fmt == "cdr" else str(fmt),
                        schema_encoding="ros2msg" if ttype in defs else "", schema_data=defs.get(ttype, b"")))
                    by_id[tid] = ch
                (total,) = con.execute("SELECT count(*) FROM messages").fetchone()
                rows = con.execute("SELECT topic_id, timestamp, CASE WHEN length(data) <= ? THEN data END, "
                                   "length(data) FROM messages ORDER BY timestamp, id",
                                   (self.limits.message_bytes,))
            except sqlite3.Error as e:
                raise UnreadableLogError(f"{self.path}: not a readable rosbag2 sqlite file: {e}") from None
            n = 0
            # blocks lose the order across channels: only when no one needs it (the channels read all
            # take blocks) and the limit records, counted in that order, cannot be reached
            blocks = total <= self.limits.records and any(ch.wanted for ch in by_id.values()) and all(
                ch.blocks for ch in by_id.values() if ch.wanted)
            try:
                if blocks:  # every channel read takes blocks: the rows are handled a batch at a time
                    yield from self._batches(rows, by_id, total)
                    return
                for row in rows:
                    n += 1
                    if n & 1023 == 0 and total:
                        self.bytes_read = int(self.size * n / total)
                    message = self._row(row, by_id)
                    if message is not None:
                        yield message
            except sqlite3.Error as e:
                self.warn(f"read stopped after {n} messages: sqlite: {e}")
        finally:
            con.close()


    def _batches(self, rows, by_id: dict, total: int):
        """The rows of the messages query, BATCH_ROWS at a time, as blocks per channel (see
        :meth:`LogReader.iter_messages`): the same messages, checks and warnings as one by one."""
        import itertools
        import sqlite3

        n = 0
        while True:
            batch: list = []
            err = None
            try:
                batch.extend(itertools.islice(rows, BATCH_ROWS))  # the rows before an error are kept
            except sqlite3.Error as e:
                err = e
            n += len(batch)
            if total:
                self.bytes_read = int(self.size * min(n, total) / total)
            if batch:
                yield from self._batch(batch, by_id)
            if err is not None:
                self.warn(f"read stopped after {n} messages: sqlite: {err}")
                return
            if len(batch) < BATCH_ROWS:
                return

    def _batch(self, batch: list, by_id: dict):
        tids, times, datas, lengths = zip(*batch)
        try:
            tid_arr = np.array(tids, dtype=np.int64)
            t_arr = np.array(times, dtype=np.int64)
            # NULL (no data, or over the limit message_bytes: the query leaves it out) is NaN here
            len_arr = np.array(lengths, dtype=np.float64)
        except (OverflowError, TypeError, ValueError):  # not integers: row by row, as without blocks
            yield from self._rows_one_by_one(batch, by_id)
            return
        limit = self.limits.message_bytes
        for tid in np.unique(tid_arr).tolist():
            ch = by_id.get(tid)
            if ch is None:
                continue
            idx = np.flatnonzero(tid_arr == tid)
            lens = len_arr[idx]
            if not ch.wanted:
                ok = lens <= limit  # the rows a one-by-one read would yield
                if ok.all():
                    yield ch, t_arr[idx], None
                else:
                    yield from self._rows_one_by_one([batch[i] for i in idx.tolist()], by_id)
                continue
            sel = [datas[i] for i in idx.tolist()]
            if not (lens <= limit).all():  # over the limit or NULL: warned (or skipped) one by one
                yield from self._rows_one_by_one([batch[i] for i in idx.tolist()], by_id)
                continue
            cuts = np.flatnonzero(np.diff(lens)) + 1
            if len(cuts) > MAX_RUNS:  # lengths change from message to message: one by one
                yield from self._rows_one_by_one([batch[i] for i in idx.tolist()], by_id)
                continue
            try:
                joined = b"".join(sel)
            except TypeError:  # not blobs: as one by one (which refuses them)
                yield from self._rows_one_by_one([batch[i] for i in idx.tolist()], by_id)
                continue
            if len(joined) != int(lens.sum()):  # text, whose length() counts characters
                yield from self._rows_one_by_one([batch[i] for i in idx.tolist()], by_id)
                continue
            u8 = np.frombuffer(joined, dtype=np.uint8)
            start, pos = 0, 0
            for stop in [*cuts.tolist(), len(sel)]:
                L = int(lens[start])
                yield ch, t_arr[idx[start:stop]], u8[pos:pos + L * (stop - start)].reshape(stop - start, L)
                pos += L * (stop - start)
                start = stop

    def _row(self, row, by_id: dict):
        """One row of the messages query as (channel, time, data), or None: an unknown topic, or a message over
        message_bytes (its data NULL, its length given: skipped with a warning)."""
        tid, t, data, length = row
        ch = by_id.get(tid)
        if ch is None:
            return None
        if data is None:
            if length is not None:
                self.warn(str(LimitExceeded("message_bytes", length, self.limits.message_bytes,
                                            f"message on {ch.topic} skipped")))
            return None
        return ch, int(t), bytes(data) if ch.wanted else None

    def _rows_one_by_one(self, rows, by_id: dict):
        for row in rows:
            message = self._row(row, by_id)
            if message is not None:
                yield message


class AliasRefused(ValueError):
    """metadata.yaml uses a YAML alias (rosbag2 writes none)."""


def _load_yaml(text: str) -> dict:
    """The YAML document, safe types only, refusing aliases to lists and mappings (AliasRefused): the
    document then is a tree as big as its text, never a graph that expands exponentially when walked."""
    try:
        import yaml
    except ImportError:  # rosbags itself depends on ruamel.yaml
        yaml = None
    import gc

    enabled = gc.isenabled()
    gc.disable()  # the document is a tree (no cycles): collecting while it grows only costs time
    try:
        if yaml is not None:
            # libyaml's loader when there (a 1 MB file list in a second, not tens), else PyYAML's own
            data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        else:
            from ruamel.yaml import YAML

            data = YAML(typ="safe").load(text)
    finally:
        if enabled:
            gc.enable()
    _refuse_shared(data)
    return data or {}


def _refuse_shared(data) -> None:
    """AliasRefused when a list or mapping occurs twice in ``data`` (an alias): each one is visited once."""
    seen: set[int] = set()
    todo = [data]
    while todo:
        x = todo.pop()
        if isinstance(x, (list, dict)):
            if id(x) in seen:
                raise AliasRefused("a YAML alias to a list or mapping (rosbag2 writes none): refused")
            seen.add(id(x))
            todo.extend(x.values() if isinstance(x, dict) else x)


def _describe(name) -> str:
    """A metadata.yaml entry as short text, never expanding a structure (only a string is quoted)."""
    if isinstance(name, str):
        return repr(name[:200])
    return f"an entry of type {type(name).__name__}"


def _nanoseconds(info: dict) -> int | None:
    st = info.get("starting_time")
    ns = st.get("nanoseconds_since_epoch") if isinstance(st, dict) else None
    return int(ns) if isinstance(ns, int) and not isinstance(ns, bool) and 0 <= ns < (1 << 63) else None


@register_reader
class Ros2FolderReader(LogReader):
    """A rosbag2 folder: its storage files (MCAP or .db3) in the order metadata.yaml lists them."""

    format = "ros2-folder"

    @classmethod
    def detect(cls, path, head):
        return head is None and ((path / "metadata.yaml").is_file() or any(path.glob("*.db3"))
                                 or any(path.glob("*.mcap")))

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        files: list[Path] = []
        meta = self.path / "metadata.yaml"
        if meta.is_file():
            try:
                info = _load_yaml(read_limited(meta, self.limits.schema_bytes, "metadata.yaml").decode(
                    "utf-8", "replace"))
                info = info.get("rosbag2_bagfile_information", {}) if isinstance(info, dict) else {}
                names = info.get("relative_file_paths", []) if isinstance(info, dict) else []
                names = names if isinstance(names, list) else []
                missing = 0
                seen: set = set()
                present = {e.name for e in os.scandir(self.path)}  # the folder's entries, listed once
                for name in names:
                    if isinstance(name, str):
                        if name in seen:
                            continue
                        seen.add(name)
                    # a name whose first part is not in the folder is missing: said without a file-system call
                    first = name.split("/", 1)[0] if isinstance(name, str) else None
                    f = confined(self.path, name) if first in present or first == "." else None
                    if f is None:
                        missing += 1
                        if missing <= MAX_MISSING_WARNINGS:
                            self.warn(f"metadata.yaml names {_describe(name)}, which is no regular file inside "
                                      "the bag folder: ignored (not opened)")
                    else:
                        files.append(f)
                if missing > MAX_MISSING_WARNINGS:
                    self.warn(f"metadata.yaml names {missing} files in all that are no regular file inside the "
                              f"bag folder (the first {MAX_MISSING_WARNINGS} are listed)")
                start = _nanoseconds(info) if isinstance(info, dict) else None
                if start is not None and info.get("message_count"):
                    self.start_ns = start
                    self.start_label = "metadata.yaml's starting_time (rosbags' start time)"
            except Exception as e:  # a broken metadata.yaml: fall back to the files present
                self.notes.append(f"metadata.yaml unreadable ({type(e).__name__}: {_first_line(e)[:200]}); "
                                  "using the storage files present")
        if not files:
            files = [f for f in sorted(list(self.path.glob("*.mcap")) + list(self.path.glob("*.db3")))
                     if confined(self.path, f.name) is not None]
        if not files:
            raise UnreadableLogError(f"{self.path}: ROS 2 bag folder without storage files (.mcap/.db3)")
        self.files = list(dict.fromkeys(files))
        if self.start_ns is None:  # no starting_time: the earliest of the storage files' own starts
            starts = []
            for f in self.files:
                try:
                    sub = _detect(f)(f, self.limits)
                except Exception:
                    continue
                if sub.start_ns is not None:
                    starts.append(sub.start_ns)
            if starts:
                self.start_ns = min(starts)
                self.start_label = "the storage files' earliest start (no starting_time in metadata.yaml)"

    def _messages(self):
        for f in self.files:
            try:
                sub = _detect(f)(f, self.limits)
            except Exception as e:
                self.warn(f"{f.name}: skipped: {e}")
                continue
            # one set of channels, one routing and one budget across the storage files
            sub.channels, sub._route, sub.budget = self.channels, self._route, self.budget
            try:
                yield from sub._messages()
            except UnreadableLogError as e:
                self.warn(str(e))
            self.profile = sub.profile or self.profile
            for w in sub.warnings:
                self.warn(f"{f.name}: {w}")
            self.notes.extend(f"{f.name}: {n}" for n in sub.notes)
