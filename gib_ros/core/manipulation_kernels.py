"""The compiled kernels of the manipulation TS (§II.B): the slide's substeps and the pour.

:mod:`gib_ros.core.manipulation_ts` holds the model (what slides, why, and the stage
functions); this module holds the loops, compiled with numba (:mod:`gib_ros.core.compiled`),
one implementation each. Heights in m on the container's cell vector.
"""
from __future__ import annotations

import numpy as np

from .compiled import njit


@njit
def _axis_fluxes(h, b, nbr, courant, threshold, weight, steepest, film_height, negligible,
                 open_face, q):
    """The outflows ``q`` (m, written) of every cell to its neighbour ``nbr[i]`` along one
    axis in this substep (:func:`gib_ros.core.manipulation_ts.slide`): an open face (drop
    past the friction threshold, not onto a thicker column) passes ``courant`` of the
    column (a film under ``film_height`` its ``weight`` share whole); into a jammed column
    no more than levels the two; a face steeper than ``steepest`` runs down half its excess;
    what is below ``negligible`` stops. ``open_face``: scratch (n,) bool."""
    n = h.size
    for i in range(n):
        k = nbr[i]
        open_face[i] = (k != i and (h[i] + b[i]) - (h[k] + b[k]) > threshold
                        and h[i] >= h[k])
    for i in range(n):
        k = nbr[i]
        if k == i:
            q[i] = 0.0
            continue
        hi = h[i]
        drop = (hi + b[i]) - (h[k] + b[k])
        v = 0.0
        if open_face[i]:
            v = weight * hi if hi < film_height else hi * courant
            if not open_face[k]:             # the column in front is jammed
                v = min(v, 0.5 * (hi - h[k]))
        if drop > steepest:                  # steeper than repose: runs down over it
            v = max(v, min(weight * hi, 0.5 * (drop - steepest)))
        q[i] = v if v >= negligible else 0.0


@njit
def slide_substeps(h, b, nbr, courant, threshold, weight, steepest, n_sub, film_height,
                   negligible):
    """Run ``n_sub`` substeps of the slide on ``h`` in place, all fluxes of a substep from
    the same heights (a Jacobi update). Per axis a (rows of the arguments, 1 or 2 axes):
    ``nbr[a]`` the downhill neighbour of each cell (itself at a wall), ``courant[a]``,
    ``threshold[a]`` (friction drop, m), ``weight[a]`` (the axis' share of a film),
    ``steepest[a]`` (the repose drop, m). Stops early once a substep moves nothing.
    Returns (moved height summed over cells and substeps (m), whether any height changed)."""
    n = h.size
    n_axes = nbr.shape[0]
    q = np.zeros((n_axes, n))
    open_face = np.zeros(n, dtype=np.bool_)
    before = h.copy()
    moved = 0.0
    for _ in range(n_sub):
        for a in range(n_axes):
            _axis_fluxes(h, b, nbr[a], courant[a], threshold[a], weight[a], steepest[a],
                         film_height, negligible, open_face, q[a])
        sub = 0.0
        for a in range(n_axes):              # per axis: every outflow, then every inflow
            for i in range(n):
                h[i] -= q[a, i]
                sub += q[a, i]
            for i in range(n):
                h[nbr[a, i]] += q[a, i]
        for i in range(n):
            if h[i] < 0.0:
                h[i] = 0.0                   # rounding only: outflows never exceed h
        moved += sub
        if sub == 0.0:
            break
    changed = False
    for i in range(n):
        if h[i] != before[i]:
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
