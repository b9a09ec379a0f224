"""Orientation of the container, gravity in its frame, and the tilted bottom b(x, y).

Frames (REP 103): the container frame has x, y on its bottom and z along the walls; the
world frame has z up. A pose's orientation maps container vectors to world vectors, so
gravity in the container frame is ``R^T (0, 0, -1)``.

The tilted bottom (paper notes, §II.B): gravity acts on the potential ``phi = h + b`` with
``b(x, y) = (u_x (x - x_c) + u_y (y - y_c)) / u_z``, where ``u = -g / |g|`` is "up" in the
container frame and (x_c, y_c) the container centre. ``u_z * phi`` is the true elevation of
the GIB surface, so slopes of ``phi`` are slopes against true horizontal (exact for the
bare bottom, tan(tilt); a small-slope reading for the GIB's own surface).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .compiled import njit
from .validate import gravity_vector, orientation_quaternion

#: Standard gravity (m/s^2), the one g of the project.
STANDARD_GRAVITY = 9.80665

LEVEL_GRAVITY = (0.0, 0.0, -1.0)

#: Past this tilt (deg) the container is on its side or upside down: all the GIB pours out.
TIPPED_OVER_DEG = 89.0


def unit_gravity(g) -> np.ndarray:
    """Unit gravity vector from 3 finite numbers of non-zero length (ValueError otherwise,
    see :func:`gib_ros.core.validate.gravity_vector`)."""
    x, y, z = gravity_vector(g)
    n = math.sqrt(x * x + y * y + z * z)
    if not math.isfinite(n):                           # huge components: scale first
        m = max(abs(x), abs(y), abs(z))
        x, y, z = x / m, y / m, z / m
        n = math.sqrt(x * x + y * y + z * z)
    return np.array((x / n, y / n, z / n))


def gravity_from_quaternion(*q) -> np.ndarray:
    """Unit gravity in the container frame for an orientation (container -> z-up world).

    ``q``: the quaternion as four numbers x, y, z, w (or one sequence of them). It need not
    be normalised; anything but 4 finite numbers of non-zero norm raises ValueError
    (:func:`gib_ros.core.validate.orientation_quaternion`).
    """
    q = np.array(orientation_quaternion(q[0] if len(q) == 1 else q), dtype=float)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n):                           # huge components: scale first
        q = q / np.max(np.abs(q))
        n = float(np.linalg.norm(q))
    x, y, z, w = q / n
    # Third row of the rotation matrix R(q) is R^T e_z; gravity is minus that.
    up = np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])
    return -up / np.linalg.norm(up)


def quaternion_from_tilt(roll_deg: float, pitch_deg: float) -> tuple:
    """Quaternion (x, y, z, w) of R = Ry(pitch) Rx(roll) (ROS fixed-axis RPY, yaw 0)."""
    r, p = math.radians(roll_deg) / 2.0, math.radians(pitch_deg) / 2.0
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    return (sr * cp, cr * sp, -sr * sp, cr * cp)


class Orientation(NamedTuple):
    """The container's orientation as the physics uses it (fixed while gravity is).

    ``gravity``: unit gravity in the container frame; ``up`` = -gravity; ``b``: bottom
    elevation of the inside cells (m, cell vector, read-only) or None when level or tipped;
    ``b_slope``: |grad b| = tan(tilt); ``tipped``: on its side or upside down (past
    TIPPED_OVER_DEG), when everything pours out; ``u``: ``up`` as three Python floats
    (u_x, u_y, u_z), for the stages' arithmetic (several times faster than numpy scalars').

    Immutable, and equal only to itself (a new gravity is a new Orientation; arrays have
    no one truth value to compare): a named tuple, which is built in a third of a frozen
    dataclass's time, once a frame while the container tilts.
    """

    gravity: np.ndarray
    up: np.ndarray
    b: np.ndarray | None
    b_slope: float
    tipped: bool
    u: tuple

    __eq__ = object.__eq__
    __ne__ = object.__ne__
    __hash__ = object.__hash__

    def differs_from(self, g) -> bool:
        """Whether unit gravity ``g`` differs from this one (by more than 1e-12 a component)."""
        gx, gy, gz = vector_floats(g)
        ux, uy, uz = self.u
        return abs(gx + ux) > 1e-12 or abs(gy + uy) > 1e-12 or abs(gz + uz) > 1e-12


def orient(g, cells) -> Orientation:
    """The orient stage (§II.B): unit gravity ``g`` (container frame) -> the tilted bottom
    b of the cells (``cells``: :class:`gib_ros.core.container.CellVectors`)."""
    up = -g
    u = vector_floats(up)
    if tipped_over(u[2]):
        return Orientation(g, up, None, 0.0, True, u)
    if math.hypot(u[0], u[1]) < 1e-12:   # level: phi = h, skip the additions
        return Orientation(g, up, None, 0.0, False, u)
    b = _cell_plane(u, cells)
    b.setflags(write=False)
    return Orientation(g, up, b, bottom_slope(u), False, u)


def bottom_slope(u) -> float:
    """tan(tilt) = |grad b|, the slope of the tilted bottom (m/m), for the unit up ``u``
    (floats u_x, u_y, u_z, not tipped over): sqrt(u_x^2 + u_y^2) / u_z."""
    return math.hypot(u[0], u[1]) / u[2]


def tilt_from_gravity(g) -> tuple:
    """(roll_deg, pitch_deg) of the container, the inverse of :func:`quaternion_from_tilt`."""
    u = -unit_gravity(g)
    roll = math.atan2(u[1], u[2])
    pitch = math.atan2(-u[0], math.hypot(u[1], u[2]))
    return (math.degrees(roll), math.degrees(pitch))


def tilt_angle_deg(g) -> float:
    """Angle (deg) between the container's z axis and true up."""
    u = -unit_gravity(g)
    return math.degrees(math.acos(max(-1.0, min(1.0, float(u[2])))))


def bottom_elevation(g, x: np.ndarray, y: np.ndarray, centre, vectors: bool = False):
    """b(x, y) (m, container-normal units) of the tilted bottom for gravity ``g`` (any
    length); None if tipped over. The frame's own is :func:`cell_bottom`.

    With ``vectors`` False, ``x`` (columns) and ``y`` (rows) are the 1-D grid coordinates and
    the result is (ny, nx); with ``vectors`` True they are the cells' own coordinates (m)
    and the result has their shape.
    """
    if not vectors:
        x, y = x[None, :], y[:, None]
    return _tilted_plane(unit_gravity(g), x - centre[0], y - centre[1])


def cell_bottom(g, cells):
    """b (m) of the container's cells (:class:`gib_ros.core.container.CellVectors`, whose
    coordinates relative to the container centre it reads) for unit gravity ``g``; None if
    tipped over: :func:`bottom_elevation` without a subtraction a frame."""
    u = _up_unless_tipped(g)
    return None if u is None else _cell_plane(u, cells)


def _cell_plane(u, cells):
    """b of the cells for the floats ``u`` = -g (not tipped): one compiled loop over the
    cells' own coordinate vectors (contiguous float64)."""
    out = np.empty(cells.n)
    _plane(u[0], u[1], u[2], cells.xc, cells.yc, out)
    return out


_COS_TIPPED_OVER = math.cos(math.radians(TIPPED_OVER_DEG))


def tipped_over(u_z: float) -> bool:
    """Whether a container whose unit up has z component ``u_z`` is on its side or upside
    down (tilted past TIPPED_OVER_DEG): the one test of it."""
    return u_z <= _COS_TIPPED_OVER


def vector_floats(v) -> tuple:
    """The 3 components of a vector (a numpy array or a sequence) as Python floats: their
    arithmetic is several times faster than numpy scalars', and the frame's stages do it
    every pass. A tuple of 3 floats (an :class:`Orientation`'s ``u``) is returned as it is."""
    if (type(v) is tuple and len(v) == 3 and type(v[0]) is float and type(v[1]) is float
            and type(v[2]) is float):
        return v
    return tuple(v.tolist()) if isinstance(v, np.ndarray) else tuple(map(float, v))


def _up_unless_tipped(g):
    """(u_x, u_y, u_z) floats of u = -g for unit gravity ``g``; None if tipped over."""
    gx, gy, gz = vector_floats(g)
    if tipped_over(-gz):
        return None
    return -gx, -gy, -gz


def _tilted_plane(g, xc, yc):
    """b = (u_x xc + u_y yc) / u_z for unit gravity ``g`` (u = -g) at coordinates ``xc``,
    ``yc`` (m, arrays that broadcast together) relative to the container centre; None if
    tipped over."""
    up = _up_unless_tipped(g)
    if up is None:
        return None
    xc, yc = np.broadcast_arrays(np.asarray(xc, dtype=np.float64),
                                 np.asarray(yc, dtype=np.float64))
    shape = xc.shape
    out = np.empty(xc.size)
    _plane(up[0], up[1], up[2], np.ascontiguousarray(xc).reshape(-1),
           np.ascontiguousarray(yc).reshape(-1), out)
    return out.reshape(shape)


@njit
def _plane(ux, uy, uz, xc, yc, out):
    """``out`` = (ux xc + uy yc) / uz for two coordinate vectors (m): the orient stage's one
    loop over the cells (the result is filled in, not returned: boxing a returned array
    costs more than this loop on a small pan)."""
    for i in range(xc.size):
        out[i] = (ux * xc[i] + uy * yc[i]) / uz


# --- Tilt input (the Wiimote/stdin bridge): robust directions, the tilt limit, a yaw-free
# orientation; the tilt is what drives the manipulation TS (paper §II.B). Everything here
# goes through unit_gravity / tilt_angle_deg above. Angles in degrees, vectors unitless.

def unit_direction(v) -> np.ndarray:
    """Unit vector along a 3-vector with finite components of any size (ValueError otherwise).

    The components are first divided by the largest magnitude, so squaring them can neither
    overflow (a component above about 1e154, e.g. an accelerometer line ``0 0 1e308``) nor
    underflow; :func:`unit_gravity` then normalises. A zero vector raises ValueError.
    """
    try:
        x, y, z = (float(c) for c in v)
    except (TypeError, ValueError):
        raise ValueError(f"need 3 finite numbers, got {v!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f"need 3 finite numbers, got {v!r}")
    m = max(abs(x), abs(y), abs(z))
    if m == 0.0:
        raise ValueError(f"need a non-zero vector, got {v!r}")
    return unit_gravity((x / m, y / m, z / m))


def clamp_tilt(g, max_tilt_deg: float) -> np.ndarray:
    """Unit gravity along ``g`` with its tilt (:func:`tilt_angle_deg`) limited to
    ``max_tilt_deg`` (deg), the tilt direction kept.

    Past the limit, up (``-g``) is turned back towards the container normal in its own
    vertical plane. Upside down (no horizontal direction to keep) the +x direction is used.
    """
    g = unit_direction(g)
    if tilt_angle_deg(g) <= max_tilt_deg:
        return g
    h = math.hypot(g[0], g[1])
    dx, dy = (float(g[0]) / h, float(g[1]) / h) if h > 1e-12 else (-1.0, 0.0)
    t = math.radians(max_tilt_deg)
    return np.array((dx * math.sin(t), dy * math.sin(t), -math.cos(t)))


def quaternion_from_gravity(g) -> tuple:
    """Yaw-free orientation (x, y, z, w), Python floats, with ``gravity_from_quaternion(q)``
    along ``g``: the smallest rotation R taking up (``-g``, container frame) to world +z
    (axis up x e_z, angle acos(up_z)). Upside down it is the half turn about x.
    """
    ux, uy, uz = (-float(c) for c in unit_direction(g))
    ax, ay = uy, -ux                                   # up x e_z = (uy, -ux, 0)
    s = math.hypot(ax, ay)
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if uz > 0.0 else (1.0, 0.0, 0.0, 0.0)
    half = math.atan2(s, uz) / 2.0
    k = math.sin(half) / s
    return (ax * k, ay * k, 0.0, math.cos(half))
