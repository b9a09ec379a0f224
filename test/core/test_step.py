"""The frame (gib_ros.core.step): sub-frames with and without the avalanche, what a frame
reports (slid, avalanche and spilled volumes, one spill event), and the avalanche stage on
the state's own gravity."""
import numpy as np
import pytest

from gib_ros.core import CollapseEvent, Scene, SimState, SpillEvent, Simulator, step
from gib_ros.core.avalanche import repose_thresholds
from gib_ros.core.gravity import gravity_from_quaternion, quaternion_from_tilt
from gib_ros.core.step import SUBFRAME_S

SPIKE = {"collapse_model": "local", "resolution": 0.01,
         "initial": {"preset": "spike", "volume": 2e-4}}


@pytest.mark.parametrize("n", [2, 3])
def test_without_the_avalanche_a_long_frame_is_one_pass_of_the_papers_model(n):
    sim = Simulator({**SPIKE, "avalanche": False})
    res = sim.step(dt=n * SUBFRAME_S)
    assert len([e for e in res.events if isinstance(e, CollapseEvent)]) == 1


@pytest.mark.parametrize("n", [1, 2, 3])
def test_with_the_avalanche_a_long_frame_runs_as_sub_frames_of_at_most_max_subframe_s(n):
    """One pass of the stages per SUBFRAME_S: the local model reports one event a pass."""
    sim = Simulator(SPIKE)
    res = sim.step(dt=n * SUBFRAME_S)
    assert len([e for e in res.events if isinstance(e, CollapseEvent)]) == n


def test_a_frame_reports_what_each_stage_moved():
    sim = Simulator({"resolution": 0.01, "collapse_model": "local",
                     "initial": {"preset": "column", "volume": 3e-4}})
    q = quaternion_from_tilt(0.0, 30.0)                  # past the friction angle
    res = [sim.step(orientation=q, dt=3 * SUBFRAME_S) for _ in range(5)]
    assert all(r.slid_volume >= 0.0 for r in res) and max(r.slid_volume for r in res) > 0.0
    assert all(r.avalanche_volume >= 0.0 for r in res)
    assert max(r.avalanche_volume for r in res) > 0.0


def test_a_frame_that_spills_in_several_sub_frames_reports_it_all_in_one_event():
    spec = {"resolution": 0.01, "initial": {"preset": "flat", "volume": 2.5e-3}}
    sim = Simulator(spec)
    q = quaternion_from_tilt(0.0, 45.0)
    spilled = 0.0
    for _ in range(20):
        res = sim.step(orientation=q, dt=4 * SUBFRAME_S)
        spills = [e for e in res.events if isinstance(e, SpillEvent)]
        assert all(isinstance(e, (CollapseEvent, SpillEvent)) for e in res.events)
        assert len(spills) == (1 if res.spilled_volume > 0.0 else 0)
        spilled += res.spilled_volume
        if spills:
            assert spills[0].volume == res.spilled_volume
            assert spills[0].total_spilled == pytest.approx(sim.spilled)
        assert spilled == pytest.approx(sim.spilled, rel=1e-12)
        assert sim.volume + sim.spilled == pytest.approx(sim.initial_volume, rel=1e-9)
    assert sim.spilled > 0.0


def test_a_pile_settled_under_a_held_tilt_has_no_face_steeper_than_repose_against_it():
    """The avalanche stage works on the state's own gravity (not its kernel's): settled under
    a 15 degree tilt (below friction: no slide), no neighbour pair falls by more than its
    threshold for that gravity (to the settle tolerance)."""
    scene = Scene.from_dict({"resolution": 0.01, "initial": {"preset": "pile", "volume": 2e-4},
                             "material": {"preset": "fried_rice", "friction_angle_deg": 30.0}})
    state = SimState.initial(scene)
    q = quaternion_from_tilt(0.0, 15.0)
    for _ in range(3000):
        step(scene, state, orientation=q)
        if state.settled:
            break
    assert state.settled
    cells, dx = scene.container.cells, scene.container.resolution
    g = gravity_from_quaternion(q)
    thr = repose_thresholds(-g, dx, scene.material.tan_repose)
    phi = state.h + state.orientation.b
    own = np.arange(cells.n)
    for o in range(len(thr)):                      # the avalanche's 16 offsets
        nb = cells.flow_stencil[o]
        ok = (nb != own) & (state.h > 0.0)
        assert (phi[ok] - phi[nb[ok]]).max(initial=-1.0) <= thr[o] + 2e-3 * dx


def test_time_and_frames_add_up_and_a_long_frame_reports_every_sub_frames_push():
    sim = Simulator({"resolution": 0.01, "initial": {"preset": "flat", "volume": 3e-4}})
    for _ in range(3):
        sim.step(dt=0.05)
    assert sim.state.time == pytest.approx(0.15) and sim.state.frame == 3
    sim.set_tool_pose(-0.05, 0.0)
    sim.step(dt=1 / 60)
    sim.set_tool_pose(0.05, 0.0)                  # a 10 cm push in one frame of 3 sub-frames
    res = sim.step(dt=3 * SUBFRAME_S)
    assert res.swept_cells > 0 and res.pushed_volume > 0.0
    one = Simulator({"resolution": 0.01, "initial": {"preset": "flat", "volume": 3e-4}})
    one.set_tool_pose(-0.05, 0.0)
    one.step(dt=1 / 60)
    one.set_tool_pose(0.05, 0.0)
    first = one.step(dt=SUBFRAME_S)           # the same push in a one-pass frame
    assert res.swept_cells == first.swept_cells
