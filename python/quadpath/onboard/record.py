"""Flight recording: LCM traffic into MCAP (quadpath's LCM-in-MCAP convention) and/or an LCM eventlog.

Built on quadpath.io: its writers (:class:`McapLcmWriter`, :class:`LcmLogWriter`) and its bounded
readers (:func:`iter_log`).

The LCM-in-MCAP convention (``../shared/reference/log-formats.md``): message encoding ``lcm``, schema
encoding ``lcm``, schema name = the LCM type's full name (``quadpath_msgs.vehicle_state_t``), schema data
= the ``.lcm`` source text; each message's data is the LCM-encoded bytes, so the 8-byte fingerprint at
its start identifies the type. Messages of a type quadpath does not know are kept, on a channel without
schema (schema id 0) whose metadata holds the fingerprint.

Recordings survive damage: chunks of at most 64 KiB and half a second each (:data:`MCAP_CHUNK_SIZE`,
:data:`MCAP_CHUNK_SECONDS`), each with its message index and written out as it closes, so a flipped bit or
a recording cut short loses that chunk only (less than a second), and quadpath.io's reader resumes at the
next chunk.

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
import sys
import time
from typing import Iterator, Optional

from ..errors import LogError
from ..io import detect_format as _detect_format
from ..io import open_log
from ..io.writers import (  # noqa: F401 (re-exported)
    MCAP_CHUNK_SECONDS,
    MCAP_CHUNK_SIZE,
    MESSAGE_ENCODING,
    LcmLogWriter,
    McapLcmWriter,
    RecordError,
)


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


def detect_format(path: str | os.PathLike) -> str:
    """"mcap" or "lcm" from the file's content (not its name), by quadpath.io's one detector; RecordError
    for anything else."""
    try:
        fmt = _detect_format(path)
    except LogError as e:
        raise RecordError(f"{os.fspath(path)!r} is neither MCAP nor an LCM eventlog ({e})") from None
    if fmt not in ("mcap", "lcm"):
        raise RecordError(f"{os.fspath(path)!r} is neither MCAP nor an LCM eventlog (it is {fmt})")
    return fmt


def iter_log(path: str | os.PathLike, topics=None, warnings: Optional[list] = None) -> Iterator[RecordedMessage]:
    """Streams the LCM messages of an MCAP (LCM-in-MCAP) file or an LCM eventlog, in file order, through
    quadpath.io's bounded readers; ``topics`` routes (channel names or a predicate); damage found on the
    way is appended to ``warnings`` when given."""
    detect_format(path)
    log = open_log(path)
    try:
        for ch, t, data in log.iter_messages(topics=topics):
            if ch.encoding == MESSAGE_ENCODING:
                yield RecordedMessage(ch.topic, int(t), bytes(data))
    finally:
        if warnings is not None:
            warnings.extend(log.warnings)


def convert_lcm_log(src: str | os.PathLike, dst: str | os.PathLike, overwrite: bool = False,
                    warnings: Optional[list] = None) -> dict:
    """Converts an LCM eventlog (e.g. from lcm-logger) into MCAP; returns the message count per channel.
    Damage in the source (skipped, resynchronised) is appended to ``warnings`` when given."""
    if detect_format(src) != "lcm":
        raise RecordError(f"{os.fspath(src)!r} is not an LCM eventlog")
    with McapLcmWriter(dst, overwrite=overwrite, library="quadpath-record --convert") as w:
        for m in iter_log(src, warnings=warnings):
            w.write(m.channel, m.data, m.log_time_ns)
        return dict(w.counts)


class _Stop:
    def __init__(self):
        self.flag = False

    def __call__(self, *_):
        self.flag = True


def _open_outputs(output: Optional[str], lcm_log: Optional[str], overwrite: bool):
    """Creates both outputs (exclusively unless `overwrite`); on any failure removes what it created and
    raises an error naming the path, so no partial output is ever left behind."""
    mcap_writer = None
    try:
        if output is not None:
            mcap_writer = McapLcmWriter(output, overwrite=overwrite)
        event_log = LcmLogWriter(lcm_log, overwrite=overwrite) if lcm_log is not None else None
    except BaseException as exc:
        if mcap_writer is not None:
            try:
                mcap_writer.close()
            except Exception:
                pass
            try:
                os.remove(output)
            except OSError:
                pass
        if isinstance(exc, OSError) and not isinstance(exc, RecordError):
            where = output if mcap_writer is None and output is not None else lcm_log
            if where and where not in str(exc):
                raise OSError(f"cannot create {where!r}: {exc}") from None
        raise
    return mcap_writer, event_log


def record(output: Optional[str], lcm_log: Optional[str], channels: str = ".*", duration: float = 0.0,
           url: Optional[str] = None, overwrite: bool = False, ready_file: Optional[str] = None) -> dict:
    """Records live LCM traffic until SIGINT/SIGTERM or `duration` [s]; returns counts per channel."""
    try:
        import lcm
    except ImportError:
        raise ImportError("quadpath-record needs the lcm package: pip install lcm",
                          name="lcm") from None

    if output is None and lcm_log is None:
        raise RecordError("nothing to write: give an MCAP output and/or --lcm-log")
    url = url or os.environ.get("LCM_DEFAULT_URL") or None
    try:
        lc = lcm.LCM(url) if url else lcm.LCM()
    except Exception as exc:
        raise OSError(f"cannot open LCM at {url or '(default)'}: {exc}") from None
    mcap_writer, event_log = _open_outputs(output, lcm_log, overwrite)
    counts: dict[str, int] = {}

    def on_message(channel, data):
        now = time.time_ns()
        if mcap_writer is not None:
            mcap_writer.write(channel, data, now)
        if event_log is not None:
            event_log.write(channel, data, now)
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
            damage: list = []
            counts = convert_lcm_log(args.convert, args.output, overwrite=args.force, warnings=damage)
            for w in damage:
                print(f"quadpath-record: warning: {args.convert}: {w}", file=sys.stderr)
        else:
            if not (args.duration >= 0):
                p.error("--duration must be >= 0")
            counts = record(args.output, args.lcm_log, args.channels, args.duration, args.lcm_url, args.force,
                            args.ready_file)
    except (RecordError, ImportError) as exc:  # ImportError: a missing package, named in one line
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
