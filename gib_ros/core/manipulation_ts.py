"""§II.B The manipulation transformation surface (TS): the GIB slides in a tilted container.

The paper only says the TS is "decided empirically ... from the gravity and the reaction
force" and that a GIB in a tilted container slides to the lower part (Fig. 2). Our reading
(paper notes, §II.B):

* The GIB is one object with one sliding speed ``v`` (m/s) down the bottom's slope. Past
  the bottom-friction angle mu it accelerates, ``dv/dt = g (sin a - cos a tan mu)``; below
  it, friction brakes it to rest. (Coulomb friction on an incline, a = tilt.)
* The TS of one frame is the change a conservative upwind shift of the height field by
  ``v dt`` makes: material leaves every cell downhill, so the TS has a negative lobe uphill
  and a positive lobe downhill and adds up to zero volume (Fig. 2-2).
* A face passes material only where the surface potential ``phi = h + b`` (see
  :mod:`gib_ros.core.gravity`) still falls towards the downhill neighbour by more than the
  friction slope, ``phi_A - phi_B > dx tan(mu) |d|``. A bare or evenly covered bottom
  (``phi`` falls by ``dx tan a``) slides; material that has piled up against the low wall
  jams and rests. So a held tilt reaches a state in which nothing moves, which the
  simulator detects and then skips.
* Walls are closed: nothing crosses into a cell outside the polygon. What rises above the
  wall at the rim pours out (:func:`pour_over_rim`) and is counted as spilled.

The collapse models then keep the surface at the angle of repose against true
horizontal: they act on ``phi``, not on ``h``.
"""
from __future__ import annotations

import math

import numpy as np

GRAVITY = 9.81          # m/s^2
MAX_SLIDE_SPEED = 2.0   # m/s: a skillet's rice never moves faster; bounds the substeps


def slide_speed(v: float, up: np.ndarray, tan_friction: float, dt: float) -> float:
    """New sliding speed (m/s, >= 0) after ``dt`` s under Coulomb friction on the tilt."""
    sin_a = math.hypot(up[0], up[1])
    cos_a = up[2]
    a = GRAVITY * (sin_a - cos_a * tan_friction)
    if a > 0.0:
        return min(MAX_SLIDE_SPEED, v + a * dt)
    return max(0.0, v + a * dt)


# (source slice, destination slice) of the faces between a cell and its neighbour in
# direction +1 or -1 along an axis.
_SLICES = {+1: (slice(None, -1), slice(1, None)), -1: (slice(1, None), slice(None, -1))}


def _axis_flux(h, phi, inside_to, courant, direction, threshold, axis):
    """Upwind flux (m) across the faces along ``axis`` in ``direction`` (+1/-1)."""
    src, dst = _SLICES[direction]
    if axis == 1:
        s, d = (slice(None), src), (slice(None), dst)
    else:
        s, d = (src, slice(None)), (dst, slice(None))
    open_faces = inside_to[s] & (phi[s] - phi[d] > threshold)
    return s, d, np.where(open_faces, courant * h[s], 0.0)


def slide(h: np.ndarray, b: np.ndarray, container, v: float, up: np.ndarray,
          tan_friction: float, dt: float) -> float:
    """Apply one frame of the manipulation TS to ``h`` in place; returns the volume moved (m^3).

    ``v`` is the sliding speed (m/s) for this frame, ``up`` the unit up vector in the
    container frame, ``b`` the bottom elevation (m). Volume is conserved exactly (fluxes
    between inside cells only) and heights stay >= 0 (the outflow Courant numbers add up to
    at most 1 per substep).
    """
    sin_a = math.hypot(up[0], up[1])
    if v <= 0.0 or sin_a < 1e-12:
        return 0.0
    dx = container.resolution
    d = (-up[0] / sin_a, -up[1] / sin_a)            # downhill direction on the bottom
    shift = v * dt / dx                              # cells per frame
    cx, cy = shift * abs(d[0]), shift * abs(d[1])
    n_sub = max(1, int(math.ceil(cx + cy - 1e-12)))
    cx, cy = cx / n_sub, cy / n_sub
    sx, sy = (1 if d[0] > 0 else -1), (1 if d[1] > 0 else -1)
    inside_x = container.neighbour_inside[(0, sx)]
    inside_y = container.neighbour_inside[(sy, 0)]
    thr_x, thr_y = dx * tan_friction * abs(d[0]), dx * tan_friction * abs(d[1])
    moved = 0.0
    for _ in range(n_sub):
        phi = h + b
        flux_terms = []
        if cx > 0.0:
            flux_terms.append(_axis_flux(h, phi, inside_x, cx, sx, thr_x, axis=1))
        if cy > 0.0:
            flux_terms.append(_axis_flux(h, phi, inside_y, cy, sy, thr_y, axis=0))
        sub_moved = 0.0
        for s, dst, q in flux_terms:
            h[s] -= q
            h[dst] += q
            sub_moved += float(q.sum())
        np.maximum(h, 0.0, out=h)        # rounding only: outflows never exceed h
        moved += sub_moved
        if sub_moved == 0.0:
            break
    return moved * container.cell_area


def pour_over_rim(h: np.ndarray, container) -> float:
    """Material above the wall at the rim cells pours out; returns the spilled volume (m^3)."""
    rim = container.rim
    over = h[rim] - container.wall_height
    if not np.any(over > 0.0):
        return 0.0
    excess = np.maximum(over, 0.0)
    h[rim] -= excess
    return float(excess.sum()) * container.cell_area
