"""The avalanche stage (gib_ros.core.avalanche): thresholds, invariants and physics."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from gib_ros.core.avalanche import (_VIA, COURANT, SETTLE_TOLERANCE, Avalanche,
                                    repose_thresholds)
from gib_ros.core.container import FLOW_OFFSETS, Container, regular_polygon
from gib_ros.core.gravity import quaternion_from_tilt, gravity_from_quaternion
from gib_ros.eval import equilibria as eq

OFFSETS = FLOW_OFFSETS                     # the avalanche's 16: axes, diagonals, knights
THETA = 40.0
TAN = math.tan(math.radians(THETA))
H = 0.03                                   # m, the column height of the physics tests


def square(n, half=0.05):
    return Container.build([[-half, -half], [half, -half], [half, half], [-half, half]],
                           0.05, 2.0 * half / n)


def round_pan(n, radius=0.13):
    return Container.build(regular_polygon(radius, 64), 0.05, 2.0 * radius / n)


def excess(av, h):
    """Excess phi_i - phi_k - T (m) of every pair (n, 16), -inf where k is a wall or i holds
    nothing (only a cell holding material can be over threshold)."""
    cells = av.container.cells
    phi = h + av.bottom()
    thr = av.thresholds()
    out = np.full((cells.n, len(OFFSETS)), -np.inf)
    own = np.arange(cells.n)
    for o in range(len(OFFSETS)):
        nb = cells.flow_stencil[o]
        ok = (nb != own) & (h > 0.0)
        out[ok, o] = (phi[ok] - phi[nb[ok]]) - thr[o]
    return out


def settle(av, h, dt=0.05, frames=2000, blocked=None):
    for _ in range(frames):
        av.step(h, dt, blocked=blocked)
        if av.settled:
            return True
    return False


# -- thresholds ----------------------------------------------------------------------------

def test_level_thresholds_are_d_tan_theta():
    thr = repose_thresholds((0.0, 0.0, 2.0), 0.004, TAN)
    d = np.array([math.hypot(*o) for o in OFFSETS]) * 0.004
    assert np.allclose(thr, d * TAN, rtol=1e-14, atol=0.0)


@settings(max_examples=60, deadline=None)
@given(roll=st.floats(-60, 60), pitch=st.floats(-60, 60), angle=st.floats(10, 60))
def test_thresholds_meet_the_exact_criterion(roll, pitch, angle):
    """At T the face is at most theta from true horizontal (asin(u . dP / |dP|)) and not
    steeper than d tan(theta) by the small-slope reading; a little above T it is unstable
    by one of the two (T is the largest stable drop)."""
    up = -gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
    if up[2] <= math.cos(math.radians(89.0)):
        return
    dx, t = 0.005, math.tan(math.radians(angle))
    thr = repose_thresholds(up, dx, t)
    for o, (dr, dc) in enumerate(OFFSETS):
        d = math.hypot(dr, dc) * dx
        db = -(up[0] * dc + up[1] * dr) * dx / up[2]

        def stable(p):
            dh = p - db
            true_angle = math.asin(up[2] * p / math.sqrt(d * d + dh * dh))
            return true_angle <= math.radians(angle) * (1 + 1e-12) and p <= d * t * (1 + 1e-12)

        assert 0.0 < thr[o] <= d * t * (1 + 1e-12)
        assert stable(thr[o])
        assert not stable(thr[o] * (1 + 1e-6) + 1e-15)
        for frac in (0.0, 0.25, 0.5, 0.75):
            assert stable(thr[o] * frac)


def test_a_bottom_steeper_than_repose_is_unstable_downhill():
    tilt = 50.0                                          # past the 40 deg of repose
    up = -gravity_from_quaternion(*quaternion_from_tilt(0.0, tilt))
    dx = 0.004
    thr = repose_thresholds(up, dx, TAN)
    downhill = [o for o, (dr, dc) in enumerate(OFFSETS)
                if -(up[0] * dc + up[1] * dr) * dx / up[2] > 0]
    for o in downhill:
        dr, dc = OFFSETS[o]
        db = -(up[0] * dc + up[1] * dr) * dx / up[2]
        if dr == 0:                      # along the tilt: the bare bottom itself is too steep
            assert thr[o] < db


def test_thresholds_refuse_bad_input():
    with pytest.raises(ValueError, match="up"):
        repose_thresholds((0.0, 1.0, 0.0), 0.004, TAN)          # tipped over
    with pytest.raises(ValueError, match="dx"):
        repose_thresholds((0.0, 0.0, 1.0), -1.0, TAN)
    with pytest.raises(ValueError, match="tan_repose"):
        repose_thresholds((0.0, 0.0, 1.0), 0.004, float("nan"))


# -- invariants ------------------------------------------------------------------------------

def random_field(cont, seed, blobs, noise):
    """Random heights (m): a few steep columns and boxes plus rough noise."""
    rng = np.random.default_rng(seed)
    cells = cont.cells
    h = noise * rng.random(cells.n)
    span = np.ptp(cells.x) + cont.resolution
    for _ in range(blobs):
        cx = rng.uniform(cells.x.min(), cells.x.max())
        cy = rng.uniform(cells.y.min(), cells.y.max())
        r = rng.uniform(0.05, 0.3) * span
        h += np.where(np.hypot(cells.x - cx, cells.y - cy) < r, rng.uniform(0.005, 0.04), 0.0)
    h[rng.random(cells.n) < 0.2] = 0.0
    return h


shapes = st.sampled_from(["square", "round", "triangle", "hexagon"])


def make(shape, n):
    if shape == "square":
        return square(n)
    if shape == "round":
        return round_pan(n, 0.05)
    sides = 3 if shape == "triangle" else 6
    return Container.build(regular_polygon(0.05, sides), 0.05, 0.1 / n)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shape=shapes, n=st.integers(8, 24), seed=st.integers(0, 2 ** 31),
       roll=st.floats(-35, 35), pitch=st.floats(-35, 35), angle=st.floats(25, 45),
       blobs=st.integers(0, 4), noise=st.sampled_from([0.0, 0.002, 0.02]),
       dt=st.sampled_from([1 / 240, 1 / 30, 0.2]))
def test_invariants_until_settled(shape, n, seed, roll, pitch, angle, blobs, noise, dt):
    """Volume exact, heights finite and >= 0, nothing over threshold once settled, and a
    settled field left bit-identical by further frames."""
    cont = make(shape, n)
    g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
    h = random_field(cont, seed, blobs, noise)
    v0 = h.sum()
    av = Avalanche(cont, math.tan(math.radians(angle)), gravity=g)
    for _ in range(3000):
        moved = av.step(h, dt)
        assert np.all(np.isfinite(h)) and np.all(h >= 0.0)
        assert abs(h.sum() - v0) <= 1e-12 * max(v0, 1e-300)
        assert moved >= 0.0
        if av.settled:
            break
    assert av.settled
    assert np.max(excess(av, h), initial=-np.inf) <= av.tolerance
    frozen = h.copy()
    for _ in range(3):
        assert av.step(h, dt) == 0.0
    av.wake_all()                                    # even when every cell is looked at
    assert av.step(h, dt) == 0.0
    assert np.array_equal(h, frozen)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shape=shapes, n=st.integers(6, 20), seed=st.integers(0, 2 ** 31),
       roll=st.floats(-30, 30), pitch=st.floats(-30, 30), with_block=st.booleans())
def test_every_substep_goes_downhill_and_never_overshoots(
        shape, n, seed, roll, pitch, with_block):
    """One substep per frame (dt below a Courant step), each flux recorded: it leaves a cell
    holding material for a lower, inside, unblocked neighbour over threshold; the applied
    change is exactly the fluxes; no flowing pair ends below its threshold; the potential
    energy falls."""
    cont = make(shape, n)
    cells = cont.cells
    g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
    h = random_field(cont, seed, 3, 0.01)
    av = Avalanche(cont, TAN, gravity=g)
    rng = np.random.default_rng(seed + 1)
    blocked = (rng.random(cells.n) < 0.15) if with_block else None
    b = av.bottom()
    thr = av.thresholds()
    own = np.arange(cells.n)
    for _ in range(40):
        before = h.copy()
        phi = before + b
        tallest = max(h.max(), np.ptp(phi), 1e-9)     # bounds every speed height H_i
        dt = 0.9 * COURANT * cont.resolution / (av.speed_coefficient *
                                                math.sqrt(9.80665 * tallest))
        av.step(h, dt, blocked=blocked, record=True)
        if av.settled:
            break
        assert av.substeps <= 1
        f = av.recorded
        assert np.all(f >= 0.0)
        gain = np.zeros(cells.n)
        for o in range(len(OFFSETS)):
            nb = cells.flow_stencil[o]
            go = f[:, o] > 0.0
            assert np.all(nb[go] != own[go])                       # never through a wall
            assert np.all(before[go] > 0.0)
            assert np.all(phi[go] - phi[nb[go]] > thr[o])          # downhill, over threshold
            if blocked is not None:
                assert not np.any(blocked[go]) and not np.any(blocked[nb[go]])
                for v in _VIA[o]:                  # nor over a blocked cell (a knight move)
                    assert not np.any(blocked[cells.flow_stencil[v][go]])
            np.add.at(gain, nb[go], f[go, o])
            after = h + b
            assert np.all(after[go] - after[nb[go]] >= thr[o] - 1e-12 * H)  # no overshoot
        assert np.allclose(h, np.maximum(before - f.sum(axis=1) + gain, 0.0), rtol=0,
                           atol=1e-15)
        energy = lambda x: float(np.sum(x * (0.5 * x + b)))      # noqa: E731
        if f.sum() > 0.0:
            assert energy(h) < energy(before)


def test_a_stable_field_does_not_change_at_all():
    """A cone at 0.9 of the repose slope on a tilted pan: stable, so bit-identical."""
    cont = square(40)
    g = gravity_from_quaternion(*quaternion_from_tilt(8.0, -5.0))
    av = Avalanche(cont, TAN, gravity=g)
    cells = cont.cells
    r = np.hypot(cells.x, cells.y)
    # phi = h + b must fall no faster than 0.9 of the threshold: a cone in phi over b
    phi = 0.02 - 0.7 * TAN * r
    h = np.maximum(phi - av.bottom(), 0.0)
    assert np.max(excess(av, h)) < 0.0
    frozen = h.copy()
    for dt in (1 / 240, 0.2, 1.0):
        assert av.step(h, dt) == 0.0
    assert av.settled and av.n_awake == 0
    assert np.array_equal(h, frozen)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(8, 30), seed=st.integers(0, 2 ** 31))
def test_a_symmetric_scene_stays_symmetric(n, seed):
    """On a square, level pan a field symmetric under the 8 mirror/rotation maps of the
    square keeps them all to round-off, frame after frame (no scan-order bias)."""
    cont = square(n)
    cells = cont.cells
    grid = cells.scatter(random_field(cont, seed, 3, 0.01), np.zeros(cont.shape))
    sym = [grid, grid.T, grid[::-1], grid[:, ::-1], grid[::-1, ::-1], grid.T[::-1],
           grid.T[:, ::-1], grid.T[::-1, ::-1]]
    h = cells.gather(np.mean(sym, axis=0))
    av = Avalanche(cont, TAN)
    for _ in range(30):
        av.step(h, 1 / 60)
        g2 = cells.scatter(h, np.zeros(cont.shape))
        for other in (g2.T, g2[::-1], g2[:, ::-1]):
            assert np.max(np.abs(other - g2)) <= 1e-12 * H


# -- the awake cells and the blocked ones ------------------------------------------------

def test_only_cells_near_a_write_wake_and_the_rest_costs_nothing():
    cont = round_pan(64)
    cells = cont.cells
    h = cells.gather(eq.column(cont, 0.03, 0.02))
    av = Avalanche(cont, TAN)
    assert settle(av, h)
    assert av.step(h, 1 / 60) == 0.0 and av.substeps == 0
    patch = np.hypot(cells.x - 0.08, cells.y) < 0.006        # a spike far from the pile
    h[patch] += 0.02
    assert av.wake_changed(h) == int(patch.sum())
    assert av.n_awake < 3 * patch.sum() + 40
    v0 = h.sum()
    assert av.step(h, 1 / 60) > 0.0
    assert av.n_awake < cells.n // 10
    assert settle(av, h)
    assert abs(h.sum() - v0) <= 1e-12 * v0
    assert np.max(excess(av, h)) <= av.tolerance
    h[patch] += 0.01                                          # the same through wake()
    av.wake(patch)
    assert av.step(h, 1 / 60) > 0.0


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shape=shapes, n=st.integers(6, 20), seed=st.integers(0, 2 ** 31),
       roll=st.floats(-45, 45), pitch=st.floats(-45, 45),
       dt=st.sampled_from([1 / 960, 1 / 240, 1 / 60, 0.2]))
def test_after_every_frame_the_donor_of_every_pair_over_threshold_is_awake(
        shape, n, seed, roll, pitch, dt):
    """The active region's invariant, checked against every pair with numpy after every
    frame: a cell holding material with a pair over threshold (excess > tol, into an inside
    cell) is on the awake list, so nothing over threshold is left to sleep. A cell that fell
    wakes only the neighbours whose pair towards it it brought over threshold."""
    cont = make(shape, n)
    g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
    h = random_field(cont, seed, 3, 0.006)
    av = Avalanche(cont, TAN, gravity=g)
    av.start(h)
    for _ in range(30):
        av.step(h, dt)
        over = (excess(av, h) > av.tolerance).any(axis=1)
        assert set(np.flatnonzero(over).tolist()) <= set(av.awake().tolist())
        if av.settled:
            break


def _centre_spike():
    """A 1 cm spike at the centre of a level 21-cell square: (an Avalanche started on it,
    the heights, the spike's cell, the first substep's length in s)."""
    cont = square(21)
    av = Avalanche(cont, TAN)
    h = np.zeros(cont.cells.n)
    centre = int(np.argmin(np.hypot(cont.cells.x, cont.cells.y)))
    h[centre] = 0.01
    av.start(h)
    tau = COURANT * cont.resolution / (av.speed_coefficient * math.sqrt(9.80665 * 0.01))
    return av, h, centre, tau


def test_a_cell_that_only_received_does_not_wake_its_neighbours():
    """After one substep of a spike on a level pan, the spike (it gave) and its 8 nearest
    neighbours (they received) are awake, and nothing further out: a receiver's neighbours'
    drops towards it only fell, so they cannot start to give to it, and the bare cells a
    knight move away have no pair over threshold towards the spike."""
    av, h, centre, tau = _centre_spike()
    cells = av.container.cells
    assert av.step(h, 1.5 * tau) > 0.0 and av.substeps == 1
    ring = set(cells.stencil[:, centre].tolist()) | {centre}
    assert set(av.awake().tolist()) == ring
    assert np.count_nonzero(h) == 9


def test_set_gravity_wakes_all_and_the_pile_runs_downhill():
    cont = round_pan(48)
    cells = cont.cells
    h = cells.gather(eq.cone(cont, 2e-5, THETA))
    av = Avalanche(cont, TAN)
    assert settle(av, h)
    assert av.step(h, 0.1) == 0.0
    av.set_gravity(gravity_from_quaternion(*quaternion_from_tilt(0.0, 25.0)))
    assert av.n_awake == cells.n
    x0 = float(np.sum(h * cells.x) / h.sum())
    assert av.step(h, 0.1) > 0.0
    assert settle(av, h)
    assert np.max(excess(av, h)) <= av.tolerance
    x1 = float(np.sum(h * cells.x) / h.sum())
    up = -gravity_from_quaternion(*quaternion_from_tilt(0.0, 25.0))
    assert (x1 - x0) * up[0] < 0.0              # the centre of mass moved down the slope


def test_blocked_cells_neither_give_nor_receive_and_resume_when_freed():
    cont = square(40)
    cells = cont.cells
    h = cells.gather(eq.layer(cont, H, (1.0, 0.0)))
    av = Avalanche(cont, TAN)
    blocked = np.abs(cells.y) < 0.01
    frozen = h[blocked].copy()
    settle(av, h, blocked=blocked, frames=400)
    assert np.array_equal(h[blocked], frozen)
    assert not av.settled                       # the cliff in the blocked band is waiting
    assert settle(av, h)                        # freed: it settles
    assert np.max(excess(av, h)) <= av.tolerance


def test_bad_input_is_refused_and_changes_nothing():
    cont = square(10)
    h = np.full(cont.cells.n, 0.01)
    h[0] = 0.05
    av = Avalanche(cont, TAN)
    before = h.copy()
    for bad in (h[:-1], h.astype(np.float32), list(h), h[::1].reshape(-1, 1)):
        with pytest.raises(ValueError, match="h"):
            av.step(bad, 0.1)
    with pytest.raises(ValueError, match="dt"):
        av.step(h, 0.0)
    with pytest.raises(ValueError, match="dt"):
        av.step(h, float("inf"))
    with pytest.raises(ValueError, match="blocked"):
        av.step(h, 0.1, blocked=np.zeros(3, bool))
    with pytest.raises(ValueError, match="blocked"):
        av.step(h, 0.1, blocked=np.zeros(cont.cells.n))
    with pytest.raises(ValueError, match="gravity"):
        av.set_gravity((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="tan_repose"):
        av.set_gravity((0.0, 0.0, -1.0), -1.0)
    with pytest.raises(ValueError, match="where"):
        av.wake(np.array([cont.cells.n]))
    with pytest.raises(ValueError, match="courant"):
        Avalanche(cont, TAN, courant=1.5)
    assert np.array_equal(h, before)
    assert av.n_awake == cont.cells.n
    assert av.step(h, 0.1) > 0.0                # still works


def test_tipped_over_the_stage_does_nothing():
    cont = square(10)
    h = np.full(cont.cells.n, 0.01)
    h[0] = 0.05
    av = Avalanche(cont, TAN, gravity=(1.0, 0.0, 0.0))
    assert av.tipped
    assert av.step(h, 0.1) == 0.0


# -- physics: the equilibria, dt and the grid ------------------------------------------------

def collapse(cont, h_grid, dt, t_max=4.0):
    """Run to sleep; returns (settled grid, seconds until within 1 % L1 of it, seconds)."""
    cells = cont.cells
    h = cells.gather(h_grid)
    av = Avalanche(cont, TAN)
    hist = [(0.0, h.copy())]
    t = 0.0
    while t < t_max and not av.settled:
        av.step(h, dt)
        t += av.elapsed
        hist.append((t, h.copy()))
    assert av.settled
    v = h.sum()
    t1 = next(tt for tt, x in hist if np.abs(x - h).sum() <= 0.01 * v)
    return cells.scatter(h, np.zeros(cont.shape)), t1, t


def l1(a, ref):
    return float(np.abs(a - ref).sum() / ref.sum())


# Measured on 128^2: L1 0.0042 (aspect 0.3), 0.022 (1), 0.038 (3) over the 16 offsets; with
# the 8 axis and diagonal ones 0.007, 0.035 and 0.047 (they settle an octagonal pile: between
# the octagonal and the round cone of the same volume the L1 is 0.044).
@pytest.mark.parametrize("aspect, bound", [(0.3, 0.01), (1.0, 0.03), (3.0, 0.045)])
def test_squat_cylinder_ends_at_its_least_motion_equilibrium(aspect, bound):
    cont = round_pan(128)
    start = eq.column(cont, H / aspect, H)
    final, _, _ = collapse(cont, start, 1 / 60)
    assert abs(final.sum() - start.sum()) <= 1e-12 * start.sum()
    assert l1(final, eq.cylinder(cont, H / aspect, H, THETA)) < bound


@pytest.mark.parametrize("normal", [(1.0, 0.0), (1.0, 1.0), (1.0, math.tan(math.pi / 8))])
def test_cliff_ends_as_the_ramp_through_its_mid_height(normal):
    cont = square(64, 0.1) if normal[1] in (0.0, 1.0) else round_pan(64, 0.1)
    final, _, _ = collapse(cont, eq.layer(cont, H, normal), 1 / 60)
    assert l1(final, eq.cliff(cont, H, THETA, normal)) < 0.01


def test_shape_and_settling_time_do_not_depend_on_dt_or_the_grid():
    """A column of aspect 1 at dt 1/240 s and 1/5 s, on 64^2 and 128^2: the settled shapes
    differ by little more than the grid's own error, the time to come within 1 % of the
    settled shape is a few sqrt(H / g) and the same at both dt to a frame."""
    results = {}
    for n in (64, 128):
        cont = round_pan(n)
        for dt in (1 / 240, 1 / 5):
            results[(n, dt)] = collapse(cont, eq.column(cont, H, H), dt)
    tg = math.sqrt(H / 9.80665)
    for n in (64, 128):
        fine, coarse = results[(n, 1 / 240)], results[(n, 1 / 5)]
        assert l1(coarse[0], fine[0]) < 0.01
        assert abs(coarse[1] - fine[1]) <= 2 * (1 / 5)             # within two frames
        assert 1.0 * tg < fine[1] < 5.0 * tg
    f64, f128 = results[(64, 1 / 240)][0], results[(128, 1 / 240)][0]
    coarse128 = f128.reshape(64, 2, 64, 2).mean(axis=(1, 3))
    assert l1(coarse128, f64) < 0.01


@pytest.mark.parametrize("n", [64, 128])
def test_a_collapse_takes_the_same_time_at_any_frame_rate(n):
    """The sequence of substeps is the state's, not the frames': at dt 1/240, 1/60 and
    1/25 s a column sleeps after the same simulated time, comes within 1 % of its settled
    shape within one frame of the others and settles to the same field. (With the last
    substep of a frame cut short, a cut substep held by its caps moved as much as a whole
    one: on 64^2, 0.08 s at 1/240 against 0.17 s at 1/60.)"""
    cont = round_pan(n)
    runs = {dt: collapse(cont, eq.column(cont, H, H), dt) for dt in (1 / 240, 1 / 60, 1 / 25)}
    final, t1, t_sleep = runs[1 / 240]
    for dt, (f, t, ts) in runs.items():
        assert abs(ts - t_sleep) <= 1e-9
        assert abs(t - t1) <= max(dt, 1 / 240)
        assert l1(f, final) <= 1e-12


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shape=shapes, n=st.integers(6, 16), seed=st.integers(0, 2 ** 31),
       roll=st.floats(-35, 35), pitch=st.floats(-35, 35), blobs=st.integers(1, 4),
       split=st.integers(2, 5), dt=st.sampled_from([1 / 240, 1 / 60, 1 / 30, 0.1]))
def test_splitting_frames_changes_nothing(shape, n, seed, roll, pitch, blobs, split, dt):
    """Frames of dt / split give, at the end of every dt, the heights frames of dt give:
    the time a frame does not use is carried to the next one, and a frame that has no
    whole substep to run waits (``waiting``) instead of moving as if it had."""
    cont = make(shape, n)
    g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
    h_whole = random_field(cont, seed, blobs, 0.002)
    h_split = h_whole.copy()
    whole = Avalanche(cont, TAN, gravity=g)
    parts = Avalanche(cont, TAN, gravity=g)
    for _ in range(40):
        whole.step(h_whole, dt)
        for _ in range(split):
            parts.step(h_split, dt / split)
        assert np.allclose(h_split, h_whole, rtol=0.0, atol=1e-12 * max(h_whole.max(), 1e-9))
        if whole.settled and parts.settled:
            break
    assert whole.settled == parts.settled


@settings(max_examples=30, deadline=None)
@given(shape=shapes, n=st.integers(6, 16), roll=st.floats(-85, 85), pitch=st.floats(-85, 85))
def test_no_pair_falls_further_than_its_height_and_the_bottoms_steepest_drop(
        shape, n, roll, pitch):
    """A frame whose next substep cannot fit waits without relaxing (its speed height
    is bounded by the tallest awake cell plus ``drop``): for that, the bottom between
    any two neighbours falls by no more than the state's ``drop``, which a tilt sets."""
    cont = make(shape, n)
    g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
    av = Avalanche(cont, TAN, gravity=g)
    if av.tipped:
        return
    b, nb = av.bottom(), cont.cells.flow_stencil.T
    fall = b[:, None] - b[nb]
    drop = av.state.drop
    assert fall.max() <= drop * (1.0 + 1e-9) + 1e-12
    assert drop <= fall.max() + 1e-12                            # and it is that drop


def test_a_cell_full_to_the_brim_pours_what_flows_into_it():
    """With ``pours_at_rim`` (the simulator's), a rim cell at the wall's height takes what
    flows to it and what rises above the wall leaves, counted in ``poured``; the rest stays
    within repose, no rim cell ends above the wall, and volume + poured is the start's."""
    cont = square(12)
    cells = cont.cells
    wall = cont.wall_height
    h = np.zeros(cells.n)
    low = cells.cols == cells.cols.max()
    h[low] = wall                                         # full to the brim at the +x wall
    h[cells.cols == cells.cols.max() - 1] = wall + 0.02   # and a heap behind it, higher
    h[cells.cols == cells.cols.max() - 2] = wall + 0.01
    v0 = h.sum()
    poured = 0.0
    av = Avalanche(cont, TAN, pours_at_rim=True)
    for _ in range(400):
        av.step(h, 1 / 60)
        poured += av.poured / av.cell_area
        assert np.all(h >= 0.0) and h[cells.rim].max() <= wall
        if av.settled:
            break
    assert av.settled and poured > 0.0
    assert abs(h.sum() + poured - v0) <= 1e-12 * v0
    assert np.max(excess(av, h)) <= av.tolerance
    kept = h.copy()
    h2 = np.where(low, wall, 0.0) + np.where(cells.cols == cells.cols.max() - 1, wall + 0.02, 0)
    h2 += np.where(cells.cols == cells.cols.max() - 2, wall + 0.01, 0.0)
    plain = Avalanche(cont, TAN)                          # on its own it pours nothing
    for _ in range(400):
        plain.step(h2, 1 / 60)
        assert plain.poured == 0.0
    assert abs(h2.sum() - v0) <= 1e-12 * v0 and h2.sum() > kept.sum()


def test_a_pile_held_by_a_block_moves_in_the_first_frame_after_it_lifts():
    """Cells waiting on blocked ones keep their time (up to one substep), so the frame in
    which the block lifts runs a substep even where a substep is longer than a frame (a
    collapse that restarted on the same cells every pass starved the avalanche for ever)."""
    cont = square(10)                                     # 1 cm cells: substeps ~ 28 ms
    cells = cont.cells
    h = np.where(cells.cols < 5, 0.03, 0.0)
    av = Avalanche(cont, TAN)
    blocked = cells.cols >= 4
    for _ in range(10):
        assert av.step(h, 1 / 60, blocked=blocked) == 0.0
    assert not av.state.waiting
    assert av.step(h, 1 / 60) > 0.0 and av.substeps >= 1


def test_tolerance_is_the_documented_fraction_of_dx():
    av = Avalanche(square(10), TAN)
    assert av.tolerance == SETTLE_TOLERANCE * av.dx


@pytest.mark.parametrize("film", [1e-300, 1e-250, 5e-324])
def test_a_film_whose_rate_underflows_still_passes_on_exactly(film):
    """A donor whose rate h * ... underflows to 0 still scales its shares (a hypothesis run
    through the simulator once found 1e-292 m films creating metres of rice)."""
    cont = square(12)
    av = Avalanche(cont, math.tan(math.radians(26.6)), gravity=(-0.866, -0.155, -0.476))
    h = np.zeros(cont.cells.n)
    h[::3] = film
    h[5] = 0.02
    v0 = h.sum()
    for _ in range(20):
        av.step(h, 1 / 60)
        assert h.max() <= 0.02 and abs(h.sum() - v0) <= 1e-12 * v0


def test_a_denormal_film_on_a_steep_bottom_runs_down():
    """A film of 5e-324 m cannot be split (half of it rounds to 0): it passes on whole to
    its steepest neighbour, so no film is left on a bottom steeper than repose."""
    cont = square(12)
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, 70.0))
    av = Avalanche(cont, TAN, gravity=g)
    h = np.zeros(cont.cells.n)
    h[cont.cells.cols == 3] = 5e-324
    v0 = h.sum()
    for _ in range(50):
        av.step(h, 1 / 60)
    assert h.sum() == v0
    low = cont.cells.cols == cont.cells.cols.max()       # the low wall (+x lowered)
    assert np.all(h[~low] == 0.0)


def test_bottom_and_thresholds_are_those_of_the_state_asked_for():
    """One Avalanche, several states (a SimState each): each state's own tilted bottom."""
    av = Avalanche(round_pan(20), TAN)
    g = gravity_from_quaternion(quaternion_from_tilt(0.0, 20.0))
    tilted = av.new_state(g)
    assert np.all(av.bottom() == 0.0)                       # its own state: level
    assert np.ptp(av.bottom(tilted)) > 0.0
    assert np.array_equal(av.bottom(tilted), av.bottom(state=tilted))
    assert not np.array_equal(av.thresholds(tilted), av.thresholds())


@pytest.mark.parametrize("where, why", [
    (np.zeros(3, dtype=bool), "cell mask must have shape"),
    (np.array([0.5]), "integers in"), (np.array([-1]), "integers in"),
    ("n", "integers in")])
def test_wake_refuses_bad_cells_by_name(where, why):
    av = Avalanche(square(6), TAN)
    av.step(np.zeros(av.n), 1.0)                            # everything asleep
    assert av.settled
    assert av.step(np.zeros(av.n), 0.5) == 0.0 and (av.substeps, av.elapsed) == (0, 0.0)
    if isinstance(where, str):
        where = np.array([av.n])                            # one past the last cell
    with pytest.raises(ValueError, match=r"^where: .*" + why):
        av.wake(where)
    assert av.settled                                       # nothing woken
    av.wake(np.array([0]))
    assert av.n_awake > 0


def test_step_returns_the_volume_moved_in_cubic_metres():
    """Every flux leaves one cell and enters another: the volume moved is at least half the
    L1 change of the heights (times the cell area) and at most the volume times the
    substeps; a wrong h says what it got."""
    c = square(10)
    av = Avalanche(c, TAN)
    h = np.zeros(av.n)
    h[av.n // 2] = 0.02
    before = h.copy()
    moved = av.step(h, 0.02)
    dA = c.resolution ** 2
    assert 0.5 * np.abs(h - before).sum() * dA <= moved * (1 + 1e-12)
    assert moved <= before.sum() * dA * av.substeps
    with pytest.raises(ValueError, match=r"^h: .*float32 \(3,\)"):
        av.step(np.zeros(3, dtype=np.float32), 0.02)


@settings(max_examples=80, deadline=None)
@given(roll=st.floats(-60.0, 60.0), pitch=st.floats(-60.0, 60.0), theta=st.floats(5.0, 80.0))
def test_thresholds_are_the_largest_stable_drop_against_true_horizontal(roll, pitch, theta):
    """repose_thresholds: at T every pair is stable by both readings (the face's angle
    with true horizontal, asin(u_z dphi / |P_i - P_j|) <= theta, and dphi <= d tan theta),
    and just above T one of them fails."""
    g = gravity_from_quaternion(quaternion_from_tilt(roll, pitch))
    u = -np.asarray(g)
    if u[2] <= math.cos(math.radians(89.0)):
        return
    dx, tan_t = 0.01, math.tan(math.radians(theta))
    sin_t = math.sin(math.radians(theta))
    thr = repose_thresholds(u, dx, tan_t)

    def stable(dphi, d, db):
        return (u[2] * dphi <= sin_t * math.hypot(d, dphi - db) * (1 + 1e-12) + 1e-18
                and dphi <= d * tan_t * (1 + 1e-12))

    for o, (dr, dc) in enumerate(OFFSETS):
        d = math.hypot(dr, dc) * dx
        db = -(u[0] * dc + u[1] * dr) * dx / u[2]
        t = thr[o]
        assert t > 0.0
        if math.isfinite(t):
            assert stable(t, d, db)
            assert not stable(t * (1 + 1e-6) + 1e-15, d, db)


@pytest.mark.parametrize("kwargs, match", [
    ({"tan_repose": "x"}, r"^tan_repose: must be a number, got 'x'$"),
    ({"tan_repose": -1.0}, r"^tan_repose: must be a finite number > 0, got -1\.0$"),
    ({"tan_repose": TAN, "speed_coefficient": 0.0},
     r"^speed_coefficient: must be a finite number > 0, got 0\.0$")])
def test_bad_avalanche_parameters_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Avalanche(square(4), **kwargs)


def test_visits_count_the_cells_each_substep_listed():
    """``visits`` adds the cells each substep ran on: those listed awake at its start and the
    receivers it put on the list (on a level pan every receiver's height rises). Frames of
    at most one substep let each frame's count be checked; a settled field adds nothing."""
    av, h, _, tau = _centre_spike()
    assert av.visits == 0
    av.step(h, 1.5 * tau)
    assert av.substeps == 1 and av.visits == 9     # the spike and the 8 it gave to
    checked = 0
    for _ in range(400):
        listed, before, visits = set(av.awake().tolist()), h.copy(), av.visits
        av.step(h, 0.6 * tau)                      # shorter than any substep: 0 or 1
        assert av.substeps <= 1
        rose = set(np.flatnonzero(h > before).tolist())
        assert av.visits - visits == (len(listed | rose) if av.substeps else 0)
        checked += av.substeps
        if av.settled:
            break
    assert av.settled and checked >= 5
    visits = av.visits
    assert av.step(h, 1 / 60) == 0.0 and av.visits == visits
