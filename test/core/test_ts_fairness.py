"""§III reduction and decision budgets are fair: equal candidates are taken together, so a
symmetric scene collapses symmetrically and the cone lands on the centre (issue 8)."""
import numpy as np
import pytest

from gib_ros.core import Simulator
from gib_ros.core.ts_collapse import MAX_REDUCED_PER_FRAME, budget_cut, level_tolerance
from gib_ros.eval.metrics import shape_error, symmetry_error
from gib_ros.eval.reference import Grid, cell_centres, cone_heights


def square(n, side=0.26):
    half = side / 2
    return {"shape": "polygon", "vertices": [[-half, -half], [half, -half], [half, half],
                                             [-half, half]]}, side / n


@pytest.mark.parametrize("n", [64, 96])
def test_a_hundred_equal_spikes_collapse_into_one_centred_cone(n):
    container, dx = square(n)
    sim = Simulator({"container": container, "resolution": dx, "initial": {"preset": "none"}})
    h = np.zeros(sim.container.shape)
    c = n // 2                                   # the centre lies between rows/cols c-1, c
    picks = [c - 1 - 2 * k for k in range(5)] + [c + 2 * k for k in range(5)]
    h[np.ix_(picks, picks)] = 1.0
    assert np.count_nonzero(h) == 100 > MAX_REDUCED_PER_FRAME
    h *= 3e-4 / (h.sum() * dx * dx)
    sim.set_heights(h)
    for _ in range(200):
        sim.step()
        if sim.settled:
            break
    assert sim.settled
    final = np.array(sim.heights)
    g = Grid.of(sim.container)
    x, y = cell_centres(g)
    cone = cone_heights(g.mask, x, y, (0.0, 0.0), 3e-4, sim.material.angle_of_repose_deg)
    assert shape_error(final, sim.container, cone, g) < 0.01
    assert symmetry_error(final) < 0.01


def test_the_budget_never_splits_a_level():
    zs = np.array([5.0, 4.0] + [3.0] * 60 + [2.0] * 10)
    tie = level_tolerance(zs)
    assert budget_cut(zs, 48, tie) == 62            # the whole level of 3.0 comes along
    assert budget_cut(zs[:40], 48, tie) == 40
    many = np.array([9.0] + [3.0] * 2000)
    assert budget_cut(many, 48, tie) == 1           # too many equal ones: cut above them
    assert budget_cut(np.full(3000, 3.0), 48, tie) == 0
