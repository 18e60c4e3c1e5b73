"""Frame conversions at the edge: the autopilots' NED/FRD data enter quadpath's REP-103 frames here.

PX4 (ULog), ArduPilot (DataFlash) and MAVLink log positions and velocities in a local **NED** frame
(x north, y east, z down) and attitude as the rotation of the **FRD** body (x forward, y right, z down)
from NED; heading is measured clockwise from north. quadpath works in REP-103: world **ENU** (x east,
y north, z up), body = the yaw frame FLU (x forward, y left, z up), yaw counter-clockwise from east.

    x_enu = y_ned (east),  y_enu = x_ned (north),  z_enu = -z_ned
    yaw_enu = pi/2 - yaw_ned                      (the same heading, other reference and sense)
    v_body = R(-yaw_enu) v_enu                     (the yaw frame of eq. (1), x forward, y left)

The conventions are stated once, in the core (cpp/include/quadpath/core/frames.hpp, bound as quadpath._core's
``yaw_enu_from_ned``, ``enu_from_ned``, ...): the yaw map and the GPS projection here *are* the core's; the
axis permutations are numpy one-liners of the same maps, checked against the core's element for element
(tests/python/test_analyze_frames.py). Every function works on numbers and on numpy arrays alike (a message or
a batch of them); each axis and the yaw sign have a unit test.
"""
from __future__ import annotations

import numpy as np

from .._core import geodetic_to_local_many, yaw_enu_from_ned


def wrap_angle(a):
    """Angle wrapped to (-pi, pi] [rad]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def ned_to_enu(north, east, down):
    """A NED vector (position [m] or velocity [m/s]) -> (x east, y north, z up)."""
    return east, north, -down


def ned_yaw_to_enu(yaw_ned):
    """Heading clockwise from north [rad] -> yaw counter-clockwise from east [rad], wrapped (the core's map)."""
    y = yaw_enu_from_ned(yaw_ned)
    return float(y) if np.ndim(y) == 0 else y


def enu_to_body(vx_enu, vy_enu, yaw_enu):
    """World ENU horizontal velocity -> the yaw (body) frame of eq. (1): (forward, left) [m/s]."""
    c, s = np.cos(yaw_enu), np.sin(yaw_enu)
    return c * vx_enu + s * vy_enu, -s * vx_enu + c * vy_enu


def ned_velocity_to_body(vn, ve, yaw_ned):
    """NED horizontal velocity and heading -> the yaw (body) frame: (forward, left) [m/s]."""
    return enu_to_body(ve, vn, ned_yaw_to_enu(yaw_ned))


def quaternion_frd_ned_yaw(w, x, y, z):
    """Heading [rad] (NED, clockwise from north) of the FRD->NED attitude quaternion (PX4 order w, x, y, z)."""
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def geodetic_to_local(lat_deg, lon_deg, lat0_deg, lon0_deg):
    """GPS fixes -> (east, north) [m] from an origin fix, by the core's WGS-84 tangent-plane projection (the one
    the .plan mission reader uses, so a logged track and a mission file land on the same metres)."""
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (lat_deg, lon_deg, lat0_deg, lon0_deg)))
    shape = arrays[0].shape
    en = geodetic_to_local_many(*(np.ravel(a) for a in arrays))
    east, north = en[:, 0].reshape(shape), en[:, 1].reshape(shape)
    return (float(east), float(north)) if not shape else (east, north)
