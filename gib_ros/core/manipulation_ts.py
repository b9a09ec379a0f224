"""§II.B The manipulation transformation surface (TS): the GIB slides in a tilted container.

The paper only says the TS is "decided empirically ... from the gravity and the reaction
force" and that a GIB in a tilted container slides to the lower part (Fig. 2). Our reading
(paper notes, §II.B):

* The GIB is one object with one sliding speed ``v`` (m/s) down the bottom's slope. Past
  the bottom-friction angle mu it accelerates, ``dv/dt = g (sin a - cos a tan mu)``; below
  it, friction brakes it to rest. (Coulomb friction on an incline, a = tilt.)
* The TS of one frame is the change a conservative upwind shift of the height field by
  ``v dt`` makes: material leaves every cell downhill, so the TS has a negative lobe uphill
  and a positive lobe downhill and adds up to zero volume (Fig. 2-2).
* A face passes material only where the column is not leaning on the one in front of it:
  the downhill neighbour is no thicker (``h_B <= h_A``) and the surface potential
  ``phi = h + b`` (see :mod:`gib_ros.core.gravity`) still falls towards it by more than the
  friction slope (``phi_A - phi_B > dx tan(mu) |d|``). An evenly covered bottom slides;
  material that has piled up against the low wall jams, and the pile grows back uphill,
  its surface free to keep any slope up to the angle of repose (the collapse models see to
  that), so a moderately tilted skillet holds its rice as a real one does. A held tilt
  reaches a state in which nothing moves, which the simulator detects and then skips.
  A column pours into a jammed one at most what levels the two, so nothing overshoots.
* Where the surface falls downhill more steeply than the angle of repose, material runs
  down over the pile in front whether it leans on it or not (half the excess slope a
  substep): tipped past the angle of repose, a skillet empties over its low rim.
* Walls are closed: nothing crosses into a cell outside the polygon. What rises above the
  wall at the rim pours out (:func:`pour_over_rim`) and is counted as spilled.

The collapse models then keep the surface at the angle of repose against true
horizontal: they act on ``phi``, not on ``h``.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .avalanche import SETTLE_TOLERANCE
from .gravity import STANDARD_GRAVITY
from .manipulation_kernels import pour_rim, slide_substeps

MAX_SLIDE_SPEED = 0.5   # m/s: rice slides over a pan no faster (an estimate); bounds the substeps

#: A column thinner than this (m, a hundredth of a millimetre) that slides moves on whole:
#: the upwind shift would otherwise leave an ever-thinning film behind that never stops.
FILM_HEIGHT = 1e-5


def slide_speed(v: float, up: np.ndarray, tan_friction: float, dt: float) -> float:
    """New sliding speed (m/s, >= 0) after ``dt`` s under Coulomb friction on the tilt."""
    sin_a = math.hypot(up[0], up[1])
    cos_a = up[2]
    a = STANDARD_GRAVITY * (sin_a - cos_a * tan_friction)
    if a > 0.0:
        return min(MAX_SLIDE_SPEED, v + a * dt)
    return max(0.0, v + a * dt)


def slide_stage(scene, state, dt: float, blocked=None) -> float:
    """The slide stage of a frame (§II.B): update the sliding speed of ``state`` under its
    tilt and move the GIB by it; returns the volume moved (m^3). Level: at rest.
    ``blocked``: bool cell vector of cells the tool holds (walls to the slide), or None."""
    o = state.orientation
    if o.b is None:
        state.slide_speed = 0.0
        return 0.0
    m, c = scene.material, scene.container
    state.slide_speed = slide_speed(state.slide_speed, o.up, m.tan_friction, dt)
    if state.slide_speed <= 0.0:
        return 0.0
    slid, changed = _slide(state.h, o.b, c.cells, c.resolution, state.slide_speed, o.up,
                           m.tan_friction, dt, m.tan_repose, blocked)
    slid = slid * c.cell_area if changed else 0.0   # fluxes below the heights' resolution
    if slid == 0.0:
        state.slide_speed = 0.0                  # jammed against the wall: at rest
    return slid


def slide(h: np.ndarray, b: np.ndarray, cells, dx: float, v: float, up: np.ndarray,
          tan_friction: float, dt: float, tan_repose: float = math.inf, blocked=None) -> float:
    """Apply one frame of the manipulation TS to the cell vector ``h`` (m) in place.

    ``b``: bottom elevation of the cells (m); ``cells``: the container's CellVectors;
    ``dx``: cell size (m); ``v``: sliding speed for this frame (m/s); ``up``: unit up vector
    in the container frame; ``blocked``: bool cell vector of cells that are walls for this
    frame (the tool's, :mod:`gib_ros.core.tool`), or None. Returns the volume moved per unit
    cell area (m, summed).
    Volume is conserved exactly (a face to a wall passes nothing) and heights stay >= 0
    (the outflow Courant numbers add up to at most 1 per substep).

    Per substep (a Jacobi update, the loops in
    :func:`gib_ros.core.manipulation_kernels.slide_substeps`), along each axis of the
    downhill direction: a column whose surface falls to its neighbour by more than the
    friction drop, and that does not lean on a thicker one, passes its Courant share; into a
    jammed column it pours no more than levels the two (no overshoot, so a jammed pile never
    grows past what feeds it); a film under FILM_HEIGHT moves on whole; a surface falling
    more steeply than the angle of repose runs down over the pile in front, half its excess
    a substep, leaning or not; fluxes below SETTLE_TOLERANCE dx stop (the jam and run
    limits halve towards 0: what is left is no grain).
    """
    return _slide(h, b, cells, dx, v, up, tan_friction, dt, tan_repose, blocked)[0]


@functools.lru_cache(maxsize=8)
def _no_block(n: int) -> np.ndarray:
    """A bool cell vector of n False, writable like the tool's mask (one compiled signature
    of the slide kernel for both; the kernel never writes it)."""
    return np.zeros(n, dtype=np.bool_)


def _slide(h, b, cells, dx, v, up, tan_friction, dt, tan_repose, blocked=None):
    """(moved height summed over cells (m), whether a height changed) of :func:`slide`."""
    sin_a = math.hypot(up[0], up[1])
    if v <= 0.0 or sin_a < 1e-12:
        return 0.0, False
    d = (-up[0] / sin_a, -up[1] / sin_a)            # downhill direction on the bottom
    shift = v * dt / dx                              # cells per frame
    cx, cy = shift * abs(d[0]), shift * abs(d[1])
    n_sub = max(1, int(math.ceil(cx + cy - 1e-12)))
    share = abs(d[0]) + abs(d[1])
    # per axis: the index of (0, +-1) or (+-1, 0) in AXIS_OFFSETS (-1: no motion along it),
    # the Courant number, the friction drop, the share of a film, the repose drop
    ax, ay = abs(d[0]), abs(d[1])
    axis_x = (0 if d[0] > 0 else 1) if cx > 0.0 else -1
    axis_y = (2 if d[1] > 0 else 3) if cy > 0.0 else -1
    use_blocked = blocked is not None    # the tool's cells are walls: a neighbour reads as itself

    def drop(tan, component):            # a slope's drop (m) across one cell of an axis in use
        return dx * tan * component if component > 0.0 else 0.0

    moved, changed = slide_substeps(
        h, b, cells.stencil, blocked if use_blocked else _no_block(cells.n), use_blocked,
        axis_x, axis_y, cx / n_sub, cy / n_sub, drop(tan_friction, ax), drop(tan_friction, ay),
        ax / share, ay / share, drop(tan_repose, ax), drop(tan_repose, ay), n_sub,
        FILM_HEIGHT, SETTLE_TOLERANCE * dx)
    return float(moved), bool(changed)


def pour_over_rim(h: np.ndarray, cells, wall_height: float) -> float:
    """Material above the wall at the rim cells pours out; returns it per unit cell area
    (m, summed)."""
    return float(pour_rim(h, cells.rim, wall_height))


def pour_stage(scene, state) -> float:
    """The pour stage of a frame: material above the wall at the rim leaves the container
    and is added to ``state.spilled``; returns this frame's spilled volume (m^3)."""
    c = scene.container
    spilled = pour_over_rim(state.h, c.cells, c.wall_height) * c.cell_area
    state.spilled += spilled
    return spilled
