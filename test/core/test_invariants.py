"""Invariants under random tilts, both models (hypothesis): volume, signs, the outside."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings, strategies as st

from gib_ros.core import Simulator, quaternion_from_tilt, gravity_from_quaternion

MODELS = ["ts", "local"]

tilt_script = st.lists(st.tuples(st.floats(-60, 60), st.floats(-60, 60), st.integers(1, 200)),
                       min_size=3, max_size=12)


def check_state(sim):
    h = sim.heights
    assert np.all(np.isfinite(h))
    assert h.min() >= 0.0
    assert np.all(h[~sim.container.mask] == 0.0)


@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(script=tilt_script, preset=st.sampled_from(["pile", "column", "flat", "spike"]),
       material=st.sampled_from(["fried_rice", "dry_rice", "sand", "sugar"]))
def test_volume_is_conserved_and_heights_stay_valid(model, script, preset, material):
    sim = Simulator({"collapse_model": model, "material": material,
                     "initial": {"preset": preset, "volume": 4e-4}})
    v0 = sim.initial_volume
    frames = 0
    while frames < 2000:
        for roll, pitch, n in script:
            g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
            for _ in range(n):
                res = sim.step(gravity=g, dt=1 / 60)
                frames += 1
                check_state(sim)
                assert res.spilled_volume >= 0.0
    assert abs(sim.volume + sim.spilled - v0) / v0 < 1e-9


@pytest.mark.parametrize("model", MODELS)
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(1e-4, 0.08))
def test_random_fields_stay_valid(model, seed, scale):
    sim = Simulator({"collapse_model": model, "resolution": 0.02})
    rng = np.random.default_rng(seed)
    h = np.where(sim.container.mask, rng.random(sim.container.shape) * scale, 0.0)
    sim.set_heights(h)
    v0 = sim.volume
    for k in range(150):
        sim.step(gravity=(rng.normal(0, 0.3), rng.normal(0, 0.3), -1.0))
        check_state(sim)
    assert abs(sim.volume + sim.spilled - v0) / v0 < 1e-9


PANS = {"round": {"container": {"shape": "circle", "radius": 0.1, "sides": 32}},
        "hexagon": {"container": {"shape": "circle", "radius": 0.1, "sides": 6}},
        "triangle": {"container": {"shape": "circle", "radius": 0.1, "sides": 3}}}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pan=st.sampled_from(sorted(PANS)), resolution=st.sampled_from([0.008, 0.012]),
       volume=st.sampled_from([3e-5, 3e-4]), tilt=st.sampled_from([0.0, 25.0, 50.0, 80.0]),
       azimuth=st.sampled_from([0.0, 30.0, 45.0]), dt=st.sampled_from([1 / 60, 0.2]))
@example(pan="hexagon", resolution=0.008, volume=3e-4, tilt=80.0, azimuth=30.0, dt=0.2)
def test_a_settled_state_stays_put_when_every_cell_is_woken(pan, resolution, volume, tilt,
                                                            azimuth, dt):
    """The default model, settled under a held tilt, moves nothing when its heights are
    written back as they are (which wakes every cell): no pair over threshold was left
    asleep. (The example: a rim cell that the slide left above its brim, poured down to
    it by the avalanche while only receiving, used to leave its neighbour asleep over
    threshold.)"""
    sim = Simulator({**PANS[pan], "resolution": resolution,
                     "initial": {"preset": "pile", "volume": volume}})
    a, p = math.radians(tilt), math.radians(azimuth)
    g = (math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), -math.cos(a))
    t = 0.0
    while t < 20.0 and not (t > 0.0 and sim.settled):
        sim.step(gravity=g, dt=dt)
        t += dt
    assume(sim.settled)
    h = np.array(sim.heights)
    sim.set_heights(h)
    for _ in range(3):
        sim.step(gravity=g, dt=dt)
    assert np.array_equal(np.asarray(sim.heights), h)


@pytest.mark.parametrize("model", MODELS)
def test_pouring_out_is_counted_as_spilled(model):
    sim = Simulator({"collapse_model": model})
    g = gravity_from_quaternion(*quaternion_from_tilt(70.0, 0.0))
    spilled = sum(sim.step(gravity=g).spilled_volume for _ in range(600))
    assert spilled > 0.5 * sim.initial_volume
    assert spilled == pytest.approx(sim.spilled)
    assert sim.volume + sim.spilled == pytest.approx(sim.initial_volume, rel=1e-12)
    upside_down = sim.step(gravity=(0.0, 0.0, 1.0))          # past 89 degrees: all of it
    assert sim.volume == 0.0 and sim.spilled == pytest.approx(sim.initial_volume, rel=1e-12)
    assert upside_down.moved or sim.initial_volume == spilled


def test_bad_gravity_and_dt_are_refused_and_change_nothing():
    sim = Simulator()
    before = sim.heights.copy()
    for bad in ((0.0, 0.0, 0.0), (np.nan, 0.0, -1.0), (1.0, 2.0)):
        with pytest.raises(ValueError):
            sim.step(gravity=bad)
    for dt in (0.0, -1.0, np.inf):
        with pytest.raises(ValueError, match="dt"):
            sim.step(dt=dt)
    assert np.array_equal(sim.heights, before) and sim.frame == 0


def test_step_takes_an_orientation_quaternion():
    from gib_ros.core import quaternion_from_tilt, tilt_from_gravity
    sim = Simulator()
    sim.step(orientation=quaternion_from_tilt(10.0, -5.0))
    roll, pitch = tilt_from_gravity(sim.gravity)
    assert roll == pytest.approx(10.0) and pitch == pytest.approx(-5.0)
    with pytest.raises(ValueError):
        sim.step(orientation=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        sim.step(gravity=(0, 0, -1), orientation=(0, 0, 0, 1))
