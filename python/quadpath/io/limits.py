"""Reading limits: what one untrusted log may make quadpath spend, and decompression that honours them.

Every reader takes a :class:`Limits` (the defaults below, raised per run with ``--limit NAME=VALUE``).
A part of a file over a limit (a chunk, a message, a schema) is skipped with a warning that names the
limit, and the rest of the file is read; a file-wide limit (``total_bytes``, ``records``) stops the read
there, with a warning. Decompression is checked *while it streams*: no call ever produces more than the
remaining allowance, whatever size the file declares.
"""
from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

from ..errors import LimitExceeded, UnreadableLogError

KiB, MiB, GiB = 1 << 10, 1 << 20, 1 << 30


@dataclass(frozen=True)
class Limits:
    """Bounds on what reading one file may cost. Sizes in bytes, counts in elements."""

    #: Decompressed bytes of one chunk (MCAP chunk, ROS 1 bag chunk) [bytes].
    chunk_bytes: int = 256 * MiB
    #: Decompressed bytes of one file in total [bytes].
    total_bytes: int = 4 * GiB
    #: One message, record or event [bytes].
    message_bytes: int = 64 * MiB
    #: Elements of one decoded array, whether its length comes from a schema or from a message.
    array_length: int = 1_000_000
    #: One decoded string [bytes].
    string_bytes: int = 1 * MiB
    #: Records (messages, and any other record of the format) read from one file. A message of a channel
    #: mapped to signals costs ~100 bytes of memory: the default bounds that to ~500 MB (7 h of a 200 Hz
    #: state and battery).
    records: int = 5_000_000
    #: Channels (topics, connections) of one file.
    channels: int = 10_000
    #: One schema, message definition or small side file (metadata.yaml, mapping, .lcm) [bytes].
    schema_bytes: int = 1 * MiB
    #: Schemas and message definitions kept for one file, all together [bytes].
    schema_total_bytes: int = 64 * MiB

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                raise ValueError(f"limit {f.name} must be a positive integer, got {v!r}")

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    def with_overrides(self, items: list[str]) -> "Limits":
        """A copy with ``NAME=VALUE`` overrides (``VALUE`` may end in K, M, G: binary multiples).
        Raises ValueError naming the bad item."""
        changes = {}
        for item in items:
            name, sep, value = item.partition("=")
            name = name.strip()
            if not sep or name not in self.names():
                raise ValueError(f"--limit {item!r}: expected NAME=VALUE with NAME one of {', '.join(self.names())}")
            changes[name] = parse_size(value, f"--limit {item!r}")
        return dataclasses.replace(self, **changes)


_SIZE = re.compile(r"^\s*(\d+)\s*([KMG]?)i?B?\s*$", re.IGNORECASE)


def parse_size(text: str, where: str = "size") -> int:
    """``"64M"`` -> 67108864; a plain integer stays as it is."""
    m = _SIZE.match(text)
    if not m:
        raise ValueError(f"{where}: {text!r} is not a size (e.g. 1000, 64M, 4G)")
    return int(m.group(1)) * {"": 1, "K": KiB, "M": MiB, "G": GiB}[m.group(2).upper()]


def format_size(n: int) -> str:
    """The shortest exact form :func:`parse_size` reads back: 268435456 -> "256M"."""
    for unit, size in (("G", GiB), ("M", MiB), ("K", KiB)):
        if n >= size and n % size == 0:
            return f"{n // size}{unit}"
    return str(n)


DEFAULT_LIMITS = Limits()


class Budget:
    """The file-wide allowances of one read (decompressed bytes, records), spent as the reader goes."""

    __slots__ = ("limits", "decompressed", "records", "schemas")

    def __init__(self, limits: Limits):
        self.limits = limits
        self.decompressed = 0
        self.records = 0
        self.schemas = 0

    def remaining_bytes(self) -> int:
        return self.limits.total_bytes - self.decompressed

    def keep_schema(self, n: int, what: str = "schema") -> None:
        """Accounts for ``n`` bytes of schema kept; LimitExceeded (schema_total_bytes) past the limit."""
        if self.schemas + n > self.limits.schema_total_bytes:
            raise LimitExceeded("schema_total_bytes", self.schemas + n, self.limits.schema_total_bytes,
                                f"{what}: schemas kept")
        self.schemas += n


#: Bytes produced per step of a streaming decompression.
_STEP = 1 * MiB


def decompress(compression: str, data, declared: int | None, budget: Budget, what: str = "chunk"):
    """Decompresses ``data`` (zstd, lz4 frame, bz2 or none), never producing more than the smallest of
    ``declared`` (the size the file states; None: unknown), ``limits.chunk_bytes`` and what is left of
    ``limits.total_bytes``; returns a bytes-like object. Raises LimitExceeded naming the limit the output would cross, or
    UnreadableLogError for corrupt data or an output that disagrees with the declared size."""
    lim = budget.limits
    if declared is not None and declared > lim.chunk_bytes:
        raise LimitExceeded("chunk_bytes", declared, lim.chunk_bytes, f"{what} declares")
    cap = lim.chunk_bytes if declared is None else declared
    left = budget.remaining_bytes()
    if compression in ("", "none"):
        out = data
        if declared is not None and len(out) != declared:
            raise UnreadableLogError(f"{what}: {len(out)} bytes where {declared} are declared")
        return out
    over = "chunk_bytes" if cap <= left else "total_bytes"
    allow = min(cap, left)
    out = bytearray()
    try:
        if compression == "zstd":
            try:
                import zstandard
            except ImportError:
                raise UnreadableLogError(f"{what}: zstd chunks need the zstandard package: pip install zstandard") \
                    from None

            reader = zstandard.ZstdDecompressor().stream_reader(memoryview(data), read_across_frames=True)
            while True:
                piece = reader.read(min(_STEP, allow + 1 - len(out)) or 1)
                if not piece:
                    break
                out += piece
                if len(out) > allow:
                    break
        elif compression in ("lz4", "bz2"):
            if compression == "lz4":
                try:
                    import lz4.frame
                except ImportError:
                    raise UnreadableLogError(f"{what}: lz4 chunks need the lz4 package: pip install lz4") from None

                dec = lz4.frame.LZ4FrameDecompressor()
            else:
                import bz2

                dec = bz2.BZ2Decompressor()
            chunk = memoryview(data)
            while True:
                piece = dec.decompress(chunk, max_length=min(_STEP, allow + 1 - len(out)) or 1)
                chunk = b""
                out += piece
                if len(out) > allow or dec.eof or (not piece and getattr(dec, "needs_input", True)):
                    break
        else:
            raise UnreadableLogError(f"{what}: unknown compression {compression!r}")
    except (LimitExceeded, UnreadableLogError):
        raise
    except Exception as e:  # zstd/lz4/bz2 errors on corrupt input
        raise UnreadableLogError(f"{what}: {compression} data corrupt ({type(e).__name__}: {e})") from None
    if len(out) > allow:
        if declared is not None and allow == declared and over == "chunk_bytes":
            raise UnreadableLogError(f"{what}: decompresses to more than the {declared} bytes declared")
        raise LimitExceeded(over, len(out), lim.chunk_bytes if over == "chunk_bytes" else lim.total_bytes,
                            f"{what} decompresses to more than")
    if declared is not None and len(out) != declared:
        raise UnreadableLogError(f"{what}: {len(out)} bytes decompressed where {declared} are declared")
    budget.decompressed += len(out)
    return out  # a bytearray: no second copy of a large chunk
