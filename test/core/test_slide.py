"""§II.B the manipulation TS (gib_ros.core.manipulation_ts): Coulomb sliding speed, downhill
in every direction, films moving on whole, the run over a pile past the angle of repose, the
volume it reports, motion that does not depend on how time is cut into frames, and the
kernel's active region (it looks again only at the columns that can change)."""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from gib_ros.core import Scene, SimState, Simulator
from gib_ros.core.avalanche import SETTLE_TOLERANCE, repose_thresholds
from gib_ros.core.gravity import (STANDARD_GRAVITY, gravity_from_quaternion, orient,
                                  quaternion_from_tilt)
from gib_ros.core.manipulation_ts import (FILM_HEIGHT, HOLD_RATIO, MAX_SLIDE_SPEED,
                                          SLIDE_COURANT, slide, slide_speed, slide_stage,
                                          substeps_for)
from gib_ros.eval.scenes import square_pan
from gib_ros.eval.stability import tilt_gravity

DX = 0.01
N = 12


def scene(dx=DX, **extra):
    half = N * dx / 2
    return Scene.from_dict({"container": {"shape": "polygon", "vertices": [
        [-half, -half], [half, -half], [half, half], [-half, half]]}, "resolution": dx,
        "initial": {"preset": "none"}, "avalanche": False, **extra})


def tilted(sc, roll, pitch):
    g = gravity_from_quaternion(quaternion_from_tilt(roll, pitch))
    return orient(g, sc.container.cells)


def at_the_low_wall(sc, pitch, wall_h, behind_h):
    """A state of ``sc`` tilted ``pitch`` deg (downhill +x) and sliding at full speed, with
    the middle row's column at the +x wall ``wall_h`` and the one behind it ``behind_h``
    thick (m), nothing else: (state, the wall column's index, the one behind's)."""
    cells = sc.container.cells
    row = cells.rows == N // 2
    wall_cell = int(np.flatnonzero(row & (cells.cols == N - 1))[0])
    a = int(np.flatnonzero(row & (cells.cols == N - 2))[0])
    state = SimState.initial(sc)
    state.orientation = tilted(sc, 0.0, pitch)
    state.h[wall_cell], state.h[a] = wall_h, behind_h
    state.slide_speed = MAX_SLIDE_SPEED
    return state, wall_cell, a


@pytest.mark.parametrize("roll, pitch", [(0.0, 30.0), (30.0, 0.0), (-20.0, 20.0), (5.0, 10.0)])
def test_slide_speed_is_coulomb_friction_on_the_tilt(roll, pitch):
    """dv/dt = g (sin a - cos a tan mu) (a = the tilt, whatever its direction), v >= 0,
    at most MAX_SLIDE_SPEED."""
    sc = scene()
    o = tilted(sc, roll, pitch)
    a = math.acos(o.up[2])
    tan_mu = sc.material.tan_friction
    accel = STANDARD_GRAVITY * (math.sin(a) - math.cos(a) * tan_mu)
    dt = 0.01
    v = slide_speed(0.1, o.up, tan_mu, dt)
    assert v == pytest.approx(min(MAX_SLIDE_SPEED, max(0.0, 0.1 + accel * dt)), rel=1e-12)
    assert slide_speed(MAX_SLIDE_SPEED, o.up, tan_mu, 1.0) <= MAX_SLIDE_SPEED


@pytest.mark.parametrize("roll, pitch", [(0.0, 30.0), (0.0, -30.0), (30.0, 0.0), (-30.0, 0.0),
                                         (25.0, 25.0), (-25.0, 25.0)])
def test_a_layer_slides_downhill_whichever_way_the_pan_tilts(roll, pitch):
    sc = scene()
    cells = sc.container.cells
    o = tilted(sc, roll, pitch)
    h = np.where((np.abs(cells.x) < 3 * DX) & (np.abs(cells.y) < 3 * DX), 0.004, 0.0)
    down = -o.up[:2] / np.hypot(o.up[0], o.up[1])
    before = float((h * (cells.x * down[0] + cells.y * down[1])).sum())
    v0 = h.sum()
    moved = slide(h, o.b, cells, DX, o.up, sc.material.tan_friction, 2, sc.material.tan_repose)
    after = float((h * (cells.x * down[0] + cells.y * down[1])).sum())
    assert moved > 0.0 and after > before                   # its centre went downhill
    assert h.sum() == pytest.approx(v0, rel=1e-12) and h.min() >= 0.0


def test_a_film_moves_on_whole_and_leaves_no_tail():
    """A film (thinner than FILM_HEIGHT, thicker than the negligible SETTLE_TOLERANCE dx)
    moves to the next cell whole, where an upwind shift would leave part of it behind."""
    dx = 0.002
    sc = scene(dx)
    cells = sc.container.cells
    o = tilted(sc, 0.0, 30.0)
    src = int(np.flatnonzero((cells.rows == N // 2) & (cells.cols == N // 2))[0])
    h = np.zeros(cells.n)
    film = 0.5 * FILM_HEIGHT
    h[src] = film
    assert film > SETTLE_TOLERANCE * dx
    moved = slide(h, o.b, cells, dx, o.up, sc.material.tan_friction)
    assert h[src] == 0.0 and moved == pytest.approx(film)
    assert h.sum() == pytest.approx(film) and np.count_nonzero(h) == 1


def test_past_the_angle_of_repose_material_runs_over_the_pile_in_front_and_stops_at_it():
    """Tilted 50 degrees (past repose, 40): a column runs down onto the thicker one against
    the low wall, half its excess slope a substep, and never past the repose slope."""
    sc = scene()
    state, wall_cell, a = at_the_low_wall(sc, 50.0, 0.011, 0.010)  # the one in front thicker
    down = -state.orientation.up[:2]
    assert down[0] > 0 and abs(down[1]) < 1e-12                # downhill is +x
    slid, _ = slide_stage(sc, state, 1 / 20)                      # 2.5 cells: 5 substeps
    phi = state.h + state.orientation.b
    steepest = DX * sc.material.tan_repose
    assert slid > 0.0 and state.h[a] < 0.010
    assert phi[a] - phi[wall_cell] >= steepest * (1 - 1e-9)    # no overshoot
    assert state.h.sum() == pytest.approx(0.021, rel=1e-12)


@pytest.mark.parametrize("held, behind, after", [
    (0.004, 0.002, (0.004, 0.002)),         # a thinner column behind a held one stays
    (0.002, 0.002 / HOLD_RATIO, (0.002, 0.004)),   # so does one up to twice as thick
    (0.0019, 0.004, (0.0039, 0.002)),       # a thicker one runs on over it, once
    (1e-4, 0.010, (0.0051, 0.005))])        # and over a held film
def test_a_held_column_holds_back_one_up_to_twice_as_thick(held, behind, after):
    """Tilted 25 degrees (past friction, below repose), the column at the low wall held:
    the column behind it stops if the held one is at least HOLD_RATIO (a half) of its
    thickness, and otherwise runs on over it with its share, which leaves the held one no
    thicker than the column was. So a layer jams as it arrives instead of levelling on with
    what holds it, and a thin held film does not hold back a thick heap."""
    sc = scene()
    state, wall_cell, a = at_the_low_wall(sc, 25.0, held, behind)
    slide_stage(sc, state, 1 / 20)
    assert (state.h[wall_cell], state.h[a]) == pytest.approx(after, rel=1e-12)
    assert state.slide_jammed == (after == (held, behind))   # a call that moves nothing
    assert state.h.sum() == pytest.approx(held + behind, rel=1e-12)


def _heap_to_the_low_wall(n, seconds=6.0):
    """A 1e-4 m^3 heap of 35 deg flanks 8 cm uphill of the centre of a 0.3 m square pan of
    n^2 cells (5 cm wall), tilted to 12 deg past friction towards +x over 0.5 s and held,
    the default model: (simulated s after which the field stays within 1 % (L1 / volume) of
    its final one, the final heights, the pan's x of each column (m))."""
    sim = Simulator({**square_pan(0.3, n, wall_height=0.05), "initial": {
        "preset": "pile", "volume": 1e-4, "angle_deg": 35.0, "centre": [-0.08, 0.0]}})
    tilt = sim.material.friction_angle_deg + 12.0
    dt = 1 / 60
    fields = []
    for k in range(round((0.5 + seconds) / dt)):
        sim.step(gravity=tilt_gravity(tilt * min(1.0, (k + 1) * dt / 0.5)), dt=dt)
        fields.append(np.array(sim.heights))
    final = fields[-1]
    off = [np.abs(f - final).sum() / final.sum() >= 0.01 for f in fields]
    packed = (len(off) - off[::-1].index(True)) * dt
    x, _ = sim.container.grid_xy()
    return packed, final, x


def test_a_heap_slides_to_the_low_wall_and_packs_in_a_time_the_grid_does_not_set():
    """Past friction, a heap slides down to the low wall and comes to rest there in a time
    set by the material, not by the cell: on 16^2, 32^2 and 64^2 cells it is within 1 % of
    its final shape after about the same time (0.77, 0.85, 1.0 s measured; when a held
    column levelled on with the one behind it each substep, 1.3, 1.8 and 3.0 s, twice as
    long at each halving of the cell), and the final heaps lie alike on 32^2 and 64^2: under
    2 % of the heap on the uphill half (1.4 and 0.1 % measured: a film thinner than the
    slide's tolerance, a thousandth of a cell, stays), centroids 7.0 and 7.5 cm downhill of
    the centre."""
    runs = {n: _heap_to_the_low_wall(n) for n in (16, 32, 64)}
    times = {n: r[0] for n, r in runs.items()}
    assert times[64] < 1.5 * times[16], times
    centroid = {}
    for n in (32, 64):
        _, final, x = runs[n]
        assert final[x < 0.0].sum() < 0.02 * final.sum(), n
        centroid[n] = float((final * x).sum() / final.sum())
    assert abs(centroid[64] - centroid[32]) < 0.02, centroid
    assert centroid[64] > 0.05, centroid


def test_the_slide_leaves_no_face_over_the_avalanches_tolerance():
    """Past friction, a held ramp along the fall line whose every face is 1.6 tolerances
    steeper than repose (what the slide used to leave: its run down stopped below two
    tolerances, where a half-excess flux fell under the cut) is run down by the slide until
    every face is within the avalanche's tolerance: the two stages agree on which faces
    stand, to the tolerance. A ramp left over it the avalanche can only relax from its ends,
    a diffusion: on the large pan's 256^2 grid it crept on for 20 s."""
    sc = scene()
    cells = sc.container.cells
    o = tilted(sc, 0.0, 30.0)
    tol = SETTLE_TOLERANCE * DX
    steepest = repose_thresholds(o.up, DX, sc.material.tan_repose)[0]    # along +x
    row = np.flatnonzero(cells.rows == N // 2)
    row = row[np.argsort(cells.cols[row])]                     # uphill to the low wall
    h = np.zeros(cells.n)
    phi = o.b[row[-1]] + 0.01 + np.arange(N)[::-1] * (steepest + 1.6 * tol)   # 1 cm at the wall
    h[row] = phi - o.b[row]
    assert np.all(h[row] > 0.0) and np.all(h[row][1:] >= 0.5 * h[row][:-1])   # held
    slide(h, o.b, cells, DX, o.up, sc.material.tan_friction, 200, sc.material.tan_repose)
    excess = (h + o.b)[row][:-1] - (h + o.b)[row][1:] - steepest
    assert excess.max() <= tol * (1 + 1e-9), excess.max() / tol


def test_a_full_rim_pours_in_every_substep():
    """A rim cell is a sink in each slide substep: what rises above the wall there pours out
    at once (and what another stage left above it pours when the slide first looks at it).
    A column ten wall heights thick behind a full rim cell passes half of itself a substep
    and that half pours (10 -> 5 -> 2.5 -> 1.25 wall heights), until the rim, full, holds
    it (1.25 is under twice the wall). Poured once a frame, the rim would have held it
    after the first substep."""
    wall = 0.002
    sc = scene(wall_height=wall)
    state, rim, a = at_the_low_wall(sc, 25.0, 1.5 * wall, 10 * wall)
    slid, poured = slide_stage(sc, state, 1 / 20)                  # 5 substeps
    area = sc.container.cell_area
    assert (state.h[rim], state.h[a]) == pytest.approx((wall, 1.25 * wall), rel=1e-12)
    assert poured == pytest.approx((0.5 + 8.75) * wall * area, rel=1e-12)
    assert state.spilled == poured
    assert slid == pytest.approx(8.75 * wall * area, rel=1e-12)
    assert state.h.sum() * area + poured == pytest.approx(11.5 * wall * area, rel=1e-12)


def test_the_volume_a_slide_reports_is_what_left_its_cells():
    """A diagonal tilt moves material along x and y in the same substep; both count."""
    sc = scene()
    cells = sc.container.cells
    o = tilted(sc, -25.0, 25.0)
    src = int(np.flatnonzero((cells.rows == N // 2) & (cells.cols == N // 2))[0])
    h = np.zeros(cells.n)
    h[src] = 0.003
    moved = slide(h, o.b, cells, DX, o.up, sc.material.tan_friction)
    assert moved == pytest.approx(0.003 - h[src], rel=1e-12)
    assert h[src] == pytest.approx(0.003 * (1 - SLIDE_COURANT), rel=1e-12)
    assert np.count_nonzero(h) == 3                             # itself, x and y neighbours


def test_a_substep_covers_slide_courant_of_a_cell_along_the_axes():
    sc = scene()
    for roll, pitch, cells_per_dx in [(0.0, 30.0, 1.0), (30.0, 0.0, 1.0),
                                      (-25.0, 25.0, None)]:
        up = tilted(sc, roll, pitch).up
        d = -up[:2] / np.hypot(up[0], up[1])
        per_dx = cells_per_dx or abs(d[0]) + abs(d[1])
        assert substeps_for(DX, DX, up) == pytest.approx(per_dx / SLIDE_COURANT, rel=1e-12)
    assert substeps_for(1.0, DX, np.array([0.0, 0.0, 1.0])) == 0.0      # level: no slope


def run_slide(frames, dt, roll=0.0, pitch=25.0, dx=0.005):
    """Heights after ``frames`` frames of the slide stage alone from a block of rice."""
    sc = scene(dx)
    cells = sc.container.cells
    state = SimState.initial(sc)
    state.orientation = tilted(sc, roll, pitch)
    state.h[(np.abs(cells.x + 2 * dx) < 3 * dx) & (np.abs(cells.y) < 3 * dx)] = 0.004
    for _ in range(frames):
        slide_stage(sc, state, dt)
    return state


@pytest.mark.parametrize("roll, pitch", [(0.0, 25.0), (20.0, 20.0)])
def test_the_slide_does_not_depend_on_how_time_is_cut_into_frames(roll, pitch):
    """The same 0.1 s in frames of 1/240, 1/60 and 1/20 s: the same heights and speed. (With
    the Courant number of a substep set by the frame, the upwind shift smeared the block
    more at one dt than at another.)"""
    ref = run_slide(24, 1 / 240, roll, pitch)
    for frames, dt in [(6, 1 / 60), (2, 1 / 20)]:
        st = run_slide(frames, dt, roll, pitch)
        assert np.allclose(st.h, ref.h, rtol=0.0, atol=1e-15)
        assert st.slide_speed == pytest.approx(ref.slide_speed, rel=1e-12)
    assert ref.slide_speed > 0.0 and not np.array_equal(ref.h, run_slide(0, 1 / 60).h)


def test_a_jammed_layer_rests_until_something_changes():
    """Against the low wall the slide jams: speed 0 and no more substeps, frame after frame,
    until heights change (then it may slide again)."""
    sc = scene()
    cells = sc.container.cells
    state = SimState.initial(sc)
    state.orientation = tilted(sc, 0.0, 25.0)
    state.h[:] = 0.003                                  # a layer over the whole bottom
    for _ in range(600):                                # it packs against the wall and jams
        slide_stage(sc, state, 1 / 60)
        if state.slide_jammed:
            break
    assert state.slide_jammed and state.slide_speed == 0.0
    assert state.h.sum() == pytest.approx(0.003 * cells.n, rel=1e-12)
    frozen = state.h.copy()
    slide_stage(sc, state, 1 / 60)
    assert np.array_equal(state.h, frozen) and state.slide_speed == 0.0
    low = cells.cols == cells.cols.max()
    state.h[low] = 0.0                                  # the column at the wall taken away
    state.slide_jammed = False                          # (the frame clears it: heights changed)
    moved = sum(slide_stage(sc, state, 1 / 60)[0] for _ in range(60))
    assert moved > 0.0


def potential_energy(h, b):
    """sum of h (b + h / 2) (m^2 per cell area): the GIB's potential energy / (rho g dA)."""
    return float((h * (b + 0.5 * h)).sum())


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), roll=st.floats(-60, 60), pitch=st.floats(-60, 60),
       dt=st.sampled_from([1 / 240, 1 / 60, 1 / 10]), speed=st.floats(0.0, MAX_SLIDE_SPEED))
def test_nothing_climbs_and_volume_is_kept(seed, roll, pitch, dt, speed):
    """On random fields under any tilt: every frame keeps the volume (with what poured over
    the rim), keeps heights >= 0, never raises the highest surface point and never raises
    the potential energy (sliding only lowers the GIB: a column pours only onto a surface
    below its own, or over the wall). A slide that let a column pour onto a jammed one
    built towers (a 49 mm layer at 25 deg to 565 mm)."""
    sc = scene(0.005)
    cells = sc.container.cells
    rng = np.random.default_rng(seed)
    state = SimState.initial(sc)
    state.orientation = tilted(sc, roll, pitch)
    state.h[:] = np.where(rng.random(cells.n) < 0.7, rng.uniform(0.0, 0.02, cells.n), 0.0)
    state.slide_speed = speed
    b = state.orientation.b if state.orientation.b is not None else np.zeros(cells.n)
    v0 = state.h.sum()
    area, wall = sc.container.cell_area, sc.container.wall_height
    lowest_pour = float(b[cells.rim].min()) + wall   # no material pours from below this
    for _ in range(30):
        phi_max, energy = (state.h + b)[state.h > 0].max(initial=-np.inf), potential_energy(
            state.h, b)
        _, poured = slide_stage(sc, state, dt)
        kept = state.h.sum() + state.spilled / area
        assert np.all(state.h >= 0.0) and abs(kept - v0) <= 1e-12 * max(v0, 1e-300)
        assert (state.h + b)[state.h > 0].max(initial=-np.inf) <= phi_max + 1e-12
        # what poured out took its energy with it, at least lowest_pour a unit of height
        assert potential_energy(state.h, b) <= energy - poured / area * lowest_pour + 1e-15


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 31), tilt=st.floats(0.5, 75.0), azimuth=st.floats(0.0, 360.0),
       relief=st.floats(0.05, 3.0))
def test_the_slide_runs_down_only_what_the_avalanche_holds_over_threshold(
        seed, tilt, azimuth, relief):
    """With the bottom's friction out of the way (tan mu huge: no column slides), a slide
    substep moves material iff some column passes its axis neighbour by more than the
    avalanche's repose threshold for that pair (repose_thresholds, exact against the
    current gravity), by a flux above the negligible one. Its own reading, the repose slope
    projected on the downhill direction, ran material down faces of 31 deg against gravity
    at the low corner of a pan tilted 50 deg off its axes, and the pile never came to rest."""
    sc = scene(0.005)
    cells, dx = sc.container.cells, sc.container.resolution
    rng = np.random.default_rng(seed)
    a, p = math.radians(tilt), math.radians(azimuth)
    g = np.array([math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), -math.cos(a)])
    o = orient(g, cells)
    h = np.where(rng.random(cells.n) < 0.8, rng.uniform(0.0, relief * dx, cells.n), 0.0)
    tan_t = sc.material.tan_repose
    thr = repose_thresholds(o.up, dx, tan_t)
    d = -o.up[:2] / math.hypot(*o.up[:2])
    axes = [(0 if d[0] > 0 else 1, abs(d[0])), (2 if d[1] > 0 else 3, abs(d[1]))]
    share = abs(d[0]) + abs(d[1])
    negligible = SETTLE_TOLERANCE * dx
    phi = h + o.b
    fluxes = []                           # the first flux each pair would give (no margin)
    for axis, component in axes:
        if component == 0.0:
            continue
        k = cells.stencil[axis]
        e = phi - phi[k] - thr[axis]
        q = np.minimum(SLIDE_COURANT * component / share * h, 0.5 * e)
        fluxes.append(q[(k != np.arange(cells.n)) & (h > 0.0) & (e > 0.0)])
    fluxes = np.concatenate(fluxes)
    assume(not np.any(np.abs(fluxes - negligible) < 1e-9 * negligible))   # no tie
    before = h.copy()
    moved = slide(h, o.b, cells, dx, o.up, 1e9, 1, tan_t)
    assert (moved > 0.0) == bool(np.any(fluxes >= negligible))
    assert (moved > 0.0) == (not np.array_equal(h, before))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), tilt=st.floats(0.5, 80.0), azimuth=st.floats(0.0, 360.0),
       substeps=st.integers(2, 40), layer=st.floats(0.0, 1.0), tool=st.booleans())
def test_substeps_in_one_call_look_again_only_at_what_can_change(
        seed, tilt, azimuth, substeps, layer, tool):
    """The slide kernel's active region: after a call's first substep it looks again only
    at a column whose own height, or the height or the held state of the column in front
    of it, changed since it last saw it, or that moved then (one that did neither would do
    the same again). A call of one substep looks at every column, so n substeps in one call
    must give, bit for bit, what n calls of one substep give: the same heights and the
    same volume moved, on fields with held layers, walls and the tool's blocked cells."""
    sc = scene(0.005)
    cells, dx = sc.container.cells, sc.container.resolution
    rng = np.random.default_rng(seed)
    a, p = math.radians(tilt), math.radians(azimuth)
    o = orient(np.array([math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), -math.cos(a)]),
               cells)
    h = np.where(rng.random(cells.n) < 0.7, rng.uniform(0.0, 0.02, cells.n), 0.0)
    h = np.where(rng.random(cells.n) < layer, 0.004, h)       # even patches: held columns
    blocked = (rng.random(cells.n) < 0.1) if tool else None
    m = sc.material
    one_call = h.copy()
    moved = slide(one_call, o.b, cells, dx, o.up, m.tan_friction, substeps, m.tan_repose,
                  blocked)
    each = h.copy()
    moved_each = 0.0
    for _ in range(substeps):
        moved_each += slide(each, o.b, cells, dx, o.up, m.tan_friction, 1, m.tan_repose,
                            blocked)
    assert np.array_equal(one_call, each)
    assert moved == moved_each


def _pile_against_a_wall(azimuth_deg, tilt_deg, seconds=10.0):
    """A 40 deg pile in a 20 cm square pan tilted ``tilt_deg`` (past the 18 deg of friction)
    towards ``azimuth_deg``, held: (seconds until nothing moves or ``seconds``, the pile's x
    centroid (m) at the end of the ramp and at the end)."""
    square = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
    sim = Simulator({"container": {"shape": "polygon", "vertices": square},
                     "resolution": 0.005, "wall_height": 0.05,
                     "initial": {"preset": "pile", "volume": 2e-4, "angle_deg": 40.0}})
    x, _ = sim.container.grid_xy()

    def centroid():
        return float((sim.heights * x).sum() / sim.heights.sum())

    for i in range(30):
        sim.step(gravity=tilt_gravity(tilt_deg * (i + 1) / 30, azimuth_deg))
    start, t = centroid(), 0.0
    while t < seconds and sim.step(gravity=tilt_gravity(tilt_deg, azimuth_deg)).moved:
        t += 1 / 60
    return t, start, centroid()


@pytest.mark.parametrize("azimuth", [93.0, 88.0])
def test_a_pile_pressed_against_a_wall_across_the_fall_line_does_not_creep_along_it(azimuth):
    """Tilted 25 deg nearly along y, the pile slides to the +y wall and rests: along x what
    is left of gravity, tan 25 deg |cos azimuth| = 0.02 to 0.03, is far below friction
    (tan 18 deg = 0.32). When a held column still slid along the other axis at that axis'
    share, the pile crept along the wall and moved 9 to 13 mm in x in 10 s, never at
    rest."""
    t, start, end = _pile_against_a_wall(azimuth, 25.0)
    assert t < 5.0
    assert abs(end - start) < 0.001


def test_a_pile_slides_along_the_wall_where_the_bottom_alone_falls_past_friction_along_it():
    """Tilted 35 deg towards 60 deg, the slope along x alone, tan 35 deg cos 60 deg = 0.35,
    is past friction (0.32): held by the +y wall the pile still slides along it towards the
    +x corner (its centroid moves 2 cm) and then rests."""
    t, start, end = _pile_against_a_wall(60.0, 35.0)
    assert t < 10.0
    assert end - start > 0.01
