"""§II.B The manipulation transformation surface (TS): the GIB slides in a tilted container.

The paper only says the TS is "decided empirically ... from the gravity and the reaction
force" and that a GIB in a tilted container slides to the lower part (Fig. 2). Our reading
(paper notes, §II.B):

* The GIB is one object with one sliding speed ``v`` (m/s) down the bottom's slope. Past
  the bottom-friction angle mu it accelerates, ``dv/dt = g (sin a - cos a tan mu)``; below
  it, friction brakes it to rest. (Coulomb friction on an incline, a = tilt.)
* The TS is the change a conservative upwind shift of the height field by the distance
  slid makes: material leaves every cell downhill, so the TS has a negative lobe uphill
  and a positive lobe downhill and adds up to zero volume (Fig. 2-2). It runs in substeps
  of a fixed Courant number (SLIDE_COURANT) on a clock of its own (the distance slid is
  carried from frame to frame), so it is the same at every dt (:func:`slide_stage`).
* A substep visits the cells downhill first, so a column knows whether the one in front
  of it moved on. A face passes material where the surface potential ``phi = h + b``
  (see :mod:`gib_ros.core.gravity`) falls towards the neighbour by more than the friction
  slope (``phi_A - phi_B > dx tan(mu) |d|``) and the neighbour moved on or was empty. A
  neighbour that is held (by the wall, the tool, or what they hold) holds the column back
  if it is at least HOLD_RATIO of its thickness: the GIB moves as one body, so a layer
  jams as it arrives against what holds it, in the time it takes to get there, whatever
  the grid (levelling on with the held one each substep, as an earlier build did, spread
  the layer like a diffusion of coefficient about v dx, so packing took a time that
  doubled at every halving of the cell). A thinner held one, such as the film a sliding
  heap sends ahead of it, does not: the column runs on over it, which leaves it no
  thicker than the column was (nothing grows thicker than what feeds it, nothing
  climbs). A column held along one
  axis of the downhill direction slides on along the other only where the bottom's slope
  along that axis alone is past friction (tan(tilt) |d_a| > tan(mu), Coulomb on what is left
  of gravity once the wall takes the push): a heap pressed against a wall across the fall
  line rests there instead of creeping along it. A layer over the whole
  bottom is held by the wall; a heap slides until it meets the wall and jams against it,
  its surface free to keep any slope up to the angle of repose (the collapse models and
  the avalanche see to that), so a moderately tilted skillet holds its rice as a real one
  does. A held tilt reaches a state in which nothing moves, which the simulator detects
  and then skips.
* Where the surface falls downhill more steeply than the angle of repose, material runs
  down over the pile in front whether it leans on it or not (half the excess slope a
  substep): tipped past the angle of repose, a skillet empties over its low rim. "More
  steeply" is the avalanche's criterion for that neighbour pair
  (:func:`gib_ros.core.avalanche.repose_thresholds`, exact against the current gravity),
  so the two stages agree on which faces stand.
* Walls are closed: nothing crosses into a cell outside the polygon. What rises above the
  wall at the rim pours out and is counted as spilled: in every slide substep (a rim cell
  full to the wall is a sink, :attr:`gib_ros.core.container.Container.brim`), and once a
  frame for what the other stages leave there (:func:`pour_over_rim`).

The collapse models then keep the surface at the angle of repose against true
horizontal: they act on ``phi``, not on ``h``.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .avalanche import SETTLE_TOLERANCE, pair_thresholds
from .container import no_brim
from .gravity import STANDARD_GRAVITY, bottom_slope, vector_floats
from .manipulation_kernels import pour_rim, slide_substeps

MAX_SLIDE_SPEED = 0.5   # m/s: rice slides over a pan no faster (an estimate); bounds the substeps

#: The Courant number of a slide substep: the share of a column it moves on (its axes' shares
#: add up to this). Fixed, so that the upwind shift smears a sliding layer alike at every dt.
SLIDE_COURANT = 0.5

#: A held column holds back the one behind it only if it is at least this fraction of its
#: thickness; a column over twice as thick as the held one in front runs on over it (a
#: thin held film, such as the toe a sliding heap sends ahead, does not stop the heap).
#: HOLD_RATIO + SLIDE_COURANT <= 1, so a held column never ends thicker than the column that
#: fed it.
HOLD_RATIO = 0.5
if HOLD_RATIO + SLIDE_COURANT > 1.0:
    raise ImportError("manipulation_ts: HOLD_RATIO + SLIDE_COURANT must not exceed 1")

#: A column thinner than this (m, a hundredth of a millimetre) that slides moves on whole:
#: the upwind shift would otherwise leave an ever-thinning film behind that never stops.
FILM_HEIGHT = 1e-5


def slide_speed(v: float, up: np.ndarray, tan_friction: float, dt: float) -> float:
    """New sliding speed (m/s, >= 0) after ``dt`` s under Coulomb friction on the tilt."""
    ux, uy, cos_a = vector_floats(up)
    sin_a = math.hypot(ux, uy)
    a = STANDARD_GRAVITY * (sin_a - cos_a * tan_friction)
    if a > 0.0:
        return min(MAX_SLIDE_SPEED, v + a * dt)
    return max(0.0, v + a * dt)


def slide_stage(scene, state, dt: float, blocked=None) -> tuple:
    """The slide stage of a frame (§II.B): update the sliding speed of ``state`` under its
    tilt and move the GIB by it; returns (volume moved, volume poured over the rim) in m^3,
    the poured volume added to ``state.spilled``. Level: at rest.
    ``blocked``: bool cell vector of cells the tool holds (walls to the slide), or None.
    A rim cell full to the wall is a sink in every substep (what rises above the wall
    pours out there and then): poured once a frame instead, a full rim let one column's
    surplus out per frame, so a heap drained over it in a time that grew with the grid.

    The GIB moves in whole substeps of a fixed Courant number (SLIDE_COURANT, :func:`slide`):
    a frame adds the distance it slid to ``state.slide_progress`` (in substeps) and runs the
    whole substeps in it, carrying the rest to the next frame. So the motion is the same
    whatever the frames are. With the Courant number of a substep set by the frame (v dt
    over the substeps that frame needed), the upwind shift smeared the layer more at some
    dt than at others, and its jam and run limits (per substep) acted more often per second
    in short frames: this stage and the pour alone, on a 1 cm layer in a 0.2 m pan of 64^2
    cells held at 25 deg, spilled 3.1e-5 m^3 in 2 s at dt 1/240 s and 1.2e-4 m^3 at 1/60.
    A substep that moves nothing means jammed: the GIB is at rest (``state.slide_jammed``,
    speed 0) until heights or gravity change or the tool moves (the frame clears it,
    :func:`gib_ros.core.step.step`); what a substep does does not depend on the speed, so
    the same substep would move nothing later either."""
    o = state.orientation
    if o.b is None or state.slide_jammed:
        state.slide_speed = 0.0
        state.slide_progress = 0.0
        return 0.0, 0.0
    m, c = scene.material, scene.container
    v0 = state.slide_speed
    state.slide_speed = slide_speed(v0, o.u, m.tan_friction, dt)
    if state.slide_speed <= 0.0:
        state.slide_progress = 0.0
        return 0.0, 0.0
    # the distance of the frame: the mean of the speeds at its ends (exact while the
    # acceleration holds, so it does not depend on how the time is cut into frames)
    distance = 0.5 * (v0 + state.slide_speed) * dt
    state.slide_progress += substeps_for(distance, c.resolution, o.u)
    n_sub = int(state.slide_progress)
    if n_sub == 0:
        return 0.0, 0.0                           # under way: the next cell in a later frame
    state.slide_progress -= n_sub
    slid, changed, poured = _slide(state.h, o.b, c.cells, c.resolution, o.up, m.tan_friction,
                                   n_sub, m.tan_repose, blocked, tan_tilt=o.b_slope,
                                   brim=c.brim)
    slid = slid * c.cell_area if changed else 0.0   # fluxes below the heights' resolution
    poured *= c.cell_area
    state.spilled += poured
    if slid == 0.0 and poured == 0.0:            # jammed against the wall: at rest
        state.slide_speed = 0.0
        state.slide_progress = 0.0
        state.slide_jammed = True
    return slid, poured


def substeps_for(distance: float, dx: float, up) -> float:
    """The slide substeps (a float) in a ``distance`` (m) down the bottom's slope under the
    unit ``up``: a substep moves SLIDE_COURANT of a column one cell along the axes, split
    between them as the downhill direction d is, so it covers
    SLIDE_COURANT dx / (|d_x| + |d_y|) m."""
    ux, uy, _ = vector_floats(up)
    sin_a = math.hypot(ux, uy)
    if sin_a < 1e-12:
        return 0.0
    return distance * (abs(ux) + abs(uy)) / (sin_a * dx * SLIDE_COURANT)


def slide(h: np.ndarray, b: np.ndarray, cells, dx: float, up: np.ndarray,
          tan_friction: float, substeps: int = 1, tan_repose: float = math.inf,
          blocked=None) -> float:
    """Run ``substeps`` substeps of the manipulation TS on the cell vector ``h`` (m) in place.

    ``b``: bottom elevation of the cells (m); ``cells``: the container's CellVectors;
    ``dx``: cell size (m); ``up``: unit up vector in the container frame; ``blocked``: bool
    cell vector of cells that are walls for this frame (the tool's,
    :mod:`gib_ros.core.tool`), or None. A substep moves SLIDE_COURANT of every open column
    one cell down the slope (:func:`substeps_for`; :func:`slide_stage` runs as many as the
    speed covers). Returns the volume moved per unit cell area (m, summed).
    Volume is conserved exactly (a face to a wall passes nothing) and heights stay >= 0
    (the outflow Courant numbers add up to SLIDE_COURANT per substep).

    Per substep (the loop in :func:`gib_ros.core.manipulation_kernels.slide_substeps`,
    which visits the cells downhill first), along each axis of the downhill direction: a
    column whose surface falls to its neighbour by more than the friction drop passes its
    Courant share if the column in front moved on along that axis or was empty, or is held
    but thinner than HOLD_RATIO of it (a held one at least that thick holds it back; what
    it passes leaves a held one no thicker than it was); a column held along one axis
    slides along the other only if the bottom alone falls past friction along it;
    a film under FILM_HEIGHT moves on whole; a surface falling more steeply than the angle
    of repose (the avalanche's threshold for the pair) runs down over the pile in front,
    half its excess a substep, held or not;
    sliding fluxes below SETTLE_TOLERANCE dx stop (what is left is no grain), and a face
    runs down while it is more than that over repose (the avalanche's tolerance: the two
    stages agree on which faces stand). After the first substep the kernel looks again only at the
    columns that can pass more than they did (its active region, exact: see
    :func:`gib_ros.core.manipulation_kernels.slide_substeps`). ``up`` must not be tipped
    over (there is no bottom to slide on).
    """
    return _slide(h, b, cells, dx, up, tan_friction, substeps, tan_repose, blocked)[0]


@functools.lru_cache(maxsize=8)
def _no_block(n: int) -> np.ndarray:
    """A bool cell vector of n False, writable like the tool's mask (one compiled signature
    of the slide kernel for both; the kernel never writes it)."""
    return np.zeros(n, dtype=np.bool_)


def _slide(h, b, cells, dx, up, tan_friction, n_sub, tan_repose, blocked=None, tan_tilt=None,
           brim=None):
    """(moved height summed over cells (m), whether a height changed, height poured over
    the wall (m, summed)) of :func:`slide`; ``tan_tilt``: the bottom's slope when the
    caller has it (a frame's :attr:`gib_ros.core.gravity.Orientation.b_slope`), else
    computed from ``up``; ``brim``: :attr:`gib_ros.core.container.Container.brim`, or None
    (nothing pours)."""
    u = vector_floats(up)
    ux, uy = u[0], u[1]
    sin_a = math.hypot(ux, uy)
    if n_sub <= 0 or sin_a < 1e-12:
        return 0.0, False, 0.0
    if tan_tilt is None:
        tan_tilt = bottom_slope(u)
    d = (-ux / sin_a, -uy / sin_a)                  # downhill direction on the bottom
    ax, ay = abs(d[0]), abs(d[1])
    share = ax + ay
    # per axis: the index of (0, +-1) or (+-1, 0) in AXIS_OFFSETS (-1: no motion along it),
    # the Courant number, the friction drop, the share of a film, the repose drop
    axis_x = (0 if d[0] > 0 else 1) if ax > 0.0 else -1
    axis_y = (2 if d[1] > 0 else 3) if ay > 0.0 else -1
    use_blocked = blocked is not None    # the tool's cells are walls: a neighbour reads as itself

    def drop(tan, component):            # a slope's drop (m) across one cell of an axis in use
        return dx * tan * component if component > 0.0 else 0.0

    # the repose drop to the axis neighbour: the avalanche's threshold for that pair, so
    # that the slide runs down no face the avalanche holds stable (the repose slope
    # projected on the downhill direction ran material down faces of 31 deg against
    # gravity in a triangular pan held at 50 deg, still draining it after 20 s)
    repose = (np.full(4, math.inf) if math.isinf(tan_repose)
              else pair_thresholds(np.asarray(up, dtype=np.float64), dx, tan_repose))
    order = cells.downhill_first(1 if d[0] >= 0 else -1, 1 if d[1] >= 0 else -1)
    moved, changed, poured = slide_substeps(
        h, b, cells.stencil, order, blocked if use_blocked else _no_block(cells.n), use_blocked,
        axis_x, axis_y, SLIDE_COURANT * ax / share, SLIDE_COURANT * ay / share,
        drop(tan_friction, ax), drop(tan_friction, ay), ax / share, ay / share,
        repose[axis_x] if axis_x >= 0 else 0.0, repose[axis_y] if axis_y >= 0 else 0.0,
        tan_tilt * ax > tan_friction, tan_tilt * ay > tan_friction, n_sub,
        FILM_HEIGHT, SETTLE_TOLERANCE * dx, no_brim(cells.n) if brim is None else brim,
        HOLD_RATIO)
    return float(moved), bool(changed), float(poured)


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
