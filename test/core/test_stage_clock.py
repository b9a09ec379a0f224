"""The stage clock (gib_ros.core.stage_clock): off by default, it changes no result, it
counts frames and passes, and its stages' seconds add up to no more than the frames took."""
import time

import numpy as np
import pytest

from gib_ros.core import STAGES, Simulator, StageClock
from gib_ros.core.gravity import gravity_from_quaternion, quaternion_from_tilt
from gib_ros.core.step import SUBFRAME_S

PILE = {"resolution": 0.005, "initial": {"preset": "pile", "volume": 2e-4}}


def _run(sim, frames, dt=SUBFRAME_S, tilt_deg=35.0):
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, tilt_deg))
    for _ in range(frames):
        sim.step(gravity=g, dt=dt)


def test_off_by_default():
    assert Simulator(PILE).state.stage_clock is None


@pytest.mark.parametrize("model", ["ts", "local"])
def test_timing_changes_no_result(model):
    plain, timed = (Simulator({**PILE, "collapse_model": model}) for _ in range(2))
    timed.state.stage_clock = StageClock()
    _run(plain, 40)
    _run(timed, 40)
    assert np.array_equal(plain.heights, timed.heights)
    assert plain.spilled == timed.spilled


def test_stages_frames_and_passes_add_up():
    sim = Simulator(PILE)
    clock = sim.state.stage_clock = StageClock()
    t0 = time.perf_counter()
    _run(sim, 30, dt=2 * SUBFRAME_S)            # two passes a frame
    wall = time.perf_counter() - t0
    assert tuple(clock.seconds) == STAGES
    assert clock.frames == 30 and clock.passes == 60
    assert all(v >= 0.0 for v in clock.seconds.values())
    for stage in ("orient", "slide", "collapse", "avalanche", "settle"):
        assert clock.seconds[stage] > 0.0, stage
    assert 0.0 < clock.total <= wall
    ms = clock.mean_ms()
    assert ms["avalanche"] == pytest.approx(1e3 * clock.seconds["avalanche"] / 30)


def test_a_settled_frame_adds_a_frame_and_no_pass():
    sim = Simulator({**PILE, "initial": {"preset": "flat", "volume": 2e-4}})
    _run(sim, 5, tilt_deg=0.0)
    assert sim.state.settled
    clock = sim.state.stage_clock = StageClock()
    _run(sim, 3, tilt_deg=0.0)
    assert (clock.frames, clock.passes, clock.total) == (3, 0, 0.0)


def test_a_copied_state_gets_its_own_clock_and_reset_zeroes():
    sim = Simulator(PILE)
    clock = sim.state.stage_clock = StageClock()
    _run(sim, 3)
    branch = sim.state.copy()
    assert branch.stage_clock is not clock and branch.stage_clock.seconds == clock.seconds
    _run(sim, 2)
    assert branch.stage_clock.frames == 3 and clock.frames == 5
    clock.reset()
    assert (clock.frames, clock.passes, clock.total, clock.mean_ms()) == (0, 0, 0.0, {})
