"""The one reader entry and the base every format's reader derives from.

:func:`open_log` picks the reader from the file's first bytes (or a folder's structure), never from its
name, like ``mcap``'s ``make_reader`` and rosbags' ``AnyReader``. A reader yields
``(channel, log_time_ns, data)`` lazily with :meth:`LogReader.iter_messages`; ``topics=`` routes: only the
channels it selects are yielded (and, where the format allows, only their chunks are decompressed), every
channel is still counted. The per-message bookkeeping (counts, first/last time, progress, the ``records``
limit) is done here once, for every format.

A new format is one class::

    @register_reader
    class UlogReader(LogReader):
        format = "ulog"
        extensions = (".ulg",)
        magic = b"ULog\\x01\\x12\\x35"        # or a classmethod detect(path, head) for anything subtler

        def _messages(self):                   # every message in file order
            ch = self.add_channel(key, Channel(topic=..., type_name=..., encoding="ulog"))
            yield ch, t_ns, data               # data: bytes (or any object its decoder takes)

and a decoder for its ``encoding`` (``quadpath.analysis.decoders``). Damage is reported with
:meth:`LogReader.warn` and reading goes on. The limits hold for every reader: this base enforces
``records``, ``channels`` and ``message_bytes``; compressed data goes through
:func:`quadpath.io.limits.decompress` (``chunk_bytes``, ``total_bytes``); a reader checks every length it
reads against what is left of its file or buffer, and lengths it allocates for against ``self.limits``.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np

from ..errors import UnknownFormatError, UnreadableLogError
from .files import check_input, open_regular
from .limits import DEFAULT_LIMITS, Budget, Limits

#: Bytes of the file's start handed to the readers' ``detect``.
HEAD_BYTES = 64
#: Distinct warnings a reader lists; further ones are only counted (one closing line says how many).
MAX_WARNINGS = 100
#: Text messages of the log (PX4 'L', ArduPilot MSG, STATUSTEXT) kept for ``--info``; further ones are counted.
MAX_LOG_MESSAGES = 2000
#: Parameter changes kept in all (each name keeps at most MAX_LOG_MESSAGES); further ones are counted.
MAX_PARAM_CHANGES = 100_000
#: Bytes of one log text message, parameter name or value text kept (the rest is cut, and said with "...").
MAX_TEXT_BYTES = 200
#: Runs of a repeating pattern of records, read as blocks (LCM eventlog, MCAP): records walked one by one before
#: looking for one; the longest pattern looked for (records); the fewest repetitions read as a run.
RUN_PROBE, RUN_MAX_PERIOD, RUN_MIN = 16, 8, 4


@dataclass(eq=False)
class Channel:
    """One stream of messages of one type (an MCAP channel, a bag topic, an LCM channel)."""

    topic: str
    type_name: str = ""  #: message type as the log names it ("" when unknown, e.g. LCM without types)
    encoding: str = ""  #: message encoding: cdr, ros1, json, protobuf, lcm, ...
    schema_encoding: str = ""  #: ros2msg, ros1msg, lcm, lcm-fingerprint, rosbags, ...
    schema_data: bytes = b""
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    key: object = None  #: reader-specific identity
    source: object = None  #: the reader that read it (decoders may need its typestore)
    wanted: bool | None = None  #: the routing decision of the current iter_messages (None: not made yet)
    #: The consumer takes this channel's messages in blocks (set by the routing predicate; see
    #: :meth:`LogReader.iter_messages`). A reader may then yield runs of its messages as one block.
    blocks: bool = False

    def seen(self, t_ns: int, count: int = 1) -> None:
        self.count += count
        if self.first_ns is None or t_ns < self.first_ns:
            self.first_ns = t_ns
        if self.last_ns is None or t_ns > self.last_ns:
            self.last_ns = t_ns

    @property
    def rate_hz(self) -> float:
        if self.count < 2 or self.first_ns is None or self.last_ns == self.first_ns:
            return 0.0
        return (self.count - 1) / ((self.last_ns - self.first_ns) * 1e-9)


Topics = Optional[Union[Iterable[str], Callable[[Channel], bool]]]


def _router(topics: Topics) -> Callable[[Channel], bool]:
    if topics is None:
        return lambda ch: True
    if callable(topics):
        return topics
    names = frozenset([topics] if isinstance(topics, str) else topics)
    return lambda ch: ch.topic in names


class LogReader:
    """Base of the readers. ``channels`` fills in as the file is read; ``warnings`` collects damage
    (truncation, corrupt parts, limits), ``notes`` what is merely worth knowing."""

    format: str = ""
    #: Extensions files of this format usually have (only to note a misnamed file).
    extensions: tuple[str, ...] = ()

    def __init__(self, path: str | os.PathLike, limits: Limits | None = None):
        self.path = Path(path)
        self.limits = limits or DEFAULT_LIMITS
        self.budget = Budget(self.limits)
        self.profile = ""
        self.channels: dict = {}
        self.warnings: list[str] = []
        self.notes: list[str] = []
        self.size = _size(self.path)
        self.bytes_read = 0  #: progress: readers advance it as they go
        self.message_total = 0  #: every message read, yielded or not
        self.progress: Callable[[int, int], None] | None = None  #: called with (bytes_read, size) now and then
        self._route: Callable[[Channel], bool] = _router(None)
        #: What a format needs beyond the file (``rate_hz`` for a CSV without a time column); set by open_log.
        self.options: dict = {}
        #: The log's own zero, in the clock of its stamps [ns]: where the format's own tools count from (the ULog
        #: header's start as pyulog's ``start_timestamp``, DataFlash's first ``TimeUS``, a bag's start, an MCAP's
        #: message start). None: the reader knows none, and the analyzer takes the earliest stamp.
        self.start_ns: int | None = None
        #: What :attr:`start_ns` is, in words (``--info`` says it).
        self.start_label: str = ""
        #: The log's parameters at its start (PX4 'P', ArduPilot PARM): name -> value.
        self.params: dict = {}
        #: Parameters the log changes after its start: name -> [(t_ns, value)] (bounded like the messages).
        self.param_changes: dict = {}
        #: Parameters' defaults where the log states them (PX4 'Q'): name -> value.
        self.param_defaults: dict = {}
        #: The log's text messages, [(t_ns, level, text)] in file order, at most MAX_LOG_MESSAGES.
        self.log_messages: list = []
        self.log_messages_dropped = 0
        self._param_changes_n = 0
        self.param_changes_dropped = 0
        self._warned: set = set()
        self._skipped_channels: dict = {}
        self.channels_skipped = 0  #: channels over the ``channels`` limit (skipped, counted)
        self._warnings_dropped = 0

    #: The bytes files of this format start with (the default :meth:`detect` looks for them).
    magic: bytes = b""
    #: What the time this reader yields is: the log's own (receive) time, or the messages' own stamps
    #: where the format has no other (ULog, DataFlash); said in the analyzer's output.
    time_label: str = "log time"

    # ---- what a format implements ----
    @classmethod
    def detect(cls, path: Path, head: bytes | None) -> bool:
        """True when the file (its first bytes ``head``) or folder (``head`` None) is of this format;
        by default, when the file starts with :attr:`magic`."""
        return bool(cls.magic) and head is not None and head.startswith(cls.magic)

    def _messages(self) -> Iterator[tuple[Channel, int, object]]:  # pragma: no cover - abstract
        """Every message of the file in file order, as (channel, log time [ns], data)."""
        raise NotImplementedError

    # ---- what readers use ----
    def add_channel(self, key, channel: Channel) -> Channel:
        """Registers a channel the reader found (once per key) and makes the routing decision for it."""
        have = self.channels.get(key)
        if have is not None:
            return have
        if len(self.channels) >= self.limits.channels:
            # over the limit: the channel is skipped (never yielded, not listed) and counted, the rest reads on
            skipped = self._skipped_channels.get(key)
            if skipped is None:
                if len(self._skipped_channels) < self.limits.channels:
                    self._skipped_channels[key] = channel
                self.channels_skipped += 1
                self.warn(f"channels over the limit channels={self.limits.channels} skipped "
                          "(raise it with --limit channels=N)")
                channel.key, channel.wanted = key, False
                if channel.source is None:
                    channel.source = self
                skipped = channel
            return skipped
        channel.key = key
        if channel.source is None:
            channel.source = self
        self.channels[key] = channel
        channel.wanted = bool(self._route(channel))
        return channel

    def wants(self, channel: Channel) -> bool:
        """The routing decision for a channel (made once per iter_messages)."""
        if channel.key in self._skipped_channels:
            return False
        if channel.wanted is None:
            channel.wanted = bool(self._route(channel))
        return channel.wanted

    def warn(self, text: str, summary: bool = False) -> None:
        """Records a warning once (O(1) per call); past MAX_WARNINGS distinct ones, only counts them. A ``summary``
        (a reader's closing count of one kind of damage) is always listed."""
        if text in self._warned:
            return
        if summary:
            self._warned.add(text)
            self.warnings.append(text)
            return
        if len(self._warned) >= MAX_WARNINGS:
            self._warnings_dropped += 1
            return
        self._warned.add(text)
        self.warnings.append(text)

    def _close_warnings(self) -> None:
        if self._warnings_dropped:
            line = f"{self._warnings_dropped} further distinct warnings not listed (the first {MAX_WARNINGS} are)"
            if self.warnings and self.warnings[-1].endswith(f"(the first {MAX_WARNINGS} are)"):
                self.warnings[-1] = line
            else:
                self.warnings.append(line)

    def add_log_message(self, t_ns: int, level: str, text: str) -> None:
        """One text message of the log (bounded in count and length)."""
        if len(self.log_messages) >= MAX_LOG_MESSAGES:
            self.log_messages_dropped += 1
            return
        self.log_messages.append((int(t_ns), str(level), clip_text(text)))

    def set_param(self, name: str, value, t_ns: int | None = None) -> None:
        """A parameter of the log: its first value, or (``t_ns`` given, after the start) a change."""
        name = clip_text(name, 64)
        if t_ns is None or name not in self.params:
            if len(self.params) < self.limits.channels or name in self.params:
                self.params[name] = value
            return
        ch = self.param_changes.get(name)
        if self._param_changes_n < MAX_PARAM_CHANGES and (ch is None or len(ch) < MAX_LOG_MESSAGES):
            self.param_changes.setdefault(name, []).append((int(t_ns), value))
            self._param_changes_n += 1
        else:
            self.param_changes_dropped += 1

    # ---- what users call ----
    def iter_messages(self, topics: Topics = None) -> Iterator[tuple[Channel, int, object]]:
        """Yields (channel, log time [ns], data) in file order for the channels ``topics`` selects: None
        (all), topic names, or a predicate called once per channel. Call it once per reader.

        Blocks: for a channel whose ``blocks`` the predicate set, a reader may yield a run of consecutive
        messages of that channel as one item ``(channel, times, rows)``: ``times`` a numpy array of their
        log times [ns] (int64 or uint64), ``rows`` an (n, L) uint8 array of their data, all of length L
        (a view into the reader's buffer, valid until the next item). The order within the channel is
        the file's; only the interleaving with other channels' messages is lost. Readers yield blocks for
        no other channel (except, with ``rows`` None, unwanted ones: only counted)."""
        self._route = _router(topics)
        for ch in list(self.channels.values()):  # channels known before the first message (an index)
            ch.wanted = bool(self._route(ch))
        for ch in self._skipped_channels.values():
            ch.wanted = False
        limit = self.limits.records
        msg_limit = self.limits.message_bytes
        n = 0
        mark = min(1024, limit + 1)
        progress = self.progress
        try:
            for ch, t, data in self._messages():
                if type(t) is np.ndarray:  # a block: a run of one channel's messages
                    k = len(t)
                    cut = n + k > limit  # the records limit holds message by message: the block is cut
                    if cut:
                        k = max(0, limit - n)
                        t = t[:k]
                        data = data[:k] if data is not None else None
                    if k:
                        lo, hi = int(t.min()), int(t.max())
                        ch.count += k
                        if ch.first_ns is None or lo < ch.first_ns:
                            ch.first_ns = lo
                        if ch.last_ns is None or hi > ch.last_ns:
                            ch.last_ns = hi
                        n += k
                        if n >= mark:
                            mark = min(n + 1024, limit + 1)
                            self.message_total = n
                            if progress is not None:
                                progress(self.bytes_read, self.size)
                        if ch.wanted:
                            if data.shape[1] > msg_limit:
                                self.warn(f"messages on {ch.topic!r} over the limit message_bytes={msg_limit} "
                                          "skipped (raise it with --limit message_bytes=N)")
                            else:
                                yield ch, t, data
                    if cut:
                        self.warn(f"stopped after {limit} messages: limit records={limit} "
                                  f"(raise it with --limit records=N)")
                        break
                    continue
                ch.count += 1
                if ch.first_ns is None or t < ch.first_ns:
                    ch.first_ns = t
                if ch.last_ns is None or t > ch.last_ns:
                    ch.last_ns = t
                n += 1
                if n >= mark:
                    if n > limit:
                        ch.count -= 1
                        n -= 1
                        self.warn(f"stopped after {limit} messages: limit records={limit} "
                                  f"(raise it with --limit records=N)")
                        break
                    mark = min(n + 1024, limit + 1)
                    self.message_total = n
                    if progress is not None:
                        progress(self.bytes_read, self.size)
                if ch.wanted:
                    if type(data) is bytes and len(data) > msg_limit:  # every format, whatever its reader checks
                        self.warn(f"messages on {ch.topic!r} over the limit message_bytes={msg_limit} skipped "
                                  "(raise it with --limit message_bytes=N)")
                        continue
                    yield ch, t, data
        finally:
            self.message_total = n
            self.bytes_read = self.size
            self._close_warnings()

    def messages(self) -> Iterator[tuple[Channel, int, object]]:
        """Every message: ``iter_messages()`` without routing."""
        return self.iter_messages()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, format={self.format!r})"


def run_period(hist: list) -> int | None:
    """The shortest period P (at most RUN_MAX_PERIOD records) with which the last records walked repeat:
    ``hist[i][1:]`` (what makes a record's layout: its lengths and channel, never its time) equal for the last P
    records and the P before them; None when there is none."""
    m = len(hist)
    for p in range(1, RUN_MAX_PERIOD + 1):
        if 2 * p > m:
            return None
        if all(hist[m - 1 - i][1:] == hist[m - 1 - i - p][1:] for i in range(p)):
            return p
    return None


def period_rows(u8: np.ndarray, start: int, count: int, width: int, stride: int) -> np.ndarray:
    """A read-only (count, width) view of ``u8``: row j is the ``width`` bytes at ``start + j * stride`` (the same
    record of each period of a run)."""
    return np.lib.stride_tricks.as_strided(u8[start:], shape=(count, width), strides=(stride, 1), writeable=False)


def clip_text(text, limit: int = MAX_TEXT_BYTES) -> str:
    """``text`` (str or bytes) as printable text of at most ``limit`` characters ("..." marks a cut)."""
    if isinstance(text, (bytes, bytearray, memoryview)):
        text = bytes(text[:limit * 4]).split(b"\0", 1)[0].decode("utf-8", "replace")
    text = "".join(c if c.isprintable() else " " for c in str(text)[:limit + 1])
    return text if len(text) <= limit else text[:limit - 3] + "..."


# ---- the registry of formats ----
_READERS: list[type[LogReader]] = []


def register_reader(cls: type[LogReader]) -> type[LogReader]:
    """Class decorator: makes ``cls`` one of the formats :func:`open_log` recognises (in registration order)."""
    if not cls.format or any(r.format == cls.format for r in _READERS):
        raise ValueError(f"reader {cls.__name__}: format {cls.format!r} empty or taken")
    _READERS.append(cls)
    return cls


def formats() -> tuple[str, ...]:
    """The registered formats, in detection order."""
    return tuple(r.format for r in _READERS)


def reader_class(fmt: str) -> type[LogReader]:
    for r in _READERS:
        if r.format == fmt:
            return r
    raise ValueError(f"unknown log format {fmt!r}; known: {', '.join(formats())}")


def _detect(p: Path) -> type[LogReader]:
    p = check_input(p, "log")
    if p.is_dir():
        for r in _READERS:
            if r.detect(p, None):
                return r
        raise UnknownFormatError(f"{p}: a folder that is no log this tool reads (a ROS 2 bag folder holds "
                                 "metadata.yaml or .db3 / .mcap files)")
    with open_regular(p, "log") as f:
        head = f.read(HEAD_BYTES)
    if not head:
        raise UnreadableLogError(f"{p}: empty file (0 bytes), nothing to analyze")
    for r in _READERS:
        if r.detect(p, head):
            return r
    raise UnknownFormatError(
        f"{p}: not a log this tool reads (first bytes {head[:8]!r}); expected one of: "
        + ", ".join(r.format for r in _READERS))


def detect_format(path: str | os.PathLike) -> str:
    """The log format of ``path`` from its content: one of :func:`formats`.

    Raises UnreadableLogError (missing, empty, special file) or UnknownFormatError (not a log)."""
    return _detect(Path(path)).format


def open_log(path: str | os.PathLike, limits: Limits | None = None, options: dict | None = None) -> LogReader:
    """Opens a log with the reader its content calls for; notes an extension that disagrees with it.
    ``options``: what a format needs beyond the file (``rate_hz``: the rate of a CSV without a time column)."""
    p = Path(path)
    cls = _detect(p)
    log = cls(p, limits)
    log.options.update(options or {})
    ext = p.suffix.lower()
    if not p.is_dir() and ext not in cls.extensions:
        other = next((r.format for r in _READERS if ext in r.extensions), None)
        if other is not None:
            log.notes.append(f"extension {ext} but the content is {cls.format}: read as {cls.format}")
    return log


def _size(path: Path) -> int:
    try:
        if path.is_dir():
            return sum(f.stat().st_size for f in path.iterdir() if f.is_file())
        return path.stat().st_size
    except OSError:
        return 0
