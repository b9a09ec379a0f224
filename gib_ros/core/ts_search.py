"""The compiled kernels of the §III TS collapse: its per-frame search and its surfaces.

:class:`gib_ros.core.ts_collapse.TSCollapse` is the model (what it does and why, with the
paper's equations); this module holds the loops it runs every frame, compiled with numba
(:mod:`gib_ros.core.compiled`), one implementation each:

* :func:`steep_and_candidates`: one pass over the cells (§III.C, eqs. 2 and 3, and the
  steepness test that skips a frame in which no cone can be under-filled);
* :func:`within`: does a cell set hold a cell within a radius of each candidate;
* :func:`reduce_candidates`: the greedy cone-of-repose reduction (§III.D), which sorts only
  the highest candidates (:func:`highest`);
* :func:`judge`: R = V_GIB / V_p of each final candidate (§III.E, eq. 5), only over the
  cells its area can reach;
* :func:`cone_and_radius`: the cone of one apex (for the collapse area and its surface);
* :func:`cone_apex`: the apex that gives a clipped cone an exact volume (§III.B);
* :func:`cone_surface`: the cone TS of one collapse area (§III.B), around cone_apex;
* :func:`apply_delta`: add a TS to the heights, volume exact and heights >= 0.

Heights in m, coordinates in m, cell vectors as in
:class:`gib_ros.core.container.CellVectors`. No kernel here allocates per cell unless it
returns a cell vector. Arrays are allocated with ``np.empty`` only (then filled by a loop or
a slice): each of numba's ``np.zeros``, ``np.ones``, ``np.arange`` and ``np.empty_like`` is
another compile at a cold start (50-100 ms each, per argument types), and so is each
further signature of a kernel (a literal or a non-contiguous argument).
"""
from __future__ import annotations

import math

import numpy as np

from .compiled import njit


@njit(inline="always")
def _distance(ax, ay, bx, by):
    """The distance (m) between two points (m) of the container's plane, sqrt(dx^2 + dy^2):
    a pan's coordinates are far from overflow and underflow, and math.hypot's care for them
    took half of the search's time."""
    dx = ax - bx
    dy = ay - by
    return math.sqrt(dx * dx + dy * dy)


#: Potentials closer than this, relative to max(1 m, |phi|), are one level: the round-off of
#: the potential (:func:`level_tolerance`). A vertex candidate must also stand more than this
#: above the means of its neighbours (eqs. 2, 3): on a plane face the potential equals them
#: but for round-off, which alone made 3 to 14 of the 1,984 inside cells of a tilted plane
#: candidates (so a symmetric pile's mirror cells could differ, and a round-off of 1e-17 m
#: made the paper's model take another collapse a few frames later).
LEVEL_TOLERANCE = 1e-9


@njit(inline="always")
def round_off(z):
    """The round-off (m) of a potential of size ``z`` (m): LEVEL_TOLERANCE of max(1 m, |z|)."""
    return LEVEL_TOLERANCE * max(1.0, abs(z))


@njit
def steep_and_candidates(phi, h, nb, inv_dist, limit, min_height, min_apex, is_rim, rim_top,
                         busy):
    """One pass over the cells, looking only at those holding material (h >
    ``min_height``; the rest can be neither): returns (the vertex candidates, the steep
    cells) as cell indices. Steep: falls to an 8-neighbour more steeply than ``limit`` (m of
    drop per cell of distance, ``inv_dist`` (8) the inverse distances in cells). Candidate
    (eqs. 2 and 3): phi above the mean of its two x neighbours and of its two y neighbours by
    more than LEVEL_TOLERANCE (relative to max(1 m, |phi|)), h > ``min_apex``, a rim cell
    below ``rim_top`` m, not ``busy``. ``nb`` (n, 8): neighbour indices, a wall the cell
    itself."""
    count = 0
    n_steep = 0
    cand = np.empty(h.size, dtype=np.int64)
    steep = np.empty(h.size, dtype=np.int64)
    for i in range(h.size):
        if not h[i] > min_height:
            continue
        p = phi[i]
        worst = -np.inf
        for o in range(8):
            d = (p - phi[nb[i, o]]) * inv_dist[o]
            if d > worst:
                worst = d
        if worst > limit:
            steep[n_steep] = i
            n_steep += 1
        above = p - round_off(p)         # clear of the potential's round-off
        if (h[i] > min_apex and not busy[i]
                and above > 0.5 * (phi[nb[i, 0]] + phi[nb[i, 1]])
                and above > 0.5 * (phi[nb[i, 2]] + phi[nb[i, 3]])
                and (not is_rim[i] or h[i] < rim_top)):
            cand[count] = i
            count += 1
    return cand[:count], steep[:n_steep]


@njit(inline="always")
def _first_at_or_above(marked, rows, row):
    """The first position in ``marked`` (cell indices, rows ascending) whose row is at least
    ``row`` (marked.size if none)."""
    lo, hi = 0, marked.size
    while lo < hi:
        mid = (lo + hi) // 2
        if rows[marked[mid]] < row:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit
def within(idx, radius, marked, x, y, rows, cols, ny, nx, dx):
    """For the cells ``idx``: is one of the cells ``marked`` (indices in ascending order,
    so their rows ascend too) within ``radius`` (m, one per entry of idx, may be inf) of
    it? Exact discs when the pairs are few (each against the marked cells of the rows the
    disc can reach, found by bisection, plus a row either side for round-off), else the
    enclosing squares from one summed-area table, O(1) a candidate (the square holds the
    disc, so this errs towards True)."""
    out = np.empty(idx.size, dtype=np.bool_)
    for a in range(idx.size):
        out[a] = False
    if idx.size * marked.size <= 20_000:
        for a in range(idx.size):
            i = idx[a]
            r2 = radius[a] * radius[a]
            start, stop = 0, marked.size
            if radius[a] / dx < ny:              # the rows within reach: bisect for them
                band = int(math.ceil(radius[a] / dx)) + 1
                start = _first_at_or_above(marked, rows, rows[i] - band)
                stop = _first_at_or_above(marked, rows, rows[i] + band + 1)
            for q in range(start, stop):
                m = marked[q]
                if (x[i] - x[m]) ** 2 + (y[i] - y[m]) ** 2 <= r2:
                    out[a] = True
                    break
        return out
    table = np.empty((ny + 1, nx + 1))
    for r in range(ny + 1):
        for c in range(nx + 1):
            table[r, c] = 0.0
    for m in marked:
        table[rows[m] + 1, cols[m] + 1] = 1.0
    for r in range(1, ny + 1):
        for c in range(1, nx + 1):
            table[r, c] += table[r - 1, c] + table[r, c - 1] - table[r - 1, c - 1]
    big = max(ny, nx)
    for a in range(idx.size):
        reach = big if not radius[a] / dx < big else int(math.ceil(radius[a] / dx))
        r, k = rows[idx[a]], cols[idx[a]]
        i0, i1 = max(r - reach, 0), min(r + reach + 1, ny)
        j0, j1 = max(k - reach, 0), min(k + reach + 1, nx)
        out[a] = table[i1, j1] - table[i0, j1] - table[i1, j0] + table[i0, j0] > 0.0
    return out


@njit(inline="always")
def level_tolerance(z) -> float:
    """Heights (m) closer than this count as one level: the :func:`round_off` of the
    largest |z|."""
    top = 0.0
    for v in z:
        if abs(v) > top:
            top = abs(v)
    return round_off(top)


@njit(inline="always")
def budget_cut(zs, budget, tie, most):
    """How many of the candidates ``zs`` (sorted high to low) a frame takes when it takes
    about ``budget``: never part of a level (equal candidates are all taken or all left, so a
    symmetric scene stays symmetric), at most ``most`` (then the cut falls at the last level
    boundary before it, or none is taken)."""
    if zs.size <= budget:
        return zs.size
    last = zs[budget - 1] - tie
    whole = 0
    for z in zs:
        whole += z >= last
    if whole <= most:
        return whole
    cut = 0
    for k in range(1, min(zs.size, most) + 1):
        if zs[k - 1] - zs[k] > tie:
            cut = k
    return cut


@njit
def stable_order(key, idx, sign):
    """The entries ``idx`` ordered by ``sign * key[idx]`` from low to high (sign -1: high to
    low), equal ones in their given order: a stable bottom-up merge sort (plain loops
    compile in a fraction of the time numpy's sort takes in numba)."""
    n = idx.size
    a = idx.copy()
    b = np.empty(n, dtype=np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):
                if i < mid and (j >= hi or sign * key[a[i]] <= sign * key[a[j]]):
                    b[k] = a[i]
                    i += 1
                else:
                    b[k] = a[j]
                    j += 1
        a, b = b, a
        width *= 2
    return a


#: Bins of the histogram with which :func:`highest` finds the top of many candidates.
HIGHEST_BINS = 1024


@njit(inline="always")
def highest(key, idx, keep):
    """The entries of ``idx`` whose ``key`` is among the ``keep`` highest, ties included,
    in their given order: an upper set (every entry left out is lower than every one kept),
    so a stable sort of it begins as the stable sort of all of ``idx`` does, for ``keep``
    entries at least. One histogram of the keys over HIGHEST_BINS bins, O(n): the bins from
    the top down until they hold ``keep`` entries (all of ``idx`` when the keys are equal).
    Plain loops: each numpy routine here would be another compile at a cold start."""
    n = idx.size
    if keep >= n:
        return idx
    lo = key[idx[0]]
    hi = lo
    for k in range(n):
        z = key[idx[k]]
        if z < lo:
            lo = z
        if z > hi:
            hi = z
    if not hi > lo:
        return idx
    scale = HIGHEST_BINS / (hi - lo)
    count = np.empty(HIGHEST_BINS + 1, dtype=np.int64)
    for j in range(HIGHEST_BINS + 1):
        count[j] = 0
    for k in range(n):                    # a monotone bin of the key: higher, never lower
        count[int((key[idx[k]] - lo) * scale)] += 1
    first = HIGHEST_BINS
    total = count[first]
    while total < keep:
        first -= 1
        total += count[first]
    out = np.empty(total, dtype=np.int64)
    q = 0
    for k in range(n):
        if int((key[idx[k]] - lo) * scale) >= first:
            out[q] = idx[k]
            q += 1
    return out


@njit
def reduce_candidates(phi, h, idx, x, y, tan_repose, limit, budget, most):
    """Final vertex candidates, highest first (§III.D): rows (x m, y m, phi_apex m, h_apex
    m). Greedy in the paper's order: each kept candidate drops those inside its cone (apex
    at its top, slope tan_repose); level candidates within reach of each other join into one,
    at their centroid. At most ``budget`` candidates (whole levels, :func:`budget_cut`) are
    looked at; after ``limit`` kept ones the search stops at the next level boundary.

    Only the max(``budget``, ``most``) + 1 highest can matter (the cut looks at the first
    ``budget``, takes at most ``most``, and looks one further for a level boundary; with
    fewer than ``budget`` + 1 to look at it would take them all), so only they are sorted
    (:func:`highest`; a large pan has tens of thousands of candidates); the level tolerance
    is that of all of them."""
    zs = np.empty(idx.size)
    for k in range(idx.size):
        zs[k] = phi[idx[k]]
    tie = level_tolerance(zs)
    order = stable_order(phi, highest(phi, idx, max(budget, most) + 1), -1.0)   # highest first
    zs = np.empty(order.size)
    for k in range(order.size):
        zs[k] = phi[order[k]]
    m = budget_cut(zs, budget, tie, most)
    zs = zs[:m]
    hs = np.empty(m)
    xs = np.empty(m)
    ys = np.empty(m)
    for k in range(m):
        hs[k] = h[order[k]]
        xs[k] = x[order[k]]
        ys[k] = y[order[k]]
    alive = np.empty(m, dtype=np.bool_)
    for k in range(m):
        alive[k] = True
    group = np.empty(m, dtype=np.bool_)            # cleared for each kept candidate
    stack = np.empty(m, dtype=np.int64)
    kept = np.empty((m, 4))
    n_kept = 0
    for k in range(m):
        if not alive[k]:
            continue
        if n_kept >= limit and zs[k] < kept[n_kept - 1, 2] - tie:
            break                                   # the budget ends between two levels
        # the connected component of k among alive level candidates within reach
        for i in range(m):
            group[i] = False
        group[k] = True
        stack[0] = k
        top = 1
        while top:
            top -= 1
            i = stack[top]
            for j in range(m):
                if (alive[j] and not group[j] and abs(zs[i] - zs[j]) <= tie
                        and _distance(xs[i], ys[i], xs[j], ys[j]) * tan_repose <= hs[i]):
                    group[j] = True
                    stack[top] = j
                    top += 1
        sx = 0.0
        sy = 0.0
        sh = 0.0
        count = 0
        for i in range(m):
            if group[i]:
                sx += xs[i]
                sy += ys[i]
                sh += hs[i]
                count += 1
        for i in range(m):
            if not group[i]:
                continue
            for j in range(m):                      # what the cone of i covers
                if alive[j] and not group[j]:
                    slope = _distance(xs[i], ys[i], xs[j], ys[j]) * tan_repose
                    if (zs[j] <= zs[i] - slope + tie
                            or (abs(zs[i] - zs[j]) <= tie and slope <= hs[i])):
                        alive[j] = False
        for i in range(m):
            if group[i]:
                alive[i] = False
        kept[n_kept, 0] = sx / count
        kept[n_kept, 1] = sy / count
        kept[n_kept, 2] = zs[k]
        kept[n_kept, 3] = sh / count
        n_kept += 1
    out = np.empty((n_kept, 4))
    for k in range(n_kept):
        for c in range(4):
            out[k, c] = kept[k, c]
    return out


@njit(inline="always")
def _box(ax, ay, reach, x0, y0, dx, ny, nx):
    """Rows and columns [r0, r1) x [c0, c1) of the grid within ``reach`` m of (ax, ay)."""
    if not reach < 1e30:
        return 0, ny, 0, nx
    r0 = max(int(math.floor((ay - reach - y0) / dx)) - 1, 0)
    r1 = min(int(math.ceil((ay + reach - y0) / dx)) + 2, ny)
    c0 = max(int(math.floor((ax - reach - x0) / dx)) - 1, 0)
    c1 = min(int(math.ceil((ax + reach - x0) / dx)) + 2, nx)
    return r0, max(r1, r0), c0, max(c1, c0)


@njit(inline="always")
def _cone_over_bottom(d, az, tan_repose, b_i, rim, wall_height):
    """The height (m) of the cone of apex potential ``az`` above the bottom ``b_i`` at the
    distance ``d`` (m) from its apex, cut at ``wall_height`` on a ``rim`` cell; <= 0 where
    the cone is below the bottom (not in the collapse area)."""
    v = az - d * tan_repose - b_i
    if v > 0.0 and rim and v > wall_height:
        v = wall_height
    return v


@njit
def cone_and_radius(apex, reach, b, x, y, index, is_rim, wall_height, tan_repose, x0, y0, dx):
    """(cells, cone height above the bottom m, distance to the apex m) of the cells where
    the cone of ``apex`` (x, y, phi, h) stands above the bottom (its collapse area), cut at
    ``wall_height`` on the rim; cells in grid order."""
    ny, nx = index.shape
    ax, ay, az = apex[0], apex[1], apex[2]
    r0, r1, c0, c1 = _box(ax, ay, reach, x0, y0, dx, ny, nx)
    size = (r1 - r0) * (c1 - c0)
    cells = np.empty(size, dtype=np.int64)
    cone = np.empty(size)
    dist = np.empty(size)
    count = 0
    for r in range(r0, r1):
        for c in range(c0, c1):
            i = index[r, c]
            if i < 0:
                continue
            d = _distance(x[i], y[i], ax, ay)
            v = _cone_over_bottom(d, az, tan_repose, b[i], is_rim[i], wall_height)
            if v <= 0.0:
                continue
            cells[count] = i
            cone[count] = v
            dist[count] = d
            count += 1
    return cells[:count].copy(), cone[:count].copy(), dist[:count].copy()


@njit
def judge(apexes, reach, h, b, x, y, index, is_rim, wall_height, tan_repose, x0, y0, dx):
    """Eq. 5 for each apex row (x, y, phi, h_apex): (R, V_GIB in m summed over cells) with
    the cone ``gen = phi - r tan_repose`` above the bottom ``b`` (cut at ``wall_height`` on
    the rim), over the cells within ``reach[k]`` m (beyond it the cone is below the bottom;
    inf: every cell). ``index`` (ny, nx): the cell of each grid node or -1."""
    k = apexes.shape[0]
    ratio = np.empty(k)
    v_gib = np.empty(k)
    ny, nx = index.shape
    for a in range(k):                   # the cells of cone_and_radius, in its order
        ax, ay, az = apexes[a, 0], apexes[a, 1], apexes[a, 2]
        r0, r1, c0, c1 = _box(ax, ay, reach[a], x0, y0, dx, ny, nx)
        vp = 0.0
        vg = 0.0
        for r in range(r0, r1):
            for c in range(c0, c1):
                i = index[r, c]
                if i < 0:
                    continue
                cone = _cone_over_bottom(_distance(x[i], y[i], ax, ay), az, tan_repose,
                                         b[i], is_rim[i], wall_height)
                if cone > 0.0:
                    vp += cone
                    vg += min(h[i], cone)
        v_gib[a] = vg
        ratio[a] = vg / vp if vp > 0.0 else 1.0
    return ratio, v_gib


@njit
def cone_apex(c, floor, cap, total):
    """Apex a with sum(clip(a - c, floor, cap)) = total, exactly, or nan if the capped area
    cannot hold ``total`` (cap may be inf). f(a) is piecewise linear and non-decreasing: a
    cell adds slope 1 between its breakpoints c + floor and c + cap. The segment that
    reaches ``total`` is found by selection, not by sorting: a breakpoint q of those still
    in question splits them (quickselect's partition); f(q) = f0 + S q - M, with S the sum
    of the slope changes of the breakpoints at or below q and M that of change times
    breakpoint, says on which side of q the segment lies; each side's S and M carry over.
    O(n) on average (a collapse area of 10,000 cells: 0.05 ms, a merge sort of its
    breakpoints took 0.9); then the segment is interpolated."""
    n = c.size
    n_end = 0
    for i in range(n):
        n_end += math.isfinite(cap[i])
    points = np.empty(n + n_end)
    change = np.empty(n + n_end)
    f0 = 0.0
    lowest = np.inf
    j = n
    for i in range(n):
        points[i] = c[i] + floor[i]
        change[i] = 1.0
        f0 += floor[i]
        lowest = min(lowest, points[i])
        if math.isfinite(cap[i]):
            points[j] = c[i] + cap[i]
            change[j] = -1.0
            lowest = min(lowest, points[j])
            j += 1
    if n == 0:
        return np.nan                  # no cell: nothing holds it
    goal = total - 1e-15 * max(abs(total), 1.0)
    if f0 >= goal:                     # f(a) = f0 up to the lowest breakpoint
        return lowest
    # lo: a breakpoint with f(lo) < goal, slope and moment (S and M) of those <= lo;
    # hi: one with f(hi) >= goal (inf: none yet); points[s0:s1] are those in between
    lo = lowest
    hi = np.inf
    slope = 0.0
    moment = 0.0
    s1 = 0
    for i in range(points.size):
        if points[i] <= lo:
            slope += change[i]
            moment += change[i] * points[i]
        else:
            points[s1] = points[i]
            change[s1] = change[i]
            s1 += 1
    s0 = 0
    while s1 > s0:
        q = points[s0 + (s1 - s0) // 2]
        below = s0                     # [s0, below): < q, [below, equal): == q, then > q
        for i in range(s0, s1):
            if points[i] < q:
                points[below], points[i] = points[i], points[below]
                change[below], change[i] = change[i], change[below]
                below += 1
        equal = below
        for i in range(below, s1):
            if points[i] == q:
                points[equal], points[i] = points[i], points[equal]
                change[equal], change[i] = change[i], change[equal]
                equal += 1
        d_slope = 0.0
        d_moment = 0.0
        for i in range(s0, equal):
            d_slope += change[i]
            d_moment += change[i] * points[i]
        if f0 + (slope + d_slope) * q - (moment + d_moment) >= goal:
            hi = q                     # the segment ends at or before q
            s1 = below
        else:
            lo = q
            slope += d_slope
            moment += d_moment
            s0 = equal
    f_lo = f0 + slope * lo - moment    # f is linear of slope ``slope`` on [lo, hi]
    if slope > 0.0:
        return lo + (total - f_lo) / slope
    if hi == np.inf:
        return np.nan                   # capped out: the area cannot hold it
    return hi


@njit
def cone_surface(cells, dist, h, b, area, nb, keep, has_keep, is_rim, wall_height, tan_repose,
                 total):
    """(found, TS m per cell of ``cells``) of
    :meth:`gib_ros.core.ts_collapse.TSCollapse.cone_surface` (which documents the surface):
    ``cells`` the collapse area's cells (``area`` its bool cell vector), ``dist`` their
    distances to the apex (m), ``b`` the bottom (m), ``nb`` (n, 8) the neighbour table (the
    first 4 offsets are the axes), ``keep`` what the stable cones stand on (m; read only
    with ``has_keep``), ``total`` the area's volume (m summed over its cells, numpy's sum of
    h[cells], so that the apex solves for the figure the caller has). found is False when no
    apex exists. min and max as numpy's minimum, maximum and clip take them."""
    m = cells.size
    hv = np.empty(m)
    floor = np.empty(m)
    c = np.empty(m)
    cap = np.empty(m)
    f0 = np.inf                          # the lowest height on the area's inner edge
    lowest = np.inf
    for q in range(m):
        i = cells[q]
        hv[q] = h[i]
        lowest = hv[q] if hv[q] < lowest else lowest
        if not (area[nb[i, 0]] and area[nb[i, 1]] and area[nb[i, 2]] and area[nb[i, 3]]):
            f0 = hv[q] if hv[q] < f0 else f0
    if f0 == np.inf:                     # no edge cell: the area's lowest
        f0 = lowest
    for q in range(m):
        i = cells[q]
        fl = hv[q] if hv[q] < f0 else f0
        if has_keep:
            k = hv[q] if hv[q] < keep[i] else keep[i]
            fl = fl if fl > k else k
        c[q] = dist[q] * tan_repose + b[i]
        cap[q] = wall_height if is_rim[i] else np.inf
        floor[q] = fl if fl < cap[q] else cap[q]
    apex = cone_apex(c, floor, cap, total)
    if math.isnan(apex):                 # the rim cannot hold it: no cap (it spills later)
        for q in range(m):
            cap[q] = np.inf
        apex = cone_apex(c, floor, cap, total)
        if math.isnan(apex):
            return False, hv
    out = np.empty(m)
    for q in range(m):
        v = apex - c[q]
        v = v if v > floor[q] else floor[q]
        v = v if v < cap[q] else cap[q]
        out[q] = v - hv[q]
    return True, out


@njit
def apply_delta(h, cells, delta):
    """Add ``delta`` (m) at ``cells`` of the cell vector ``h`` in place, volume exact and
    h >= 0: the negative part is limited to the material present, the positive part scaled
    to what was taken. Returns the height taken (m, summed over cells)."""
    taken = 0.0
    given = 0.0
    for k in range(cells.size):
        d = delta[k]
        if d < 0.0:
            taken += min(-d, h[cells[k]])
        else:
            given += d
    if taken <= 0.0 or given <= 0.0:
        return 0.0
    scale = taken / given
    for k in range(cells.size):
        i = cells[k]
        d = delta[k]
        if d < 0.0:
            h[i] = max(h[i] + max(d, -h[i]), 0.0)
        else:
            h[i] = max(h[i] + d * scale, 0.0)
    return taken


@njit(inline="always")
def area_radius(h_apex, b_slope, tan_repose):
    """Bound (m) on the radius of each collapse area, where ``gen > b``: h_P / (tan theta -
    |grad b|) per apex height h_P (m), inf if the bottom is as steep as the angle of repose."""
    out = np.empty(h_apex.size)
    for k in range(h_apex.size):
        out[k] = np.inf if b_slope >= tan_repose else h_apex[k] / (tan_repose - b_slope)
    return out


@njit
def area_reach(apexes, b_slope, tan_repose, dx):
    """Per apex row (x, y, phi, h): the distance (m) beyond which its cone is below the
    bottom, with a margin for the round-off of a level's potential and one cell."""
    column = np.empty(apexes.shape[0])     # a contiguous copy: level_tolerance then has the
    for k in range(column.size):           # one signature its other callers give it
        column[k] = apexes[k, 2]
    tie = level_tolerance(column)
    for k in range(column.size):
        column[k] = apexes[k, 3] + tie
    reach = area_radius(column, b_slope, tan_repose)
    for k in range(reach.size):
        reach[k] = reach[k] * (1.0 + 1e-6) + dx
    return reach


#: The columns of :func:`find_and_judge`'s ``found``: the apex row x, y, phi, h (the
#: columns before FOUND_REACH), then its reach (m), R and V_GIB.
FOUND_REACH, FOUND_RATIO, FOUND_V_GIB = 4, 5, 6
FOUND_COLUMNS = 7


@njit
def find_and_judge(phi, h, b, nb, inv_dist, is_rim, rim_top, busy, has_busy, x, y,
                   rows, cols, index, x0, y0, dx, wall_height, b_slope, tan_repose,
                   limit_ratio, min_height, min_apex, decisions, budget, most, found):
    """§III.C-E of one frame in one call: the candidates (:func:`steep_and_candidates`;
    none if no cell is steep), pruned when there are more than ``decisions`` (those with no
    steep cell within their area's bound plus a cell, then those with a busy cell within
    it), reduced (:func:`reduce_candidates`) and judged (:func:`judge`). Writes row k of
    ``found`` (at least ``most`` rows of FOUND_COLUMNS) for the k-th final candidate: its
    apex row (x, y, phi, h), its reach (m), R and V_GIB; returns how many there are (the
    frame's caller reads them without an array to box per result)."""
    idx, steep = steep_and_candidates(phi, h, nb, inv_dist, limit_ratio, min_height,
                                      min_apex, is_rim, rim_top, busy)
    if steep.size == 0:
        idx = idx[:0]
    ny, nx = index.shape
    if idx.size > decisions:
        radius = np.empty(idx.size)
        for k in range(idx.size):
            radius[k] = h[idx[k]]
        radius = area_radius(radius, b_slope, tan_repose)
        reach = np.empty(idx.size)
        for k in range(idx.size):
            reach[k] = radius[k] + dx
        keep = within(idx, reach, steep, x, y, rows, cols, ny, nx, dx)
        count = 0                                  # keep those in place (idx and radius
        for k in range(idx.size):                  # are this call's own arrays)
            if keep[k]:
                idx[count] = idx[k]
                radius[count] = radius[k]
                count += 1
        idx, radius = idx[:count], radius[:count]
        if idx.size > decisions and has_busy:
            owned = np.empty(busy.size, dtype=np.int64)
            n_owned = 0
            for i in range(busy.size):
                if busy[i]:
                    owned[n_owned] = i
                    n_owned += 1
            near = within(idx, radius, owned[:n_owned], x, y, rows, cols, ny, nx, dx)
            count = 0
            for k in range(idx.size):
                if not near[k]:
                    idx[count] = idx[k]
                    count += 1
            idx = idx[:count]
    if idx.size == 0:
        return 0
    apexes = reduce_candidates(phi, h, idx, x, y, tan_repose, decisions, budget, most)
    reach = area_reach(apexes, b_slope, tan_repose, dx)
    ratio, v_gib = judge(apexes, reach, h, b, x, y, index, is_rim, wall_height, tan_repose,
                         x0, y0, dx)
    for k in range(apexes.shape[0]):
        for c in range(FOUND_REACH):             # the apex row (x, y, phi, h)
            found[k, c] = apexes[k, c]
        found[k, FOUND_REACH] = reach[k]
        found[k, FOUND_RATIO] = ratio[k]
        found[k, FOUND_V_GIB] = v_gib[k]
    return apexes.shape[0]
