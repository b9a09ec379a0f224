"""Where the methods fail (issue 4, item 4): the shipped defaults lie in the stable region,
and on a level container the potential energy never rises (both models and the reference)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from gib_ros.core import Scene, Simulator
from gib_ros.eval.metrics import potential_energy
from gib_ros.eval.reference import relax_step
from gib_ros.bench.physics import run_simulator
from gib_ros.bench.stability import stability_table
from gib_ros.eval.stability import LABELS, classify, tilt_gravity

COARSE = 0.026  # m: about 80 cells on the default skillet, keeps the property tests fast


def test_shipped_defaults_are_stable():
    """Scene.from_dict({}) settles, conserves volume, never gains energy on the level skillet
    and ends within SLOPE_TOL_DEG of the angle of repose (measured over 8 neighbours)."""
    row = classify(Simulator(Scene.from_dict({})))
    assert row["label"] == "stable", row


@pytest.mark.parametrize("azimuth", [0.0, 37.0, 115.0, 250.0])
def test_a_tilt_goes_downhill_towards_its_azimuth(azimuth):
    """tilt_gravity(deg, azimuth): unit, tilted deg from -z, its pull on the bottom along
    (cos azimuth, sin azimuth); azimuth 0 is the tilt about y (downhill +x)."""
    g = np.array(tilt_gravity(30.0, azimuth))
    a = np.radians(azimuth)
    assert np.linalg.norm(g) == pytest.approx(1.0)
    assert np.degrees(np.arccos(-g[2])) == pytest.approx(30.0)
    assert g[:2] / np.linalg.norm(g[:2]) == pytest.approx([np.cos(a), np.sin(a)], abs=1e-12)


def test_a_triangular_pan_held_past_repose_off_its_axes_comes_to_rest():
    """A pile in a triangular pan tilted 50 deg towards 115 deg (the physics check's polygon
    runs): stable. When the slide judged faces by the repose slope projected on the downhill
    direction, it ran material down faces of 31 deg against gravity and this pile was still
    draining over the rim after 29.5 s (no settling); it now settles in 10.2 s (the last
    of it drains over the rim slowly: README, Known limits)."""
    row = classify(run_simulator("default", 1343, "pile89", "triangle"), tilt_deg=50.0,
                   azimuth_deg=115.0)
    assert row["label"] == "stable" and row["held_settle_s"] < 15.0, row


def _level_scene(model, heights):
    base = Scene.from_dict({"resolution": COARSE, "collapse_model": model,
                            "initial": {"preset": "none"}})
    h = np.where(base.container.mask, heights[:base.container.ny, :base.container.nx], 0.0)
    return Scene.from_dict({"resolution": COARSE, "collapse_model": model,
                            "initial": {"heights": h}})


random_piles = arrays(np.float64, (12, 12), elements=st.floats(0.0, 0.06))


def _assert_energy_never_rises(sim, frames=40):
    c, rho = sim.container, sim.material.bulk_density
    pe = potential_energy(sim.heights, c.resolution, rho)
    for frame in range(frames):
        res = sim.step(gravity=(0.0, 0.0, -1.0))
        new = potential_energy(sim.heights, c.resolution, rho)
        assert new <= pe * (1.0 + 1e-12) + 1e-300, (sim.collapse_model, frame, pe, new)
        pe = new
        if not res.moved:
            break


@pytest.mark.parametrize("model", ["ts", "local"])
@settings(max_examples=15, deadline=None)
@given(heights=random_piles)
def test_potential_energy_never_rises_on_a_level_container_models(model, heights):
    _assert_energy_never_rises(Simulator(_level_scene(model, heights)))


@pytest.mark.parametrize("model", ["ts", "local"])
def test_potential_energy_never_rises_next_to_a_notch(model):
    """The smallest case hypothesis found against the first TS collapse (it overshot into
    the notch, building a 38 mm bump on a 31 mm layer): a level layer with three empty cells."""
    h = np.full((12, 12), 0.03125)
    h[7, 1] = h[7, 2] = h[8, 1] = 0.0
    _assert_energy_never_rises(Simulator(_level_scene(model, h)))


@settings(max_examples=25, deadline=None)
@given(heights=random_piles, angle=st.floats(20.0, 50.0), stencil=st.sampled_from([8, 16]))
def test_potential_energy_never_rises_on_a_level_container_reference(heights, angle, stencil):
    mask = np.ones(heights.shape, dtype=bool)
    mask[:2, :2] = mask[-2:, -3:] = False
    h = np.where(mask, heights, 0.0)
    pe = potential_energy(h, 0.01, 550.0)
    for _ in range(60):
        h, change = relax_step(h, mask, 0.01, angle, stencil=stencil)
        new = potential_energy(h, 0.01, 550.0)
        assert new <= pe * (1.0 + 1e-12) + 1e-300
        pe = new
        if change == 0.0:
            break


def test_classify_labels_a_broken_simulator():
    """The labels are reachable: a fake simulator that gains volume, and one that never
    stops moving, get the matching labels."""
    real = Simulator(Scene.from_dict({"resolution": COARSE}))

    class Gains:
        container, material = real.container, real.material
        initial_volume, spilled = real.volume, 0.0

        def __init__(self):
            self.heights = np.array(real.heights)

        @property
        def volume(self):
            return float(self.heights.sum()) * self.container.cell_area

        def step(self, gravity=None, dt=None):
            self.heights = self.heights * 1.01
            return type("R", (), {"moved": True})()

    row = classify(Gains(), max_frames=20)
    assert row["label"] == "volume drift" and "no settling" in row["flags"]
    assert "oscillation" in row["flags"]               # growing heights gain energy too
    assert set(row["flags"]) <= set(LABELS)
    table = stability_table([dict(row, model="fake", factor="x", value=1)])
    assert "| fake | x | 1 | volume drift | no settling, oscillation |" in table


@settings(max_examples=25, deadline=None)
@given(heights=random_piles, tilt=st.floats(-0.6, 0.6),
       friction=st.sampled_from([None, 5.0, 20.0]))
def test_reference_energy_never_rises_on_a_tilted_bottom_either(heights, tilt, friction):
    """On h + b the energy rho g ((h + b)^2 - b^2) / 2 falls too (the same bound applies to
    the potential z = h + b), with and without sliding over the bottom."""
    from gib_ros.eval.reference import Grid, bottom_from_gravity
    mask = np.ones(heights.shape, dtype=bool)
    g = Grid(mask, 0.01, (0.0, 0.0))
    b = bottom_from_gravity(g, (np.sin(tilt), 0.5 * np.sin(tilt), -np.cos(tilt)))
    h = heights
    pe = potential_energy(h, 0.01, 550.0, b=b)
    for _ in range(40):
        h, change = relax_step(h, mask, 0.01, 35.0, b=b, friction_angle_deg=friction)
        new = potential_energy(h, 0.01, 550.0, b=b)
        assert new <= pe + 1e-12 * abs(pe) + 1e-300
        pe = new
        if change == 0.0:
            break


def test_classify_labels_non_finite_heights_and_a_steep_settled_pile():
    real = Simulator(Scene.from_dict({"resolution": COARSE}))

    class Broken:
        container, material = real.container, real.material
        spilled = 0.0

        def __init__(self, heights, moves):
            self.heights, self.moves = np.array(heights), moves
            self.initial_volume = self.volume

        @property
        def volume(self):
            return float(np.nansum(self.heights)) * self.container.cell_area

        def step(self, gravity=None, dt=None):
            out = self.moves(self.heights)
            if out is not None:
                self.heights = out
            return type("R", (), {"moved": out is not None})()

    nan = Broken(real.heights, lambda h: np.where(h == h.max(), np.nan, h))
    assert classify(nan, max_frames=10)["label"] == "non-finite"
    spike = np.zeros(real.container.shape)
    spike[real.container.ny // 2, real.container.nx // 2] = 0.05      # 0.05 m over 0.026 m
    steep = Broken(spike, lambda h: None)                             # never moves
    row = classify(steep, max_frames=10)
    assert row["label"] == "too steep" and row["settled"] and row["max_slope_deg"] > 60.0
