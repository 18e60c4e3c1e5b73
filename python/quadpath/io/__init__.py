"""quadpath's one log-I/O layer: readers chosen by content, the writers, the LCM type registry, the limits.

Used by the analyzer (``quadpath.analysis``) and the onboard tools (``quadpath-record``, ``quadpath-fly``).

    from quadpath.io import open_log
    log = open_log("flight.mcap")                      # MCAP, ROS 1/2 bags, LCM eventlog, PX4 ULog, DataFlash, CSV
    for channel, t_ns, data in log.iter_messages(topics=["/odom"]):
        ...
    log.channels, log.warnings                          # every channel counted; damage, without aborting

What an untrusted log can make quadpath spend is bounded by :class:`Limits` (see the threat model in docs/analysis.md).
A new format is one :class:`LogReader` subclass registered with :func:`register_reader` (see
:mod:`quadpath.io.base`).

Layering: this package imports only ``quadpath.errors``, the core (``_core``, for a simulated record) and,
to write quadpath's own LCM types, ``quadpath.onboard.msgs`` (the message definitions only); never ``quadpath.analysis`` or the onboard tools,
which import it.
"""
from .base import Channel, LogReader, detect_format, formats, open_log, reader_class, register_reader  # noqa: F401
from .files import create_exclusive, create_unique, open_regular, read_limited  # noqa: F401
from .lcmtypes import LcmMessage, LcmType, LcmTypeRegistry  # noqa: F401
from .limits import DEFAULT_LIMITS, Limits, parse_size  # noqa: F401

# the readers, in detection order (importing a reader module registers it)
from . import mcapfile, ros1, ros2, lcmlog, ulog, dataflash, tlog, csvlog  # noqa: F401,E402,I001

#: The formats open_log recognises.
FORMATS = formats()


def preload() -> None:
    """Imports what the readers import lazily and builds the built-in ROS type tables, once per process.

    A process that forks one child per file (``quadpath-analyze --jobs``, ``analyze_logs`` on an executor, a Dask
    worker) calls this before forking, so that the children inherit them instead of each paying for them again
    (about 0.1 s per file, more than a small log takes to analyse). Nothing here reads a file."""
    import bz2  # noqa: F401
    import sqlite3  # noqa: F401

    try:  # a missing package is said by the reader that needs it, for the file that needs it
        import lz4.frame  # noqa: F401
        import zstandard  # noqa: F401
        from pymavlink import DFReader  # noqa: F401  (DataFlash)
        from pymavlink.dialects.v20 import ardupilotmega  # noqa: F401  (tlog: about 0.5 s to import)
    except ImportError:
        pass

    from . import rosmsg

    try:
        rosmsg.preload()
    except ImportError:
        pass
