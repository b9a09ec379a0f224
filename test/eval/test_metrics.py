"""Accuracy metrics (gib_ros.eval.metrics): each one against a case with a known answer."""
import math

import numpy as np
import pytest

from gib_ros.eval.metrics import (max_slope_deg, potential_energy, settle_simulator,
                                  shape_error, symmetry_error, volume_drift)
from gib_ros.eval.reference import Grid


def test_shape_error_zero_for_same_shape_two_for_disjoint_and_scales_linearly():
    g = Grid(np.ones((6, 6), dtype=bool), 0.01, (0.0, 0.0))
    a = np.zeros((6, 6))
    a[1, 1] = 0.02
    b = np.zeros((6, 6))
    b[4, 4] = 0.02
    assert shape_error(a, g, a, g) == 0.0
    assert shape_error(b, g, a, g) == pytest.approx(2.0)
    half = a.copy()
    half[1, 1] = 0.01
    half[1, 2] = 0.01
    assert shape_error(half, g, a, g) == pytest.approx(1.0)


def test_shape_error_remaps_a_finer_reference_by_area():
    coarse = Grid(np.ones((4, 4), dtype=bool), 0.03, (0.015, 0.015))
    fine = Grid(np.ones((12, 12), dtype=bool), 0.01, (0.005, 0.005))
    hf = np.zeros((12, 12))
    hf[0:3, 0:3] = 0.02                               # exactly coarse cell [0, 0]
    hc = np.zeros((4, 4))
    hc[0, 0] = 0.02
    assert shape_error(hc, coarse, hf, fine) == pytest.approx(0.0, abs=1e-12)


def test_max_slope_of_a_ramp_and_of_empty_cells_on_a_tilted_bottom():
    dx = 0.01
    x = np.arange(8) * dx
    ramp = np.tile(0.5 * x + 0.001, (8, 1))           # slope 0.5 along x
    m = np.ones((8, 8), dtype=bool)
    assert max_slope_deg(ramp, m, dx) == pytest.approx(math.degrees(math.atan(0.5)))
    tilt = math.atan(0.3)                              # the +x edge lowered: b = -0.3 x
    g = (math.sin(tilt), 0.0, -math.cos(tilt))
    assert max_slope_deg(np.zeros((8, 8)), m, dx, gravity=g) == 0.0   # no material, no slope
    # the ramp's surface points rise 0.5 dx a cell in the container frame: against true
    # horizontal that is the angle of (1, 0.5) tilted back by atan(0.3)
    assert max_slope_deg(ramp, m, dx, gravity=g) == pytest.approx(
        math.degrees(math.atan(0.5) - tilt))
    # tipped 1 rad, the +x edge lowered: a layer at the low wall (last column) under a bare
    # bottom steeper than any repose: only its own edge is a face (the bare pairs above it
    # have nothing that could fall)
    steep = (math.sin(1.0), 0.0, -math.cos(1.0))
    berm = np.zeros((8, 8))
    berm[:, 7] = 0.02
    assert max_slope_deg(berm, m, dx, gravity=steep) == pytest.approx(
        math.degrees(math.atan2(0.02, dx) - 1.0))
    assert max_slope_deg(np.zeros((8, 8)) + 1e-3, m, dx, gravity=steep) == pytest.approx(
        math.degrees(1.0))                               # a film on that bottom: 1 rad
    spike = np.zeros((8, 8))
    spike[4, 4] = 0.01
    m2 = m.copy()
    m2[4, 5] = False                                  # a wall cell does not count
    assert max_slope_deg(spike, m2, dx) == pytest.approx(45.0)
    assert max_slope_deg(spike, m, dx, stencil=16) == pytest.approx(45.0)


@pytest.mark.parametrize("facing", [0.0, 22.5, 30.0])
def test_the_knight_moves_see_an_off_axis_face_the_eight_neighbours_underrate(facing):
    """A plane of 42 deg whose fall line is ``facing`` deg off the x axis: the 16 neighbours
    read it within 0.1 deg at these headings, the 8 exactly only along an axis or a diagonal;
    22.5 deg off, they read cos 22.5 deg of its slope (39.75 deg), so a face the avalanche
    settles there by its 8 pairs can stand at 42.2 deg (eval.stability rows report the 16's
    figure as max_slope16_deg)."""
    dx, n = 0.01, 20
    a, s = math.radians(facing), math.tan(math.radians(42.0))
    yy, xx = np.mgrid[0:n, 0:n] * dx
    plane = 1.0 - s * (xx * math.cos(a) + yy * math.sin(a))
    m = np.ones((n, n), dtype=bool)
    assert max_slope_deg(plane, m, dx, stencil=16) == pytest.approx(42.0, abs=0.1)
    eight = max_slope_deg(plane, m, dx, stencil=8)
    off = math.radians(min(facing, 45.0 - facing))          # to the nearest of the 8
    assert eight == pytest.approx(math.degrees(math.atan(s * math.cos(off))), abs=1e-9)


def test_volume_drift_counts_spill_as_kept():
    assert volume_drift(9e-4, 1e-3, spilled=1e-4) == pytest.approx(0.0)
    assert volume_drift(1.1e-3, 1e-3) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        volume_drift(1.0, 0.0)


def test_symmetry_error_of_symmetric_and_shifted_piles():
    x = np.linspace(-1, 1, 21)
    X, Y = np.meshgrid(x, x)
    cone = np.maximum(0.5 - np.hypot(X, Y), 0.0)
    assert symmetry_error(cone) < 1e-12
    shifted = np.maximum(0.5 - np.hypot(X - 0.1, Y), 0.0)
    assert symmetry_error(shifted) > 0.1
    tall = np.zeros((5, 7))
    tall[2, 3] = 1.0
    assert symmetry_error(tall) == 0.0                # not square: mirrors only
    assert symmetry_error(np.zeros((3, 3))) == 0.0


def test_potential_energy_values():
    h = np.zeros((3, 3))
    h[1, 1] = 1.0
    assert potential_energy(h, 1.0, 1.0, g=2.0) == pytest.approx(1.0)
    assert potential_energy(h, 1.0, 1.0, g=2.0, b=np.zeros((3, 3))) == pytest.approx(1.0)
    # on a bottom at b = 1 the column from 1 to 2 has centre 1.5: rho g A h * 1.5 = 3
    assert potential_energy(h, 1.0, 1.0, g=2.0, b=np.ones((3, 3))) == pytest.approx(3.0)
    spread = np.zeros((3, 3))
    spread[1, 1] = spread[1, 2] = 0.5
    assert potential_energy(spread, 1.0, 1.0) < potential_energy(h, 1.0, 1.0)


class _FakeResult:
    def __init__(self, moved):
        self.moved = moved


class _FakeSim:
    """Moves for the first n frames, then is quiet (or moves every other frame)."""
    def __init__(self, n, flicker=False):
        self.n, self.flicker, self.frame = n, flicker, 0

    def step(self, gravity=None, dt=None):
        self.frame += 1
        if self.flicker:
            return _FakeResult(self.frame % 2 == 0)
        return _FakeResult(self.frame <= self.n)


def test_settle_simulator_counts_frames_to_the_last_move():
    run = settle_simulator(_FakeSim(7), k=3, max_frames=100)
    assert run.settled and run.frames == 7 and run.seconds >= 0.0
    run = settle_simulator(_FakeSim(0, flicker=True), k=3, max_frames=50)
    assert not run.settled and run.frames == 50
    run = settle_simulator(_FakeSim(0), k=2)
    assert run.settled and run.frames == 0


def test_settle_simulator_waits_for_the_end_of_a_schedule():
    sim = _FakeSim(2)
    run = settle_simulator(sim, k=2, schedule=[(0.1, 0.0, -1.0)] * 10)
    assert run.settled and run.frames == 2 and sim.frame == 12


def test_error_against_reference_of_the_default_scene(tmp_path):
    """The function resolution:auto calls: a finite error for the shipped default, zero-ish
    for a scene that starts as the reference's own settled state."""
    from gib_ros.core import Scene, Simulator
    from gib_ros.eval.metrics import error_against_reference
    d = {"resolution": 0.026}
    err = error_against_reference(d)
    assert 0.0 <= err < 2.0
    det = error_against_reference(d, details=True)
    assert det["error"] == pytest.approx(err) and det["settled"]
    # start from a settled, flat layer: the model does nothing, the reference does nothing
    flat = Simulator(Scene.from_dict({**d, "initial": {"preset": "flat", "volume": 5e-4}}))
    assert error_against_reference(flat, ref_resolution=0.026) == pytest.approx(0.0, abs=1e-12)


def test_quick_accuracy_rows_and_chart(tmp_path):
    from gib_ros.bench.accuracy import accuracy_table, pareto_front, run_accuracy, write_chart
    rows = run_accuracy(quick=True)
    keys = {"model", "vertices", "setting", "scene", "error", "max_slope_deg",
            "settle_frames", "settle_s", "steps_per_s"}
    assert rows and all(keys <= set(r) for r in rows)
    assert {r["model"] for r in rows} == {"default", "ts", "local", "reference"}
    assert all(math.isfinite(r["error"]) and r["error"] >= 0.0 for r in rows)
    assert {317, 529} <= {r["vertices"] for r in rows}
    path = write_chart(rows, str(tmp_path / "chart.png"))
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert pareto_front([(1.0, 1.0), (2.0, 0.5), (2.5, 0.7), (0.5, 3.0)]) == [3, 0, 1]
    table = accuracy_table(rows)
    assert table.count("\n| spike | ") == 4 and "| tilt_held | ts |" in table
