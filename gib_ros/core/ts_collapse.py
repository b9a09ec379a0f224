"""§III The proposed collapse: whole cone-shaped areas reshaped by a transformation surface.

Per frame, on the potential phi = h + b (b = 0 on a level container, see
:mod:`gib_ros.core.gravity`):

1. **Candidates** (§III.C, eqs. 2 and 3): cells holding material whose phi is higher than
   the mean of their two x neighbours and higher than the mean of their two y neighbours.
   A wall is not a drop: a neighbour outside the container counts as the cell itself.
2. **Reduction** (§III.D): from the highest candidate down ("sequentially from the length
   vertex"), a candidate Q is dropped when it lies inside the cone of a kept candidate P:
   apex at P's top, slope at the angle of repose theta, ``phi_Q <= phi_P - |PQ| tan theta``.
   Candidates of P's height within reach of its cone (the corners of a flat top) join P,
   which moves to their centroid: a symmetric pile stays symmetric.
3. **Decision** (§III.E): the generatrix height ``gen = phi_P - r tan theta``; over the
   container's cells ``V_p = sum (gen - b)^+ dA`` and ``V_GIB = sum min(h, (gen - b)^+) dA``
   (eq. 5). Summing V_p on the same cells as V_GIB (not eq. 4, which has no pi and ignores
   the walls; paper notes) keeps R = V_GIB / V_p exactly 1 for a pile that is itself a cone
   at the angle of repose. The area (where gen > b) collapses when R < 1 -
   ``ratio_tolerance``; the small tolerance keeps collapses too small to see from running
   forever.
4. **TS** (§III.B, Figs. 7-9): TS = (surface after) - (surface before), of equal volume,
   centred at P and scaled to the collapse area. ``surface_shape`` chooses the after
   surface:

   * ``"cone"`` (default): the equal-volume cone at the angle of repose over the collapse
     area, resting on what lies at the area's edge; the before surface is the pile itself.
     **A departure from the paper, and why:** the paper fits both piles with Gaussians.
     A Gaussian of volume V that is stable (R = 1 needs its steepest slope,
     A e^(-1/2) / sigma, at most tan theta) stands only (e / 6)^(1/3) = 0.77 of the cone's
     height (3 V tan^2 theta / pi)^(1/3), and a taller one is not stable and collapses
     again; so a pile made of Gaussians settles too flat (we measured 0.35-0.5 of the
     cone's apex for a spike). The cone is the stable shape the R test itself accepts.
   * ``"gaussian"``: the paper's literal TS, a narrow before-Gaussian of height h_P minus a
     wide after-Gaussian of height h_P R^(1/3) (the equal-volume cone's), both of volume
     V_GIB (widths from ``V = 2 pi A sigma^2``). Kept for comparison.

   Either surface is sampled on the cells inside the container, so walls stay closed.
5. **Progress** (§III.B, Figs. 19, 20): the TS is applied in ``steps`` equal parts over as
   many frames (the material's ``collapse_steps``): the knob that makes a collapse fast or
   slow. While a collapse runs, no other collapse whose area overlaps it starts.

Every application keeps the volume exact and heights >= 0: the negative part of a frame's
TS is limited to the material present, the positive part scaled to what was taken.

Detection is skipped in a frame where no cell falls to an 8-neighbour more steeply than
``tan(theta) / OCTILE_FACTOR``: then every grid path from an apex falls at most
``r tan(theta)`` (an 8-neighbour path is at most 8.24% longer than the straight line), so no
cone is under-filled and every R is 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .container import AXIS_OFFSETS, DIAGONAL_OFFSETS
from .events import CollapseEvent

#: Longest 8-neighbour grid path over the straight distance (at 22.5 degrees).
OCTILE_FACTOR = math.cos(math.pi / 8) + (math.sqrt(2.0) - 1.0) * math.sin(math.pi / 8)

#: Heights below this (m) count as bare bottom.
MIN_HEIGHT = 1e-9

SURFACE_SHAPES = ("cone", "gaussian")

#: At most this many final candidates are judged (eq. 5) in one frame, highest first; the
#: rest are found again in the next frame. Bounds a frame's cost on a rough surface.
MAX_DECISIONS_PER_FRAME = 16


@dataclass
class _ActiveCollapse:
    delta: np.ndarray       # m per cell, the whole TS
    remaining: int          # frames still to apply
    steps: int
    area: np.ndarray        # bool, the collapse area


def apply_surface(h: np.ndarray, delta: np.ndarray, mask: np.ndarray) -> float:
    """Add ``delta`` (m) to ``h`` in place, volume exact and h >= 0; returns the height taken (m, summed)."""
    neg = np.minimum(delta, 0.0)
    np.maximum(neg, -h, out=neg)
    taken = -float(neg.sum())
    pos = np.maximum(delta, 0.0)
    pos[~mask] = 0.0
    given = float(pos.sum())
    if taken <= 0.0 or given <= 0.0:
        return 0.0
    h += neg
    pos *= taken / given
    h += pos
    np.maximum(h, 0.0, out=h)
    return taken


class TSCollapse:
    """The §III model bound to one container; keeps the collapses in progress."""

    model = "ts"

    def __init__(self, container, ratio_tolerance: float = 0.01, surface_shape: str = "cone"):
        if surface_shape not in SURFACE_SHAPES:
            raise ValueError(f"surface_shape must be one of {SURFACE_SHAPES}, got {surface_shape!r}")
        self.container = container
        self.ratio_tolerance = float(ratio_tolerance)
        self.surface_shape = surface_shape
        self.X, self.Y = container.grid_xy()
        self.active: list[_ActiveCollapse] = []
        ny, nx = container.shape
        self._pad = np.zeros((ny + 2, nx + 2))
        ins = container.neighbour_inside
        self._views = {o: (slice(1 + o[0], 1 + o[0] + ny), slice(1 + o[1], 1 + o[1] + nx))
                       for o in AXIS_OFFSETS + DIAGONAL_OFFSETS}
        self._outside = {o: ~ins[o] for o in AXIS_OFFSETS + DIAGONAL_OFFSETS}
        self._dist = {o: math.hypot(*o) for o in AXIS_OFFSETS + DIAGONAL_OFFSETS}

    def _b_slope(self, b) -> float:
        """|grad b| of the (planar) tilted bottom: tan(tilt)."""
        dx = self.container.resolution
        return math.hypot(float(b[0, 1] - b[0, 0]), float(b[1, 0] - b[0, 0])) / dx

    def reset(self):
        """Forget the collapses in progress."""
        self.active.clear()

    @property
    def busy(self) -> bool:
        """Whether a collapse is still being applied."""
        return bool(self.active)

    def _neighbours(self, phi: np.ndarray, offsets) -> list:
        """phi of each neighbour, the cell's own phi where the neighbour is outside (a wall)."""
        self._pad[1:-1, 1:-1] = phi
        out = []
        for o in offsets:
            nb = self._pad[self._views[o]].copy()
            outside = self._outside[o]
            nb[outside] = phi[outside]
            out.append(nb)
        return out

    # -- §III.C ---------------------------------------------------------------------
    def candidates(self, phi: np.ndarray, h: np.ndarray, neighbours=None) -> np.ndarray:
        """Boolean grid of vertex candidates, eqs. 2 and 3 (walls count as the cell itself)."""
        nb = neighbours if neighbours is not None else self._neighbours(phi, AXIS_OFFSETS)
        return ((phi > 0.5 * (nb[0] + nb[1])) & (phi > 0.5 * (nb[2] + nb[3]))
                & (h > MIN_HEIGHT) & self.container.mask)

    def steep_cells(self, phi: np.ndarray, h: np.ndarray, tan_repose: float, neighbours) -> np.ndarray:
        """Cells holding material that fall to an 8-neighbour more steeply than
        tan(theta) / OCTILE_FACTOR (see the module docstring: no cone is under-filled
        unless such a cell lies in its area)."""
        limit = self.container.resolution * tan_repose / OCTILE_FACTOR
        worst = np.zeros_like(phi)
        for o, nb in zip(AXIS_OFFSETS + DIAGONAL_OFFSETS, neighbours):
            np.maximum(worst, (phi - nb) / self._dist[o], out=worst)
        return (worst > limit) & (h > MIN_HEIGHT)

    def area_radius(self, h_apex, b_slope: float, tan_repose: float):
        """Bound (m) on the radius of a collapse area: where ``gen > b`` (inf if the bottom
        is steeper than the angle of repose)."""
        if b_slope >= tan_repose:
            return np.full_like(np.asarray(h_apex, dtype=float), np.inf)
        return np.asarray(h_apex, dtype=float) / (tan_repose - b_slope)

    def any_in_box(self, rows, cols, radius, cells) -> np.ndarray:
        """For each (row, col): does ``cells`` hold a True in the box of half-width
        ``radius`` (m) around it? One summed-area table, O(1) a query."""
        ny, nx = cells.shape
        table = np.zeros((ny + 1, nx + 1))
        table[1:, 1:] = np.cumsum(np.cumsum(cells, axis=0), axis=1)
        reach = np.minimum(np.ceil(radius / self.container.resolution), max(ny, nx)).astype(int) + 1
        i0, i1 = np.maximum(rows - reach, 0), np.minimum(rows + reach + 1, ny)
        j0, j1 = np.maximum(cols - reach, 0), np.minimum(cols + reach + 1, nx)
        return (table[i1, j1] - table[i0, j1] - table[i1, j0] + table[i0, j0]) > 0

    # -- §III.D ---------------------------------------------------------------------
    def reduce(self, phi: np.ndarray, h: np.ndarray, rows, cols, tan_repose: float):
        """Final vertex candidates (x, y, phi_apex, h_apex), highest first (§III.D).

        ``rows``, ``cols``: the candidates' cells. A generator: a frame that stops judging
        early (MAX_DECISIONS_PER_FRAME) does not pay for reducing the rest.
        """
        if len(rows) == 0:
            return
        z = phi[rows, cols]
        order = np.argsort(-z, kind="stable")
        rows, cols, zs = rows[order], cols[order], z[order]
        hs = h[rows, cols]
        xs, ys = self.container.x[cols], self.container.y[rows]
        alive = np.ones(zs.size, dtype=bool)
        tie = 1e-9 * max(1.0, float(np.max(np.abs(zs))))
        for k in range(zs.size):
            if not alive[k]:
                continue
            r = np.hypot(xs - xs[k], ys - ys[k])
            inside_cone = zs <= zs[k] - r * tan_repose + tie      # on the surface counts as inside
            group = alive & (np.abs(zs - zs[k]) <= tie) & (r * tan_repose <= hs[k])
            alive &= ~(inside_cone | group)
            n = int(np.count_nonzero(group))
            yield (float(xs[group].sum()) / n, float(ys[group].sum()) / n, float(zs[k]),
                   float(hs[group].sum()) / n)

    # -- §III.E -------------------------------------------------------------------------
    def decide(self, apex, h, b, tan_repose, window=(slice(None), slice(None))):
        """R, V_GIB (m, summed over cells), r (m) and the cone height above the bottom (m)
        for one apex, on the cells of ``window`` (a box holding its whole area), eq. 5."""
        x, y, z = apex[:3]
        rs, cs = window
        r = np.hypot(self.X[rs, cs] - x, self.Y[rs, cs] - y)
        cone = z - r * tan_repose
        if b is not None:
            cone -= b[rs, cs]
        np.maximum(cone, 0.0, out=cone)
        cone[~self.container.mask[rs, cs]] = 0.0
        v_p = float(cone.sum())
        v_gib = float(np.minimum(h[rs, cs], cone).sum())
        return (v_gib / v_p if v_p > 0.0 else 1.0), v_gib, r, cone

    def window(self, x, y, radius):
        """Row and column slices of the box of half-width ``radius`` (m) around (x, y)."""
        c = self.container
        dx = c.resolution
        if not math.isfinite(radius):
            return (slice(None), slice(None))
        i0 = max(0, int(math.floor((y - radius - c.origin[1]) / dx)))
        j0 = max(0, int(math.floor((x - radius - c.origin[0]) / dx)))
        i1 = min(c.ny, int(math.ceil((y + radius - c.origin[1]) / dx)) + 1)
        j1 = min(c.nx, int(math.ceil((x + radius - c.origin[0]) / dx)) + 1)
        return (slice(i0, i1), slice(j0, j1))

    # -- §III.B -------------------------------------------------------------------------
    def gaussian_surface(self, r, h_apex, ratio, v_gib):
        """The paper's literal TS: after-Gaussian minus before-Gaussian, both of volume V_GIB."""
        mask = self.container.mask
        volume = v_gib * self.container.cell_area
        r2 = r * r

        def gaussian(amplitude):
            sigma2 = volume / (2.0 * math.pi * amplitude)
            g = np.where(mask, np.exp(-r2 / (2.0 * sigma2)), 0.0)
            return g * (v_gib / float(g.sum()))

        return gaussian(h_apex * ratio ** (1.0 / 3.0)) - gaussian(h_apex)

    def cone_surface(self, r, h, b, area, tan_repose):
        """TS turning the collapse area into the equal-volume cone at the angle of repose.

        After = max(a - r tan(theta) - b, floor) on the area, floor = min(h, f0) with f0 the
        lowest height on the area's inner edge (a pile on a layer keeps the layer), and the
        apex a solved exactly (f(a) is piecewise linear: one sort) so that the area keeps
        its volume. None if no such apex exists.
        """
        edge = np.zeros_like(area)
        for o in AXIS_OFFSETS:
            self._pad[1:-1, 1:-1] = area
            edge |= (self._pad[self._views[o]] == 0.0) & ~self._outside[o]
        edge &= area
        hv = h[area]
        f0 = float(h[edge].min()) if edge.any() else float(hv.min())
        floor = np.minimum(hv, f0)
        c = r[area] * tan_repose
        if b is not None:
            c = c + b[area]
        # f(a) = sum max(a - c, floor); cells whose breakpoint k = c + floor lies below a
        # give a - c, the others their floor.
        k = c + floor
        order = np.argsort(k)
        ks, cs, fs = k[order], c[order], floor[order]
        m = np.arange(1, ks.size + 1)
        tail = np.append(np.cumsum(fs[::-1])[::-1], 0.0)
        a = (float(hv.sum()) + np.cumsum(cs) - tail[1:]) / m
        ok = (a >= ks) & (np.append(ks[1:], np.inf) >= a)
        if not ok.any():
            return None
        apex = float(a[np.argmax(ok)])
        delta = np.zeros_like(h)
        delta[area] = np.maximum(apex - c, floor) - hv
        return delta

    # -- one frame ---------------------------------------------------------------------
    def step(self, h: np.ndarray, b: np.ndarray | None, material) -> tuple:
        """One frame on ``h`` in place. Returns (moved volume m^3, [CollapseEvent])."""
        tan_repose = material.tan_repose
        phi = h if b is None else h + b
        events = []
        nb = self._neighbours(phi, AXIS_OFFSETS + DIAGONAL_OFFSETS)
        steep = self.steep_cells(phi, h, tan_repose, nb)
        if steep.any():
            busy = np.zeros(h.shape, dtype=bool)
            for c in self.active:
                busy |= c.area
            rows, cols = np.nonzero(self.candidates(phi, h, nb[:4]) & ~busy)
            b_slope = 0.0 if b is None else self._b_slope(b)
            radius = self.area_radius(h[rows, cols], b_slope, tan_repose)
            # no steep cell in reach: R = 1 for sure; a collapse in progress in reach: wait
            keep = self.any_in_box(rows, cols, radius, steep)
            if self.active:
                keep &= ~self.any_in_box(rows, cols, radius, busy)
            rows, cols = rows[keep], cols[keep]
            dx = self.container.resolution
            decisions = 0
            for apex in self.reduce(phi, h, rows, cols, tan_repose):
                if decisions >= MAX_DECISIONS_PER_FRAME:
                    break                    # the rest waits for the next frame
                x, y, z, h_apex = apex
                win = self.window(x, y, float(self.area_radius(h_apex, b_slope, tan_repose)) + dx)
                if busy[win].any():
                    continue                 # a collapse decided this frame is in reach
                decisions += 1
                ratio, v_gib, r_w, cone_w = self.decide(apex, h, b, tan_repose, win)
                if ratio >= 1.0 - self.ratio_tolerance or v_gib <= 0.0:
                    continue
                area = np.zeros(h.shape, dtype=bool)
                area[win] = cone_w > 0.0
                r = np.full(h.shape, np.inf)
                r[win] = r_w
                if self.surface_shape == "gaussian":
                    delta = self.gaussian_surface(np.hypot(self.X - x, self.Y - y), h_apex, ratio, v_gib)
                else:
                    delta = self.cone_surface(r, h, b, area, tan_repose)
                    if delta is None:
                        continue
                steps = material.collapse_steps
                self.active.append(_ActiveCollapse(delta, steps, steps, area))
                busy |= area
                events.append(CollapseEvent(
                    x=x, y=y, apex_height=h_apex, radius=float(r[area].max()), ratio=ratio,
                    volume=float(np.maximum(delta, 0.0).sum()) * self.container.cell_area,
                    steps=steps, model=self.model))
        if not self.active:
            return 0.0, events
        total = self.active[0].delta / self.active[0].steps
        for c in self.active[1:]:
            total += c.delta / c.steps
        for c in self.active:
            c.remaining -= 1
        self.active = [c for c in self.active if c.remaining > 0]
        moved = apply_surface(h, total, self.container.mask)
        return moved * self.container.cell_area, events
