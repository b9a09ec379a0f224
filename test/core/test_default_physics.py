"""The shipped default (TS + avalanche) against the analytic equilibria at the angle of repose
(gib_ros.eval.equilibria): squat and tall cylinders, a cliff and a spike end on their
least-motion equilibria, symmetric scenes stay symmetric, and the settled shape does not
depend on dt or the grid beyond the grid's own error (issue 8)."""
import numpy as np
import pytest

from gib_ros.core import Scene, Simulator
from gib_ros.eval import equilibria as eq
from gib_ros.eval.metrics import max_slope_deg, symmetry_error
from gib_ros.eval.scenes import square_pan

THETA = 40.0                 # fried rice, the default material
RADIUS = 0.04                # m


def pan(n):
    return square_pan(0.3, n, wall_height=0.2)


def settled(spec, dt=1 / 60, max_s=20.0):
    sim = Simulator(spec)
    t = 0.0
    while t < max_s:
        sim.step(dt=dt)
        t += dt
        if sim.settled:
            return sim, t
    raise AssertionError(f"not settled after {max_s} s")


def l1(h, ref, c):
    return float(np.abs(np.asarray(h) - ref).sum()) / float(ref.sum())


def grid(n):
    return Scene.from_dict({**pan(n), "initial": {"preset": "none"}}).container


@pytest.mark.parametrize("aspect, bound", [(0.3, 0.03), (1.0, 0.03), (3.0, 0.01)])
def test_cylinders_end_on_their_least_motion_equilibrium(aspect, bound):
    c = grid(64)
    sim, _ = settled({**pan(64), "initial": {"heights": eq.column(c, RADIUS, aspect * RADIUS)}})
    assert l1(sim.heights, eq.cylinder(c, RADIUS, aspect * RADIUS, THETA), c) < bound
    assert max_slope_deg(sim.heights, c.mask, c.resolution) <= THETA + 0.1
    assert symmetry_error(sim.heights) < 0.01


def test_a_cliff_ends_on_the_ramp_through_its_mid_height():
    c = grid(64)
    sim, _ = settled({**pan(64), "initial": {"heights": eq.layer(c, 0.03, (1.0, 0.0))}})
    assert l1(sim.heights, eq.cliff(c, 0.03, THETA, (1.0, 0.0)), c) < 0.01
    assert max_slope_deg(sim.heights, c.mask, c.resolution) <= THETA + 0.1


@pytest.mark.parametrize("n", [64, 128])
def test_a_spike_ends_on_the_cone_in_about_its_steps(n):
    c = grid(n)
    sim, t = settled({**pan(n), "initial": {"preset": "spike", "volume": 3e-4}})
    assert l1(sim.heights, eq.cone(c, 3e-4, THETA), c) < 0.01
    steps = sim.scene.collapse_options["steps"]
    assert steps <= round(t * 60) <= steps + 3
    assert symmetry_error(sim.heights) < 0.01


@pytest.mark.parametrize("initial", ["cylinder", "cliff"])
def test_the_settled_shape_does_not_depend_on_dt(initial):
    c = grid(64)
    h0 = (eq.column(c, RADIUS, RADIUS) if initial == "cylinder"
          else eq.layer(c, 0.03, (1.0, 0.0)))
    fine, t_fine = settled({**pan(64), "initial": {"heights": h0}}, dt=1 / 240)
    coarse, t_coarse = settled({**pan(64), "initial": {"heights": h0}}, dt=1 / 30)
    assert l1(fine.heights, np.asarray(coarse.heights), c) < 0.005
    assert abs(t_fine - t_coarse) < 0.5                 # about the same seconds


def test_the_settled_shape_does_not_depend_on_the_grid():
    """The same cylinder on 64^2 and 128^2 cells: both end within their grid's error of the
    one equilibrium (the finer the closer)."""
    errors = []
    for n in (64, 128):
        c = grid(n)
        sim, _ = settled({**pan(n), "initial": {"heights": eq.column(c, RADIUS, 0.3 * RADIUS)}})
        errors.append(l1(sim.heights, eq.cylinder(c, RADIUS, 0.3 * RADIUS, THETA), c))
    assert errors[1] <= errors[0] + 1e-3 and errors[1] < 0.01


@pytest.mark.parametrize("n", [41, 64, 100])
def test_symmetric_scenes_stay_symmetric_at_every_grid(n):
    c = grid(n)
    rng = np.random.default_rng(7)
    quarter = rng.uniform(0.0, 0.02, (n // 2 + n % 2, n // 2 + n % 2))
    quarter = np.maximum(quarter, quarter.T)           # symmetric under transposition
    h = np.zeros((n, n))
    h[:quarter.shape[0], :quarter.shape[1]] = quarter
    h = np.maximum(h, h[::-1, :])
    h = np.maximum(h, h[:, ::-1])
    h = np.where(c.mask, h, 0.0)
    sim, _ = settled({**pan(n), "initial": {"heights": h}})
    top = float(np.max(sim.heights))
    final = np.asarray(sim.heights)
    for mirrored in (final[::-1, :], final[:, ::-1], final.T):
        assert np.max(np.abs(final - mirrored)) <= 0.01 * top
