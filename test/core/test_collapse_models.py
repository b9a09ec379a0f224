"""§II.B, §II.C and §III behaviour: stability at the angle of repose, settling, symmetry,
the progress knob, sliding under tilt, and the paper's rules on hand-made fields."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from gib_ros.core import Container, Simulator, gravity_from_quaternion, quaternion_from_tilt
from gib_ros.core import ts_search
from gib_ros.core.local_collapse import LocalCollapse
from gib_ros.core.scene import Scene
from gib_ros.core.ts_collapse import TSCollapse


def settle(sim, gravity=None, budget=5000):
    """Frames until a frame moves nothing (the state is settled)."""
    for frame in range(1, budget + 1):
        if not sim.step(gravity=gravity).moved:
            return frame
    raise AssertionError(f"did not settle in {budget} frames")


def symmetry_error(h):
    """Largest of the mirror-x, mirror-y and 90-degree-rotation differences / max height."""
    return max(np.abs(h - h[::-1]).max(), np.abs(h - h[:, ::-1]).max(),
               np.abs(h - np.rot90(h)).max()) / h.max()


def analytic_apex(volume, material):
    return (3.0 * volume * material.tan_repose ** 2 / math.pi) ** (1.0 / 3.0)


@pytest.mark.parametrize("model", ["ts", "local"])
def test_a_cone_at_the_angle_of_repose_does_not_collapse(model):
    mat = Scene.from_dict({}).material
    sim = Simulator({"collapse_model": model, "resolution": 0.0065,
                     "initial": {"preset": "pile", "angle_deg": mat.angle_of_repose_deg,
                                 "volume": 3e-4}})
    before = sim.heights.copy()
    for _ in range(50):
        res = sim.step()
        assert res.events == [] and not res.moved
    assert np.array_equal(sim.heights, before)


def first_ratio(sim, model):
    """R of the highest final vertex candidate of ``sim``'s heights (level container)."""
    h = sim.container.cells.gather(np.array(sim.heights))
    idx = np.nonzero(model.candidates(h, h))[0]
    apex = model.reduce(h, h, idx, sim.material.tan_repose)[0]
    return model.decide(apex, h, None, sim.material.tan_repose)[0]


def test_the_cone_at_repose_has_ratio_exactly_one():
    sim = Simulator({"resolution": 0.0065,
                     "initial": {"preset": "pile", "angle_deg": 40.0, "volume": 3e-4}})
    model = TSCollapse(sim.container)
    assert first_ratio(sim, model) == pytest.approx(1.0, abs=1e-12)
    steeper = Simulator({"resolution": 0.0065,
                         "initial": {"preset": "pile", "angle_deg": 55.0, "volume": 3e-4}})
    assert first_ratio(steeper, model) < 0.9


@pytest.mark.parametrize("resolution", [0.005, 0.0065])
def test_a_spike_settles_to_the_cone_of_its_volume(resolution):
    sim = Simulator({"resolution": resolution, "initial": {"preset": "spike", "volume": 3e-4}})
    events = []
    for _ in range(400):
        events += sim.step().events
    assert events and all(e.model == "ts" and e.ratio < 1.0 for e in events)
    assert sim.settled
    apex = sim.heights.max()
    expected = analytic_apex(sim.initial_volume, sim.material)
    assert abs(apex - expected) / expected < 0.10, (apex, expected)
    assert abs(sim.volume - sim.initial_volume) / sim.initial_volume < 1e-12


def test_collapse_events_carry_every_field():
    sim = Simulator({"initial": {"preset": "spike", "volume": 3e-4}})
    event = sim.step().events[0]
    d = event.to_dict()
    assert set(d) >= {"kind", "x", "y", "apex_height", "radius", "ratio", "volume", "steps",
                      "model"}
    assert d["kind"] == "collapse" and d["steps"] == sim.scene.collapse_options["steps"]
    assert abs(d["x"]) < 1e-9 and abs(d["y"]) < 1e-9
    assert d["apex_height"] == pytest.approx(sim.scene.initial.max())
    assert 0 < d["ratio"] < 1 and d["volume"] > 0 and d["radius"] > 0


def test_a_symmetric_pile_stays_symmetric_in_the_proposed_model():
    sim = Simulator({"resolution": 0.0065,
                     "initial": {"preset": "pile", "angle_deg": 65.0, "volume": 4e-4}})
    worst = 0.0
    for _ in range(200):
        sim.step()
        worst = max(worst, symmetry_error(sim.heights))
    assert worst < 0.01


def test_the_conventional_models_symmetry_figure_is_reported(capsys):
    sim = Simulator({"collapse_model": "local", "resolution": 0.0065,
                     "initial": {"preset": "pile", "angle_deg": 65.0, "volume": 4e-4}})
    worst = 0.0
    for _ in range(200):
        sim.step()
        worst = max(worst, symmetry_error(sim.heights))
    print(f"conventional model symmetry error: {worst:.3f} of the maximum height")
    # the scan order and the centre-ward neighbours break the symmetry (paper notes, §II.C)
    assert worst > 0.01


def test_settle_time_follows_the_progress_knob():
    frames = []
    for steps in (2, 6, 20):
        sim = Simulator({"resolution": 0.0065, "collapse_options": {"steps": steps},
                         "initial": {"preset": "spike", "volume": 3e-4}})
        frames.append(settle(sim))
    assert frames[0] < frames[1] < frames[2]
    assert frames[2] >= 5 * frames[0]


def test_conventional_settle_time_depends_on_the_resolution():
    frames = {}
    for res in (0.013, 0.0065, 0.004):
        sim = Simulator({"collapse_model": "local", "resolution": res,
                         "initial": {"preset": "spike", "volume": 3e-4}})
        frames[res] = settle(sim)
    assert frames[0.004] > frames[0.013]


def centre_of_mass(sim):
    X, Y = sim.container.grid_xy()
    h = sim.heights
    return np.array([(X * h).sum(), (Y * h).sum()]) / h.sum()


@pytest.mark.parametrize("model", ["ts", "local"])
def test_a_tilt_past_friction_moves_material_downhill(model):
    sim = Simulator({"collapse_model": model})
    settle(sim)
    start = centre_of_mass(sim)
    tilt = sim.material.friction_angle_deg + 8.0
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, tilt))     # pitch: x goes down
    for _ in range(120):
        sim.step(gravity=g)
    moved = centre_of_mass(sim) - start
    downhill = g[:2] / np.linalg.norm(g[:2])
    assert moved @ downhill > 0.02                     # metres towards the low wall
    assert abs(moved @ np.array([-downhill[1], downhill[0]])) < 0.3 * (moved @ downhill)


@pytest.mark.parametrize("model", ["ts", "local"])
def test_a_tilt_below_friction_does_not_slide_a_flat_layer(model):
    sim = Simulator({"collapse_model": model, "initial": {"preset": "flat", "volume": 3e-4}})
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, sim.material.friction_angle_deg - 5.0))
    for _ in range(60):
        sim.step(gravity=g)
    assert sim.slide_speed == 0.0
    assert np.linalg.norm(centre_of_mass(sim)) < 1e-3


@pytest.mark.parametrize("model", ["ts", "local"])
def test_a_level_container_moves_nothing_that_is_stable(model):
    sim = Simulator({"collapse_model": model})
    settle(sim)
    before = sim.heights.copy()
    for _ in range(100):
        res = sim.step(gravity=(0.0, 0.0, -9.81))
        assert not res.moved and res.events == []
    assert np.array_equal(sim.heights, before)
    assert res.idle


def test_a_held_tilt_comes_to_rest():
    sim = Simulator()
    g = gravity_from_quaternion(*quaternion_from_tilt(25.0, 0.0))
    frames = settle(sim, gravity=g, budget=3000)
    assert sim.step(gravity=g).idle and frames < 3000


# -- the paper's rules on hand-made fields ---------------------------------------------

def square_scene(n=7, dx=0.01):
    half = n * dx / 2
    return Scene.from_dict({"container": {"shape": "polygon",
                                          "vertices": [[-half, -half], [half, -half],
                                                       [half, half], [-half, half]]},
                            "resolution": dx, "initial": {"preset": "none"}})


def test_candidates_follow_eqs_2_and_3():
    scene = square_scene()
    model = TSCollapse(scene.container)
    grid = np.zeros(scene.container.shape)
    grid[3, 3] = 1.0                           # a peak: higher than both means
    grid[1, 1:6] = 0.5                         # a ridge along x: not higher than its x-mean
    cells = scene.container.cells
    h = cells.gather(grid)
    cand = cells.scatter(model.candidates(h, h), np.zeros(grid.shape, dtype=bool))
    assert cand[3, 3] and not cand[1, 3] and cand[1, 1] and cand[1, 5]
    assert not cand[0, 0]                      # bare bottom is never a candidate


def test_reduction_drops_candidates_inside_the_cone_of_a_higher_one():
    scene = square_scene(n=21)
    model = TSCollapse(scene.container)
    tan = math.tan(math.radians(40.0))
    grid = np.zeros(scene.container.shape)
    grid[10, 10] = 0.1                         # P
    grid[10, 12] = 0.1 - 2 * 0.01 * tan - 0.01  # Q1: below P's cone
    grid[10, 18] = 0.1 - 8 * 0.01 * tan + 0.02  # Q2: above P's cone
    h = scene.container.cells.gather(grid)
    idx = np.nonzero(model.candidates(h, h))[0]
    kept = [(round(x / 0.01), round(y / 0.01)) for x, y, *_ in model.reduce(h, h, idx, tan)]
    assert kept == [(0, 0), (8, 0)]


def test_conventional_rule_sets_the_cells_taking_part_to_their_mean():
    dx = 0.01                                  # one row of two cells: each is the other's s1
    container = Container.build([[-dx, -dx / 2], [dx, -dx / 2], [dx, dx / 2], [-dx, dx / 2]],
                                0.05, dx)
    assert container.shape == (1, 2)           # a Scene needs 3 cells across; a Container does not
    rule = LocalCollapse(container)
    h = np.array([0.05, 0.0])                  # the inside cells, in scan order
    moved, changed = rule.relax(h, None, math.tan(math.radians(30.0)), 1)
    assert h[0] == pytest.approx(0.025) and h[1] == pytest.approx(0.025)
    assert moved == pytest.approx(0.025) and changed.all()
    h = np.array([0.05, 0.0])
    rule.relax(h, None, 10.0, 1)         # rule d): below the threshold nothing moves
    assert h.tolist() == [0.05, 0.0]


def test_conventional_rule_moves_material_away_from_the_centre_only():
    scene = square_scene(n=5)
    rule = LocalCollapse(scene.container)
    cells = scene.container.cells
    grid = np.zeros(scene.container.shape)
    grid[2, 3] = 0.05                          # right of the centre cell (2, 2)
    h = cells.gather(grid)
    rule.relax(h, None, math.tan(math.radians(30.0)), 3)
    grid = cells.scatter(h, np.zeros(grid.shape))
    assert grid.sum() == pytest.approx(0.05)
    assert grid[2, 2] == 0.0 and grid[:, :3].sum() == 0.0 and grid[2, 4] > 0.0


def test_conventional_rule_leaves_a_step_exactly_at_the_threshold():
    """Rule d) is strict (d_s > t moves): a step of exactly t = dx tan(theta) is a slope at
    the angle of repose, which is stable."""
    scene = square_scene(n=5)
    rule = LocalCollapse(scene.container)
    tan = math.tan(math.radians(30.0))
    t = scene.container.resolution * tan
    grid = np.zeros(scene.container.shape)
    grid[2, 3] = t                             # one step of exactly t next to the centre
    h = scene.container.cells.gather(grid)
    before = h.copy()
    assert rule.relax(h, None, tan, 3) == (0.0, None)
    assert np.array_equal(h, before)
    grid[2, 3] = t * (1.0 + 1e-9)              # just past it: it moves
    h = scene.container.cells.gather(grid)
    assert rule.relax(h, None, tan, 3)[0] > 0.0


@pytest.mark.parametrize("where", ["last", "first"])
def test_conventional_rule_takes_nothing_from_a_cell_that_is_no_neighbour(where):
    """A heap in an outermost cell (the first or last in scan order) stays: nothing lies
    further from the centre, and a missing neighbour (the centre line) is no source."""
    scene = square_scene(n=5)
    rule = LocalCollapse(scene.container)
    h = np.zeros(scene.container.n_cells)
    h[-1 if where == "last" else 0] = 0.05
    before = h.copy()
    assert rule.relax(h, None, math.tan(math.radians(30.0)), 4) == (0.0, None)
    assert np.array_equal(h, before)


@pytest.mark.parametrize("passes", [1, 3])
def test_conventional_passes_option_sets_the_passes_per_frame(passes):
    """collapse_options passes (§II.C) is what a frame runs: reported as the event's steps,
    and one pass moves a spike less than three."""
    spec = {"collapse_model": "local", "avalanche": False, "resolution": 0.01,
            "initial": {"preset": "spike", "volume": 2e-4}}
    sim = Simulator({**spec, "collapse_options": {"passes": passes}})
    res = sim.step()
    assert [e.steps for e in res.events] == [passes]
    if passes == 1:
        more = Simulator({**spec, "collapse_options": {"passes": 3}})
        assert more.step().collapsed_volume > res.collapsed_volume


def test_a_ts_that_ends_exactly_level_lowers_the_energy():
    """E(t) is convex: a slope of 0 at t = 1 (the TS lands exactly on the level) still means
    E fell all along (the lowers_energy docstring's "<= 0")."""
    h = np.array([1.0, 0.0])
    delta = np.array([-0.5, 0.5])
    assert TSCollapse.lowers_energy(h, None, delta)
    assert TSCollapse.lowers_energy(h, np.array([0.25, 0.25]), delta)
    assert not TSCollapse.lowers_energy(h, None, -delta)          # uphill


def test_a_ts_with_nowhere_to_put_the_material_changes_nothing():
    from gib_ros.core.ts_collapse import apply_surface
    h = np.array([0.2, 0.1, 0.0])
    assert apply_surface(h, np.array([-0.1, -0.05, 0.0])) == 0.0       # only takes
    assert apply_surface(h, np.array([0.0, 0.0, 0.3])) == 0.0          # only gives
    assert h.tolist() == [0.2, 0.1, 0.0]
    assert apply_surface(h, np.array([-0.4, 0.0, 0.1])) == pytest.approx(0.2)   # held: 0.2
    assert h == pytest.approx([0.0, 0.1, 0.2]) and h.min() >= 0.0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), many=st.booleans(), radius=st.floats(0.0, 0.08))
@example(seed=7, many=False, radius=math.inf)       # every row in reach
@example(seed=7, many=False, radius=0.03)           # a radius of whole cells
def test_within_is_the_exact_disc_or_a_square_that_holds_it(seed, many, radius):
    """ts_search.within: few pairs, exactly "a marked cell within radius" (it bisects for
    the rows a disc can reach: that must not lose one); many pairs, the
    enclosing square of the summed-area table, which holds the disc (it errs on the side
    of waiting) and reaches no further than one cell past the square of the radius."""
    scene = Scene.from_dict({"container": {"shape": "polygon", "vertices": [
        [-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]}, "resolution": 0.01,
        "initial": {"preset": "none"}})
    cells, dx = scene.container.cells, scene.container.resolution
    rng = np.random.default_rng(seed)
    n_marked, n_idx = (150, 150) if many else (40, 20)     # 22500 pairs: the square branch
    mask = np.zeros(cells.n, dtype=bool)
    mask[rng.choice(cells.n, size=n_marked, replace=False)] = True
    idx = rng.choice(cells.n, size=n_idx, replace=False)
    r = np.full(idx.size, radius)
    c = scene.container
    got = ts_search.within(idx.astype(np.int64), r, np.flatnonzero(mask), cells.x, cells.y,
                           cells.rows.astype(np.int64), cells.cols.astype(np.int64), c.ny, c.nx,
                           c.resolution)
    dxm = np.abs(cells.x[idx, None] - cells.x[mask])
    dym = np.abs(cells.y[idx, None] - cells.y[mask])
    disc = (dxm ** 2 + dym ** 2 <= radius * radius).any(axis=1)
    if not many:
        assert np.array_equal(got, disc)
    else:
        assert not (disc & ~got).any()                              # holds the disc
        reach = (math.ceil(radius / dx) + 0.5) * dx
        square = ((dxm <= reach) & (dym <= reach)).any(axis=1)
        assert not (got & ~square).any()
