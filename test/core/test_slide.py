"""§II.B the manipulation TS (gib_ros.core.manipulation_ts): Coulomb sliding speed, downhill
in every direction, films moving on whole, the run over a pile past the angle of repose and
the volume it reports."""
import math

import numpy as np
import pytest

from gib_ros.core import Scene, SimState
from gib_ros.core.avalanche import SETTLE_TOLERANCE
from gib_ros.core.gravity import (STANDARD_GRAVITY, gravity_from_quaternion, orient,
                                  quaternion_from_tilt)
from gib_ros.core.manipulation_ts import (FILM_HEIGHT, MAX_SLIDE_SPEED, slide, slide_speed,
                                          slide_stage)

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
    moved = slide(h, o.b, cells, DX, 0.3, o.up, sc.material.tan_friction, 1 / 60,
                  sc.material.tan_repose)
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
    h[src] = 0.5 * FILM_HEIGHT
    assert 0.5 * FILM_HEIGHT > SETTLE_TOLERANCE * dx
    moved = slide(h, o.b, cells, dx, 0.01, o.up, sc.material.tan_friction, 1 / 60)
    assert h[src] == 0.0 and moved == pytest.approx(0.5 * FILM_HEIGHT)
    assert h.sum() == pytest.approx(0.5 * FILM_HEIGHT) and np.count_nonzero(h) == 1


def test_past_the_angle_of_repose_material_runs_over_the_pile_in_front_and_stops_at_it():
    """Tilted 50 degrees (past repose, 40): a column runs down onto the thicker one against
    the low wall, half its excess slope a substep, and never past the repose slope."""
    sc = scene()
    cells = sc.container.cells
    state = SimState.initial(sc)
    state.orientation = tilted(sc, 0.0, 50.0)
    down = -state.orientation.up[:2]
    assert down[0] > 0 and abs(down[1]) < 1e-12                # downhill is +x
    row = cells.rows == N // 2
    wall_cell = int(np.flatnonzero(row & (cells.cols == N - 1))[0])
    a = int(np.flatnonzero(row & (cells.cols == N - 2))[0])
    state.h[wall_cell], state.h[a] = 0.011, 0.010               # the one in front is thicker
    slid = slide_stage(sc, state, 1 / 60)
    phi = state.h + state.orientation.b
    steepest = DX * sc.material.tan_repose
    assert slid > 0.0 and state.h[a] < 0.010
    assert phi[a] - phi[wall_cell] >= steepest * (1 - 1e-9)    # no overshoot
    assert state.h.sum() == pytest.approx(0.021, rel=1e-12)


def test_the_volume_a_slide_reports_is_what_left_its_cells():
    """A diagonal tilt moves material along x and y in the same substep; both count."""
    sc = scene()
    cells = sc.container.cells
    o = tilted(sc, -25.0, 25.0)
    src = int(np.flatnonzero((cells.rows == N // 2) & (cells.cols == N // 2))[0])
    h = np.zeros(cells.n)
    h[src] = 0.003
    moved = slide(h, o.b, cells, DX, 0.05, o.up, sc.material.tan_friction, 1 / 60)
    assert moved == pytest.approx(0.003 - h[src], rel=1e-12) and moved > 0.0
    assert np.count_nonzero(h) == 3                             # itself, x and y neighbours
