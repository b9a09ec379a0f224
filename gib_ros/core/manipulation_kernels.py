"""The compiled kernels of the manipulation TS (§II.B): the slide's substeps and the pour.

:mod:`gib_ros.core.manipulation_ts` holds the model (what slides, why, and the stage
functions); this module holds the loops, compiled with numba (:mod:`gib_ros.core.compiled`),
one implementation each. Heights in m on the container's cell vector.
"""
from __future__ import annotations

import numpy as np

from .compiled import njit


@njit
def slide_substeps(h, b, stencil, blocked, use_blocked, axis0, axis1, courant0, courant1,
                   threshold0, threshold1, weight0, weight1, steepest0, steepest1, n_sub,
                   film_height, negligible):
    """Run ``n_sub`` substeps of the slide on ``h`` in place, all fluxes of a substep from
    the same heights (a Jacobi update). Per axis a (0 and 1; an axis of index -1 is not
    used): ``stencil[axis_a]`` the downhill neighbour of each cell (itself at a wall; the
    rows of :attr:`gib_ros.core.container.CellVectors.stencil`), where with ``use_blocked``
    a cell of ``blocked`` and its neighbours read as walls to each other; ``courant_a``,
    ``threshold_a`` (friction drop, m), ``weight_a`` (the axis' share of a film),
    ``steepest_a`` (the repose drop, m). Only cells holding material give: the kernel visits
    the cells with h > 0 and every cell they pour into, so its work follows the material,
    not the pan. An open face (drop past the friction threshold, not onto a thicker column)
    passes ``courant`` of the column (a film under ``film_height`` its ``weight`` share
    whole); into a jammed column no more than levels the two; a face steeper than
    ``steepest`` runs down half its excess; what is below ``negligible`` stops. Stops early
    once a substep moves nothing. Returns (moved height summed over cells and substeps (m),
    whether any height changed)."""
    n_axes = 2 if axis1 >= 0 else 1
    if axis0 < 0:
        axis0, courant0, threshold0, weight0, steepest0 = (axis1, courant1, threshold1,
                                                           weight1, steepest1)
        n_axes = 1
    axes = (axis0, axis1)
    courant = (courant0, courant1)
    threshold = (threshold0, threshold1)
    weight = (weight0, weight1)
    steepest = (steepest0, steepest1)

    def neighbour(a, i):                 # the downhill neighbour along axis a (i: a wall)
        k = stencil[axes[a], i]
        if use_blocked and (blocked[i] or blocked[k]):
            return i
        return k

    n = h.size
    on = np.zeros(n, dtype=np.bool_)
    lst = np.empty(n, dtype=np.int64)
    nbr = np.empty((n_axes, n), dtype=np.int64)   # nbr[a, p]: the neighbour of lst[p]
    before = np.empty(n)
    count = 0
    for i in range(n):                   # the cells holding material, in cell order
        if h[i] > 0.0:
            on[i] = True
            lst[count] = i
            for a in range(n_axes):
                nbr[a, count] = neighbour(a, i)
            before[i] = h[i]
            count += 1
    q = np.empty((n_axes, n))

    def open_face(a, i, k):              # i passes on to k along axis a: a drop past the
        return (k != i and (h[i] + b[i]) - (h[k] + b[k]) > threshold[a]   # friction drop,
                and h[i] >= h[k])        # not onto a thicker column

    moved = 0.0
    for _ in range(n_sub):
        givers = count
        for a in range(n_axes):
            for p in range(givers):
                i = lst[p]
                k = nbr[a, p]
                v = 0.0
                if k != i:
                    hi = h[i]
                    if open_face(a, i, k):
                        v = weight[a] * hi if hi < film_height else hi * courant[a]
                        if not open_face(a, k, neighbour(a, k)):     # the column in front
                            v = min(v, 0.5 * (hi - h[k]))            # is jammed
                    drop = (hi + b[i]) - (h[k] + b[k])
                    if drop > steepest[a]:           # steeper than repose: runs down over it
                        v = max(v, min(weight[a] * hi, 0.5 * (drop - steepest[a])))
                q[a, p] = v if v >= negligible else 0.0
        sub = 0.0
        for a in range(n_axes):              # per axis: every outflow, then every inflow
            for p in range(givers):
                h[lst[p]] -= q[a, p]
                sub += q[a, p]
            for p in range(givers):
                k = nbr[a, p]
                if not on[k]:                # a new cell with material: visited from now on
                    on[k] = True
                    lst[count] = k
                    for c in range(n_axes):
                        nbr[c, count] = neighbour(c, k)
                    before[k] = h[k]
                    count += 1
                h[k] += q[a, p]
        for p in range(givers):
            i = lst[p]
            if h[i] < 0.0:
                h[i] = 0.0                   # rounding only: outflows never exceed h
        moved += sub
        if sub == 0.0:
            break
    changed = False
    for p in range(count):
        if h[lst[p]] != before[lst[p]]:
            changed = True
            break
    return moved, changed


@njit
def pour_rim(h, rim, wall_height):
    """Material above ``wall_height`` (m) at the ``rim`` cells leaves; returns it (m, summed
    over cells)."""
    out = 0.0
    for i in rim:
        excess = h[i] - wall_height
        if excess > 0.0:
            h[i] -= excess
            out += excess
    return out
