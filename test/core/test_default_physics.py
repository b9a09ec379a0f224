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
    # the same seconds: settled is seen in the first frame that moves nothing, so the two
    # differ by less than two coarse frames (with a frame's last avalanche substep cut
    # short, the cliff settled in 0.20 s at 1/240 and 0.43 s at 1/30)
    assert abs(t_fine - t_coarse) < 2 * (1 / 30)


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


def test_frames_shorter_than_a_substep_report_motion_until_it_ends():
    """On a coarse grid at 1 kHz most frames run no avalanche substep (the flow speed sets
    them some 30 ms apart); those frames change no height but are not at rest: ``moved``
    stays True until the state is settled, so "step until nothing moved" still means at
    rest, and the settled field is the one 1/60 s frames reach."""
    spec = {**square_pan(0.2, 20, wall_height=0.2),
            "initial": {"heights": eq.layer(grid_of(0.2, 20), 0.03, (1.0, 0.0))}}
    sim = Simulator(spec)
    unchanged_frames = 0
    for _ in range(20000):
        before = np.array(sim.heights)
        res = sim.step(dt=1e-3)
        if not res.moved:
            break
        unchanged_frames += np.array_equal(np.array(sim.heights), before)
    assert not res.moved and sim.settled and unchanged_frames > 100
    frozen = np.array(sim.heights)
    assert all(sim.step(dt=1e-3).idle for _ in range(50))
    assert np.array_equal(np.array(sim.heights), frozen)
    reference, _ = settled(spec, dt=1 / 60)
    assert l1(frozen, np.asarray(reference.heights), None) < 1e-3


def grid_of(side, n):
    return Scene.from_dict({**square_pan(side, n), "initial": {"preset": "none"}}).container


def test_a_tilted_pile_moves_alike_in_frames_of_any_length():
    """The stages run in passes of 1/60 s on the state's own clock: under a held 25 deg
    tilt, the default heap after 0.5, 1 and 1.5 s is the same to the bit in frames of
    1/240, 1/60, 1/40 and 1/20 s."""
    from gib_ros.core import gravity_from_quaternion, quaternion_from_tilt
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, 25.0))
    runs = {}
    for dt in (1 / 240, 1 / 60, 1 / 40, 1 / 20):
        sim = Simulator()
        seen = {}
        for k in range(1, round(1.5 / dt) + 1):
            sim.step(gravity=g, dt=dt)
            for t in (0.5, 1.0, 1.5):
                if k == round(t / dt):
                    seen[t] = np.array(sim.heights)
        runs[dt] = seen
    ref = runs[1 / 240]
    assert not np.array_equal(ref[0.5], np.asarray(Simulator().heights))   # it moved
    for dt, seen in runs.items():
        for t in seen:
            assert np.array_equal(seen[t], ref[t]), (dt, t)
