"""The compiled kernels of the TS collapse, the slide and the tilt wake: each against its
definition, with hypothesis."""
import math

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from gib_ros.core import Simulator, gravity_from_quaternion, quaternion_from_tilt
from gib_ros.core import ts_search
from gib_ros.core.avalanche import (_OPPOSITE, WAKE_CHANGED, WAKE_CHANGED_OR_UNSTABLE,
                                    WAKE_UNSTABLE, Avalanche, SETTLE_TOLERANCE, _wake_cells)
from gib_ros.core.container import Container, cell_volume, regular_polygon
from gib_ros.core.gravity import orient

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _pan(n=24, radius=0.1):
    return Container.build(regular_polygon(radius, 48), 0.05, 2.0 * radius / n)


def _neumaier_sum(values) -> float:
    """Neumaier's compensated sum of ``values`` in order, term by term (the definition)."""
    s = c = 0.0
    for x in values:
        t = s + x
        c += ((s - t) + x) if abs(s) >= abs(x) else ((x - t) + s)
        s = t
    return s + c


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(0, 70000), st.floats(-12.0, 0.0),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_the_volume_is_summed_to_about_one_rounding(seed, n, spread, film_share, empty_share):
    """cell_volume against the correctly rounded sum (math.fsum), on heights of widely
    different sizes (a heap with films of 1e-12 of its height): at most 2 ulps off, on
    any number of cells (a plain running sum fails this on most draws). With runs of empty
    cells (``empty_share`` of runs of 50, across the kernel's blocks, some of them -0.0),
    which the kernel skips a block at a time: the same bits as the compensated sum of
    every cell in order."""
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.0, 0.1, n) * np.where(rng.random(n) < film_share,
                                            10.0 ** rng.uniform(spread, 0.0, n), 1.0)
    runs = np.repeat(rng.random(n // 50 + 1) < empty_share, 50)[:n]
    h[runs] = np.where(rng.random(int(runs.sum())) < 0.01, -0.0, 0.0)
    exact = math.fsum(h.tolist())
    got = cell_volume(h, 1.0)
    assert abs(got - exact) <= 2.0 * math.ulp(exact)
    assert cell_volume(h, 4e-4) == got * 4e-4
    if n <= 5000:                                     # the Python loop is slow
        assert got == _neumaier_sum(h.tolist())


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(1, 400), st.floats(0.0, 0.2), st.booleans())
def test_cone_apex_gives_the_exact_volume(seed, n, cap_share, ties):
    """On areas of up to 400 cells, with many equal breakpoints (``ties``: c on a mm grid,
    caps at the floor), which the selection's partition must keep together; an area of no
    cell holds nothing (nan)."""
    assert math.isnan(ts_search.cone_apex(np.zeros(0), np.zeros(0), np.zeros(0), 1e-3))
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, 0.05, n)
    floor = rng.uniform(0.0, 0.01, n)
    if ties:
        c = np.round(c, 3)
        floor = np.round(floor, 3)
    cap = np.where(rng.random(n) < cap_share, floor + rng.uniform(0.0, 0.02, n), np.inf)
    if ties:
        cap = np.where(rng.random(n) < 0.5, floor, cap)
    total = float(floor.sum() + rng.uniform(0.0, 0.05))
    a = ts_search.cone_apex(c, floor, cap, total)
    room = float(np.minimum(cap, 1e9).sum()) if np.isfinite(cap).all() else math.inf
    if math.isnan(a):
        assert total > room * (1.0 - 1e-12)           # only when the capped area is full
    else:
        got = float(np.clip(a - c, floor, cap).sum())
        assert abs(got - total) <= 1e-12 * max(1.0, total)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(1, 60))
def test_apply_delta_keeps_volume_and_heights_non_negative(seed, n):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.0, 0.01, 80) * (rng.random(80) < 0.7)
    cells = np.sort(rng.choice(80, n, replace=False))
    delta = rng.normal(0.0, 0.01, n)
    before = h.copy()
    taken = ts_search.apply_delta(h, cells, delta)
    assert (h >= 0.0).all() and np.isfinite(h).all()
    assert abs(h.sum() - before.sum()) <= 1e-15 * 80 + 1e-12 * before.sum()
    untouched = np.setdiff1d(np.arange(80), cells)
    assert np.array_equal(h[untouched], before[untouched])
    assert taken >= 0.0


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(1, 30), st.integers(0, 400))
def test_within_finds_exactly_the_discs_or_their_squares(seed, k, n_marked):
    c = _pan(40)
    cells = c.cells
    rng = np.random.default_rng(seed)
    idx = rng.choice(cells.n, k, replace=False).astype(np.int64)
    radius = rng.uniform(0.0, 0.05, k)
    mask = np.zeros(cells.n, dtype=bool)
    mask[rng.choice(cells.n, min(n_marked, cells.n), replace=False)] = True
    got = ts_search.within(idx, radius, np.flatnonzero(mask), cells.x, cells.y,
                           cells.rows.astype(np.int64), cells.cols.astype(np.int64), c.ny, c.nx,
                           c.resolution)
    d2 = ((cells.x[idx, None] - cells.x[mask]) ** 2 + (cells.y[idx, None] - cells.y[mask]) ** 2)
    exact = (d2 <= (radius ** 2)[:, None]).any(axis=1)
    if k * int(mask.sum()) <= 20_000:
        assert np.array_equal(got, exact)
    else:
        assert (got | ~exact).all()                   # the square holds the disc
        reach = np.ceil(radius / c.resolution)[:, None]
        square = ((np.abs(cells.rows[idx, None] - cells.rows[mask]) <= reach)
                  & (np.abs(cells.cols[idx, None] - cells.cols[mask]) <= reach)).any(axis=1)
        assert np.array_equal(got, square)


def test_judge_over_the_reach_equals_judge_over_every_cell():
    """The bounded judgement (only cells within the area's radius bound) gives the same R
    and V_GIB as the sum over the whole container, tilted or level."""
    for tilt in (0.0, 20.0, 35.0):
        sim = Simulator({"resolution": 0.006, "initial": {"preset": "spike", "volume": 3e-4}})
        g = gravity_from_quaternion(*quaternion_from_tilt(tilt, 0.4 * tilt))
        o = orient(g, sim.container.cells)
        h = sim.state.h
        phi = h if o.b is None else h + o.b
        model = sim.scene.collapse
        idx, _ = model._search(phi, h, sim.material.tan_repose, None)
        apexes = model._reduce(phi, h, idx, sim.material.tan_repose, 4)
        assert apexes.shape[0] >= 1
        bound = model._reach(apexes, o.b_slope, sim.material.tan_repose)
        near = model._judge(apexes, h, o.b, bound, sim.material.tan_repose)
        every = model._judge(apexes, h, o.b, np.full(len(apexes), np.inf),
                             sim.material.tan_repose)
        np.testing.assert_allclose(near[0], every[0], rtol=1e-12)
        np.testing.assert_allclose(near[1], every[1], rtol=1e-12)


def _settled(av, h):
    for _ in range(3000):
        av.step(h, 1.0 / 60.0)
        if av.settled:
            return h
    raise AssertionError("did not settle")


def test_a_small_tilt_wakes_only_the_faces_it_sets_moving():
    """A settled pile tilted by less than its faces' margin wakes nothing; a tilt that tips
    some faces past repose wakes those (and their neighbours), not the whole pan, and the
    result equals that of waking every cell."""
    c = _pan(64, 0.15)
    av = Avalanche(c, math.tan(math.radians(40.0)))
    r = np.hypot(c.cells.x - 0.03, c.cells.y)
    h = np.ascontiguousarray(np.maximum(0.02 - r * 0.5, 0.0))     # a cone at 26.6 deg
    h = _settled(av, h)
    for tilt, woken in ((5.0, False), (20.0, True)):
        g = gravity_from_quaternion(*quaternion_from_tilt(tilt, 0.0))
        o = orient(g, c.cells)
        st_few = av.new_state()
        st_all = av.new_state()
        for st_ in (st_few, st_all):
            st_.snap[...] = h
            st_.snap_valid = True
            st_.counters[1] = 0                       # everything asleep, as after settling
            st_.counters[2] += 1                      # (a new epoch: no cell is on the list)
        av.set_orientation(o, h, st_few)
        av.set_gravity(g, state=st_all)               # the reference: wakes every cell
        assert st_all.n_awake == c.cells.n
        if not woken:
            assert st_few.n_awake == 0
            continue
        assert 0 < st_few.n_awake < c.cells.n // 2
        h_few, h_all = h.copy(), h.copy()
        for _ in range(40):
            av.step(h_few, 1.0 / 60.0, state=st_few)
            av.step(h_all, 1.0 / 60.0, state=st_all)
        assert np.abs(h_few - h_all).max() <= SETTLE_TOLERANCE * c.resolution
        assert abs(h_few.sum() - h.sum()) <= 1e-12 * h.sum()


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 50.0), st.floats(0.0, 1.0), st.booleans())
def test_the_wake_passes_wake_the_donor_of_every_pair_over_threshold(
        seed, tilt, changed_share, spans):
    """Computed here with numpy:

    * WAKE_CHANGED_OR_UNSTABLE (a frame whose gravity changed) wakes exactly the donors,
      the cells holding material with a pair over threshold, and keeps the cells already
      awake (it does not look at them again);
    * WAKE_CHANGED (heights written under the same gravity) wakes exactly the donors of
      the pairs over threshold that have a cell whose height differs from what the stage
      left, and keeps the cells already awake: a change that sets nothing moving wakes
      nothing;

    both leave the new heights remembered; WAKE_UNSTABLE, which only looks for donors,
    leaves the remembered heights as they were. With ``spans``, the material and the
    changes lie in one run of cells each, so the passes skip whole blocks of cells that
    are empty or unchanged (:mod:`gib_ros.core.cell_blocks`)."""
    c = _pan(40 if spans else 20)
    n = c.cells.n
    rng = np.random.default_rng(seed)
    h = np.ascontiguousarray(rng.uniform(0.0, 0.01, n) * (rng.random(n) < 0.6))
    snap = np.where(rng.random(n) < changed_share, rng.uniform(0.0, 0.01, n), h)
    if spans:
        inside = np.arange(n)
        a, b = np.sort(rng.integers(0, n + 1, 2))
        h[(inside < a) | (inside >= b)] = 0.0
        a, b = np.sort(rng.integers(0, n + 1, 2))
        snap = np.where((inside >= a) & (inside < b), snap, h)
    g = gravity_from_quaternion(*quaternion_from_tilt(tilt, 0.3 * tilt))
    av = Avalanche(c, math.tan(math.radians(40.0)), gravity=g)
    nb = av._nb
    ref = av.new_state(g)
    phi = h + ref.b
    over = ((phi[:, None] - phi[nb] - ref.thr[None, :] > av.tolerance)
            & (h[:, None] > 0.0))                  # (donor i, offset o) over threshold
    donors = over.any(axis=1)
    changed = h != snap

    def with_neighbours(seeds):
        seeds = np.flatnonzero(seeds)
        return set(seeds.tolist()) | set(nb[seeds].ravel().tolist())

    def woken(mode, already=()):
        st_ = av.new_state(g)
        st_.snap[...] = snap
        st_.snap_valid = True
        st_.counters[1] = 0                           # nothing awake, a new epoch
        st_.counters[2] += 1
        av.wake(np.asarray(already, dtype=np.int64), st_)    # these and their neighbours
        _wake_cells(mode, av._no_indices, h, st_.snap, st_.b, np.zeros(n), nb, _OPPOSITE, st_.thr,
                    av.tolerance, st_.mark, st_.lists, st_.counters)
        awake = st_.lists[st_.counters[0], :st_.counters[1]]
        assert np.unique(awake).size == awake.size    # each cell once
        assert np.array_equal(st_.snap, snap if mode == WAKE_UNSTABLE else h)
        return set(awake.tolist())

    assert woken(WAKE_CHANGED_OR_UNSTABLE) == set(np.flatnonzero(donors).tolist()) \
        == woken(WAKE_UNSTABLE)
    already = np.flatnonzero(rng.random(n) < 0.2)
    for mode in (WAKE_CHANGED_OR_UNSTABLE, WAKE_UNSTABLE):
        assert woken(mode, already) == (with_neighbours(np.isin(np.arange(n), already))
                                        | set(np.flatnonzero(donors).tolist()))
    pairs = np.argwhere(over)
    must = {int(i) for i, o in pairs if changed[i] or changed[nb[i, o]]}
    assert woken(WAKE_CHANGED) == must
    assert woken(WAKE_CHANGED, already) == (with_neighbours(np.isin(np.arange(n), already))
                                            | must)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(0, 70), st.integers(1, 5))
def test_the_candidates_order_is_numpys_stable_descending_sort(seed, n, levels):
    rng = np.random.default_rng(seed)
    phi = rng.integers(0, levels, 100).astype(float) * 0.01     # many equal heights
    idx = rng.choice(100, n, replace=False).astype(np.int64)
    expected = idx[np.argsort(-phi[idx], kind="stable")]
    assert np.array_equal(ts_search.stable_order(phi, idx, -1.0), expected)
    ascending = idx[np.argsort(phi[idx], kind="stable")]
    assert np.array_equal(ts_search.stable_order(phi, idx, 1.0), ascending)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(0, 300), st.integers(0, 320), st.integers(1, 8))
def test_highest_keeps_an_upper_set_of_at_least_keep_entries_in_their_order(
        seed, n, keep, levels):
    rng = np.random.default_rng(seed)
    key = rng.integers(0, levels, 400) * 0.01 + rng.random(400) * 0.02 * (levels > 4)
    idx = rng.choice(400, n, replace=False).astype(np.int64)
    top = ts_search.highest(key, idx, keep)
    kept = np.isin(idx, top)
    assert np.array_equal(idx[kept], top)                        # a subsequence of idx
    assert top.size >= min(keep, n)
    if kept.any() and not kept.all():                           # everything left is lower
        assert key[idx[~kept]].max() < key[top].min()
    descending = idx[np.argsort(-key[idx], kind="stable")]
    assert np.array_equal(ts_search.stable_order(key, top, -1.0), descending[:top.size])


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.integers(1, 400), st.integers(1, 12), st.integers(1, 40),
       st.integers(1, 6))
def test_reducing_many_candidates_is_reducing_their_highest(seed, n, budget, most, levels):
    """The reduction sorts only the max(budget, most) + 1 highest candidates
    (ts_search.highest): it must give what it gives when handed exactly those (numpy's
    stable sort picks them); the heights are below 1 m, so the level tolerance is that of
    any of them. (With the most + 1 highest alone, a budget above most took them all: 2
    apexes of most = 1.)"""
    rng = np.random.default_rng(seed)
    cells = 400
    phi = rng.integers(0, levels, cells) * 0.003 + rng.random(cells) * 0.001 * (levels > 3)
    h = phi + rng.random(cells) * 0.004
    x, y = rng.random(cells) * 0.2, rng.random(cells) * 0.2
    idx = np.sort(rng.choice(cells, n, replace=False)).astype(np.int64)
    top = np.sort(idx[np.argsort(-phi[idx], kind="stable")[:max(budget, most) + 1]])
    top = idx[np.isin(idx, top) | (phi[idx] >= phi[top].min())]  # with the ties of the last
    args = (x, y, math.tan(math.radians(40.0)), 3, budget, most)
    assert np.array_equal(ts_search.reduce_candidates(phi, h, idx, *args),
                          ts_search.reduce_candidates(phi, h, top, *args))
