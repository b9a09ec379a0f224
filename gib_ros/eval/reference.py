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

Interfaces take degrees; radians inside. Arrays are (ny, nx), row 0 the smallest y.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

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


def _padded(a, fill):
    return np.pad(a, _PAD, mode="constant", constant_values=fill)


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
    if not 0.0 < rate < 2.0:
        raise ValueError("rate must lie in (0, 2)")
    ny, nx = h.shape
    tan_t = math.tan(math.radians(angle_deg))
    offs = stencil_offsets(stencil)
    n_dir = 2 * len(offs)
    hp = _padded(np.asarray(h, dtype=float), 0.0)
    mp = _padded(np.asarray(mask, dtype=bool), False)
    zp = hp if b is None else hp + _padded(np.asarray(b, dtype=float), 0.0)
    bp = None if (b is None or friction_angle_deg is None) else _padded(b, 0.0)
    tan_f = None if friction_angle_deg is None else math.tan(math.radians(friction_angle_deg))
    core = (slice(_PAD, _PAD + ny), slice(_PAD, _PAD + nx))
    zi, mi, hi = zp[core], mp[core], hp[core]
    fluxes = []
    outflow = np.zeros_like(hp)
    for oy, ox, dist in offs:
        nb = (slice(_PAD + oy, _PAD + oy + ny), slice(_PAD + ox, _PAD + ox + nx))
        valid = mi & mp[nb]
        diff = zi - zp[nb]                           # > 0: i is higher than its neighbour j
        thr = dist * dx * tan_t
        t_down = t_up = thr                          # thresholds for i->j and j->i
        if bp is not None:
            drop = bp[core] - bp[nb]
            slide = dist * dx * tan_f
            t_down = np.where((hi > 0.0) & (drop > slide), 0.0, thr)
            t_up = np.where((hp[nb] > 0.0) & (-drop > slide), 0.0, thr)
        f = np.where(diff > t_down, diff - t_down, 0.0) - np.where(-diff > t_up, -diff - t_up, 0.0)
        f = np.where(valid, f, 0.0) * (rate / (2.0 * n_dir))  # signed: > 0 moves from i to j
        fluxes.append((nb, f))
        outflow[core] += np.maximum(f, 0.0)
        outflow[nb] += np.maximum(-f, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(outflow > hp, hp / np.where(outflow > 0, outflow, 1.0), 1.0)
    delta = np.zeros_like(hp)
    for nb, f in fluxes:
        q = np.where(f > 0.0, f * scale[core], f * scale[nb])
        delta[core] -= q
        delta[nb] += q
    d = delta[core]
    new = hi + d
    np.maximum(new, 0.0, out=new)                    # only rounding can go below 0
    new[~mask] = 0.0
    return new, float(np.max(np.abs(d))) if d.size else 0.0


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
    mask = np.asarray(mask, dtype=bool)
    cur = np.where(mask, np.asarray(h, dtype=float), 0.0)
    rim = None if wall_height is None else rim_of(mask)
    total = float(cur.sum())
    if total == 0.0:
        return cur, 0, True
    ny, nx = cur.shape
    for it in range(1, max_iter + 1):
        # Only cells within 2 of a wet cell can change (the farthest stencil pair is 2 cells
        # away and dry cells give nothing), so the update runs on that window: exact.
        rows = np.flatnonzero(cur.any(axis=1))
        cols = np.flatnonzero(cur.any(axis=0))
        if rows.size == 0:
            return cur, it, True
        win = (slice(max(rows[0] - 2, 0), min(rows[-1] + 3, ny)),
               slice(max(cols[0] - 2, 0), min(cols[-1] + 3, nx)))
        old = cur[win]
        new, _ = relax_step(old, mask[win], dx, angle_deg, None if b is None else b[win],
                            stencil, friction_angle_deg, rate)
        if rim is not None:
            r = rim[win]
            new[r] = np.minimum(new[r], wall_height)
        moved = float(np.abs(new - old).sum())
        cur[win] = new
        if moved <= tol * total:               # <=: a step that moves nothing has converged,
            return cur, it, True               # even where tol * total underflows to 0
    return cur, max_iter, False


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
