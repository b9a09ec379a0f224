"""The tool (issue 11): a blade or a disc that pushes the GIB, volume exact, no tunnelling."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from gib_ros.core import Scene, SceneError, Simulator, gravity_from_quaternion, \
    quaternion_from_tilt
from gib_ros.core.tool import TOOL_RANGES, Tool, ToolPose, sweep, tool_pose
from gib_ros.eval.metrics import max_slope_deg

HALF = 0.15                 # m: half side of the square pan
DX = 0.005                  # m
DEPTH = 0.003               # m: a layer whose step to a bare cell is below repose
WIDTH = 2 * HALF            # m: the blade, wall to wall: nothing goes round its ends
X_A, X_B = -0.08, 0.02      # m: the layer's extent along x (L = 0.1 m)
SQUARE = [[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]]


def pan(wall=0.05, tool=None, **extra):
    spec = {"container": {"shape": "polygon", "vertices": SQUARE}, "wall_height": wall,
            "resolution": DX, "initial": {"preset": "none"},
            "tool": tool or {"shape": "blade", "width": WIDTH, "thickness": 0.002}}
    spec.update(extra)
    return Simulator(spec)


def band(sim, x_a=X_A, x_b=X_B, depth=DEPTH):
    """A layer of ``depth`` m on the cells whose centres lie in [x_a, x_b)."""
    X, _ = sim.container.grid_xy()
    h = np.where(sim.container.mask & (X >= x_a) & (X < x_b), depth, 0.0)
    sim.set_heights(h)
    return h


def drag(sim, x0, x1, frames, y=0.0, z=0.0, yaw=0.0):
    """Move the tool from x0 to x1 in ``frames`` equal moves (one step each)."""
    results = []
    for k in range(frames + 1):
        sim.set_tool_pose(x0 + (x1 - x0) * k / frames, y, z, yaw)
        results.append(sim.step())
    return results


def settle(sim, frames=3000):
    for _ in range(frames):
        if sim.step().idle:
            return True
    return sim.settled


def check_state(sim):
    h = sim.heights
    assert np.all(np.isfinite(h))
    assert h.min() >= 0.0
    assert np.all(h[~sim.container.mask] == 0.0)


def conserved(sim, v0):
    return abs(sim.volume + sim.spilled - v0) / v0


# -- (1) a blade dragged over a level layer ---------------------------------------------------

def test_a_dragged_blade_leaves_the_strip_bare_and_builds_the_berm_ahead():
    sim = pan()
    h0 = band(sim)
    v0 = sim.volume
    X, Y = sim.container.grid_xy()
    strip = sim.container.mask & (X >= X_A) & (X < X_B)
    taken = float(h0[strip].sum()) * sim.container.cell_area
    assert taken == pytest.approx(DEPTH * WIDTH * (X_B - X_A), rel=1e-9)   # whole cells
    end = 0.06
    drag(sim, -0.12, end, 60)
    assert np.all(sim.heights[strip] == 0.0)                 # bare, down to the blade's edge
    ahead = float(sim.heights[X > end].sum()) * sim.container.cell_area
    assert ahead == pytest.approx(taken, rel=1e-9)           # d * L * width, to rounding
    assert settle(sim)
    assert np.all(sim.heights[X < end] == 0.0)               # nothing through the blade
    repose = sim.material.angle_of_repose_deg
    free = sim.container.mask & ~sim.tool_cells
    assert max_slope_deg(sim.heights, free, DX) <= repose + 1.0
    assert sim.heights[X > end].max() > 4 * DEPTH             # a berm, not a smear
    blade = sim.tool_cells
    sim.lift_tool()                                           # it flows back, down to repose
    assert settle(sim)
    assert max_slope_deg(sim.heights, sim.container.mask, DX) <= repose + 1.0
    assert sim.heights[blade].min() > 0.0
    assert conserved(sim, v0) < 1e-12
    assert sim.spilled == 0.0


def test_a_narrow_blade_clears_its_strip_and_the_berm_spills_round_its_ends():
    width = 0.1
    sim = pan(tool={"shape": "blade", "width": width, "thickness": 0.002})
    band(sim)
    v0 = sim.volume
    X, Y = sim.container.grid_xy()
    drag(sim, -0.12, 0.06, 60)
    inner = (np.abs(Y) < width / 2 - 2 * DX) & (X >= X_A) & (X < X_B)
    assert np.all(sim.heights[inner] == 0.0)
    assert settle(sim)
    repose = sim.material.angle_of_repose_deg
    free = sim.container.mask & ~sim.tool_cells
    assert max_slope_deg(sim.heights, free, DX) <= repose + 1.0
    assert conserved(sim, v0) < 1e-12


def test_the_berm_against_a_still_blade_stays_there():
    sim = pan(tool={"shape": "blade", "width": 0.1, "thickness": 0.002})
    band(sim, depth=0.01)
    drag(sim, -0.12, 0.06, 40)
    assert settle(sim)
    X, Y = sim.container.grid_xy()
    behind = (np.abs(Y) < 0.05 - 3 * DX) & (X > -0.06) & (X < 0.06 - 2 * DX)
    # a step of 1 cm to a bare cell slumps into the strip near its sides, never past the blade
    before = sim.heights.copy()
    for _ in range(120):
        res = sim.step()
        assert res.idle                                        # a still tool costs nothing
    assert np.array_equal(sim.heights, before)
    assert sim.heights[behind].max() < 0.01


# -- (2) against the wall ----------------------------------------------------------------------

def test_pushed_against_the_wall_the_berm_climbs_it_and_spills_what_rises_above():
    wall = 0.012
    sim = pan(wall=wall)
    band(sim, x_a=-0.14, x_b=0.10, depth=0.006)
    v0 = sim.volume
    X, Y = sim.container.grid_xy()
    stop = HALF - 4 * DX
    results = drag(sim, -0.145, stop, 80)
    settle(sim)
    rim_ahead = sim.container.rim & (X > stop) & (np.abs(Y) < HALF - DX)
    assert sim.heights[rim_ahead].min() > 0.006                 # it climbed the wall
    assert sim.heights[rim_ahead].max() == pytest.approx(wall, rel=1e-9)   # up to its top
    assert sim.spilled > 0.0                                   # and the rest went over
    assert sum(r.spilled_volume for r in results) <= sim.spilled
    assert conserved(sim, v0) < 1e-12
    # into the wall: what it holds is pushed over the rim, counted
    spilled = sim.spilled
    res = drag(sim, stop, HALF, 4)
    assert sum(r.spilled_volume for r in res) > 0.0
    assert sim.spilled > spilled
    assert conserved(sim, v0) < 1e-12
    events = [e for r in res for e in r.events if e.kind == "push"]
    assert events and all(e.volume > 0.0 for e in events)
    assert any(e.spilled > 0.0 for e in events)


# -- (3) no tunnelling --------------------------------------------------------------------------

def _layer_vector(sim, depth=0.01):
    h = np.where(sim.container.mask, depth, 0.0)
    return sim.container.cells.gather(h)


@pytest.mark.parametrize("shape,yaw", [("blade", 0.0), ("blade", 30.0), ("disc", 0.0)])
def test_ten_cells_in_one_move_sweep_as_ten_moves_of_one_cell(shape, yaw):
    tool = Tool(shape=shape, width=0.06, thickness=0.001, radius=0.02)
    sim = pan()
    c = sim.container
    u = (math.cos(math.radians(yaw)), math.sin(math.radians(yaw)))
    start = ToolPose(-0.05, -0.01, 0.0, yaw)

    def at(k):
        return ToolPose(start.x + k * DX * u[0], start.y + k * DX * u[1], 0.0, yaw)

    h_one = _layer_vector(sim)
    sweep(tool, c, h_one, None, start)
    h_ten = h_one.copy()
    carried_one = sweep(tool, c, h_one, start, at(10))[0]
    carried_ten = 0.0
    for k in range(10):
        carried_ten += sweep(tool, c, h_ten, at(k), at(k + 1))[0]
    full = _layer_vector(sim)
    # every cell whose centre it passed over is bare: the same cells, the same volume swept
    bare = h_one == 0.0
    assert bare.sum() > 10 * 6 and np.array_equal(bare, h_ten == 0.0)
    assert float(full[bare].sum()) > 0.0
    assert h_one.sum() == pytest.approx(full.sum(), rel=1e-12)
    assert h_ten.sum() == pytest.approx(full.sum(), rel=1e-12)
    # what lay there is ahead of it either way; at most a cell's worth on the footprint's
    # edge lands in a neighbouring cell (the poses differ by rounding)
    assert np.abs(h_one - h_ten).sum() <= 2 * 0.01 + 1e-12
    assert carried_one > 0.0 and carried_ten > 0.0


def test_a_fast_thin_blade_does_not_tunnel_through_the_simulator():
    one, ten = pan(), pan()
    for s in (one, ten):
        band(s)
        s.set_tool_pose(-0.12, 0.0)
        s.step()
    X, Y = one.container.grid_xy()
    strip = one.container.mask & (X >= X_A) & (X < X_B)
    swept_one = float(one.heights[strip].sum())
    one.set_tool_pose(-0.12 + 30 * DX, 0.0)                   # 30 cells in one frame
    one.step()
    drag(ten, -0.12, -0.12 + 30 * DX, 30)                      # in 30 frames
    assert swept_one > 0.0
    assert np.all(one.heights[strip & (X < -0.12 + 30 * DX)] == 0.0)
    assert np.all(ten.heights[strip & (X < -0.12 + 30 * DX)] == 0.0)
    assert one.volume == pytest.approx(ten.volume, rel=1e-12)


# -- what costs nothing ---------------------------------------------------------------------------

def test_a_tool_outside_above_or_still_moves_nothing():
    sim = pan()
    band(sim)
    before = sim.heights.copy()
    for pose in [(5.0, 5.0), (-3.0, 0.0), (0.0, 0.0, 0.05), (-0.05, 0.0, 0.004)]:
        sim.set_tool_pose(*pose)
        res = sim.step()
        assert res.pushed_volume == 0.0
        assert not [e for e in res.events if e.kind == "push"]
        assert np.array_equal(sim.heights, before)
    sim.set_tool_pose(5.0, 5.0)                                # out again (over the pan)
    sim.step()
    assert np.array_equal(sim.heights, before)
    res = sim.step()
    assert res.swept_cells == 0 and not sim.tool_cells.any()
    sim.set_tool_pose(-1e6, 0.0)                               # far out on the other side
    res = sim.step()
    assert res.swept_cells == 0 and np.array_equal(sim.heights, before)
    sim.set_tool_pose(0.0, 0.0, 0.05)
    sim.step()
    res = sim.step()                                           # still: not even a visit
    assert res.swept_cells == 0
    assert settle(sim)


def test_a_sweep_between_far_poses_only_visits_the_grid():
    sim = pan()
    band(sim)
    v0 = sim.volume
    sim.set_tool_pose(-1e6, 0.0)
    sim.step()
    sim.set_tool_pose(1e6, 0.0)                                # across the pan in one frame
    res = sim.step()
    assert res.pushed_volume > 0.0
    assert 0 < res.swept_cells < 10 * sim.container.n_cells
    assert sim.spilled > 0.0                                   # all pushed over the far wall
    assert conserved(sim, v0) < 1e-12


# -- pressing in, turning, discs --------------------------------------------------------------

def test_a_disc_pressed_into_a_layer_pushes_it_out_radially():
    sim = pan(tool={"shape": "disc", "radius": 0.03})
    sim.set_heights(np.where(sim.container.mask, 0.01, 0.0))
    v0 = sim.volume
    sim.set_tool_pose(0.0, 0.0, 0.004)
    res = sim.step()
    under = sim.tool_cells
    assert under.sum() == pytest.approx(math.pi * 0.03 ** 2 / DX ** 2, rel=0.1)
    assert np.all(sim.heights[under] <= 0.004 + 1e-15)
    assert res.pushed_volume == pytest.approx(0.006 * under.sum() * DX * DX, rel=1e-9)
    h = sim.heights
    assert np.allclose(h, h[::-1, :], atol=1e-12) and np.allclose(h, h[:, ::-1], atol=1e-12)
    assert conserved(sim, v0) < 1e-12


def test_a_turning_blade_sweeps_its_arc():
    sim = pan(tool={"shape": "blade", "width": 0.1, "thickness": 0.002})
    sim.set_heights(np.where(sim.container.mask, 0.003, 0.0))
    v0 = sim.volume
    for k in range(0, 91, 15):
        sim.set_tool_pose(0.0, 0.0, 0.0, float(k))
        sim.step()
    X, Y = sim.container.grid_xy()
    r = np.hypot(X, Y)
    # the quarter it turned over, clear of its tip (r 0.05 m), where the berm's end
    # avalanches up to a knight move (two cells) inwards
    inner = (r < 0.035) & (X < -DX) & (Y > DX)
    assert np.all(sim.heights[inner] == 0.0)
    assert conserved(sim, v0) < 1e-12


def test_the_slide_stacks_against_the_blade_and_does_not_pass_it():
    sim = pan(tool={"shape": "blade", "width": 1.0, "thickness": 0.004})
    band(sim, x_a=-0.14, x_b=-0.02, depth=0.005)
    v0 = sim.volume
    sim.set_tool_pose(0.0, 0.0)                                 # a fence across the pan
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, 30.0))  # downhill is +x
    moved = 0.0
    for _ in range(240):
        res = sim.step(gravity=g)
        moved += res.slid_volume
    X, _ = sim.container.grid_xy()
    assert moved > 0.0
    assert np.all(sim.heights[X > 2 * DX] == 0.0)
    assert conserved(sim, v0) < 1e-12


@pytest.mark.parametrize("model", ["ts", "local"])
@pytest.mark.parametrize("avalanche", [True, False])
def test_no_model_moves_material_into_the_blade(model, avalanche):
    sim = pan(collapse_model=model, avalanche=avalanche)
    h = np.zeros(sim.container.shape)
    X, Y = sim.container.grid_xy()
    h[(np.hypot(X + 0.03, Y) < 0.025) & sim.container.mask] = 0.03   # a column by the blade
    sim.set_heights(h)
    v0 = sim.volume
    sim.set_tool_pose(0.0, 0.0, 0.0, 0.0)
    for _ in range(200):
        sim.step()
        assert np.all(sim.heights[sim.tool_cells] == 0.0)
    assert np.all(sim.heights[X > 2 * DX] == 0.0)              # nothing crossed it
    assert conserved(sim, v0) < 1e-12


# -- the state and the facade ------------------------------------------------------------------

def test_snapshot_copies_the_tool():
    sim = pan()
    band(sim)
    sim.set_tool_pose(-0.12, 0.0)
    sim.step()
    snap = sim.snapshot()
    drag(sim, -0.12, 0.0, 10)
    assert snap.tool.pose == ToolPose(-0.12, 0.0, 0.0, 0.0)
    assert snap.tool.at == ToolPose(-0.12, 0.0, 0.0, 0.0)
    assert not np.array_equal(snap.tool.blocked, sim.state.tool.blocked)
    other = Simulator(sim.scene, state=snap)
    assert other.tool_pose == ToolPose(-0.12, 0.0, 0.0, 0.0)
    drag(other, -0.12, 0.0, 10)
    np.testing.assert_array_equal(other.heights, sim.heights)  # the same push from a copy


@pytest.mark.parametrize("args,field", [
    ((math.nan, 0.0), "tool.x"), ((0.0, math.inf), "tool.y"), ((0.0, 0.0, "1"), "tool.z"),
    ((0.0, 0.0, 0.0, True), "tool.yaw_deg"), ((2e6, 0.0), "tool.x"), ((None, 0.0), "tool.x")])
def test_a_bad_pose_is_refused_naming_the_field_and_changes_nothing(args, field):
    sim = pan()
    sim.set_tool_pose(0.01, 0.0)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        sim.set_tool_pose(*args)
    assert sim.tool_pose == ToolPose(0.01, 0.0, 0.0, 0.0)


def test_the_yaw_is_taken_modulo_a_turn():
    assert tool_pose(0, 0, 0, 370.0).yaw_deg == pytest.approx(10.0)
    assert tool_pose(0, 0, 0, -190.0).yaw_deg == pytest.approx(170.0)


@pytest.mark.parametrize("tool,field", [
    ({"shape": "spoon"}, "tool.shape"), ({"width": 0.0}, "tool.width"),
    ({"thickness": -1.0}, "tool.thickness"), ({"radius": 10.0}, "tool.radius"),
    ({"width": "0.1"}, "tool.width"), ({"colour": "red"}, "tool"), ("blade", "tool")])
def test_a_bad_tool_is_refused_naming_the_field(tool, field):
    with pytest.raises(SceneError) as err:
        Scene.from_dict({"tool": tool})
    assert err.value.field == field


def test_the_scene_fills_in_the_tool():
    scene = Scene.from_dict({"tool": {"shape": "disc"}})
    assert scene.tool.shape == "disc" and scene.tool.radius == Scene.from_dict().tool.radius
    lo, hi = TOOL_RANGES["width"]
    assert Scene.from_dict({"tool": {"width": hi}}).tool.width == hi
    assert Scene.from_dict({"tool": {"width": lo}}).tool.width == lo


def test_reset_and_new_heights_keep_the_pose_and_lower_the_tool_in_again():
    sim = pan()
    sim.set_tool_pose(0.0, 0.0)
    sim.step()
    sim.set_heights(np.where(sim.container.mask, 0.01, 0.0))
    assert sim.tool_pose == ToolPose(0.0, 0.0, 0.0, 0.0)
    res = sim.step()
    assert res.pushed_volume > 0.0                             # what lay under it is pushed out
    assert np.all(sim.heights[sim.tool_cells] == 0.0)
    sim.reset()
    assert sim.tool_pose == ToolPose(0.0, 0.0, 0.0, 0.0)
    rebuilt = sim.rebuilt(sim.scene)
    assert rebuilt.tool_pose == sim.tool_pose


def test_lifting_the_tool_frees_its_cells():
    sim = pan()
    band(sim, depth=0.01)
    drag(sim, -0.12, 0.06, 20)
    assert sim.tool_cells.any()
    sim.lift_tool()
    assert sim.tool_pose is None
    sim.step()
    assert not sim.tool_cells.any()
    settle(sim)
    assert sim.heights[sim.container.grid_xy()[0] < 0.06].sum() > 0.0   # flowed back


# -- (4) invariants under random paths, tilts and shapes -----------------------------------

poses = st.one_of(
    st.none(),
    st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.01, 0.03),
              st.floats(-360.0, 360.0)))
paths = st.lists(st.tuples(poses, st.floats(-50, 50), st.floats(-50, 50), st.integers(1, 12)),
                 min_size=2, max_size=10)
tools = st.one_of(
    st.fixed_dictionaries({"shape": st.just("blade"), "width": st.floats(0.002, 0.3),
                           "thickness": st.floats(0.0005, 0.03)}),
    st.fixed_dictionaries({"shape": st.just("disc"), "radius": st.floats(0.002, 0.1)}))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=paths, tool=tools, model=st.sampled_from(["ts", "local"]),
       preset=st.sampled_from(["pile", "flat", "column"]), fine=st.booleans())
def test_volume_is_conserved_along_random_tool_paths(path, tool, model, preset, fine):
    sim = Simulator({"collapse_model": model, "tool": tool, "resolution": 0.01 if fine else 0.02,
                     "initial": {"preset": preset, "volume": 4e-4}})
    v0 = sim.initial_volume
    for pose, roll, pitch, frames in path:
        if pose is None:
            sim.lift_tool()
        else:
            sim.set_tool_pose(*pose)
        g = gravity_from_quaternion(*quaternion_from_tilt(roll, pitch))
        for _ in range(frames):
            res = sim.step(gravity=g)
            check_state(sim)
            assert res.spilled_volume >= 0.0 and res.pushed_volume >= 0.0
            if sim.tool_pose is not None:
                z = max(sim.tool_pose.z, 0.0)
                assert np.all(sim.heights[sim.tool_cells] <= z * (1 + 1e-12) + 1e-15)
    assert conserved(sim, v0) < 1e-9
