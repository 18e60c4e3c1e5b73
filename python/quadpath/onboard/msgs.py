"""quadpath's LCM message types, re-exported from ``quadpath_msgs``.

``lcm-gen`` generates the classes from ``lcm_types/*.lcm`` at build time into the top-level package
``quadpath_msgs`` (LCM-generated Python imports its package absolutely), installed with quadpath; the
``.lcm`` sources are installed beside them, for the MCAP schemas of the LCM-in-MCAP convention.
"""
from __future__ import annotations

# One definition of the message set, shared with io's writers (its ImportError names what is missing).
from ..io.lcm_messages import CHANNELS, MESSAGE_TYPES, by_fingerprint, full_name, type_source  # noqa: F401
from quadpath_msgs import (  # noqa: F401
    battery_state_t, channels, controller_status_t, path_t, vehicle_state_t, velocity_command_t)

__all__ = [
    "battery_state_t", "controller_status_t", "path_t", "vehicle_state_t", "velocity_command_t", "channels",
    "MESSAGE_TYPES", "CHANNELS", "STATUS", "HOVER_STATUSES", "PATH_REFUSAL", "full_name", "type_source",
    "by_fingerprint", "decode",
]

_C = velocity_command_t
#: velocity_command_t.status codes (the ``STATUS_*`` constants of lcm_types/velocity_command_t.lcm) and their names.
STATUS = {
    _C.STATUS_TRACKING: "tracking",
    _C.STATUS_END_REACHED: "end reached",
    _C.STATUS_INVALID_STATE: "invalid state (hover)",
    _C.STATUS_STALE_STATE: "stale state (hover)",
    _C.STATUS_NO_STATE: "no state yet (hover)",
    _C.STATUS_STOPPING: "stopping (hover)",
    _C.STATUS_STALLED: "stalled",
}
#: The status codes that come with a zero-velocity (hover) command.
HOVER_STATUSES = frozenset({_C.STATUS_INVALID_STATE, _C.STATUS_STALE_STATE, _C.STATUS_NO_STATE, _C.STATUS_STOPPING})

_S = controller_status_t
#: controller_status_t.path_refusal codes (the ``PATH_*`` constants of lcm_types/controller_status_t.lcm).
PATH_REFUSAL = {_S.PATH_OK: "none", _S.PATH_UNDECODABLE: "undecodable", _S.PATH_TOO_LARGE: "too large",
                _S.PATH_INVALID: "invalid"}


_FINGERPRINTS: dict | None = None


def decode(data: bytes):
    """Decodes any quadpath message by its fingerprint; None when the fingerprint is not quadpath's.
    Raises ValueError when the fingerprint matches but the body does not decode."""
    global _FINGERPRINTS
    if _FINGERPRINTS is None:
        _FINGERPRINTS = by_fingerprint()
    cls = _FINGERPRINTS.get(bytes(data[:8]))
    if cls is None:
        return None
    try:
        return cls.decode(data)
    except Exception as exc:  # struct.error, UnicodeDecodeError, ValueError from the generated code
        raise ValueError(f"{full_name(cls)}: message does not decode ({exc})") from None
