"""The reference solver (gib_ros.eval.reference): conservation, positivity, no scan-order
bias, closed walls, the settled slope and the analytic cone (issue 4, item 1)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from gib_ros.eval.reference import (Grid, bottom_from_gravity, cone_apex_height, cone_heights,
                                    relax_step, resample, settle)
from gib_ros.eval.metrics import max_slope_deg, shape_error, symmetry_error

R = 0.13  # m, skillet radius


def disc(dx, radius=R):
    """A centred circular skillet grid: (Grid, x) with x the 1-D cell centres (m)."""
    n = int(math.ceil(radius / dx))
    x = np.arange(-n, n + 1) * dx
    mask = np.hypot(*np.meshgrid(x, x)) <= radius
    return Grid(mask, dx, (float(x[0]), float(x[0]))), x


def spike(grid, volume):
    h = np.zeros(grid.mask.shape)
    c = grid.mask.shape[0] // 2
    h[c, c] = volume / grid.resolution ** 2
    return h


@pytest.fixture(scope="module")
def settled_spike():
    g, x = disc(0.008)
    v = 5e-4
    hs, it, ok = settle(spike(g, v), g.mask, g.resolution, 35.0)
    return g, x, v, hs, it, ok


piles = arrays(np.float64, (9, 11), elements=st.floats(0.0, 0.05))
masks = arrays(np.bool_, (9, 11), elements=st.booleans())


@settings(max_examples=40, deadline=None)
@given(h=piles, m=masks, angle=st.floats(10.0, 60.0), tilt=st.floats(-0.4, 0.4),
       stencil=st.sampled_from([8, 16]), friction=st.sampled_from([None, 10.0]))
def test_one_step_conserves_volume_and_stays_non_negative(h, m, angle, tilt, stencil, friction):
    h = np.where(m, h, 0.0)
    g = Grid(m, 0.01, (0.0, 0.0))
    b = bottom_from_gravity(g, (math.sin(tilt), 0.3 * math.sin(tilt), -math.cos(tilt)))
    new, _ = relax_step(h, m, 0.01, angle, b=b, stencil=stencil, friction_angle_deg=friction)
    assert np.all(new >= 0.0)
    assert np.all(new[~m] == 0.0)                     # walls closed: nothing outside
    v0 = h.sum()
    assert abs(new.sum() - v0) <= 1e-12 * max(v0, 1e-300)


@settings(max_examples=25, deadline=None)
@given(h=piles, angle=st.floats(15.0, 50.0))
def test_settle_conserves_volume_and_leaves_no_steep_slope(h, angle):
    m = np.ones(h.shape, dtype=bool)
    m[0, :3] = False                                  # a notch in the wall
    h = np.where(m, h, 0.0)
    hs, it, ok = settle(h, m, 0.01, angle, tol=1e-12, max_iter=20000)
    assert ok
    assert abs(hs.sum() - h.sum()) <= 1e-12 * max(h.sum(), 1e-300)
    assert np.all(hs >= 0.0)
    if h.sum() > 0:
        assert max_slope_deg(hs, m, 0.01) <= angle + 0.5


def test_settle_converges_on_denormal_heights():
    """All heights 5e-324 m: tol * total underflows to 0, and a step that moves nothing
    still counts as converged (a hypothesis seed once found this)."""
    m = np.ones((6, 6), dtype=bool)
    h = np.full((6, 6), 5e-324)
    hs, it, ok = settle(h, m, 0.01, 30.0, tol=1e-12, max_iter=50)
    assert ok and it == 1 and np.array_equal(hs, h)


def test_jacobi_update_has_no_scan_order_bias():
    """Mirroring the input mirrors the output (to rounding): no in-place sweep direction."""
    rng = np.random.default_rng(3)
    h = rng.uniform(0, 0.03, (15, 17))
    m = np.ones_like(h, dtype=bool)
    a, _, _ = settle(h, m, 0.01, 30.0, max_iter=300)
    b, _, _ = settle(h[:, ::-1], m, 0.01, 30.0, max_iter=300)
    c, _, _ = settle(h[::-1, :], m, 0.01, 30.0, max_iter=300)
    assert np.allclose(a, b[:, ::-1], rtol=0, atol=1e-12)
    assert np.allclose(a, c[::-1, :], rtol=0, atol=1e-12)


def test_level_layer_on_a_gentle_tilt_stays_and_slides_past_the_friction_angle():
    g, x = disc(0.01)
    h = np.where(g.mask, 0.01, 0.0)
    tilt = math.radians(15.0)
    b = bottom_from_gravity(g, (math.sin(tilt), 0.0, -math.cos(tilt)))
    held, it, ok = settle(h, g.mask, g.resolution, 35.0, b=b)
    assert ok and np.array_equal(held, h)             # 15 deg < repose 35 deg, no sliding
    slid, it, ok = settle(h, g.mask, g.resolution, 35.0, b=b, friction_angle_deg=10.0,
                          max_iter=50000)
    X = np.meshgrid(x, x)[0]
    assert ok
    assert (slid * X).sum() / slid.sum() > 0.05       # centroid moved downhill (+x), m
    assert abs(slid.sum() - h.sum()) <= 1e-12 * h.sum()
    assert max_slope_deg(slid, g.mask, g.resolution,
                         gravity=(math.sin(tilt), 0.0, -math.cos(tilt))) <= 35.0 + 0.5


def test_settled_spike_matches_the_analytic_cone(settled_spike):
    g, x, v, hs, it, ok = settled_spike
    assert ok
    assert abs(hs.sum() * g.resolution ** 2 - v) <= 1e-12 * v
    apex = cone_apex_height(v, 35.0)
    assert abs(hs.max() / apex - 1.0) < 0.03
    cone = cone_heights(g.mask, x, x, (0.0, 0.0), v, 35.0)
    assert shape_error(hs, g, cone, g) < 0.05
    assert max_slope_deg(hs, g.mask, g.resolution) <= 35.0 + 0.5
    assert max_slope_deg(hs, g.mask, g.resolution) > 35.0 - 2.0   # it is a heap, not a puddle
    assert symmetry_error(hs) < 1e-9


def test_cone_heights_volume_and_apex():
    g, x = disc(0.002)
    v = 3e-4
    cone = cone_heights(g.mask, x, x, (0.0, 0.0), v, 40.0)
    assert abs(cone.sum() * g.resolution ** 2 - v) <= 1e-12 * v
    assert abs(cone.max() / cone_apex_height(v, 40.0) - 1.0) < 0.01
    assert np.all(cone[~g.mask] == 0.0)
    # a cone too big for the skillet is cut by the wall but keeps its volume
    big = cone_heights(g.mask, x, x, (0.05, 0.0), 4e-3, 40.0)
    assert abs(big.sum() * g.resolution ** 2 - 4e-3) <= 1e-12 * 4e-3


def test_resample_keeps_volume_and_block_averages_nested_grids():
    rng = np.random.default_rng(0)
    fine = Grid(np.ones((12, 18), dtype=bool), 0.001, (0.0005, 0.0005))
    coarse = Grid(np.ones((4, 6), dtype=bool), 0.003, (0.0015, 0.0015))
    h = rng.uniform(0, 1, (12, 18))
    c = resample(h, fine, coarse)
    assert np.allclose(c, h.reshape(4, 3, 6, 3).mean(axis=(1, 3)), rtol=0, atol=1e-12)
    g1, _ = disc(0.004)
    g2, _ = disc(0.0063)
    h1 = np.where(g1.mask, rng.uniform(0, 1, g1.mask.shape), 0.0)
    h2 = resample(h1, g1, g2)
    assert abs(h2.sum() * g2.resolution ** 2 - h1.sum() * g1.resolution ** 2) <= 1e-12 * \
        h1.sum() * g1.resolution ** 2
    assert np.all(h2[~g2.mask] == 0.0)
    assert np.allclose(resample(h1, g1, g1), h1, rtol=0, atol=1e-12)


def _model_settled(model, name, dx):
    """A core model's settled heights for a bench scene at cell size dx: (heights, Container)."""
    from gib_ros.core import Scene, Simulator
    from gib_ros.eval.metrics import settle_simulator
    from gib_ros.bench.accuracy import DT, scene_gravity, scene_initial
    sim = Simulator(Scene.from_dict({"resolution": dx, "collapse_model": model,
                                     "initial": scene_initial(name)}))
    schedule, g = scene_gravity(name)
    settle_simulator(sim, gravity=g, dt=DT, schedule=schedule, max_frames=1500)
    return np.array(sim.heights), sim.container


def test_reference_and_both_models_converge_under_a_held_tilt():
    """Issue 4: halving the cell size (26 mm -> 13 mm) changes the reference's settled shape
    (L1 / volume, the fine result remapped onto the coarse grid) by less than a tenth, on the
    pile tilted by 25 deg and held (no analytic shape there; the reference: 0.09), and
    halving it again (13 mm -> 6.5 mm) either model's by less than a fifth: 0.050 for the
    TS model and 0.157 for the conventional one (6.5 -> 3.25 mm: 0.029 and 0.126). The slide
    now jams a heap where it meets what holds it instead of levelling it on into an even
    layer, so a shape keeps more of how it got there: at 26 -> 13 mm, 10 to 20 cells across
    the skillet, the models change by 0.146 and 0.261 (0.086 and 0.165 with the levelling,
    0.46 and 0.33 with the slide that let a column pour onto a jammed one and took its
    Courant number from the frame).
    On a level skillet the TS model lays a cone whose shape hardly depends on dx, so there
    the analytic cone, not the relaxation, is the yardstick (gib_ros.bench.accuracy)."""
    from gib_ros.bench.accuracy import reference_run
    dx = 0.026
    coarse, fine = reference_run("tilt_held", dx), reference_run("tilt_held", dx / 2)
    assert coarse[4] and fine[4]
    assert shape_error(coarse[0], coarse[1], fine[0], fine[1]) < 0.1
    for model in ("ts", "local"):
        hc, cc = _model_settled(model, "tilt_held", dx / 2)
        hf, cf = _model_settled(model, "tilt_held", dx / 4)
        assert shape_error(hc, cc, hf, cf) < 0.2, model
