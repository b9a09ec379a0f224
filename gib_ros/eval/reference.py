"""The reference solver: a slow but trusted settled shape for the angle-of-repose physics.

Family: slope-flow avalanche (Kim, Pavlov, Johnson 2019, arXiv:1908.02745) and thermal
erosion (Musgrave, Kolb, Mace 1989); see the shared paper notes, "Other height-field methods".
Neither of the two models of the paper (the conventional collapse, §II.C, and the TS collapse,
§III) is used here; this is the yardstick they are measured against.

The relaxation, per iteration (all at once, a Jacobi update, so there is no scan-order bias):

* The potential is z = h + b, b the bottom elevation (0 on a level container; a plane on a
  tilted one, notes §II.B), heights in metres.
* Every pair of cells (i, j) inside the mask that are neighbours in the stencil exchanges
  material. The stencil is 8 neighbours (axis at dx, diagonals at dx*sqrt(2)) or 16 (adds the
  knight moves at dx*sqrt(5)); each pair's threshold is T_ij = d_ij * tan(theta), so the slope
  is distance-correct. 8 neighbours make octagonal piles (an apothem-to-vertex ratio of 1.082),
  16 make 16-gons (1.028): the 16 stencil is the more isotropic and is the default.
* The pair's excess e = |z_i - z_j| - T_ij (if positive) gives a flux q = rate * e / (2 N)
  (heights in metres, N = number of stencil directions, rate in (0, 2), default 1.9) from
  the higher to the lower cell. A flux limiter scales all outflows of a cell by
  min(1, h / outflow), so no cell gives more than it holds: no negative heights. Since
  N q < e <= z_i - z_j, the potential energy sum(z^2) / 2 falls strictly at every iteration
  in which anything moves (Cauchy-Schwarz on the simultaneous update: the change is at most
  the sum over pairs of q (N q - (z_i - z_j)) < 0), so it cannot oscillate.
* Walls are closed: a pair exchanges only if both cells are inside the mask; cells outside hold
  nothing. Every pair adds to one cell exactly what it takes from the other, so volume is
  conserved to rounding.
* Optional bottom friction (notes §II.B): where a cell holds material and the bottom drops to
  a neighbour by more than d_ij * tan(friction angle), that pair's threshold becomes 0 in the
  downhill direction (the material slides over the oiled bottom until it is supported by
  material as high as itself). Without it (the default) only the angle of repose acts.

Compiled: the iteration is one numba kernel (:func:`_relax_window`, with
:func:`gib_ros.core.compiled.njit`, cached on disk) that :func:`relax_step` runs once and
:func:`settle` runs in a compiled loop until convergence. It shares no code with the core's
avalanche stage (:mod:`gib_ros.core.avalanche`): only the numba options.

Interfaces take degrees; radians inside. Arrays are (ny, nx), row 0 the smallest y.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from ..core.compiled import njit

__all__ = ["Grid", "relax_step", "settle", "rim_of", "cone_heights",
           "cone_apex_height", "resample", "bottom_from_gravity", "cell_centres",
           "stencil_offsets"]

_AXIS_DIAG = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))
_KNIGHT = ((1, 2, math.sqrt(5.0)), (2, 1, math.sqrt(5.0)),
           (1, -2, math.sqrt(5.0)), (2, -1, math.sqrt(5.0)))
_PAD = 2


@dataclass(frozen=True)
class Grid:
    """A grid the way Container describes one (duck-type compatible with Container).

    mask: bool (ny, nx), True inside the container. resolution: cell size dx in metres.
    origin: (x, y) in metres of the centre of cell [0, 0].
    """
    mask: np.ndarray
    resolution: float
    origin: tuple

    @classmethod
    def of(cls, g) -> "Grid":
        """A Grid from anything with .mask, .resolution, .origin (e.g. a core Container)."""
        return cls(np.asarray(g.mask, dtype=bool), float(g.resolution),
                   (float(g.origin[0]), float(g.origin[1])))


def stencil_offsets(stencil: int = 16):
    """Half of the neighbour offsets (each pair once): (row offset, col offset, distance / dx).

    8: axis and diagonal neighbours; 16: those plus the knight moves (1, 2) and (2, 1).
    """
    if stencil == 8:
        return _AXIS_DIAG
    if stencil == 16:
        return _AXIS_DIAG + _KNIGHT
    raise ValueError(f"stencil must be 8 or 16, not {stencil!r}")


def cell_centres(grid):
    """1-D arrays (x of each column, y of each row) of cell centres in metres."""
    ny, nx = np.shape(grid.mask)
    x = grid.origin[0] + grid.resolution * np.arange(nx)
    y = grid.origin[1] + grid.resolution * np.arange(ny)
    return x, y


def bottom_from_gravity(grid, gravity) -> np.ndarray:
    """Bottom elevation b (m) of a container tilted under `gravity` (container frame).

    With the gravity vector g = (gx, gy, gz), gz < 0, a point (x, y, h) of the container frame
    lies at a true height proportional to h + b with b = (gx x + gy y) / gz, so slopes of h + b
    against x and y are the true slopes to first order in h (notes §II.B: gravity acts on
    h + b). b is defined on the whole grid (m).
    """
    gx, gy, gz = (float(c) for c in gravity)
    if not gz < 0.0:
        raise ValueError("gravity must point into the bottom (gz < 0) for a bottom elevation")
    x, y = cell_centres(grid)
    return (gx * x[None, :] + gy * y[:, None]) / gz


def _offsets_array(stencil):
    """The stencil's half offsets as a (k, 3) float array (row, col, distance / dx)."""
    return np.array(stencil_offsets(stencil), dtype=float)


@njit
def _relax_window(h, mask, b, use_b, use_friction, offs, dx, tan_t, tan_f, rate,
                  r0, r1, c0, c1, flux, outflow, delta):
    """One Jacobi iteration on the window rows r0:r1, cols c0:c1 of ``h`` (read only; the
    window is the whole grid to this iteration, nothing outside it takes part): the change of
    every window cell into ``delta`` (m); ``flux`` (k, ny, nx) and ``outflow`` are scratch.

    Per stencil offset o and pair (i, i + o) inside the mask, the signed flux (> 0 from i to
    i + o) from the excess over the thresholds (module docstring: d tan(theta), 0 downhill
    where bottom friction lets the material slide), q = rate * e / (2 N); then the outflow
    of every cell, and every flux scaled by the flux limiter min(1, h / outflow) of its
    donor and added to both cells. All fluxes come from the same h (Jacobi)."""
    n_off = offs.shape[0]
    coef = rate / (2.0 * (2 * n_off))                # N = 2 n_off stencil directions
    for i in range(r0, r1):
        for j in range(c0, c1):
            outflow[i, j] = 0.0
            delta[i, j] = 0.0
    for k in range(n_off):
        oy, ox, dist = int(offs[k, 0]), int(offs[k, 1]), offs[k, 2]
        thr = dist * dx * tan_t
        slide = dist * dx * tan_f
        j_lo, j_hi = max(c0, c0 - ox), min(c1, c1 - ox)
        for i in range(r0, r1):
            i2 = i + oy
            for j in range(c0, c1):
                flux[k, i, j] = 0.0
            if i2 >= r1:
                continue
            for j in range(j_lo, j_hi):
                j2 = j + ox
                if not (mask[i, j] and mask[i2, j2]):
                    continue
                diff = h[i, j] - h[i2, j2]           # > 0: i is the higher
                if use_b:
                    diff += b[i, j] - b[i2, j2]
                t_down = thr                         # threshold i -> i + o
                t_up = thr                           # and back
                if use_friction:
                    drop = b[i, j] - b[i2, j2]
                    if h[i, j] > 0.0 and drop > slide:
                        t_down = 0.0
                    if h[i2, j2] > 0.0 and -drop > slide:
                        t_up = 0.0
                f = 0.0
                if diff > t_down:
                    f = (diff - t_down) * coef
                    outflow[i, j] += f
                elif -diff > t_up:
                    f = -(-diff - t_up) * coef
                    outflow[i2, j2] -= f
                flux[k, i, j] = f
    for k in range(n_off):
        oy, ox = int(offs[k, 0]), int(offs[k, 1])
        j_lo, j_hi = max(c0, c0 - ox), min(c1, c1 - ox)
        for i in range(r0, min(r1, r1 - oy)):
            i2 = i + oy
            for j in range(j_lo, j_hi):
                f = flux[k, i, j]
                if f == 0.0:
                    continue
                j2 = j + ox
                if f > 0.0:
                    o, hd = outflow[i, j], h[i, j]
                else:
                    o, hd = outflow[i2, j2], h[i2, j2]
                q = f * (hd / o) if o > hd else f
                delta[i, j] -= q
                delta[i2, j2] += q


@njit
def _apply(cur, mask, delta, r0, r1, c0, c1, rim, use_rim, wall_height):
    """cur += delta on the window, clamped to >= 0 (only rounding goes below), 0 outside the
    mask, and (use_rim) at most wall_height on the rim cells. Returns (max |delta| (m),
    sum |change| (m))."""
    biggest = 0.0
    moved = 0.0
    for i in range(r0, r1):
        for j in range(c0, c1):
            d = delta[i, j]
            biggest = max(biggest, abs(d))
            old = cur[i, j]
            new = max(old + d, 0.0) if mask[i, j] else 0.0
            if use_rim and rim[i, j] and new > wall_height:
                new = wall_height
            moved += abs(new - old)
            cur[i, j] = new
    return biggest, moved


@njit
def _settle(cur, mask, b, use_b, use_friction, offs, dx, tan_t, tan_f, rate, rim, use_rim,
            wall_height, tol_total, max_iter):
    """Iterate on ``cur`` in place until an iteration moves at most tol_total (m) or after
    max_iter iterations; returns (iterations, converged). Only cells within 2 of a wet cell
    can change (the farthest stencil pair is 2 cells away and dry cells give nothing), so
    each iteration runs on that window of the wet cells' bounding box: exact."""
    ny, nx = cur.shape
    flux = np.zeros((offs.shape[0], ny, nx))
    outflow = np.zeros((ny, nx))
    delta = np.zeros((ny, nx))
    for it in range(1, max_iter + 1):
        r_lo, r_hi, c_lo, c_hi = ny, -1, nx, -1
        for i in range(ny):
            for j in range(nx):
                if cur[i, j] != 0.0:
                    r_lo, r_hi = min(r_lo, i), max(r_hi, i)
                    c_lo, c_hi = min(c_lo, j), max(c_hi, j)
        if r_hi < 0:
            return it, True
        r0, r1 = max(r_lo - _PAD, 0), min(r_hi + _PAD + 1, ny)
        c0, c1 = max(c_lo - _PAD, 0), min(c_hi + _PAD + 1, nx)
        _relax_window(cur, mask, b, use_b, use_friction, offs, dx, tan_t, tan_f, rate,
                      r0, r1, c0, c1, flux, outflow, delta)
        _, moved = _apply(cur, mask, delta, r0, r1, c0, c1, rim, use_rim, wall_height)
        if moved <= tol_total:                 # <=: a step that moves nothing has converged,
            return it, True                    # even where tol * total underflows to 0
    return max_iter, False


def _kernel_args(h, mask, b, stencil, friction_angle_deg, angle_deg, rate):
    """The arrays and flags the kernels take (checks rate and the stencil)."""
    if not 0.0 < rate < 2.0:
        raise ValueError("rate must lie in (0, 2)")
    offs = _offsets_array(stencil)
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    use_b = b is not None
    b = np.ascontiguousarray(b, dtype=float) if use_b else np.zeros((1, 1))
    use_friction = use_b and friction_angle_deg is not None
    tan_f = math.tan(math.radians(friction_angle_deg)) if use_friction else 0.0
    tan_t = math.tan(math.radians(angle_deg))
    return mask, b, use_b, use_friction, offs, tan_t, tan_f, float(rate)


def relax_step(h, mask, dx, angle_deg, b=None, stencil=16, friction_angle_deg=None,
               rate=1.9):
    """One Jacobi iteration of the slope-flow relaxation (module docstring).

    h: heights (m), (ny, nx), >= 0, 0 outside mask. mask: bool. dx: cell size (m).
    angle_deg: angle of repose (deg). b: bottom elevation (m) or None for a level bottom.
    friction_angle_deg: bottom friction angle (deg) or None (no sliding over the bottom).
    rate: flux q = rate * e / (2 N); any rate in (0, 2) keeps the potential energy falling
    (the bound in the module docstring needs N q < z_i - z_j, and e <= z_i - z_j).
    Returns (new heights, max |change| in m). h is not modified.
    """
    mask, b, use_b, use_friction, offs, tan_t, tan_f, rate = _kernel_args(
        h, mask, b, stencil, friction_angle_deg, angle_deg, rate)
    cur = np.array(h, dtype=float)
    ny, nx = cur.shape
    flux, outflow, delta = np.zeros((offs.shape[0], ny, nx)), np.zeros((ny, nx)), np.zeros(
        (ny, nx))
    _relax_window(cur, mask, b, use_b, use_friction, offs, float(dx), tan_t, tan_f, rate,
                  0, ny, 0, nx, flux, outflow, delta)
    biggest, _ = _apply(cur, mask, delta, 0, ny, 0, nx, mask, False, 0.0)
    return cur, float(biggest)


def rim_of(mask) -> np.ndarray:
    """Inside cells with an axis neighbour outside the mask (or off the grid): where material
    above the wall pours out (the same rule as the core's Container.rim)."""
    m = np.pad(np.asarray(mask, dtype=bool), 1, constant_values=False)
    inner = m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
    return m[1:-1, 1:-1] & ~inner


def settle(h, mask, dx, angle_deg, b=None, tol=1e-7, max_iter=100_000, stencil=16,
           friction_angle_deg=None, rate=1.9, wall_height=None):
    """Relax to convergence. Stops when one iteration moves less than tol of the volume
    (sum |change| / sum h, dimensionless) or after max_iter iterations.

    wall_height (m) or None: with a finite wall, after every iteration material above
    wall_height at the rim cells (rim_of) pours out (notes §II.B: spilled, not lost; the
    spilled volume is (sum h_in - sum h_out) dx^2). None: walls of unlimited height.
    The tail of the relaxation decays geometrically (on a 0.004 m skillet grid the remaining
    L1 distance to the end state is about 700 times the last iteration's change), so the
    default tol = 1e-7 leaves the shape within about 1e-4 of volume (L1) of its limit.
    Returns (settled heights (m), iterations run, converged: bool).
    """
    mask, b, use_b, use_friction, offs, tan_t, tan_f, rate = _kernel_args(
        h, mask, b, stencil, friction_angle_deg, angle_deg, rate)
    cur = np.where(mask, np.asarray(h, dtype=float), 0.0)
    total = float(cur.sum())
    if total == 0.0:
        return cur, 0, True
    use_rim = wall_height is not None
    rim = rim_of(mask) if use_rim else mask
    it, ok = _settle(cur, mask, b, use_b, use_friction, offs, float(dx), tan_t, tan_f, rate,
                     rim, use_rim, float(wall_height) if use_rim else 0.0, tol * total,
                     int(max_iter))
    return cur, int(it), bool(ok)


def _xy(x, y, shape):
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.ndim == 1 and y.ndim == 1:
        x, y = np.meshgrid(x, y)
    return np.broadcast_to(x, shape), np.broadcast_to(y, shape)


def cone_heights(mask, x, y, centre, volume, angle):
    """The analytic settled cone, discretised: h = max(H - r tan(angle), 0) inside mask, with
    r the distance (m) of each cell centre from centre (x, y in m) and the apex H (m) chosen
    so that the discrete volume sum(h) * dx^2 equals volume (m^3) exactly (to 1e-12).

    x, y: cell-centre coordinates (m), 1-D (nx,), (ny,) or 2-D (ny, nx); dx is their spacing.
    angle: angle of repose (deg). The cone is cut by the walls where it meets them; H is found
    by bisection (the discrete volume rises monotonically with H).
    """
    mask = np.asarray(mask, dtype=bool)
    X, Y = _xy(x, y, mask.shape)
    xs = np.asarray(x, float)
    dx = float(xs[1] - xs[0]) if xs.ndim == 1 else float(xs[0, 1] - xs[0, 0])
    area = dx * dx
    t = math.tan(math.radians(angle))
    r = np.hypot(X - centre[0], Y - centre[1])[mask]
    if volume <= 0:
        return np.zeros(mask.shape)

    def vol(H):
        return float(np.maximum(H - r * t, 0.0).sum()) * area

    lo, hi = 0.0, max(cone_apex_height(volume, angle), volume / (area * max(r.size, 1))) + \
        float(r.max() * t if r.size else 0.0)
    while vol(hi) < volume:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if vol(mid) < volume:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    out = np.zeros(mask.shape)
    out[mask] = np.maximum(hi - r * t, 0.0)
    out *= volume / (out.sum() * area)               # remove the last bisection residue
    return out


def cone_apex_height(volume, angle):
    """Apex height (m) of the continuous cone of volume V (m^3) at angle theta (deg) from the
    horizontal: V = pi H^3 / (3 tan^2 theta), so H = (3 V tan^2(theta) / pi)^(1/3)."""
    t = math.tan(math.radians(angle))
    return (3.0 * volume * t * t / math.pi) ** (1.0 / 3.0)


def _overlap(src0, dsrc, n_src, dst0, ddst, n_dst):
    """(n_dst, n_src) matrix of overlap lengths (m) between 1-D cells centred at src0 + i dsrc
    and dst0 + k ddst."""
    s_lo = src0 - dsrc / 2 + dsrc * np.arange(n_src)
    d_lo = dst0 - ddst / 2 + ddst * np.arange(n_dst)
    lo = np.maximum(d_lo[:, None], s_lo[None, :])
    hi = np.minimum(d_lo[:, None] + ddst, s_lo[None, :] + dsrc)
    return np.maximum(hi - lo, 0.0)


def resample(h, src, dst):
    """Move a height field from grid src to grid dst (each with .mask, .resolution, .origin),
    keeping its volume: a conservative area-weighted remap (each destination cell gets the
    volume of the exact overlap of its square with the source squares, divided by its area).
    Volume that lands outside dst.mask (where the two masks disagree at the rim) is put back
    by one uniform rescale of the inside, so the total volume is the source's exactly (the
    remap is exact when the grids are nested, e.g. a reference at dx/k on the same origin
    corner). Returns heights (m) on dst, 0 outside dst.mask."""
    h = np.where(np.asarray(src.mask, bool), np.asarray(h, float), 0.0)
    ny_s, nx_s = h.shape
    ny_d, nx_d = np.shape(dst.mask)
    wx = _overlap(src.origin[0], src.resolution, nx_s, dst.origin[0], dst.resolution, nx_d)
    wy = _overlap(src.origin[1], src.resolution, ny_s, dst.origin[1], dst.resolution, ny_d)
    vol = wy @ h @ wx.T                               # m^3 per destination cell
    out = np.where(dst.mask, vol / dst.resolution ** 2, 0.0)
    total = h.sum() * src.resolution ** 2
    got = out.sum() * dst.resolution ** 2
    if got > 0:
        out *= total / got
    return out
