"""Flight recording: LCM traffic into MCAP (quadpath's LCM-in-MCAP convention) and/or an LCM eventlog.

The LCM-in-MCAP convention (``../shared/reference/log-formats.md``): message encoding ``lcm``, schema
encoding ``lcm``, schema name = the LCM type's full name (``quadpath_msgs.vehicle_state_t``), schema data
= the ``.lcm`` source text; each message's data is the LCM-encoded bytes, so the 8-byte fingerprint at
its start identifies the type. Messages of a type quadpath does not know are kept, on a channel without
schema (schema id 0) whose metadata holds the fingerprint.

``quadpath-record`` (``main``)::

    quadpath-record flight.mcap [--lcm-log flight.lcmlog] [--channels REGEX] [--duration S] [--lcm-url URL]
    quadpath-record --convert flight.lcmlog flight.mcap

Exit codes: 0 done, 2 bad arguments or an output that exists (never overwritten without --force),
3 LCM or file failure.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import struct
import sys
import time
from typing import Iterator, Optional

from .errors import QuadpathError

MCAP_MAGIC = b"\x89MCAP0\r\n"
LCM_LOG_SYNC = b"\xed\xa1\xda\x01"
MESSAGE_ENCODING = "lcm"
SCHEMA_ENCODING = "lcm"


class RecordError(QuadpathError, ValueError):
    """A recording that cannot be written or read."""


@dataclasses.dataclass
class RecordedMessage:
    """One message of a flight log, lazily decodable."""

    channel: str
    log_time_ns: int   #: receive time [ns since the Unix epoch]
    data: bytes        #: the LCM-encoded bytes (fingerprint first)

    def decode(self):
        """The quadpath message, or None for a type quadpath does not know; ValueError if corrupt."""
        from . import msgs
        return msgs.decode(self.data)


def _utime_ns(data: bytes) -> Optional[int]:
    # Every quadpath type starts with `int64_t utime` right after the fingerprint.
    if len(data) >= 16:
        (utime,) = struct.unpack(">q", data[8:16])
        if utime > 0:
            return utime * 1000
    return None


class McapLcmWriter:
    """Writes LCM messages into an MCAP file per the LCM-in-MCAP convention. Refuses an existing file
    unless ``overwrite``. Use as a context manager, or call :meth:`close`."""

    def __init__(self, path: str | os.PathLike, overwrite: bool = False, library: str = "quadpath-record"):
        from mcap.writer import Writer

        from . import msgs

        self.path = os.fspath(path)
        if os.path.exists(self.path) and not overwrite:
            raise RecordError(f"{self.path!r} exists: refusing to overwrite it (use --force)")
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file)
        self._writer.start(profile="", library=library)
        self._known = msgs.by_fingerprint()
        self._schemas: dict[bytes, int] = {}
        self._channels: dict[tuple[str, bytes], int] = {}
        self._seq: dict[int, int] = {}
        self.counts: dict[str, int] = {}
        self._msgs = msgs

    def _channel_id(self, channel: str, fingerprint: bytes) -> int:
        key = (channel, fingerprint)
        cid = self._channels.get(key)
        if cid is not None:
            return cid
        cls = self._known.get(fingerprint)
        if cls is not None:
            sid = self._schemas.get(fingerprint)
            if sid is None:
                sid = self._writer.register_schema(name=self._msgs.full_name(cls), encoding=SCHEMA_ENCODING,
                                                   data=self._msgs.type_source(cls).encode())
                self._schemas[fingerprint] = sid
            metadata = {}
        else:
            sid = 0
            metadata = {"lcm_fingerprint": fingerprint.hex()}
        cid = self._writer.register_channel(topic=channel, message_encoding=MESSAGE_ENCODING, schema_id=sid,
                                            metadata=metadata)
        self._channels[key] = cid
        return cid

    def write(self, channel: str, data: bytes, log_time_ns: int) -> None:
        """Adds one LCM message received on `channel` at `log_time_ns` [ns since the epoch]."""
        data = bytes(data)
        cid = self._channel_id(channel, data[:8])
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        self._writer.add_message(channel_id=cid, log_time=log_time_ns, data=data,
                                 publish_time=_utime_ns(data) or log_time_ns, sequence=seq)
        self.counts[channel] = self.counts.get(channel, 0) + 1

    def close(self) -> None:
        if self._file is not None:
            self._writer.finish()
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def detect_format(path: str | os.PathLike) -> str:
    """"mcap" or "lcm" from the file's first bytes (not its name); RecordError otherwise."""
    with open(path, "rb") as f:
        head = f.read(8)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(LCM_LOG_SYNC):
        return "lcm"
    raise RecordError(f"{os.fspath(path)!r} is neither MCAP nor an LCM eventlog (first bytes {head.hex()})")


def iter_log(path: str | os.PathLike) -> Iterator[RecordedMessage]:
    """Streams the messages of an MCAP (LCM-in-MCAP) file or an LCM eventlog, in file order."""
    fmt = detect_format(path)
    if fmt == "lcm":
        import lcm

        log = lcm.EventLog(os.fspath(path), "r")
        try:
            for ev in log:
                yield RecordedMessage(ev.channel, int(ev.timestamp) * 1000, bytes(ev.data))
        finally:
            log.close()
        return
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding != MESSAGE_ENCODING:
                continue
            yield RecordedMessage(channel.topic, int(message.log_time), bytes(message.data))


def convert_lcm_log(src: str | os.PathLike, dst: str | os.PathLike, overwrite: bool = False) -> dict:
    """Converts an LCM eventlog (e.g. from lcm-logger) into MCAP; returns the message count per channel."""
    if detect_format(src) != "lcm":
        raise RecordError(f"{os.fspath(src)!r} is not an LCM eventlog")
    with McapLcmWriter(dst, overwrite=overwrite, library="quadpath-record --convert") as w:
        for m in iter_log(src):
            w.write(m.channel, m.data, m.log_time_ns)
        return dict(w.counts)


class _Stop:
    def __init__(self):
        self.flag = False

    def __call__(self, *_):
        self.flag = True


def record(output: Optional[str], lcm_log: Optional[str], channels: str = ".*", duration: float = 0.0,
           url: Optional[str] = None, overwrite: bool = False, ready_file: Optional[str] = None) -> dict:
    """Records live LCM traffic until SIGINT/SIGTERM or `duration` [s]; returns counts per channel."""
    import lcm

    if output is None and lcm_log is None:
        raise RecordError("nothing to write: give an MCAP output and/or --lcm-log")
    for p in (output, lcm_log):
        if p is not None and os.path.exists(p) and not overwrite:
            raise RecordError(f"{p!r} exists: refusing to overwrite it (use --force)")
    url = url or os.environ.get("LCM_DEFAULT_URL") or None
    try:
        lc = lcm.LCM(url) if url else lcm.LCM()
    except Exception as exc:
        raise OSError(f"cannot open LCM at {url or '(default)'}: {exc}") from None
    mcap_writer = McapLcmWriter(output, overwrite=overwrite) if output else None
    event_log = lcm.EventLog(lcm_log, "w", overwrite=overwrite) if lcm_log else None
    counts: dict[str, int] = {}

    def on_message(channel, data):
        now = time.time_ns()
        if mcap_writer is not None:
            mcap_writer.write(channel, data, now)
        if event_log is not None:
            event_log.write_event(now // 1000, channel, data)
        counts[channel] = counts.get(channel, 0) + 1

    lc.subscribe(channels, on_message)
    stop = _Stop()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    if ready_file:
        with open(ready_file, "w") as f:
            f.write("ready\n")
    deadline = time.monotonic() + duration if duration > 0 else None
    try:
        while not stop.flag and (deadline is None or time.monotonic() < deadline):
            try:
                lc.handle_timeout(50)
            except OSError:
                # A signal interrupts the wait (EINTR) before its Python handler has run: let it run, then
                # only a stop request makes this expected.
                time.sleep(0.001)
                if not stop.flag:
                    raise
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if mcap_writer is not None:
            mcap_writer.close()
        if event_log is not None:
            event_log.close()
    return counts


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="quadpath-record", description=__doc__.split("\n\n")[0])
    p.add_argument("output", nargs="?", help="MCAP file to write (LCM-in-MCAP convention)")
    p.add_argument("--lcm-log", help="also write an LCM eventlog (the format of lcm-logger)")
    p.add_argument("--channels", default=".*", help="channel regex to record (default .*)")
    p.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (default: at SIGINT/SIGTERM)")
    p.add_argument("--lcm-url", help="LCM URL (default $LCM_DEFAULT_URL)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--convert", metavar="LCMLOG", help="convert an existing LCM eventlog into OUTPUT (MCAP)")
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    try:
        if args.convert:
            if not args.output:
                p.error("--convert needs an OUTPUT file")
            counts = convert_lcm_log(args.convert, args.output, overwrite=args.force)
        else:
            if not (args.duration >= 0):
                p.error("--duration must be >= 0")
            counts = record(args.output, args.lcm_log, args.channels, args.duration, args.lcm_url, args.force,
                            args.ready_file)
    except RecordError as exc:
        print(f"quadpath-record: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"quadpath-record: error: {exc}", file=sys.stderr)
        return 3
    total = sum(counts.values())
    where = " and ".join(x for x in (args.output, args.lcm_log) if x)
    print(f"quadpath-record: {total} messages written to {where}")
    for ch in sorted(counts):
        print(f"  {ch}: {counts[ch]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
