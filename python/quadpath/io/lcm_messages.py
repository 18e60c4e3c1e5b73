"""quadpath's own LCM message classes as the writers need them, taken from the generated ``quadpath_msgs`` package
(``lcm-gen`` output, installed with quadpath) rather than from ``quadpath.onboard``, so that ``quadpath.io`` uses
nothing of quadpath above it. Importing this module raises ImportError naming what is missing when quadpath was
built without its LCM apps."""
from __future__ import annotations

from importlib import resources

try:
    import quadpath_msgs as _pkg
    from quadpath_msgs import (
        battery_state_t,
        channels,
        controller_status_t,
        path_t,
        vehicle_state_t,
        velocity_command_t,
    )
except ImportError as exc:  # pragma: no cover - only without the apps build
    raise ImportError(
        "quadpath_msgs is not installed: quadpath was built without its LCM apps "
        "(needs Debian liblcm-dev and liblcm-bin, and QUADPATH_BUILD_APPS=ON)"
    ) from exc

__all__ = ["MESSAGE_TYPES", "CHANNELS", "full_name", "type_source", "by_fingerprint"]

#: Every quadpath message type.
MESSAGE_TYPES = (vehicle_state_t, velocity_command_t, battery_state_t, path_t, controller_status_t)

#: Default channels by lower-case name (``"state"``, ``"command"``, ...), from the ``// @channel NAME = CHANNEL``
#: lines of ``lcm_types/*.lcm`` (generated into ``quadpath_msgs.channels``).
CHANNELS = {name.lower(): channel for name, channel in channels.ALL.items()}


def full_name(cls) -> str:
    """The LCM full type name, e.g. ``"quadpath_msgs.vehicle_state_t"``."""
    return f"{_pkg.__name__}.{cls.__name__}"


def type_source(cls) -> str:
    """The ``.lcm`` definition text the class was generated from."""
    return resources.files(_pkg).joinpath(f"{cls.__name__}.lcm").read_text()


def by_fingerprint() -> dict:
    """Map of the 8-byte packed fingerprint (the first 8 bytes of every encoded message) to its class."""
    return {cls._get_packed_fingerprint(): cls for cls in MESSAGE_TYPES}
