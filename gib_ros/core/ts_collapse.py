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
downhill. In a tilted container the check is not made: the cone of repose around P is
symmetric in phi, so it also puts material on P's uphill side, slightly raising it at
times; refusing those would leave most collapses under tilt undone (we measured 95% of
them refused). A known limit of the cone reading under tilt.

Detection is skipped in a frame where no cell falls to an 8-neighbour more steeply than
``tan(theta) / OCTILE_FACTOR``: then every grid path from an apex falls at most
``r tan(theta)`` (an 8-neighbour path is at most 8.24% longer than the straight line), so no
cone is under-filled and every R is 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .collapse import CollapseOutput, Option
from .events import CollapseEvent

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


@dataclass(frozen=True)
class _ActiveCollapse:
    per_frame: np.ndarray   # m per cell, the part of the TS one frame applies (cell vector)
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
    """Add ``delta`` (m) to the cell vector ``h`` in place, volume exact and h >= 0;
    returns the height taken (m, summed over cells)."""
    neg = np.minimum(delta, 0.0)
    np.maximum(neg, -h, out=neg)
    taken = -float(neg.sum())
    pos = np.maximum(delta, 0.0)
    given = float(pos.sum())
    if taken <= 0.0 or given <= 0.0:
        return 0.0
    h += neg
    pos *= taken / given
    h += pos
    np.maximum(h, 0.0, out=h)
    return taken


def level_tolerance(z) -> float:
    """Heights (m) closer than this count as one level (round-off of the potential)."""
    return 1e-9 * max(1.0, float(np.max(np.abs(z)))) if len(z) else 1e-9


def budget_cut(zs: np.ndarray, budget: int, tie: float) -> int:
    """How many of the candidates ``zs`` (sorted high to low) a frame takes when it takes
    about ``budget``: never part of a level (equal candidates are all taken or all left,
    so a symmetric scene stays symmetric), at most MAX_REDUCED_CANDIDATES (then the cut
    falls at the last level boundary before it, or none is taken: the avalanche has them)."""
    if zs.size <= budget:
        return int(zs.size)
    whole = int(np.count_nonzero(zs >= zs[budget - 1] - tie))     # the budget's last level
    if whole <= MAX_REDUCED_CANDIDATES:
        return whole
    steps = np.flatnonzero(zs[:-1] - zs[1:] > tie) + 1             # level boundaries
    steps = steps[steps <= MAX_REDUCED_CANDIDATES]
    return int(steps[-1]) if steps.size else 0


def _levels(z, items, tie) -> list:
    """``items`` (in the order of ``z``, high to low) split into runs of equal level."""
    runs = []
    for zi, item in zip(z, items):
        if runs and runs[-1][0] - zi <= tie:
            runs[-1][1].append(item)
        else:
            runs.append((zi, [item]))
    return [r for _, r in runs]


def _component(adjacent: np.ndarray, k: int) -> np.ndarray:
    """Bool mask of the connected component of node ``k`` in the (small, symmetric)
    adjacency matrix ``adjacent``."""
    group = np.zeros(adjacent.shape[0], dtype=bool)
    group[k] = True
    while True:
        grown = group | adjacent[group].any(axis=0)
        if np.array_equal(grown, group):
            return group
        group = grown


class TSCollapse:
    """The §III model bound to one container.

    Works on cell vectors (the container's inside cells, see
    :class:`gib_ros.core.container.CellVectors`): ``h`` and ``b`` are 1-D arrays. The
    collapses in progress live in a :class:`TSState` (the simulation state), not here.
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
        self.cells = container.cells
        self.steps = int(options.get("steps", 1 if material is None else steps_for(material)))
        self.pace = options.get("pace", "seconds")
        self.surface_shape = options.get("surface", "cone")
        if self.surface_shape not in SURFACE_SHAPES:
            raise ValueError(f"surface must be one of {SURFACE_SHAPES}, "
                             f"got {self.surface_shape!r}")
        self.ratio_tolerance = float(options.get("ratio_tolerance", 0.01))
        self._inv_dist = (1.0 / self.cells.distance)[:, None]
        self._rim_mask = np.zeros(self.cells.n, dtype=bool)
        self._rim_mask[self.cells.rim] = True

    def new_state(self) -> TSState:
        """No collapse in progress."""
        return TSState()

    # -- §III.C ---------------------------------------------------------------------
    def candidates(self, phi: np.ndarray, h: np.ndarray, nb=None) -> np.ndarray:
        """Boolean cell vector of vertex candidates, eqs. 2 and 3 (a wall reads as the cell
        itself)."""
        if nb is None:
            nb = phi[self.cells.stencil[:4]]
        cand = ((phi > 0.5 * (nb[0] + nb[1])) & (phi > 0.5 * (nb[2] + nb[3]))
                & (h > MIN_APEX_HEIGHT))
        rim = self.cells.rim
        cand[rim] &= h[rim] < self.container.wall_height * (1.0 - 1e-9)
        return cand

    def steep_cells(self, phi: np.ndarray, h: np.ndarray, tan_repose: float, nb) -> np.ndarray:
        """Cells holding material that fall to an 8-neighbour more steeply than
        tan(theta) / OCTILE_FACTOR: no cone is under-filled unless one lies in its area."""
        limit = self.container.resolution * tan_repose / OCTILE_FACTOR
        worst = ((phi - nb) * self._inv_dist).max(axis=0)
        return (worst > limit) & (h > MIN_HEIGHT)

    @staticmethod
    def area_radius(h_apex, b_slope: float, tan_repose: float):
        """Bound (m) on the radius of a collapse area, where ``gen > b``: h_P / (tan theta -
        |grad b|), inf if the bottom is as steep as the angle of repose."""
        if b_slope >= tan_repose:
            return np.full_like(np.asarray(h_apex, dtype=float), np.inf)
        return np.asarray(h_apex, dtype=float) / (tan_repose - b_slope)

    # -- §III.D ---------------------------------------------------------------------
    def reduce(self, phi: np.ndarray, h: np.ndarray, idx, tan_repose: float, limit=None) -> list:
        """Final vertex candidates [(x, y, phi_apex, h_apex)], highest first (§III.D).

        ``idx``: the candidates' cells; ``limit``: stop after this many (a frame judges at
        most MAX_DECISIONS_PER_FRAME). Greedy in the paper's order: each kept candidate
        drops those inside its cone; a dropped one drops nothing itself.
        """
        if len(idx) == 0:
            return []
        z = phi[idx]
        order = np.argsort(-z, kind="stable")
        idx, zs = idx[order], z[order]
        hs = h[idx]
        xs, ys = self.cells.x[idx], self.cells.y[idx]
        tie = level_tolerance(zs)
        m = budget_cut(zs, MAX_REDUCED_PER_FRAME, tie)   # the rest waits a frame
        idx, zs, hs, xs, ys = idx[:m], zs[:m], hs[:m], xs[:m], ys[:m]
        # the cone tests between all pairs, one small matrix (k <= MAX_REDUCED_CANDIDATES)
        slope = np.hypot(xs[:, None] - xs[None, :], ys[:, None] - ys[None, :]) * tan_repose
        level = np.abs(zs[:, None] - zs[None, :]) <= tie
        joins = level & (slope <= hs[:, None])          # a level candidate within reach
        covered = (zs[None, :] <= zs[:, None] - slope + tie) | joins
        alive = np.ones(zs.size, dtype=bool)
        kept = []
        k = 0
        while True:
            k += int(alive[k:].argmax())                # the highest candidate still alive
            if not alive[k]:
                break
            if limit is not None and len(kept) >= limit and zs[k] < kept[-1][2] - tie:
                break                                   # the budget ends between two levels
            group = _component(joins & alive[None, :] & alive[:, None], k)
            for j in np.flatnonzero(group):
                alive &= ~covered[j]
            alive &= ~group
            n = int(np.count_nonzero(group))
            kept.append((float(xs[group].sum()) / n, float(ys[group].sum()) / n, float(zs[k]),
                         float(hs[group].sum()) / n))
        return kept

    # -- §III.E -------------------------------------------------------------------------
    def decide(self, apex, h, b, tan_repose):
        """(R, V_GIB in m summed over cells, r in m, cone height above the bottom in m) for
        one apex, eq. 5: one row of :meth:`decide_many`."""
        ratio, v_gib, r, cone = self.decide_many([apex], h, b, tan_repose)
        return float(ratio[0]), float(v_gib[0]), r[0], cone[0]

    def decide_many(self, apexes, h, b, tan_repose):
        """Eq. 5 for several apexes at once: arrays R (k), V_GIB (k, m summed over cells),
        r (k x n, m) and the cone height above the bottom (k x n, m), cut at the wall height
        on the rim cells."""
        ax = np.array([a[0] for a in apexes])[:, None]
        ay = np.array([a[1] for a in apexes])[:, None]
        az = np.array([a[2] for a in apexes])[:, None]
        r = np.hypot(self.cells.x[None, :] - ax, self.cells.y[None, :] - ay)
        cone = az - r * tan_repose
        if b is not None:
            cone -= b[None, :]
        np.maximum(cone, 0.0, out=cone)
        rim = self.cells.rim
        cone[:, rim] = np.minimum(cone[:, rim], self.container.wall_height)
        v_p = cone.sum(axis=1)
        v_gib = np.minimum(h[None, :], cone).sum(axis=1)
        ratio = np.where(v_p > 0.0, v_gib / np.where(v_p > 0.0, v_p, 1.0), 1.0)
        return ratio, v_gib, r, cone

    # -- §III.B -------------------------------------------------------------------------
    def gaussian_surface(self, r, h_apex, ratio, v_gib):
        """The paper's literal TS: after-Gaussian minus before-Gaussian, both of volume V_GIB."""
        volume = v_gib * self.container.cell_area
        r2 = r * r

        def gaussian(amplitude):
            sigma2 = volume / (2.0 * math.pi * amplitude)
            g = np.exp(-r2 / (2.0 * sigma2))
            return g * (v_gib / float(g.sum()))

        return gaussian(h_apex * ratio ** (1.0 / 3.0)) - gaussian(h_apex)

    def cone_surface(self, r, h, b, area, tan_repose, keep=None):
        """TS turning the collapse area into the equal-volume cone at the angle of repose.

        After = clip(a - r tan(theta) - b, floor, cap) on the area: floor = min(h, f0) with
        f0 the lowest height on the area's inner edge (a pile on a layer keeps the layer),
        raised to min(h, keep) where ``keep`` is the union of the cones of the candidates
        judged stable in this frame (a collapse does not undermine a stable neighbour, or
        the two would undo each other in turn);
        cap = the wall height on the rim cells (a collapse does not throw material over the
        wall while there is room below it) and no cap elsewhere. The apex a is solved so
        that the area keeps its volume, exactly (:meth:`_apex`). If the capped area cannot
        hold its volume the cap is dropped (and the excess later spills).
        None if no apex exists.
        """
        cells = self.cells
        edge = area & ~area[cells.stencil[:4]].all(axis=0)
        hv = h[area]
        total = float(hv.sum())
        f0 = float(h[edge].min()) if edge.any() else float(hv.min())
        floor = np.minimum(hv, f0)
        if keep is not None:                 # what the stable cones next to it stand on
            floor = np.maximum(floor, np.minimum(hv, keep[area]))
        c = r[area] * tan_repose
        if b is not None:
            c = c + b[area]
        rim = self._rim_mask[area]
        cap = np.where(rim, self.container.wall_height, np.inf)
        floor = np.minimum(floor, cap)
        apex = self._apex(c, floor, cap, total)
        if apex is None:                      # the rim cannot hold it: no cap (it spills later)
            cap = np.full_like(c, np.inf)
            apex = self._apex(c, floor, cap, total)
            if apex is None:
                return None
        after = np.clip(apex - c, floor, cap)
        delta = np.zeros_like(h)
        delta[area] = after - hv
        return delta

    @staticmethod
    def _apex(c, floor, cap, total):
        """Apex a with sum(clip(a - c, floor, cap)) = total, exactly, or None.

        f(a) is piecewise linear and non-decreasing: a cell adds slope 1 between its
        breakpoints c + floor and c + cap. One sort of the breakpoints, then the segment
        that reaches ``total`` is interpolated.
        """
        start = c + floor
        end = c + cap
        finite = np.isfinite(end)
        points = np.concatenate([start, end[finite]])
        change = np.concatenate([np.ones(start.size), -np.ones(int(finite.sum()))])
        order = np.argsort(points, kind="stable")
        points, change = points[order], change[order]
        slope = np.cumsum(change)                  # slope of f just after each point
        f = float(floor.sum()) + np.concatenate([[0.0], np.cumsum(slope[:-1] * np.diff(points))])
        reach = np.flatnonzero(f >= total - 1e-15 * max(abs(total), 1.0))
        if reach.size:
            i = int(reach[0])
            if i == 0:
                return float(points[0])
            i -= 1                                 # total lies on the segment after point i
            return (float(points[i] + (total - f[i]) / slope[i]) if slope[i] > 0
                    else float(points[i + 1]))
        if slope[-1] <= 0:
            return None                            # capped out: the area cannot hold it
        return float(points[-1] + (total - f[-1]) / slope[-1])

    @staticmethod
    def lowers_energy(h, b, delta) -> bool:
        """Whether applying ``delta`` in equal parts lowers the potential energy at every part.

        E(t) = sum((h + t delta + b)^2 - b^2) rho g dA / 2 is convex in t, so it falls all
        along t in [0, 1] exactly when its slope at t = 1, sum(delta (h + delta + b)), is
        <= 0. A TS that fails this would carry material uphill (the cone of a pile's
        volume built over a hollow in a layer, say) and is not applied.
        """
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
                                       blocked)
        if not state.active:
            return CollapseOutput(events=events)
        if b is None:
            # on a level container no frame may raise the potential energy, whatever was
            # started while it was tilted: a collapse whose next part would is dropped
            state.active = [c for c in state.active
                            if float(np.dot(c.per_frame, 2.0 * h + c.per_frame)) <= 0.0]
            if not state.active:
                return CollapseOutput(events=events)
        total = state.active[0].per_frame.copy()
        for c in state.active[1:]:
            total += c.per_frame
        state.active = [replace(c, remaining=c.remaining - 1) for c in state.active
                        if c.remaining > 1]
        if blocked is not None:
            total[blocked] = 0.0              # one started before the tool came: not there
        moved = apply_surface(h, total) * self.container.cell_area
        return CollapseOutput(moved=moved, events=events, busy_area=state.busy_area())

    def frames_per_collapse(self, dt: float) -> int:
        """Frames a collapse started now takes (§III.B): ``steps``, or with pace "seconds"
        the whole frames of ``dt`` s closest to steps / REFERENCE_RATE_HZ seconds (>= 1)."""
        if self.pace == "frames":
            return self.steps
        return max(1, int(round(self.steps / (REFERENCE_RATE_HZ * dt))))

    def _start_collapses(self, h, phi, b, b_slope, tan_repose, dt, state,
                         blocked=None) -> list:
        """§III.C-E in one frame: find, reduce and judge the candidates; every unstable area
        that does not overlap a collapse in progress (or the tool's cells, ``blocked``)
        gets its TS (§III.B) added to ``state``. Returns the events of the collapses
        started."""
        nb = phi[self.cells.stencil]
        steep = self.steep_cells(phi, h, tan_repose, nb)
        if not steep.any():
            return []
        cand = self.candidates(phi, h, nb)
        busy = state.busy_area()
        if blocked is not None:               # the tool's cells act as a collapse in progress
            busy = blocked.copy() if busy is None else (busy | blocked)
        if busy is not None:
            cand &= ~busy
        idx = np.nonzero(cand)[0]
        # prune only when there are more candidates than a frame judges: judging a few
        # costs less than pruning them, and the judgement is exact
        if idx.size > MAX_DECISIONS_PER_FRAME:
            reach = self.area_radius(h[idx], b_slope, tan_repose)
            keep = self._within(idx, reach + self.container.resolution, steep)
            idx, reach = idx[keep], reach[keep]
            if idx.size > MAX_DECISIONS_PER_FRAME and busy is not None:
                idx = idx[~self._within(idx, reach, busy)]
        apexes = self.reduce(phi, h, idx, tan_repose, limit=MAX_DECISIONS_PER_FRAME)
        if not apexes:
            return []
        ratios, v_gibs, rs, cones = self.decide_many(apexes, h, b, tan_repose)
        unstable = (ratios < 1.0 - self.ratio_tolerance) & (v_gibs > 0.0)
        # what the stable cones of this frame stand on, kept by every collapse
        stable = cones[~unstable].max(axis=0) if (~unstable).any() else None
        events = []
        surfaces = 0
        frames = self.frames_per_collapse(dt)
        for level in _levels([apexes[k][2] for k in np.flatnonzero(unstable)],
                             np.flatnonzero(unstable), level_tolerance(phi)):
            if surfaces >= MAX_SURFACES_PER_FRAME:
                break                    # the budget ends between two levels
            areas = {k: cones[k] > 0.0 for k in level}
            for k in level:
                area = areas[k]
                if busy is not None and (area & busy).any():
                    continue             # overlaps a collapse in progress: wait for it
                if any((area & areas[j]).any() for j in level if j != k):
                    continue             # overlaps an equal one: neither goes first (symmetry)
                surfaces += 1
                x, y, z, h_apex = apexes[k]
                ratio, v_gib, r = float(ratios[k]), float(v_gibs[k]), rs[k]
                if self.surface_shape == "gaussian":
                    delta = self.gaussian_surface(r, h_apex, ratio, v_gib)
                else:
                    delta = self.cone_surface(r, h, b, area, tan_repose, keep=stable)
                    if delta is None:
                        continue
                if b is None and not self.lowers_energy(h, b, delta):
                    continue             # it would lift material: no collapse here
                state.active.append(_ActiveCollapse(delta / frames, frames, area))
                busy = area.copy() if busy is None else (busy | area)
                events.append(CollapseEvent(
                    x=x, y=y, apex_height=h_apex, radius=float(r[area].max()), ratio=ratio,
                    volume=float(np.maximum(delta, 0.0).sum()) * self.container.cell_area,
                    steps=frames, model=self.name))
        return events

    def _within(self, idx, radius, cells_mask):
        """For candidates ``idx``: does ``cells_mask`` hold a cell within ``radius`` (m) of
        them? Exact discs when the pairs are few, else the enclosing squares from one
        summed-area table, O(1) a candidate.

        Used twice: a candidate with no steep cell within its area's radius bound has R = 1
        (module docstring); one with a collapse in progress within it waits (the square
        holds the disc, so this errs on the side of waiting)."""
        cells = self.cells
        c = self.container
        marked = np.flatnonzero(cells_mask)
        if idx.size * marked.size <= 20_000:          # few pairs: exact discs, cheaper
            d2 = ((cells.x[idx, None] - cells.x[marked]) ** 2
                  + (cells.y[idx, None] - cells.y[marked]) ** 2)
            return (d2 <= (radius * radius)[:, None]).any(axis=1)
        grid = np.zeros((c.ny + 1, c.nx + 1))
        grid[cells.rows + 1, cells.cols + 1] = cells_mask
        table = grid.cumsum(axis=0).cumsum(axis=1)
        reach = np.minimum(np.ceil(radius / c.resolution), max(c.ny, c.nx)).astype(np.intp)
        r, k = cells.rows[idx], cells.cols[idx]
        i0, i1 = np.maximum(r - reach, 0), np.minimum(r + reach + 1, c.ny)
        j0, j1 = np.maximum(k - reach, 0), np.minimum(k + reach + 1, c.nx)
        return (table[i1, j1] - table[i0, j1] - table[i1, j0] + table[i0, j0]) > 0
