"""Analytic equilibria at the angle of repose, to measure the avalanche stage against.

Each shape is the *least-motion* settled state of a simple initial state on a level pan:
material moves only where a face is steeper than repose theta and rests as soon as it is not,
so the part of the GIB that was already stable stays where it was and what leaves a steep face
lies at its foot, at theta. Heights in m, lengths in m, angles in degrees at the interface (as
in :mod:`gib_ros.eval.metrics`), t = tan(theta) below.

All functions return **cell averages** on a container's grid, (ny, nx) arrays (rows along y,
columns along x, as ``Container.mask``), 0 outside the container: each cell's value is the
mean of the shape over its square, by the midpoint rule on ``samples`` x ``samples``
sub-points (exact for the plane parts, an O((dx / samples)^2) error only in the cells a kink
crosses). So ``sum(h) * dx^2`` is the shape's volume, and an L1 error
``sum |h - h_eq| * dx^2 / V`` measures the settled shape, not the sampling. The initial
states (:func:`column`, :func:`layer`) are cell averages the same way, so an initial state
and its equilibrium hold the same volume to that accuracy.

The shapes assume the pile does not reach a wall (the cone and the cylinder raise ValueError
if theirs would); the cliff's ramp is translation-invariant along the cliff, so it also holds
against walls, provided the container is mirror-symmetric about the cliff line (otherwise
what leaves the top and what fills the foot do not match in volume; that is not checked).
"""
from __future__ import annotations

import math

import numpy as np

from .reference import cone_apex_height

#: Sub-points per cell side for the cell averages (midpoint rule).
SAMPLES = 8


def _sub_grid(container, samples: int):
    """Sub-point coordinates X, Y (ny*s, nx*s) of the container's cells (m)."""
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples: must be an integer >= 1, got {samples!r}")
    s = int(samples)
    dx = float(container.resolution)
    frac = ((np.arange(s) + 0.5) / s - 0.5) * dx
    xs = (np.asarray(container.x, float)[:, None] + frac[None, :]).reshape(-1)
    ys = (np.asarray(container.y, float)[:, None] + frac[None, :]).reshape(-1)
    return np.meshgrid(xs, ys)


def _cell_average(container, values: np.ndarray, samples: int) -> np.ndarray:
    """Average sub-point values (ny*s, nx*s) over each cell; 0 outside the mask."""
    ny, nx = np.shape(container.mask)
    s = int(samples)
    avg = values.reshape(ny, s, nx, s).mean(axis=(1, 3))
    return np.where(container.mask, avg, 0.0)


def _check_inside(container, values: np.ndarray, samples: int, what: str):
    """ValueError if the shape puts material in cells outside the container."""
    ny, nx = np.shape(container.mask)
    s = int(samples)
    per_cell = values.reshape(ny, s, nx, s).max(axis=(1, 3))
    if np.any(per_cell[~np.asarray(container.mask, bool)] > 0.0):
        raise ValueError(f"{what}: the equilibrium reaches the container's wall; this "
                         "analytic shape holds only for a pile clear of the walls")


def _tan(angle_deg) -> float:
    a = float(angle_deg)
    if not 0.0 < a < 90.0:
        raise ValueError(f"angle_deg: must be in (0, 90), got {angle_deg!r}")
    return math.tan(math.radians(a))


def _positive(name, value) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def _centre(container, centre):
    return tuple(container.centre) if centre is None else (float(centre[0]), float(centre[1]))


def cone(container, volume, angle_deg, centre=None, samples: int = SAMPLES) -> np.ndarray:
    """The cone at the angle of repose that a spike of ``volume`` (m^3) settles into.

    Derivation: a spike (all the volume on one cell) is steeper than repose everywhere, and
    the least-motion rest state of a point source is the cone h(r) = max(0, H - r t) about it
    (every radial section at theta, nothing below the foot). Its volume is
    V = integral of 2 pi r (H - r t) dr over [0, H / t] = pi H^3 / (3 t^2), so
    H = (3 V t^2 / pi)^(1/3) (``reference.cone_apex_height``). ``centre`` (x, y, m) defaults
    to the container centre.
    """
    volume = _positive("volume", volume)
    t = _tan(angle_deg)
    cx, cy = _centre(container, centre)
    H = cone_apex_height(volume, angle_deg)
    X, Y = _sub_grid(container, samples)
    vals = np.maximum(H - np.hypot(X - cx, Y - cy) * t, 0.0)
    _check_inside(container, vals, samples, "volume")
    return _cell_average(container, vals, samples)


def column(container, radius, height, centre=None, samples: int = SAMPLES) -> np.ndarray:
    """The initial squat cylinder: h = ``height`` (m) within ``radius`` (m) of ``centre``."""
    radius = _positive("radius", radius)
    height = _positive("height", height)
    cx, cy = _centre(container, centre)
    X, Y = _sub_grid(container, samples)
    vals = np.where(np.hypot(X - cx, Y - cy) < radius, height, 0.0)
    _check_inside(container, vals, samples, "radius")
    return _cell_average(container, vals, samples)


def cylinder_foot_radius(radius, height, angle_deg) -> tuple:
    """(r1, r2) (m): plateau radius and foot radius of the settled squat cylinder
    (r1 = 0 and r2 the cone's foot when no plateau survives). See :func:`cylinder`."""
    R = _positive("radius", radius)
    H = _positive("height", height)
    t = _tan(angle_deg)
    k = H / t                                    # horizontal run of a face of height H
    if k <= math.sqrt(3.0) * R:
        r2 = 0.5 * (k + math.sqrt(4.0 * R * R - k * k / 3.0))
        return (max(r2 - k, 0.0), r2)
    apex = (3.0 * R * R * H * t * t) ** (1.0 / 3.0)
    return (0.0, apex / t)


def cylinder(container, radius, height, angle_deg, centre=None,
             samples: int = SAMPLES) -> np.ndarray:
    """The least-motion equilibrium of a squat cylinder (radius R, height H, m) at theta.

    Derivation: the cylinder's side is vertical, steeper than repose; its top is level and
    stable. Material leaves the rim of the top and comes to rest at the foot, and the face
    ends straight at theta: h(r) = min(H, (r2 - r) t) for r < r2, 0 beyond, a frustum with
    a plateau of radius r1 = r2 - k, k = H / t. Its volume is the cone of apex r2 t minus
    the cone above H: pi t (r2^3 - r1^3) / 3. Setting it to pi R^2 H:
    r2^3 - (r2 - k)^3 = 3 R^2 k, i.e. r2^2 - k r2 + k^2 / 3 - R^2 = 0, so
    r2 = (k + sqrt(4 R^2 - k^2 / 3)) / 2. A plateau survives (r1 >= 0) iff
    k <= sqrt(3) R, i.e. H <= sqrt(3) R t; otherwise everything slides and the rest state
    is the full cone of the cylinder's volume, apex (3 R^2 H t^2)^(1/3) (as :func:`cone`).
    At H = sqrt(3) R t both give the cone of apex H: the shape is continuous in H.
    """
    R = _positive("radius", radius)
    H = _positive("height", height)
    t = _tan(angle_deg)
    r1, r2 = cylinder_foot_radius(R, H, angle_deg)
    top = H if r1 > 0.0 else r2 * t
    cx, cy = _centre(container, centre)
    X, Y = _sub_grid(container, samples)
    vals = np.clip((r2 - np.hypot(X - cx, Y - cy)) * t, 0.0, top)
    _check_inside(container, vals, samples, "radius")
    return _cell_average(container, vals, samples)


def _signed_distance(container, point, normal, samples):
    nx_, ny_ = float(normal[0]), float(normal[1])
    n = math.hypot(nx_, ny_)
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"normal: must be a non-zero 2-vector, got {normal!r}")
    px, py = (tuple(container.centre) if point is None else (float(point[0]), float(point[1])))
    X, Y = _sub_grid(container, samples)
    return ((X - px) * nx_ + (Y - py) * ny_) / n


def layer(container, height, normal, point=None, samples: int = SAMPLES) -> np.ndarray:
    """The initial cliff: a level layer of ``height`` (m) on the side of the line through
    ``point`` (x, y, m; default the container centre) away from ``normal`` (the normal
    points to the bare side)."""
    height = _positive("height", height)
    s = _signed_distance(container, point, normal, samples)
    return _cell_average(container, np.where(s < 0.0, height, 0.0), samples)


def cliff(container, height, angle_deg, normal, point=None,
          samples: int = SAMPLES) -> np.ndarray:
    """The least-motion equilibrium of a straight cliff of ``height`` H (m): the straight
    ramp at theta through the cliff's mid-height.

    Derivation: with s the signed distance from the cliff line (towards the bare side,
    along ``normal``), the layer is h = H for s < 0. The top corner is steeper than
    repose; the settled section is a straight ramp at theta joining the layer to the bare
    bottom, h(s) = clip(H / 2 - s t, 0, H). The volume per unit length of the line it cuts
    from the top corner (s in [-H / (2 t), 0]) is a triangle of area H^2 / (8 t), exactly
    what it fills at the foot (s in [0, H / (2 t)]): crossing the cliff line at mid-height is
    what conserves volume, for any section.
    """
    H = _positive("height", height)
    t = _tan(angle_deg)
    s = _signed_distance(container, point, normal, samples)
    return _cell_average(container, np.clip(0.5 * H - s * t, 0.0, H), samples)


__all__ = ["SAMPLES", "cliff", "column", "cone", "cylinder", "cylinder_foot_radius", "layer"]
