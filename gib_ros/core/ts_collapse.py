"""§III The proposed collapse: whole cone-shaped areas reshaped by a transformation surface.

Per frame, on the potential phi = h + b (b = 0 on a level container, see
:mod:`gib_ros.core.gravity`):

1. **Candidates** (§III.C, eqs. 2 and 3): cells holding material whose phi is higher than
   the mean of their two x neighbours and higher than the mean of their two y neighbours.
   A wall is not a drop: a neighbour outside the container counts as the cell itself. A
   rim cell filled to the top of the wall leans on it and is no vertex of a free pile
   (two such cells along a wall would otherwise undo each other's collapse forever).
2. **Reduction** (§III.D): from the highest candidate down ("sequentially from the length
   vertex"), a candidate Q is dropped when it lies inside the cone of a kept candidate P:
   apex at P's top, slope at the angle of repose theta, ``phi_Q <= phi_P - |PQ| tan theta``.
   Candidates of P's height within reach of its cone (the corners of a flat top) join P,
   which moves to their centroid: a symmetric pile stays symmetric.
3. **Decision** (§III.E): the generatrix height ``gen = phi_P - r tan theta``; over the
   container's cells ``V_p = sum (gen - b)^+ dA`` and ``V_GIB = sum min(h, (gen - b)^+) dA``
   (eq. 5). Summing V_p on the same cells as V_GIB (not eq. 4, which has no pi and ignores
   the walls; paper notes) keeps R = V_GIB / V_p exactly 1 for a pile that is itself a cone
   at the angle of repose. At the rim the cone is cut at the wall height (nothing stays
   above the wall there), so a pile leaning on the wall can be stable too. The area (where
   gen > b) collapses when R < 1 - ``ratio_tolerance``; the small tolerance keeps
   collapses too small to see from running forever. A frame judges at most
   MAX_DECISIONS_PER_FRAME final candidates, all on the same heights.
4. **TS** (§III.B, Figs. 7-9): TS = (surface after) - (surface before), of equal volume,
   centred at P and scaled to the collapse area. ``surface_shape`` chooses the after
   surface:

   * ``"cone"`` (default): the equal-volume cone at the angle of repose over the collapse
     area, resting on what lies at the area's edge; the before surface is the pile itself.
     **A departure from the paper, and why:** the paper fits both piles with Gaussians.
     A Gaussian of volume V that is stable (R = 1 needs its steepest slope,
     A e^(-1/2) / sigma, at most tan theta) stands only (e / 6)^(1/3) = 0.77 of the cone's
     height (3 V tan^2 theta / pi)^(1/3), and a taller one is not stable and collapses
     again; so a pile made of Gaussians settles too flat. The cone is the stable shape the
     R test itself accepts. A spike of 3e-4 m^3 on the default skillet settles with its
     apex at 0.87, 0.93 and 0.95 of the cone's at 13, 6.5 and 5 mm cells with the cone,
     but 0.75 at 13 mm with the Gaussians.
   * ``"gaussian"``: the paper's literal TS, a narrow before-Gaussian of height h_P minus a
     wide after-Gaussian of height h_P R^(1/3) (the equal-volume cone's), both of volume
     V_GIB (widths from ``V = 2 pi A sigma^2``). Kept for comparison. Where the pile is no
     Gaussian its TS can lift material; on a level container that TS is refused (below),
     and on the same spike at 6.5 and 5 mm the collapse then stops with the apex still 5
     and 23 times the cone's: a second reason for the cone.

   Either surface is sampled on the cells inside the container, so walls stay closed.
5. **Progress** (§III.B, Figs. 19, 20): the TS is applied in equal parts over a number of
   frames that the ``steps`` option sets (by default from the material's viscosity): the
   knob that makes a collapse fast or slow. With ``pace: seconds`` (the default) a
   collapse lasts steps / 60 s whatever the frame length, so its motion does not depend
   on dt; ``pace: frames`` counts frames, as the paper does. While a collapse runs, no
   other collapse whose area may overlap it starts (the area is bounded by a disc of
   radius h_P / (tan theta - tan tilt) around P).

Every application keeps the volume exact and heights >= 0: the negative part of a frame's
TS is limited to the material present, the positive part scaled to what was taken. On a
level container a TS that would raise the potential energy at any of its frames is not
applied (:meth:`TSCollapse.lowers_energy`): there a collapse only carries material
downhill. In a tilted container the cone of repose around P is symmetric in phi, so it
also puts material on P's uphill side, slightly raising it at times. With an avalanche
stage behind it (``FrameContext.backed``, the default model) such a TS is refused too,
and the avalanche takes the pile down: applied, it and the slide could undo each other
for ever (a column held at 25 deg repeated the same two moves every frame for 20 s). The
paper's model on its own applies it, since refusing would leave most collapses under tilt
undone (we measured 95% of them refused): a known limit of the cone reading under tilt.

Detection is skipped in a frame where no cell falls to an 8-neighbour more steeply than
``tan(theta) / OCTILE_FACTOR``: then every grid path from an apex falls at most
``r tan(theta)`` (an 8-neighbour path is at most 8.24% longer than the straight line), so no
cone is under-filled and every R is 1.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import ts_search
from .collapse import CollapseOutput, Option
from .events import CollapseEvent
from .ts_search import level_tolerance  # noqa: F401  (re-exported)

#: Longest 8-neighbour grid path over the straight distance (at 22.5 degrees).
OCTILE_FACTOR = math.cos(math.pi / 8) + (math.sqrt(2.0) - 1.0) * math.sin(math.pi / 8)

#: Heights below this (m) count as bare bottom.
MIN_HEIGHT = 1e-9

#: A vertex candidate must hold at least this much (m): a film thinner than a tenth of a
#: millimetre (a fraction of a grain) is no pile; without this, the film a slide leaves on
#: a steep bottom would start collapses over the whole downhill side.
MIN_APEX_HEIGHT = 1e-4

SURFACE_SHAPES = ("cone", "gaussian")

#: How the ``steps`` of a collapse are counted: in frames of 1 / REFERENCE_RATE_HZ seconds
#: whatever dt is ("seconds"), or in frames of whatever length ("frames", the paper).
PACES = ("seconds", "frames")

#: The frame rate (Hz) at which ``steps`` frames is the duration of a collapse with pace
#: "seconds" (the node's default rate).
REFERENCE_RATE_HZ = 60.0

#: At most this many final candidates are judged (eq. 5) in one frame, highest first; the
#: rest are found again in the next frame. Bounds a frame's cost on a rough surface.
MAX_DECISIONS_PER_FRAME = 4

#: The reduction looks at about the highest this-many candidates of a frame (never part of
#: a level: equal candidates are all taken or all left); lower ones are found again in the
#: next frame, once the higher ones have collapsed.
MAX_REDUCED_PER_FRAME = 48

#: The most candidates the reduction takes in a frame however many share a level (its
#: pairwise matrix has this many squared entries).
MAX_REDUCED_CANDIDATES = 1024

#: At most this many TS are built in one frame (a built TS may still be refused for lifting
#: material, see :meth:`TSCollapse.lowers_energy`); the rest wait for the next frame.
MAX_SURFACES_PER_FRAME = 2


#: Frames per collapse of a material of relative viscosity 1 (§III.B reading: the paper says
#: the material, density and viscosity, sets the number of steps; we read that as
#: ``steps = round(STEPS_PER_VISCOSITY * viscosity)`` with a relative viscosity, 1 = a dry
#: free-flowing grain). Figs. 19 and 20: the knob makes a collapse fast or slow.
STEPS_PER_VISCOSITY = 4.0


def steps_for(material) -> int:
    """The default ``steps`` of a material: round(STEPS_PER_VISCOSITY * viscosity), >= 1."""
    return max(1, int(round(STEPS_PER_VISCOSITY * material.viscosity)))


class _ActiveCollapse(NamedTuple):
    """One collapse in progress (immutable: a state's copy shares it; a named tuple, as a
    new one is made for every collapse in every frame)."""
    cells: np.ndarray       # int cell indices of the collapse area (ascending)
    per_frame: np.ndarray   # m per cell of ``cells``, the part of the TS one frame applies
    remaining: int          # frames still to apply
    area: np.ndarray        # bool cell vector, the collapse area


class TSState:
    """The collapses in progress (the §III model's share of the simulation state)."""

    def __init__(self, active=()):
        self.active = list(active)

    @property
    def busy(self) -> bool:
        """Whether a collapse is still being applied."""
        return bool(self.active)

    def reset(self):
        """Forget the collapses in progress."""
        self.active.clear()

    def copy(self) -> "TSState":
        """An independent copy (the TS arrays are never written in place, so they are shared)."""
        return TSState(self.active)

    def busy_area(self):
        """Bool cell vector of the cells the collapses in progress own, or None."""
        if not self.active:
            return None
        area = self.active[0].area.copy()
        for c in self.active[1:]:
            area |= c.area
        return area


def apply_surface(h: np.ndarray, delta: np.ndarray) -> float:
    """Add ``delta`` (m, a cell vector) to the cell vector ``h`` in place, volume exact and
    h >= 0; returns the height taken (m, summed over cells)."""
    cells = np.flatnonzero(delta)
    return float(ts_search.apply_delta(h, cells, np.ascontiguousarray(delta[cells])))


def budget_cut(zs: np.ndarray, budget: int, tie: float) -> int:
    """How many of the candidates ``zs`` (sorted high to low) a frame takes when it takes
    about ``budget``: never part of a level (equal candidates are all taken or all left,
    so a symmetric scene stays symmetric), at most MAX_REDUCED_CANDIDATES (then the cut
    falls at the last level boundary before it, or none is taken: the avalanche has them)."""
    return int(ts_search.budget_cut(np.asarray(zs, dtype=float), int(budget), float(tie),
                                    MAX_REDUCED_CANDIDATES))


def _levels(z, items, tie) -> list:
    """``items`` (in the order of ``z``, high to low) split into runs of equal level."""
    runs = []
    for zi, item in zip(z, items):
        if runs and runs[-1][0] - zi <= tie:
            runs[-1][1].append(item)
        else:
            runs.append((zi, [item]))
    return [r for _, r in runs]


class TSCollapse:
    """The §III model bound to one container.

    Works on cell vectors (the container's inside cells, see
    :class:`gib_ros.core.container.CellVectors`): ``h`` and ``b`` are 1-D arrays. The
    collapses in progress live in a :class:`TSState` (the simulation state), not here. The
    loops run in the compiled kernels of :mod:`gib_ros.core.ts_search`.
    """

    name = "ts"
    OPTIONS = (
        Option("steps", steps_for, "Frames one collapse takes (§III.B progress knob); default "
               "round(4 * material viscosity).", lo=1, hi=100_000, integer=True),
        Option("surface", "cone", "After-collapse surface: 'cone' (the equal-volume cone at "
               "the angle of repose) or 'gaussian' (the paper's two Gaussians).",
               choices=SURFACE_SHAPES),
        Option("ratio_tolerance", 0.01, "An area collapses when R < 1 - ratio_tolerance "
               "(§III.E).", lo=0.0, hi=0.5),
        Option("pace", "seconds", "'seconds': a collapse lasts steps / 60 s whatever the frame "
               "length (steps frames at 60 Hz, rounded to whole frames of the current dt); "
               "'frames': it lasts steps frames (the paper's reading).",
               choices=PACES),
    )
    progress_option = "steps"

    def __init__(self, container, material=None, options=None):
        options = dict(options or {})
        self.container = container
        self.cells = cells = container.cells
        self.steps = int(options.get("steps", 1 if material is None else steps_for(material)))
        self.pace = options.get("pace", "seconds")
        self.surface_shape = options.get("surface", "cone")
        if self.surface_shape not in SURFACE_SHAPES:
            raise ValueError(f"surface must be one of {SURFACE_SHAPES}, "
                             f"got {self.surface_shape!r}")
        self.ratio_tolerance = float(options.get("ratio_tolerance", 0.01))
        self._nb = np.ascontiguousarray(cells.stencil.T, dtype=np.int64)
        self._inv_dist = 1.0 / cells.distance
        self._rim_mask = np.zeros(cells.n, dtype=bool)
        self._rim_mask[cells.rim] = True
        self._no_cells = np.zeros(cells.n, dtype=bool)
        self._no_keep = np.zeros(cells.n)     # cone_surface's keep when there is none
        self._level = cells.level_bottom      # b of a level pan (read-only, shared)
        self._x0, self._y0 = container.origin
        self._rim_top = container.wall_height * (1.0 - 1e-9)
        # the arguments of ts_search.find_and_judge that are fixed with the container
        self._grid_args = (self._nb, self._inv_dist, self._rim_mask, self._rim_top)
        self._cell_args = (cells.x, cells.y, cells.rows, cells.cols, cells.index, self._x0,
                           self._y0, container.resolution, container.wall_height)
        self._limit_args = (MIN_HEIGHT, MIN_APEX_HEIGHT, MAX_DECISIONS_PER_FRAME,
                            MAX_REDUCED_PER_FRAME, MAX_REDUCED_CANDIDATES)
        # what find_and_judge finds in a frame (its rows are read in that frame only)
        self._found = np.zeros((MAX_REDUCED_CANDIDATES, ts_search.FOUND_COLUMNS))

    def new_state(self) -> TSState:
        """No collapse in progress."""
        return TSState()

    # -- §III.C ---------------------------------------------------------------------
    def _search(self, phi, h, tan_repose, busy):
        """(candidate cells, steep cells) in one compiled pass over the cells holding
        material (module docstring: no steep cell, no under-filled cone)."""
        return ts_search.steep_and_candidates(
            phi, h, self._nb, self._inv_dist, self._steep_limit(tan_repose), MIN_HEIGHT,
            MIN_APEX_HEIGHT, self._rim_mask, self._rim_top,
            self._no_cells if busy is None else busy)

    def candidates(self, phi: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Boolean cell vector of vertex candidates, eqs. 2 and 3 (a wall reads as the cell
        itself)."""
        idx, _ = self._search(np.ascontiguousarray(phi, dtype=float),
                              np.ascontiguousarray(h, dtype=float), 1.0, None)
        cand = np.zeros(self.cells.n, dtype=bool)
        cand[idx] = True
        return cand

    def _steep_limit(self, tan_repose):
        """The drop (m per cell of distance) past which a cell counts as steep:
        dx tan(theta) / OCTILE_FACTOR (module docstring)."""
        return self.container.resolution * tan_repose / OCTILE_FACTOR

    def _reach(self, apexes, b_slope, tan_repose):
        """Per apex row: the distance (m) beyond which its cone is below the bottom
        (:func:`gib_ros.core.ts_search.area_reach`)."""
        return ts_search.area_reach(apexes, float(b_slope), float(tan_repose),
                                    self.container.resolution)

    # -- §III.D ---------------------------------------------------------------------
    def reduce(self, phi: np.ndarray, h: np.ndarray, idx, tan_repose: float, limit=None) -> list:
        """Final vertex candidates [(x, y, phi_apex, h_apex)], highest first (§III.D).

        ``idx``: the candidates' cells; ``limit``: stop after this many (a frame judges at
        most MAX_DECISIONS_PER_FRAME). Greedy in the paper's order: each kept candidate
        drops those inside its cone; a dropped one drops nothing itself.
        """
        rows = self._reduce(np.ascontiguousarray(phi, dtype=float),
                            np.ascontiguousarray(h, dtype=float),
                            np.asarray(idx, dtype=np.int64), tan_repose, limit)
        return [tuple(float(v) for v in row) for row in rows]

    def _reduce(self, phi, h, idx, tan_repose, limit):
        if idx.size == 0:
            return np.zeros((0, 4))
        return ts_search.reduce_candidates(
            phi, h, idx, self.cells.x, self.cells.y, tan_repose,
            idx.size if limit is None else int(limit), MAX_REDUCED_PER_FRAME,
            MAX_REDUCED_CANDIDATES)

    # -- §III.E -------------------------------------------------------------------------
    def decide(self, apex, h, b, tan_repose):
        """(R, V_GIB in m summed over cells) for one apex (x, y, phi, h_apex), eq. 5."""
        ratio, v_gib = self._judge(np.asarray([apex], dtype=float),
                                   np.ascontiguousarray(h, dtype=float), b, np.array([np.inf]),
                                   tan_repose)
        return float(ratio[0]), float(v_gib[0])

    def _judge(self, apexes, h, b, reach, tan_repose):
        """(R, V_GIB) per apex row over the cells within ``reach`` (m) of it."""
        return ts_search.judge(apexes, reach, h, self._level if b is None else b,
                               self.cells.x, self.cells.y, self.cells.index, self._rim_mask,
                               self.container.wall_height, tan_repose, self._x0, self._y0,
                               self.container.resolution)

    def _cone(self, apex, reach, b, tan_repose):
        """(cells, cone height above the bottom, distance to the apex) of ``apex``'s area."""
        return ts_search.cone_and_radius(
            apex, reach, self._level if b is None else b, self.cells.x, self.cells.y,
            self.cells.index, self._rim_mask, self.container.wall_height, tan_repose, self._x0,
            self._y0, self.container.resolution)

    # -- §III.B -------------------------------------------------------------------------
    def gaussian_surface(self, apex, h_apex, ratio, v_gib):
        """The paper's literal TS: after-Gaussian minus before-Gaussian, both of volume
        V_GIB, centred at ``apex`` (x, y): a cell vector (m)."""
        r = np.hypot(self.cells.x - apex[0], self.cells.y - apex[1])
        volume = v_gib * self.container.cell_area
        r2 = r * r

        def gaussian(amplitude):
            sigma2 = volume / (2.0 * math.pi * amplitude)
            g = np.exp(-r2 / (2.0 * sigma2))
            return g * (v_gib / float(g.sum()))

        return gaussian(h_apex * ratio ** (1.0 / 3.0)) - gaussian(h_apex)

    def cone_surface(self, cells, dist, h, b, area, tan_repose, keep=None):
        """TS (m, on ``cells``, the collapse area ``area``, distances ``dist`` m to the apex)
        turning the area into the equal-volume cone at the angle of repose.

        After = clip(a - r tan(theta) - b, floor, cap) on the area: floor = min(h, f0) with
        f0 the lowest height on the area's inner edge (a pile on a layer keeps the layer),
        raised to min(h, keep) where ``keep`` is the union of the cones of the candidates
        judged stable in this frame (a collapse does not undermine a stable neighbour, or
        the two would undo each other in turn);
        cap = the wall height on the rim cells (a collapse does not throw material over the
        wall while there is room below it) and no cap elsewhere. The apex a is solved so
        that the area keeps its volume, exactly (:func:`gib_ros.core.ts_search.cone_apex`).
        If the capped area cannot hold its volume the cap is dropped (and the excess later
        spills). None if no apex exists.
        """
        found, delta = ts_search.cone_surface(
            cells, dist, h, self._level if b is None else b, area, self._nb,
            self._no_keep if keep is None else keep, keep is not None, self._rim_mask,
            self.container.wall_height, tan_repose, float(h[cells].sum()))
        return delta if found else None

    @staticmethod
    def lowers_energy(h, b, delta, cells=None) -> bool:
        """Whether applying ``delta`` (m, on ``cells``, or a cell vector) in equal parts
        lowers the potential energy at every part.

        E(t) = sum((h + t delta + b)^2 - b^2) rho g dA / 2 is convex in t, so it falls all
        along t in [0, 1] exactly when its slope at t = 1, sum(delta (h + delta + b)), is
        <= 0. A TS that fails this would carry material uphill (the cone of a pile's
        volume built over a hollow in a layer, say) and is not applied.
        """
        if cells is not None:
            h = h[cells]
            b = None if b is None else b[cells]
        phi_after = h + delta if b is None else h + delta + b
        return float(np.dot(delta, phi_after)) <= 0.0

    # -- one frame ---------------------------------------------------------------------
    def step(self, h: np.ndarray, frame, state: TSState) -> CollapseOutput:
        """One frame on the cell vector ``h`` (m) in place (``frame``: a
        :class:`gib_ros.core.collapse.FrameContext`; ``state``: the collapses in progress)."""
        b, tan_repose = frame.b, frame.tan_repose
        phi = h if b is None else h + b
        blocked = frame.blocked               # the tool's cells: no collapse reaches into them
        events = self._start_collapses(h, phi, b, frame.b_slope, tan_repose, frame.dt, state,
                                       blocked, frame.backed)
        if not state.active:
            return CollapseOutput(events=events)
        if b is None:
            # on a level container no frame may raise the potential energy, whatever was
            # started while it was tilted: a collapse whose next part would is dropped
            state.active = [c for c in state.active
                            if float(np.dot(c.per_frame, 2.0 * h[c.cells] + c.per_frame)) <= 0.0]
            if not state.active:
                return CollapseOutput(events=events)
        if len(state.active) == 1:
            cells, delta = state.active[0].cells, state.active[0].per_frame
        elif self.surface_shape == "cone":      # the areas of cone collapses are apart
            cells = np.concatenate([c.cells for c in state.active])
            delta = np.concatenate([c.per_frame for c in state.active])
        else:                                   # Gaussians reach every cell: add them up
            cells, at = np.unique(np.concatenate([c.cells for c in state.active]),
                                  return_inverse=True)
            delta = np.bincount(at, weights=np.concatenate([c.per_frame for c in state.active]),
                                minlength=cells.size)
        state.active = [_ActiveCollapse(c.cells, c.per_frame, c.remaining - 1, c.area)
                        for c in state.active if c.remaining > 1]
        if blocked is not None:               # one started before the tool came: not there
            delta = np.where(blocked[cells], 0.0, delta)
        moved = float(ts_search.apply_delta(h, cells, delta)) * self.container.cell_area
        return CollapseOutput(moved=moved, events=events, busy_area=state.busy_area())

    def frames_per_collapse(self, dt: float) -> int:
        """Frames a collapse started now takes (§III.B): ``steps``, or with pace "seconds"
        the whole frames of ``dt`` s closest to steps / REFERENCE_RATE_HZ seconds (>= 1)."""
        if self.pace == "frames":
            return self.steps
        return max(1, int(round(self.steps / (REFERENCE_RATE_HZ * dt))))

    def _start_collapses(self, h, phi, b, b_slope, tan_repose, dt, state,
                         blocked=None, backed=False) -> list:
        """§III.C-E in one frame: find, reduce and judge the candidates; every unstable area
        that does not overlap a collapse in progress (or the tool's cells, ``blocked``)
        gets its TS (§III.B) added to ``state``. Returns the events of the collapses
        started."""
        if b_slope >= tan_repose:
            return []                         # no cone of repose stands on such a bottom
        busy = state.busy_area()
        if blocked is not None:               # the tool's cells act as a collapse in progress
            busy = blocked.copy() if busy is None else (busy | blocked)
        n_found = ts_search.find_and_judge(
            phi, h, self._level if b is None else b, *self._grid_args,
            self._no_cells if busy is None else busy, busy is not None, *self._cell_args,
            float(b_slope), tan_repose, self._steep_limit(tan_repose), *self._limit_args,
            self._found)
        if n_found == 0:
            return []
        # a frame judges a handful of candidates (MAX_DECISIONS_PER_FRAME): Python numbers,
        # one list per candidate (the FOUND_ columns)
        rows = self._found[:n_found].tolist()
        limit = 1.0 - self.ratio_tolerance
        judged = [(r[ts_search.FOUND_RATIO], r[ts_search.FOUND_V_GIB]) for r in rows]
        unstable = [k for k, (ratio, v_gib) in enumerate(judged) if ratio < limit and v_gib > 0.0]
        if not unstable:
            return []
        apexes = self._found[:n_found, :ts_search.FOUND_REACH]
        areas = {k: self._cone(apexes[k], rows[k][ts_search.FOUND_REACH], b, tan_repose)
                 for k in range(n_found)}
        # what the stable cones of this frame stand on, kept by every collapse (a cone's
        # cells are distinct, so one fancy assignment takes the maximum)
        stable = None
        for k in range(len(judged)):
            if k in unstable:
                continue
            if stable is None:
                stable = np.zeros(self.cells.n)
            cells, cone, _ = areas[k]
            stable[cells] = np.maximum(stable[cells], cone)
        masks = {}
        for k in unstable:
            masks[k] = np.zeros(self.cells.n, dtype=bool)
            masks[k][areas[k][0]] = True
        events = []
        surfaces = 0
        frames = self.frames_per_collapse(dt)
        for level in _levels([rows[k][2] for k in unstable], unstable,
                             ts_search.level_tolerance(phi)):
            if surfaces >= MAX_SURFACES_PER_FRAME:
                break                    # the budget ends between two levels
            for k in level:
                area = masks[k]
                cells, _, dist = areas[k]
                if busy is not None and busy[cells].any():
                    continue             # overlaps a collapse in progress: wait for it
                if any(masks[j][cells].any() for j in level if j != k):
                    continue             # overlaps an equal one: neither goes first (symmetry)
                surfaces += 1
                x, y, z, h_apex = rows[k][:ts_search.FOUND_REACH]
                ratio, v_gib = judged[k]
                if self.surface_shape == "gaussian":
                    delta = self.gaussian_surface((x, y), h_apex, ratio, v_gib)
                    cells = np.arange(self.cells.n)
                else:
                    delta = self.cone_surface(cells, dist, h, b, area, tan_repose, keep=stable)
                    if delta is None:
                        continue
                if (b is None or backed) and not self.lowers_energy(h, b, delta, cells):
                    continue             # it would lift material: no collapse here
                state.active.append(_ActiveCollapse(cells, delta / frames, frames, area))
                busy = area.copy() if busy is None else (busy | area)
                events.append(CollapseEvent(
                    x=x, y=y, apex_height=h_apex, radius=float(dist.max()), ratio=ratio,
                    volume=float(np.maximum(delta, 0.0).sum()) * self.container.cell_area,
                    steps=frames, model=self.name))
        return events
