"""Bad input names the field and shows the bad value; the tool's pose forms (survivors of the
mutation sample on the compiled build: the fast gravity path, the tool's pose parser)."""
import math

import numpy as np
import pytest

from gib_ros.core import Simulator
from gib_ros.core.events import PushEvent
from gib_ros.core.tool import MAX_TOOL_COORD, ToolPose, pose_from, tool_pose, tool_stage
from gib_ros.core.validate import choice, gravity_vector, orientation_quaternion, time_step
from gib_ros.core.errors import SceneError


def test_a_non_finite_gravity_array_is_refused_with_its_value():
    with pytest.raises(ValueError) as exc:
        gravity_vector(np.array([0.0, np.nan, -1.0]))
    assert str(exc.value).startswith("gravity must be") and "nan" in str(exc.value)
    assert gravity_vector(np.array([0.5, 0.0, -1.0])) == (0.5, 0.0, -1.0)
    assert gravity_vector(np.array([[0.5], [0.0], [-1.0]])) == (0.5, 0.0, -1.0)
    assert gravity_vector(np.array([1, 0, -2])) == (1.0, 0.0, -2.0)      # ints: the slow path


def test_the_messages_show_the_bad_value():
    with pytest.raises(ValueError, match=r"dt must be a finite number of seconds > 0, got -0\.5"):
        time_step(-0.5)
    with pytest.raises(SceneError, match=r"material: must be one of a, b, got 'c'"):
        choice("material", "c", ("a", "b"))
    with pytest.raises(ValueError, match=r"orientation quaternion .* got \(0, 0, 0, 0\)"):
        orientation_quaternion((0, 0, 0, 0))


def test_a_quaternion_at_the_smallest_norm_is_accepted():
    from gib_ros.core.validate import MIN_QUATERNION_NORM
    q = (MIN_QUATERNION_NORM, 0.0, 0.0, 0.0)
    assert orientation_quaternion(q) == q


def test_tool_pose_forms():
    assert pose_from(None) is None
    p = ToolPose(0.01, 0.02, 0.0, 0.0)
    assert pose_from(p) is p
    assert pose_from({"x": 0.01, "y": 0.02}) == p
    assert pose_from({"x": 0.01, "y": 0.02, "z": 0.003, "yaw_deg": 30.0}) == \
        ToolPose(0.01, 0.02, 0.003, 30.0)
    assert pose_from((0.01, 0.02, 0.003, 30.0)) == ToolPose(0.01, 0.02, 0.003, 30.0)
    assert pose_from(np.array([0.01, 0.02])) == p
    for bad in ({"x": 0.01}, {"y": 0.01}, {"x": 0.0, "y": 0.0, "roll": 1.0}):
        with pytest.raises(ValueError) as exc:
            pose_from(bad)
        assert str(exc.value).startswith("tool: a pose needs x and y")
        assert repr(sorted(bad)[0])[1:-1] in str(exc.value)            # shows what it got
    for bad in ((0.0,), (0.0, 0.0, 0.0, 0.0, 0.0), "0 0"):
        with pytest.raises(ValueError, match="tool: a pose must be None"):
            pose_from(bad)


def test_tool_pose_bounds_the_coordinates_not_the_yaw():
    assert tool_pose(0.0, 0.0, 0.0, 720.0 + 30.0).yaw_deg == pytest.approx(30.0)
    big = 10 * MAX_TOOL_COORD
    for field, args in (("x", (big, 0.0)), ("x", (-big, 0.0)), ("y", (0.0, -big)),
                        ("z", (0.0, 0.0, -big))):
        with pytest.raises(ValueError, match=f"tool.{field}"):
            tool_pose(*args)
    with pytest.raises(ValueError, match="tool.yaw_deg"):
        tool_pose(0.0, 0.0, 0.0, math.inf)


def test_no_tool_blocks_nothing_and_a_still_tool_only_its_cells():
    sim = Simulator({"resolution": 0.01})
    assert tool_stage(sim.scene, sim.state).blocked is None           # no pose yet
    sim.set_tool_pose(0.0, 0.0)
    sim.step()
    out = tool_stage(sim.scene, sim.state)                            # still: nothing to do
    assert out.moved == 0.0 and out.blocked is not None
    assert 0 < int(out.blocked.sum()) < sim.container.n_cells // 4
    sim.set_tool_pose(0.5, 0.5)                                       # out of the pan
    sim.step()
    assert tool_stage(sim.scene, sim.state).blocked is None


def test_push_event_dict():
    d = PushEvent(volume=2e-6, spilled=1e-7, x=0.01, y=-0.02, z=0.001, yaw_deg=15.0,
                  swept_cells=7, model="ts").to_dict()
    assert d["kind"] == "push" and d["volume"] == 2e-6 and d["spilled"] == 1e-7
    assert (d["x"], d["y"], d["z"], d["yaw_deg"]) == (0.01, -0.02, 0.001, 15.0)
    assert d["swept_cells"] == 7 and d["steps"] == 1 and d["model"] == "ts"
    assert d["apex_height"] is None and d["radius"] is None and d["ratio"] is None
