"""Vectorised decoding of the recognised message types (ROS 2 CDR, ROS 1, LCM), numpy over batches.

Instead of building a Python object per message, a channel's raw messages are buffered and, every
:data:`BATCH` messages, decoded at once: the message layout (byte offset of every numeric field) is
computed by walking the schema over one message, and every message of the same length whose
layout-determining bytes (string and sequence lengths, LCM array dimensions) are equal has the same
layout, so each field is one strided numpy view over the batch. Messages with another layout get their
own walk. Only the fields of the recognised type's FieldSpecs are read. Anything this module does not
understand (wstrings, nested LCM types) returns None and the generic decoder is used; a message the walk
refuses (big-endian CDR, damage) is decoded by the generic decoder in its place. The tests check both
paths give the same numbers.

Readers that can (MCAP chunks, LCM eventlogs, ROS 2 .db3 pages of rows) hand runs of a channel's messages
over as blocks, an (n, L) uint8 array straight over their buffer (:meth:`FastCollector.add_block`): no
Python object per message at all.
"""
from __future__ import annotations

import functools
import struct

import numpy as np

from ..errors import LimitExceeded, SchemaError
from ..io.lcmtypes import parse as lcm_parse
from ..io.limits import DEFAULT_LIMITS
from ..io.rosmsg import PRIMITIVES as _PRIM
from ..errors import UnsupportedLayout
from ..io.rosmsg import Layout, _walk
from .signals import FLYING_NAVDATA_STATES, SignalGroup, known_specs

BATCH = 16384
#: Bytes of raw messages buffered per channel before a batch is decoded (bounds the memory of big messages).
BATCH_BYTES = 1 << 21
#: Message shapes (layouts) kept per message length; a channel whose messages take more shapes than this
#: is walked message by message (each walk is bounded by the message's bytes).
MAX_LAYOUTS = 64

_LCM_PRIM = {"int8_t": "int8", "int16_t": "int16", "int32_t": "int32", "int64_t": "int64", "float": "float32",
             "double": "float64", "boolean": "int8", "byte": "uint8"}


# ---- ROS (CDR little-endian and ROS 1): the walk over the definitions lives with them ----
def _ros_walk(data: bytes, types, msgtype: str, cdr: bool, want: set[str]) -> Layout:
    """Layout of one ROS message (``types``: anything with ``fielddefs``, e.g. :class:`RosTypes`)."""
    return _walk(data, types, msgtype, cdr, want)


# ---- LCM (big-endian, 8-byte fingerprint) over the .lcm source ----
def parse_lcm_struct(source: str, struct_name: str):
    """[(type, name, [dims])] of one struct in .lcm source (dims are ints or member names), from the one
    LCM grammar parser (:mod:`quadpath.io.lcmtypes`); parsed once per (source, struct) and shared by the
    channels that use it (many channels on one large schema cost one parse)."""
    got = _lcm_struct_cached(source, struct_name)
    if isinstance(got, UnsupportedLayout):
        raise UnsupportedLayout(str(got))
    return [(t, n, list(d)) for t, n, d in got]


@functools.lru_cache(maxsize=32)
def _lcm_struct_cached(source, struct_name: str):
    # ``source`` as bytes (a channel's schema data: one object per schema, its hash computed once) or str
    try:
        structs = lcm_parse(source.decode("utf-8", "replace") if isinstance(source, bytes) else source)
    except (SchemaError, LimitExceeded) as e:
        return UnsupportedLayout(str(e))
    for st in structs:
        if st.name == struct_name:
            return tuple((m.type, m.name, tuple(m.dims)) for m in st.members)
    return UnsupportedLayout(f"struct {struct_name} not in source")


def _lcm_walk(data: bytes, fields, want: set[str]) -> Layout:
    lay = Layout()
    pos = 8
    values: dict[str, int] = {}
    dim_names = {d for _, _, dims in fields for d in dims if isinstance(d, str)}

    def leaf(t, path):
        nonlocal pos
        if t == "string":
            if pos + 4 > len(data):
                raise UnsupportedLayout("short")
            (n,) = struct.unpack_from(">i", data, pos)
            lay.sig.append((pos, 4))
            pos += 4 + n
            return
        if t not in _LCM_PRIM:
            raise UnsupportedLayout(f"nested LCM type {t}")
        size, kind = _PRIM[_LCM_PRIM[t]]
        if path in want:
            lay.leaves[path] = (pos, ">" + kind)
        pos += size

    for t, name, dims in fields:
        if not dims:
            if name in dim_names and t in _LCM_PRIM:  # a dimension of a later array: shapes the layout
                size, kind = _PRIM[_LCM_PRIM[t]]
                if pos + size > len(data):
                    raise UnsupportedLayout("short")
                values[name] = int(np.frombuffer(data, ">" + kind, 1, pos)[0])
                lay.sig.append((pos, size))
            leaf(t, name)
            continue
        counts = [d if isinstance(d, int) else values[d] for d in dims]
        total = int(np.prod(counts)) if counts else 0
        if total < 0 or total > len(data):
            raise UnsupportedLayout("bad dimension")
        if t != "string" and not any(k.startswith(name + "[") for k in want):
            pos += _PRIM[_LCM_PRIM[t]][0] * total if t in _LCM_PRIM else 0
            if t not in _LCM_PRIM:
                raise UnsupportedLayout(f"nested LCM type {t}")
            continue
        for i in range(total):
            leaf(t, f"{name}[{i}]")
    if pos > len(data):
        raise UnsupportedLayout("message shorter than its layout")
    lay.size = len(data)
    return lay


# ---- the collector ----
def _needed_paths(specs) -> set[str]:
    want = set()
    for _sig, op, path, _f in specs:
        if op in ("quat", "imu_quat"):
            want |= {f"{path}.{c}" for c in "xyzw"}
            if op == "imu_quat":
                want.add(f"{path}_covariance[0]")
        else:
            want.add(path)
    return want


_UINT = {1: "u1", 2: "<u2", 4: "<u4", 8: "<u8"}


def _equal_bytes(arr: np.ndarray, o: int, v: bytes) -> np.ndarray:
    """Which rows of ``arr`` hold the bytes ``v`` at column ``o`` (one integer compare for 1, 2, 4, 8 bytes)."""
    kind = _UINT.get(len(v))
    if kind is None:
        return np.all(arr[:, o:o + len(v)] == np.frombuffer(v, dtype=np.uint8), axis=1)
    col = np.ascontiguousarray(arr[:, o:o + len(v)]).view(kind)[:, 0]
    return col == np.frombuffer(v, dtype=kind)[0]


class FastCollector:
    """Buffers a channel's raw messages and decodes them in vectorised batches into a SignalGroup."""

    def __init__(self, group: SignalGroup, specs, walk, stamp: tuple[str, str] | None = None,
                 header: int = 0, fallback=None):
        self.group, self.specs, self.walk = group, specs, walk
        #: Leading bytes every row of a layout shares (CDR's encapsulation kind: the byte order).
        self.header = header
        #: fn() -> the generic decoder of the channel: it decodes the messages the walk refuses (None: none).
        self.fallback = fallback
        self._decoder = None
        self.want = _needed_paths(specs)
        self.stamp = stamp  #: (kind, path) of the type's own stamp (signals.STAMP_SPECS), or None
        if stamp is not None:
            kind, path = stamp
            self.want |= {path} if kind == "utime" else {f"{path}.sec", f"{path}.nanosec"}
        self.t: list[int] = []
        self.data: list[bytes] = []
        self.layouts: dict[int, list[Layout]] = {}
        self.count = 0
        self.failed = 0
        self.pending = 0
        self.batch = BATCH  #: set from the first message's size: at most BATCH_BYTES per batch
        self.blocks: list[tuple[np.ndarray, np.ndarray]] = []  #: blocks pending: (times, rows)
        self.block_rows = 0

    def add(self, t: int, data: bytes) -> None:
        if not self.data and not self.count:
            self.batch = max(256, min(BATCH, BATCH_BYTES // max(1, len(data))))
        self.t.append(t)
        self.data.append(data)
        if len(self.data) >= self.batch:
            self.flush()

    def flush(self) -> None:
        if self.blocks:  # the blocks pending came before the messages pending
            self._flush_blocks()
        if not self.data:
            return
        data = list(self.data)
        times = list(self.t)
        self.pending = 0
        self.t.clear()  # in place: extract() appends to these very lists
        self.data.clear()
        try:
            t = np.array(times, dtype=np.int64)
        except OverflowError:  # a corrupt timestamp: drop those messages
            ok = [-(1 << 63) <= v < (1 << 63) for v in times]
            self.failed += ok.count(False)
            data = [d for d, k in zip(data, ok) if k]
            t = np.array([v for v, k in zip(times, ok) if k], dtype=np.int64)
        lengths = np.fromiter((len(d) for d in data), dtype=np.int64, count=len(data))
        if len(lengths) and (lengths == lengths[0]).all():  # one length: the rows as they are
            L = int(lengths[0])
            self._decode(t, np.frombuffer(b"".join(data), dtype=np.uint8).reshape(len(data), L))
            return
        # several lengths: each length's rows decoded apart, the samples put back in the messages' order
        parts = []
        for L in np.unique(lengths):
            idx = np.flatnonzero(lengths == L)
            arr = np.frombuffer(b"".join([data[i] for i in idx]), dtype=np.uint8).reshape(len(idx), int(L))
            done, cols, stamps = self._rows(arr)
            parts.append((idx[done], cols, stamps))
        self._merge(t, parts)

    def add_block(self, times: np.ndarray, rows: np.ndarray) -> None:
        """A run of the channel's messages as one block (``times`` [ns], ``rows`` (n, L) uint8, possibly a
        view into the reader's buffer): kept until about a batch of rows is pending, then decoded at once,
        in the file's order with the messages added one by one before it."""
        if times.dtype != np.int64:  # uint64 log times (MCAP): one past int64 is corrupt, dropped
            bad = times >= np.uint64(1 << 63)
            if bad.any():
                self.failed += int(np.count_nonzero(bad))
                times, rows = times[~bad], rows[~bad]
            times = times.astype(np.int64)
        if not len(times):
            return
        if not self.count and not self.blocks and not self.data:
            self.batch = max(256, min(BATCH, BATCH_BYTES // max(1, rows.shape[1])))
        if self.data:  # the messages added one by one since the last block come before this one
            self._absorb()
        self.blocks.append((times, rows))
        self.block_rows += len(times)
        if self.block_rows >= self.batch:
            self._flush_blocks()

    def _absorb(self) -> None:
        """The pending messages (all added after the pending blocks) as one more block, or, when their
        lengths or times do not allow it, everything pending decoded now."""
        L = len(self.data[0])
        try:
            t = np.array(self.t, dtype=np.int64)
        except OverflowError:
            t = None
        if t is None or any(len(d) != L for d in self.data):
            self.flush()
            return
        rows = np.frombuffer(b"".join(self.data), dtype=np.uint8).reshape(len(self.data), L)
        self.t.clear()
        self.data.clear()
        self.blocks.append((t, rows))
        self.block_rows += len(t)

    def _flush_blocks(self) -> None:
        """Decodes the pending blocks, those of one length together, in their order."""
        blocks, self.blocks, self.block_rows = self.blocks, [], 0
        i = 0
        while i < len(blocks):
            L = blocks[i][1].shape[1]
            j = i + 1
            while j < len(blocks) and blocks[j][1].shape[1] == L:
                j += 1
            if j == i + 1:
                t, arr = blocks[i]
            else:
                t = np.concatenate([b[0] for b in blocks[i:j]])
                arr = np.concatenate([b[1] for b in blocks[i:j]])
            self._decode(t, arr)
            i = j

    def _decode(self, t: np.ndarray, arr: np.ndarray) -> None:
        done, cols, stamps = self._rows(arr)
        if done.all():
            self._add(t, cols, stamps)
        else:
            self._merge(t, [(np.flatnonzero(done), cols, stamps)])

    def _merge(self, t: np.ndarray, parts) -> None:
        """Adds the decoded rows of ``parts`` ([(indices in t, columns, stamps)]) in the order of ``t``."""
        idx = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
        if not len(idx):
            return
        order = np.argsort(idx, kind="stable")
        cols = {k: np.concatenate([p[1][k] for p in parts])[order] for k in parts[0][1]}
        stamps = None if parts[0][2] is None else np.concatenate([p[2] for p in parts])[order]
        self._add(t[idx[order]], cols, stamps)

    def _add(self, t, cols, stamps) -> None:
        if len(t):
            self.group.add_columns(t, cols, stamps)
            self.count += len(t)

    def _rows(self, arr: np.ndarray):
        """Decodes the rows of one length: (which rows were decoded, their columns, their stamps), the
        values of the decoded rows in row order.

        A layout applies to every row whose bytes at the layout's shape positions equal the values the
        walk read there: the walk's control flow depends on nothing else. Past MAX_LAYOUTS shapes of one
        length (each message shaped differently), the rest are walked one by one: matching every row
        against every shape would cost rows x shapes."""
        nrow, L = arr.shape
        todo = np.ones(nrow, dtype=bool)
        done = np.zeros(nrow, dtype=bool)
        cands = self.layouts.setdefault(L, [])
        parts = []  # (row mask, columns, stamps)
        while todo.any():
            first = int(np.flatnonzero(todo)[0])
            row = arr[first].tobytes()
            lay = next((c for c in cands if all(row[o:o + n] == v for (o, n), v in zip(c.sig, c.sigval))), None)
            if lay is None:
                lay = self._walk_row(row)
                if lay is None:
                    todo[first] = False
                    self._generic_row(row, first, nrow, parts)
                    continue
                if len(cands) >= MAX_LAYOUTS:
                    for i in np.flatnonzero(todo):
                        lay = self._walk_row(arr[i].tobytes())
                        m = np.zeros(nrow, dtype=bool)
                        m[i] = True
                        if lay is not None:
                            parts.append((m, *self._values(lay, arr[i:i + 1])))
                        else:
                            self._generic_row(arr[i].tobytes(), int(i), nrow, parts)
                    break
                cands.append(lay)
            m = todo.copy()
            for (o, n), v in zip(lay.sig, lay.sigval):
                m &= _equal_bytes(arr, o, v)
            parts.append((m, *self._values(lay, arr if m.all() else arr[m])))
            todo &= ~m
        for m, _, _ in parts:
            done |= m
        if len(parts) == 1 and parts[0][0].all():
            return done, parts[0][1], parts[0][2]
        # rows of several layouts: each row's values put back at its place
        where = np.cumsum(done) - 1
        names = [s for s, *_ in self.specs]
        k = int(np.count_nonzero(done))
        cols = {sig: np.empty(k) for sig in names}
        stamps = np.empty(k, dtype=np.int64) if self.stamp is not None else None
        for m, c, st in parts:
            at = where[m]
            for sig in names:
                cols[sig][at] = c[sig]
            if stamps is not None:
                stamps[at] = st
        return done, cols, stamps

    def _walk_row(self, row: bytes) -> Layout | None:
        """The layout of one message, or None when the walk refuses it."""
        try:
            lay = self.walk(row, self.want)
            missing = self.want - set(lay.leaves)
            if missing:
                raise UnsupportedLayout(f"fields {sorted(missing)} not in the message")
        except Exception:
            return None
        if self.header and len(row) >= self.header:
            lay.sig.insert(0, (0, self.header))
        lay.sigval = [row[o:o + n] for o, n in lay.sig]
        return lay

    def _generic_row(self, row: bytes, i: int, nrow: int, parts: list) -> None:
        """A message the walk refuses (big-endian CDR, ...), decoded by the channel's generic decoder and
        read by the group's getters as :meth:`SignalGroup.add` reads it; its values join ``parts`` at row
        ``i``. Undecodable: counted as failed; a getter's error counted in the group, as there."""
        try:
            if self._decoder is None:
                if self.fallback is None:
                    raise UnsupportedLayout("no generic decoder")
                self._decoder = self.fallback()
            msg = self._decoder(row)
        except Exception:
            self.failed += 1
            return
        grp = self.group
        try:
            vals = [float(g(msg)) for g in grp.getters]
            st = grp.stamp(msg) if grp.stamp is not None else None
            if st is not None and not -(1 << 63) <= st < (1 << 63):
                st = 0  # a corrupt stamp: unset, the log time stands in
        except Exception as e:  # a field missing in this message: counted, as SignalGroup.add does
            grp.errors += 1
            if not grp.first_error:
                grp.first_error = f"{type(e).__name__}: {e}"
            return
        m = np.zeros(nrow, dtype=bool)
        m[i] = True
        cols = {n: np.array([v]) for n, v in zip(grp.names, vals)}
        stamps = np.array([0 if st is None else st], dtype=np.int64) if self.stamp is not None else None
        parts.append((m, cols, stamps))

    def _col(self, lay: Layout, arr: np.ndarray, path: str) -> np.ndarray:
        off, kind = lay.leaves[path]
        size = np.dtype(kind).itemsize
        return np.ascontiguousarray(arr[:, off:off + size]).view(kind)[:, 0].astype(np.float64)

    def _values(self, lay: Layout, arr: np.ndarray):
        """(columns, stamps) of rows ``arr`` of one layout."""
        cols = {}
        for sig, op, path, f in self.specs:
            if op == "val":
                cols[sig] = self._col(lay, arr, path) * f
            elif op in ("quat", "imu_quat"):
                x, y, z, w = (self._col(lay, arr, f"{path}.{c}") for c in "xyzw")
                yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
                if op == "imu_quat":
                    yaw = np.where(self._col(lay, arr, f"{path}_covariance[0]") == -1.0, np.nan, yaw)
                cols[sig] = yaw
            elif op == "flying":
                cols[sig] = np.isin(self._col(lay, arr, path), FLYING_NAVDATA_STATES).astype(np.float64)
        stamps = None
        if self.stamp is not None:
            kind, path = self.stamp
            if kind == "utime":
                stamps = self._int(lay, arr, path) * 1000
            else:
                stamps = self._int(lay, arr, f"{path}.sec") * 1_000_000_000 + self._int(lay, arr, f"{path}.nanosec")
        return cols, stamps

    def _int(self, lay: Layout, arr: np.ndarray, path: str) -> np.ndarray:
        off, kind = lay.leaves[path]
        size = np.dtype(kind).itemsize
        return np.ascontiguousarray(arr[:, off:off + size]).view(kind)[:, 0].astype(np.int64)


class ColumnCollector:
    """The record formats' batch path (ULog): a batch of raw records is one numpy structured array, and
    each signal's function (:mod:`.autopilot`) runs once over its columns."""

    def __init__(self, group: SignalGroup, specs, batch_decode):
        from .autopilot import OPTIONAL

        self.group, self.specs, self.decode = group, specs, batch_decode
        self.optional = OPTIONAL
        self.t: list[int] = []
        self.data: list = []
        self.count = 0
        self.failed = 0
        self.batch = BATCH

    def add(self, t: int, data) -> None:
        self.t.append(t)
        self.data.append(data)
        if len(self.data) >= self.batch:
            self.flush()

    def flush(self) -> None:
        if not self.data:
            return
        try:
            t = np.array(self.t, dtype=np.int64)
            arr = self.decode(self.data)
        except Exception:
            self.failed += len(self.data)
            arr = None
        self.t.clear()
        self.data.clear()
        if arr is None:
            return
        cols = {}
        for sig, fn in self.specs:
            try:
                cols[sig] = np.broadcast_to(np.asarray(fn(arr), dtype=np.float64), (len(arr),))
            except KeyError as e:
                if sig not in self.optional:
                    self.failed += len(arr)
                    self.group.errors += len(arr)
                    self.group.first_error = self.group.first_error or f"KeyError: {e}"
                    return
                cols[sig] = np.full(len(arr), np.nan)
        self.group.add_columns(t, cols)
        self.count += len(arr)


def make_fast_collector(channel, group: SignalGroup, registry=None, log=None):
    """A FastCollector for a recognised type on a channel whose encoding this module reads, else None."""
    from .signals import column_specs

    cols = column_specs(channel.type_name) if channel.type_name else None
    batch = getattr(channel.source, "batch_decoder_for", None)
    if cols and batch is not None and [s for s, _ in cols] == group.names:
        return ColumnCollector(group, cols, batch(channel))
    specs = known_specs(channel.type_name, channel.topic) if channel.type_name else None
    if not specs or [s for s, *_ in specs] != group.names:
        return None
    from .signals import STAMP_SPECS, normalize_type

    stamp = STAMP_SPECS.get(normalize_type(channel.type_name))
    enc = (channel.encoding or "").lower()

    def generic():  # built on the first message the walk refuses
        from .decoders import make_decoder

        return make_decoder(log, channel, registry)

    try:
        if enc in ("cdr", "ros1"):
            from .decoders import normalize_ros_type, ros_types_for

            ts = ros_types_for(channel, getattr(log, "limits", None) or DEFAULT_LIMITS)
            t = normalize_ros_type(channel.type_name, msg=True)
            if ts is None or t not in ts.fielddefs:
                return None
            ts.check(t)
            cdr = enc == "cdr"
            return FastCollector(group, specs, lambda data, want: _ros_walk(data, ts, t, cdr, want), stamp,
                                 header=2 if cdr else 0, fallback=generic)
        if enc == "lcm":
            source = None
            if channel.schema_encoding == "lcm" and channel.schema_data:
                source = bytes(channel.schema_data)
            elif registry is not None:
                source = registry.source_for(channel.schema_data)
            if not source:
                return None
            fields = parse_lcm_struct(source, channel.type_name.rpartition(".")[2])
            return FastCollector(group, specs, lambda data, want: _lcm_walk(data, fields, want), stamp,
                                 fallback=generic)
    except UnsupportedLayout:
        return None
    except Exception:
        return None
    return None
