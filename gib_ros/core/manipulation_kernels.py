"""The compiled kernels of the manipulation TS (§II.B): the slide's substeps and the pour.

:mod:`gib_ros.core.manipulation_ts` holds the model (what slides, why, and the stage
functions); this module holds the loops, compiled with numba (:mod:`gib_ros.core.compiled`),
one implementation each. Heights in m on the container's cell vector.
"""
from __future__ import annotations

import numpy as np

from .compiled import njit


@njit
def slide_substeps(h, b, stencil, order, blocked, use_blocked, axis0, axis1, courant0, courant1,
                   threshold0, threshold1, weight0, weight1, steepest0, steepest1, alone0,
                   alone1, n_sub, film_height, negligible, brim, hold):
    """Run ``n_sub`` substeps of the slide on ``h`` in place. Per axis a (0 and 1; an axis of
    index -1 is not used): ``stencil[axis_a]`` the downhill neighbour of each cell (itself
    at a wall; the rows of :attr:`gib_ros.core.container.CellVectors.stencil`), where with
    ``use_blocked`` a cell of ``blocked`` and its neighbours read as walls to each other;
    ``courant_a`` (the share of a column that moves on along a in a substep), ``threshold_a``
    (friction drop, m), ``weight_a`` (the axis' share of a film), ``steepest_a`` (the
    largest stable drop to that neighbour, m: the avalanche's repose threshold),
    ``alone_a`` (whether the bottom's own slope along a, without the other axis' share,
    is past friction); ``brim`` the height (m) above which a cell pours over the wall
    (:attr:`gib_ros.core.container.Container.brim`, inf where it cannot); ``hold`` the
    thickness, as a fraction of a column's, from which a held column in front holds it
    back (:data:`gib_ros.core.manipulation_ts.HOLD_RATIO`).

    A substep visits the cells in ``order``, in which every cell comes after its downhill
    neighbours (:meth:`gib_ros.core.container.CellVectors.downhill_first`), so a column
    knows whether the one in front of it moved on: a column gives only what it held when
    the substep began (what flows in moves on in the next one). Where the surface
    phi = h + b falls to the neighbour by more than the friction drop, the column passes
    ``courant`` of itself (a film under ``film_height`` its ``weight`` share whole) if the
    column in front moved on all of its own share along that axis or was empty, or is
    held (by a wall, the tool, or what they hold) but thinner than ``hold`` of it: a thick
    column runs on over a thin held one (``hold`` + the shares <= 1, so the held one ends
    no thicker than the column was, and nothing climbs). A held one at least that thick
    holds it back, and it stops as it arrives: a layer jams as one body against what
    holds it instead of levelling on with it substep after substep (that spread a
    thickness difference like a diffusion of coefficient about v dx, so a held layer took
    a time that grew with the grid to pack). A column held along one axis (a wall, the
    tool or a held column in front) slides on along the other only where the bottom alone
    falls past friction along it (``alone``): the wall takes the push along the held axis,
    and what is left of gravity along the other no longer overcomes the friction of the
    bottom (Coulomb: tan(tilt) |d_a| > tan(mu)), so a pile pressed against a wall across
    the fall line does not creep along it. What slides below ``negligible`` stops. A face
    steeper than ``steepest`` by more than ``negligible`` (the avalanche's tolerance) runs
    down half its excess (at most the column's share), however small that half is: with
    the cut applied to it too, the slide left faces up to two tolerances over repose, long
    ramps the avalanche could only relax from their ends (on the large pan's 256^2 grid
    its last cell slept 26.8 s after the tilt instead of 6.4 s). A rim
    cell full to the wall is a sink: what a column passes to it above the wall pours out
    at once (a column another stage left above the wall pours when it is looked at), so a
    full rim drains in every substep. Stops early once a substep moves nothing.

    The active region: after the first substep a column is looked at again only if it
    moved when it was last looked at, received since, or the column in front of it (along
    an axis in use) moved. What a column passes grows only with its own height, the fall
    of the surface in front, or the column in front coming free, which it does only by
    moving on; a column in front that gains or is held only holds it back (a smaller drop,
    a thicker held one, a held axis). So a column not looked at again would do exactly
    what it did the last time, nothing: the result is bit for bit that of looking at every
    column (a held layer and an empty bottom cost one look a substep). Returns (moved
    height summed over cells and substeps (m), whether any height changed, height poured
    over the wall (m, summed))."""
    n_axes = 2 if axis1 >= 0 else 1
    if axis0 < 0:
        axis0, courant0, threshold0, weight0, steepest0, alone0 = (
            axis1, courant1, threshold1, weight1, steepest1, alone1)
        n_axes = 1
    axes = (axis0, axis1)
    courant = (courant0, courant1)
    threshold = (threshold0, threshold1)
    weight = (weight0, weight1)
    steepest = (steepest0, steepest1)
    alone = (alone0, alone1)

    def neighbour(a, i):                 # the downhill neighbour along axis a (i: a wall)
        k = stencil[axes[a], i]
        if use_blocked and (blocked[i] or blocked[k]):
            return i
        return k

    n = h.size
    # free[a, i]: it moved on all of its share along axis a this substep (or was empty)
    free = np.ones((2, n), dtype=np.bool_)
    dirty = np.ones(n, dtype=np.bool_)   # its inputs may have changed since it was last seen

    def wake_uphill(j):                  # the cells that read j as the one in front
        for a in range(n_axes):
            u = stencil[axes[a] ^ 1, j]  # AXIS_OFFSETS pairs each axis with its opposite
            if u != j:
                dirty[u] = True

    moved = 0.0
    poured = 0.0
    changed = False                      # a height changed (a flux may round to nothing)
    for _ in range(n_sub):
        sub = 0.0
        for p in range(n):
            i = order[p]
            if not dirty[i]:             # nothing it reads changed and it moved nothing
                continue                 # when last seen: it would do the same again
            dirty[i] = False
            hi = h[i]                    # its donors come later: what it held at the start
            free[0, i] = True
            free[1, i] = True
            if hi > brim[i]:             # another stage left it above the wall: that pours
                poured += hi - brim[i]
                hi = h[i] = brim[i]
                changed = True
                wake_uphill(i)
            if hi <= 0.0:
                continue
            phi_i = hi + b[i]
            film = hi < film_height
            out = 0.0
            k0 = neighbour(0, i)
            k1 = neighbour(1, i) if n_axes == 2 else i
            # held along an axis: a wall, the tool or a held column in front along it
            held0 = n_axes == 2 and (k0 == i or not free[0, k0])
            held1 = n_axes == 2 and (k1 == i or not free[1, k1])
            for a in range(n_axes):
                k = k0 if a == 0 else k1
                if k == i:               # a wall (or the tool) in front: it stays
                    free[a, i] = False
                    continue
                q = 0.0
                share = weight[a] * hi if film else courant[a] * hi   # sliding on along a
                drop = phi_i - (h[k] + b[k])
                other_held = held1 if a == 0 else held0
                if drop > threshold[a] and (alone[a] or not other_held):
                    q = share                    # it slides on
                    if not free[a, k] and h[k] >= hold * hi:  # held in front, thick
                        q = 0.0                  # enough to hold it back: it stops
                if q < negligible:
                    q = 0.0
                if drop - steepest[a] > negligible:  # steeper than repose: runs down over it
                    q = max(q, min(courant[a] * hi, 0.5 * (drop - steepest[a])))
                if q > 0.0:
                    hk = h[k] + q
                    changed = changed or hk != h[k]
                    if hk > brim[k]:             # full to the wall at the rim: a sink,
                        poured += hk - brim[k]   # what rises above the wall pours out
                        hk = brim[k]
                    h[k] = hk
                    out += q
                    dirty[k] = True          # it holds more: seen again next substep
                free[a, i] = q >= share * (1.0 - 1e-12)
            if out > 0.0:
                h[i] = max(0.0, hi - out)    # rounding only: out never exceeds hi
                changed = changed or h[i] != hi
                sub += out
                dirty[i] = True
                wake_uphill(i)
        moved += sub
        if sub == 0.0:
            break
    return moved, changed, poured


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
