"""Accuracy metrics for the settled shapes of the two models (paper §II.C and §III) against the
reference (:mod:`gib_ros.eval.reference`) and against the angle-of-repose physics.

Every metric is a plain function of arrays (heights in m, cell size in m), so it works on the
core's Simulator, on the reference and on analytic shapes alike. Degrees at the interface.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import time

import numpy as np

from ..core import Scene, Simulator
from ..core.container import Container
from ..core.gravity import STANDARD_GRAVITY
from .reference import Grid, resample, settle, stencil_offsets, bottom_from_gravity

__all__ = ["shape_error", "max_slope_deg", "volume_drift", "symmetry_error",
           "potential_energy", "SettleRun", "settle_simulator", "reference_settled",
           "error_against_reference", "STANDARD_GRAVITY"]


def shape_error(h, grid, h_ref, grid_ref) -> float:
    """Settled-shape error: L1 height difference times cell area, normalised by volume.

        error = sum over cells |h - R(h_ref)| * dx^2 / (sum h_ref * dx_ref^2)

    on the grid of h (cell size dx = grid.resolution), where R is
    ``reference.resample``: a conservative area-weighted remap of h_ref onto h's grid (exact
    square-cell overlaps; volume that falls outside the mask at the rim is put back by a
    uniform rescale), so R(h_ref) has h_ref's volume. grid and grid_ref are anything with
    .mask, .resolution (m), .origin (m) (a core Container or a reference.Grid). If the two
    grids are the same, R is the identity. Dimensionless; 0 = the same shape, 2 = disjoint.
    """
    g, gr = Grid.of(grid), Grid.of(grid_ref)
    vol_ref = float(np.sum(np.where(gr.mask, h_ref, 0.0))) * gr.resolution ** 2
    if vol_ref <= 0.0:
        raise ValueError("the reference holds no volume")
    same = (g.mask.shape == gr.mask.shape and math.isclose(g.resolution, gr.resolution)
            and np.allclose(g.origin, gr.origin))
    r = np.where(gr.mask, h_ref, 0.0) if same else resample(h_ref, gr, g)
    diff = np.abs(np.where(g.mask, h, 0.0) - r)
    return float(diff.sum()) * g.resolution ** 2 / vol_ref


#: The neighbours a face's slope is measured over by default: 16 (axes, diagonals and knight
#: moves) read a plane's true slope to within 1 - cos 13.3 deg whatever its direction; the 8
#: nearest underrate a face whose fall line lies between an axis and a diagonal by up to
#: 1 - cos 22.5 deg.
SLOPE_STENCIL = 16


def max_slope_deg(h, mask, dx, gravity=None, stencil=SLOPE_STENCIL) -> float:
    """Steepest settled face (deg) against the current gravity: the largest angle to true
    horizontal of the segment between the surface points of two neighbouring cells, over
    pairs of cells inside ``mask`` whose upper point holds material (a bare bottom above a
    pile has nothing that could fall, so it is no face).

    ``h``: heights (rows, cols, m, row 0 at the smallest y); ``dx``: cell size (m);
    ``gravity``: gravity in the container frame (any length; None: level). With u = -g/|g|
    the surface point (x, y, h) of a cell lies at the true height u . (x, y, h), so a pair
    at grid distance d with height step dh has the angle asin(|u . (d, dh)| / |(d, dh)|),
    exact for any tilt (on a level container atan(|dh| / d)). stencil=8: the 4 axis
    neighbours (d = dx) and the 4 diagonals (d = dx sqrt 2); 16 (the default,
    SLOPE_STENCIL) adds the knight moves (d = dx sqrt 5). Compare with the angle of
    repose. 0 for no pairs.
    """
    h = np.asarray(h, dtype=float)
    mask = np.asarray(mask, dtype=bool)
    u = np.array([0.0, 0.0, 1.0]) if gravity is None else -np.asarray(gravity, dtype=float)
    u = u / np.linalg.norm(u)
    ny, nx = h.shape
    best = 0.0
    for oy, ox, dist in stencil_offsets(stencil):
        a = (slice(0, ny - oy), slice(max(0, -ox), nx - max(0, ox)))
        c = (slice(oy, ny), slice(max(0, ox), nx - max(0, -ox)))
        dh = h[c] - h[a]                                 # segment from a to c: (ox, oy) dx, dh
        rise = u[0] * ox * dx + u[1] * oy * dx + u[2] * dh
        upper_holds = np.where(rise >= 0.0, h[c], h[a]) > 0.0
        ok = mask[a] & mask[c] & upper_holds
        if ok.any():
            sine = np.abs(rise[ok]) / np.sqrt((dist * dx) ** 2 + dh[ok] ** 2)
            best = max(best, float(np.max(sine)))
    return math.degrees(math.asin(min(1.0, best)))


def volume_drift(volume, initial_volume, spilled=0.0) -> float:
    """Relative volume drift: (volume + spilled - initial_volume) / initial_volume, all m^3.
    Spilled volume is counted as kept (it left through the rim, it was not lost)."""
    if initial_volume <= 0.0:
        raise ValueError("initial_volume must be > 0")
    return (float(volume) + float(spilled) - float(initial_volume)) / float(initial_volume)


def symmetry_error(h) -> float:
    """Symmetry error of a pile centred on a symmetric grid: the largest of
    max|h - mirror_x(h)|, max|h - mirror_y(h)| and (square arrays only) max|h - rot90(h)|,
    as a fraction of max h. 0 for a perfectly symmetric shape (and for an empty one)."""
    h = np.asarray(h, dtype=float)
    top = float(h.max()) if h.size else 0.0
    if top <= 0.0:
        return 0.0
    diffs = [np.abs(h - h[:, ::-1]).max(), np.abs(h - h[::-1, :]).max()]
    if h.shape[0] == h.shape[1]:
        diffs.append(np.abs(h - np.rot90(h)).max())
    return float(max(diffs)) / top


def potential_energy(h, dx, density, g=STANDARD_GRAVITY, b=None) -> float:
    """Potential energy (J) of the GIB above the bottom: sum over cells of
    rho g h^2 / 2 * dx^2 on a level container, and rho g ((h + b)^2 - b^2) / 2 * dx^2 with a
    bottom elevation b (m), i.e. the energy of columns from b to h + b. density rho in
    kg/m^3, g in m/s^2, h and dx in m. Issue 4: on a level container it must never rise."""
    h = np.asarray(h, dtype=float)
    if b is None:
        e = h * h
    else:
        b = np.asarray(b, dtype=float)
        # = (h + b)^2 - b^2, without the cancellation at tiny h (3.6e-62 m films read as
        # rising energy)
        e = h * (h + 2.0 * b)
    return 0.5 * float(density) * float(g) * float(e.sum()) * dx * dx


@dataclass
class SettleRun:
    """Result of settle_simulator: frames stepped, wall time (s), settled (bool), and the
    frames per second of wall time while stepping (steps_per_s)."""
    frames: int
    seconds: float
    settled: bool
    steps_per_s: float


def settle_simulator(sim, gravity=(0.0, 0.0, -1.0), dt=1.0 / 60.0, k=3, max_frames=3000,
                     max_seconds=None, schedule=()) -> SettleRun:
    """Frames and wall time to settle: step ``sim`` (a core Simulator) with time step dt (s),
    first once per gravity vector of ``schedule`` (container frame; a tilt that moves), then
    with ``gravity`` held, until ``res.moved`` is False for k consecutive frames after the
    schedule ended, or max_frames frames (schedule included), or max_seconds of wall time.

    frames: the frames up to and including the last one that moved (the k quiet frames that
    confirm it are not counted). seconds: wall time (time.perf_counter) from the start to the
    end of the last frame that moved or was scheduled, when it settled; else of every frame
    stepped. steps_per_s: those frames / seconds, the frame rate while the model is at work
    (the quiet frames of a settled Simulator are idle and nearly free; counting them would
    flatter it). A run that never moved reports all its frames and time.
    """
    quiet = 0
    frames = 0
    last_moved = 0
    t0 = time.perf_counter()
    t_busy = t0
    schedule = list(schedule)
    while frames < max_frames:
        scheduled = frames < len(schedule)
        g = schedule[frames] if scheduled else gravity
        res = sim.step(gravity=g, dt=dt)
        frames += 1
        if res.moved or scheduled:
            t_busy = time.perf_counter()
        if res.moved:
            quiet = 0
            last_moved = frames
        elif not scheduled:
            quiet += 1
            if quiet >= k:
                break
        if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
            break
    settled = quiet >= k
    busy_frames = max(last_moved, len(schedule) if settled else 0)
    if settled and busy_frames > 0:
        n, seconds = busy_frames, t_busy - t0
    else:
        n, seconds = frames, time.perf_counter() - t0
    return SettleRun(frames=last_moved, seconds=seconds, settled=settled,
                     steps_per_s=n / seconds if seconds > 0 else float("inf"))


def reference_settled(h, grid, angle_deg, ref_resolution=None, gravity=None,
                      friction_angle_deg=None, vertices=None, wall_height=1.0, **settle_kw):
    """The reference's settled shape for the initial heights h on grid (m).

    h is moved onto a finer grid of cell size ref_resolution (m; default grid.resolution / 2)
    with reference.resample (volume kept), the reference relaxation settles it there (bottom
    b from gravity if gravity is given, reference.bottom_from_gravity) and the result comes
    back as (heights on the fine grid, fine Grid, iterations, converged). The fine grid is a
    core Container built from `vertices` (the container polygon) when given, otherwise the
    same extent as grid subdivided, with the mask taken from grid's mask at the fine centres.
    """
    g = Grid.of(grid)
    dx_f = g.resolution / 2.0 if ref_resolution is None else float(ref_resolution)
    if vertices is not None:
        fine = Grid.of(Container.build(vertices, wall_height, dx_f))
    else:
        fine = _subdivided(g, dx_f)
    h_f = resample(h, g, fine)
    b = None if gravity is None else bottom_from_gravity(fine, gravity)
    hs, it, ok = settle(h_f, fine.mask, dx_f, angle_deg, b=b,
                        friction_angle_deg=friction_angle_deg, **settle_kw)
    return hs, fine, it, ok


def _subdivided(g, dx_f):
    ny, nx = g.mask.shape
    lo_x = g.origin[0] - g.resolution / 2
    lo_y = g.origin[1] - g.resolution / 2
    nfx = int(math.ceil(nx * g.resolution / dx_f - 1e-9))
    nfy = int(math.ceil(ny * g.resolution / dx_f - 1e-9))
    xs = lo_x + dx_f * (np.arange(nfx) + 0.5)
    ys = lo_y + dx_f * (np.arange(nfy) + 0.5)
    ix = np.clip(np.floor((xs - lo_x) / g.resolution).astype(int), 0, nx - 1)
    iy = np.clip(np.floor((ys - lo_y) / g.resolution).astype(int), 0, ny - 1)
    return Grid(g.mask[np.ix_(iy, ix)], dx_f, (float(xs[0]), float(ys[0])))


def error_against_reference(scene, ref_resolution=None, gravity=(0.0, 0.0, -1.0),
                            dt=1.0 / 60.0, max_frames=3000, k=3, details=False):
    """Settled-shape error (shape_error) of a model against the reference, for one scene.

    scene: a scene dict (Scene.from_dict), a core Scene, or a core Simulator (whose *initial*
    heights are used; it is reset first). The model is stepped under the fixed gravity
    (container frame) until it settles (settle_simulator); the reference starts from the
    same initial heights moved onto a grid of ref_resolution (m; default the model's dx / 2:
    on the default pile, dx / 3 gave the same error to 0.001 at 317 to 2000 vertices for
    about three times the time)
    over the same container polygon, settles with the material's angle of repose and
    bottom-friction angle, and is remapped onto the model's grid for the L1 comparison.
    Returns the error (dimensionless), or with details=True a dict with "error",
    "max_slope_deg", "settle_frames", "settle_s", "settled", "ref_resolution",
    "ref_iterations".
    """
    if isinstance(scene, dict):
        sim = Simulator(Scene.from_dict(scene))
    elif isinstance(scene, Scene):
        sim = Simulator(scene)
    else:
        sim = scene
    sim.reset()
    c, m = sim.container, sim.material
    h0 = np.array(sim.heights, dtype=float)
    run = settle_simulator(sim, gravity=gravity, dt=dt, k=k, max_frames=max_frames)
    level = gravity is None or (gravity[0] == 0.0 and gravity[1] == 0.0)
    ref_g = None if level else gravity
    dx_f = c.resolution / 2.0 if ref_resolution is None else float(ref_resolution)
    hr, fine, it, _ = reference_settled(h0, c, m.angle_of_repose_deg, dx_f, gravity=ref_g,
                                        friction_angle_deg=m.friction_angle_deg,
                                        vertices=c.vertices, wall_height=c.wall_height)
    err = shape_error(sim.heights, c, hr, fine)
    if not details:
        return err
    return {"error": err, "max_slope_deg": max_slope_deg(sim.heights, c.mask, c.resolution,
                                                         None if level else gravity),
            "settle_frames": run.frames, "settle_s": run.seconds, "settled": run.settled,
            "ref_resolution": dx_f, "ref_iterations": it}
