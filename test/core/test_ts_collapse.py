"""§III details of the proposed collapse (gib_ros.core.ts_collapse) that the mutation sample
found unpinned: the steep-cell gate, the exact apex, the rim cap, several collapses at once,
equal levels, the cone on a tilted bottom, the event's volume, the pace and the level-pan
energy rule."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gib_ros.core import CollapseEvent, Scene, SimState, step
from gib_ros.core.collapse import FrameContext
from gib_ros.core.gravity import quaternion_from_tilt
from gib_ros.core import ts_search
from gib_ros.core.ts_collapse import OCTILE_FACTOR, TSCollapse, TSState, _ActiveCollapse

DX = 0.005
N = 40                                    # cells across the square


def square_scene(heights=None, **extra):
    half = N * DX / 2
    spec = {"container": {"shape": "polygon", "vertices": [[-half, -half], [half, -half],
                                                           [half, half], [-half, half]]},
            "resolution": DX, "collapse_model": "ts", "avalanche": False,
            "initial": {"preset": "none"} if heights is None else {"heights": heights}}
    return Scene.from_dict({**spec, **extra})


def spikes(*cells, height=0.03):
    grid = np.zeros((N, N))
    for r, c in cells:
        grid[r, c] = height
    return grid


def test_steep_cells_are_those_falling_faster_than_tan_theta_over_the_octile_factor():
    scene = square_scene()
    ts, cells = scene.collapse, scene.container.cells
    tan = scene.material.tan_repose
    limit = tan / OCTILE_FACTOR
    for factor, steep in ((1.01, True), (0.99, False)):
        grid = np.zeros((N, N))
        grid[10, 10] = factor * limit * DX        # falls factor * limit to its 4 neighbours
        grid[30, 30] = 1e-6                       # a film far away: no steep fall
        h = cells.gather(grid)
        _, got = ts._search(h, h, tan, None)          # (candidates, steep cells)
        assert (cells.index[10, 10] in got) == steep
        assert got.size == int(steep)


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(0.05, 0.5), st.floats(0.0, 1.0))
def test_no_cell_of_a_plane_face_is_a_vertex_candidate_whatever_the_round_off(
        sx, sy, base, curve):
    """Eqs. 2 and 3 ask a candidate to stand above the mean of its neighbours; on a plane
    the potential equals them but for round-off, which made some inside cells of a tilted
    plane candidates and not their mirror images. No inside cell of a plane is one (a
    wall reads as the cell itself, so a rim cell may be); a cap bent down across y
    (``curve`` > 0: a ridge along x) still has no candidate inside, the x means being
    exact, while a dome (bent both ways) has its top."""
    scene = square_scene()
    ts, cells = scene.collapse, scene.container.cells
    x, y = cells.xc, cells.yc
    inside = np.all(ts._nb[:, :4] != np.arange(cells.n)[:, None], axis=1)
    plane = base + sx * x + sy * y + 0.2
    ridge = plane - curve * 40.0 * y * y
    for h in (plane, ridge):
        assert not ts.candidates(h, h)[inside].any()
    dome = 0.3 - 40.0 * (x * x + y * y)
    top = ts.candidates(dome, dome)
    assert top[inside].sum() >= 1 and top[int(np.argmax(dome))]


@settings(max_examples=60, deadline=None)
@given(c=st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=12), data=st.data())
def test_apex_solves_the_volume_exactly_or_says_it_cannot(c, data):
    """cone_apex: sum(clip(a - c, floor, cap)) = total for some a, or nan when the caps
    cannot hold the total (then cone_surface drops the cap)."""
    n = len(c)
    c = np.array(c)
    floor = np.array(data.draw(st.lists(st.floats(0.0, 0.5), min_size=n, max_size=n)))
    capped = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    extra = np.array(data.draw(st.lists(st.floats(0.0, 0.5), min_size=n, max_size=n)))
    cap = np.where(capped, floor + extra, np.inf)
    total = data.draw(st.floats(float(floor.sum()), float(floor.sum()) + 5.0))
    a = ts_search.cone_apex(c, floor, cap, total)
    room = cap.sum()                                  # inf unless every cell is capped
    if total > room + 1e-9:
        assert math.isnan(a)
    elif total < room - 1e-9:
        assert math.isfinite(a)
        assert np.clip(a - c, floor, cap).sum() == pytest.approx(total, rel=1e-9, abs=1e-12)


def test_a_rim_area_that_cannot_hold_its_volume_drops_the_cap():
    """cone_surface: capped at the wall the area cannot hold it, so the cap goes (and the
    excess spills later); the volume stays exact."""
    scene = square_scene()
    ts, cells, c = scene.collapse, scene.container.cells, scene.container
    rim = np.zeros(cells.n, dtype=bool)
    rim[cells.rim] = True
    area = rim & (np.abs(cells.y - cells.y.min()) < 1e-12) & (np.abs(cells.x) < 3 * DX)
    assert area.sum() >= 3
    h = np.where(area, 3.0 * c.wall_height, 0.0)
    k = int(np.flatnonzero(area)[0])
    r = np.hypot(cells.x - cells.x[k], cells.y - cells.y[k])
    where = np.flatnonzero(area)
    delta = ts.cone_surface(where, r[where], h, None, area, scene.material.tan_repose)
    assert delta is not None and delta.shape == where.shape     # on the area's cells only
    after = h.copy()
    after[where] += delta
    assert after.sum() == pytest.approx(h.sum(), rel=1e-12) and after.min() >= 0.0
    assert after.max() > c.wall_height


def test_two_separate_piles_collapse_at_once_and_both_own_their_area():
    """Two piles of different heights (two levels) start in the same frame
    (MAX_SURFACES_PER_FRAME = 2) and each owns its area while it runs."""
    heights = spikes((10, 10), height=0.03) + spikes((30, 30), height=0.028)
    scene = square_scene(heights, collapse_options={"steps": 4, "pace": "frames"})
    state = SimState.initial(scene)
    top = state.h.max()
    res = step(scene, state)
    assert len(res.events) == 2 and len(state.collapse.active) == 2
    busy = state.collapse.busy_area()
    for c in state.collapse.active:
        assert not (c.area & ~busy).any()
    cells = scene.container.cells
    apexes = [int(np.flatnonzero((cells.rows == r) & (cells.cols == k))[0])
              for r, k in ((10, 10), (30, 30))]
    assert busy[apexes].all()
    for _ in range(3):
        step(scene, state)
    assert not state.collapse.busy
    assert state.h[apexes].max() < 0.5 * top               # both came down


def test_equal_piles_that_overlap_wait_and_an_equal_one_elsewhere_goes():
    """Equal apexes whose areas overlap: neither goes first (symmetry); one of the same
    level that overlaps nothing starts in the same frame."""
    scene = square_scene(spikes((8, 5), (8, 15), (30, 30), height=0.03))
    state = SimState.initial(scene)
    res = step(scene, state)
    assert len(res.events) == 1
    cells = scene.container.cells
    far = int(np.flatnonzero((cells.rows == 30) & (cells.cols == 30))[0])
    assert (res.events[0].x, res.events[0].y) == pytest.approx((cells.x[far], cells.y[far]))


def test_on_a_tilted_bottom_the_collapse_leaves_a_cone_of_repose_in_the_potential():
    """After a one-frame collapse on a 10 degree tilt (below friction: no slide) no pair of
    neighbours in its area is steeper than repose against the current gravity."""
    scene = square_scene(spikes((20, 20), height=0.04),
                         collapse_options={"steps": 1, "pace": "frames"})
    state = SimState.initial(scene)
    res = step(scene, state, orientation=quaternion_from_tilt(0.0, 10.0))
    assert len(res.events) == 1 and res.slid_volume == 0.0
    ev, cells = res.events[0], scene.container.cells
    phi = state.h + state.orientation.b
    inside = np.hypot(cells.x - ev.x, cells.y - ev.y) < ev.radius - DX
    tan = scene.material.tan_repose
    for o in ((0, 1), (1, 0)):
        k = cells.neighbour[o]
        pair = inside & inside[k] & (k != np.arange(cells.n))
        assert pair.sum() > 50
        assert np.abs(phi[pair] - phi[k[pair]]).max() <= DX * tan * (1 + 1e-9)


def test_a_collapse_reports_the_volume_it_moves():
    scene = square_scene(spikes((20, 20), height=0.03),
                         collapse_options={"steps": 1, "pace": "frames"})
    state = SimState.initial(scene)
    res = step(scene, state)
    assert len(res.events) == 1
    assert res.events[0].volume == pytest.approx(res.collapsed_volume, rel=1e-9)
    assert 0.0 < res.collapsed_volume <= state.initial_volume


@pytest.mark.parametrize("dt", [1 / 30, 1 / 60, 1 / 120, 1 / 240])
def test_with_pace_seconds_a_collapse_lasts_the_same_time_whatever_dt(dt):
    scene = square_scene(spikes((20, 20)), collapse_options={"steps": 12})
    assert scene.collapse.frames_per_collapse(dt) == round(12 / 60 / dt)
    state = SimState.initial(scene)
    res = step(scene, state, dt=dt)
    assert [e.steps for e in res.events] == [round(12 / 60 / dt)]
    frames = square_scene(collapse_options={"steps": 12, "pace": "frames"}).collapse
    assert frames.frames_per_collapse(dt) == 12


def test_on_a_level_pan_a_collapse_in_progress_that_would_lift_material_is_dropped():
    """Whatever was started while tilted: on a level container no frame raises the
    potential energy (here a part that carries material up onto the higher cell)."""
    scene = square_scene()
    ts = scene.collapse
    n = scene.container.n_cells
    h = np.zeros(n)
    h[100], h[101] = 0.01, 0.1
    per_frame = np.zeros(n)
    per_frame[100], per_frame[101] = -0.005, 0.005
    where = np.flatnonzero(per_frame)
    state = TSState([_ActiveCollapse(where, per_frame[where], 3, per_frame != 0.0)])
    before = h.copy()
    out = ts.step(h, FrameContext(b=None, b_slope=0.0, tan_repose=scene.material.tan_repose,
                                  cell_area=scene.container.cell_area, dt=1 / 60), state)
    assert out.moved == 0.0 and not state.busy and np.array_equal(h, before)
    state = TSState([_ActiveCollapse(where, -per_frame[where], 3, per_frame != 0.0)])  # down
    out = ts.step(h, FrameContext(b=None, b_slope=0.0, tan_repose=scene.material.tan_repose,
                                  cell_area=scene.container.cell_area, dt=1 / 60), state)
    assert out.moved > 0.0 and h[101] < before[101]


def test_no_collapse_starts_on_a_bottom_steeper_than_repose():
    """Past the angle of repose no cone of repose can stand on the bottom, so the TS starts
    none (the slide's run and the avalanche take the pile down); just below it, it does."""
    def events_at(tilt):
        sc = Scene.from_dict({"collapse_model": "ts", "avalanche": False})
        state = SimState.initial(sc)
        started = []
        for _ in range(5):
            started += step(sc, state, orientation=quaternion_from_tilt(0.0, tilt)).events
        return [e for e in started if isinstance(e, CollapseEvent)]
    repose = Scene.from_dict({}).material.angle_of_repose_deg
    assert events_at(repose + 2.0) == []
    assert events_at(repose - 15.0) != []


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31), tilt=st.floats(5.0, 35.0), azimuth=st.floats(0.0, 360.0))
def test_backed_by_the_avalanche_no_collapse_under_tilt_lifts_material(seed, tilt, azimuth):
    """With an avalanche stage behind it (``FrameContext.backed``, the default model) every
    collapse the TS starts under a tilt lowers the potential energy in each of its parts;
    one that would lift material is left to the avalanche (applied, it and the slide undid
    each other for ever). On its own (not backed) the TS keeps the paper's reading."""
    from gib_ros.core.gravity import gravity_from_quaternion, orient
    rng = np.random.default_rng(seed)
    grid = np.zeros((N, N))
    for _ in range(3):
        r, c = rng.integers(4, N - 4, size=2)
        grid[r - 2:r + 3, c - 2:c + 3] += rng.uniform(0.005, 0.04)
    grid += rng.uniform(0.0, 0.004, grid.shape)
    scene = square_scene(grid)
    ts = scene.collapse
    o = orient(gravity_from_quaternion(quaternion_from_tilt(
        tilt * np.sin(np.radians(azimuth)), tilt * np.cos(np.radians(azimuth)))),
        scene.container.cells)
    h = scene.container.cells.gather(np.asarray(scene.initial, dtype=float))
    state = TSState()
    ts.step(h.copy(), FrameContext(b=o.b, b_slope=o.b_slope, tan_repose=scene.material.tan_repose,
                                   cell_area=scene.container.cell_area, dt=1 / 60,
                                   backed=True), state)
    for c in state.active:
        total = c.per_frame * (c.remaining + 1)
        assert TSCollapse.lowers_energy(h, o.b, total, c.cells)
