"""The explicit state (gib_ros.core.state) and the frame over it (gib_ros.core.step)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gib_ros.core import COLLAPSE_MODELS, Scene, SimState, Simulator, quaternion_from_tilt, step
from gib_ros.core.collapse import CollapseOutput, NoState, Option

tilts = st.lists(st.tuples(st.floats(-40, 40), st.floats(-40, 40)), min_size=1, max_size=40)


def run(scene, state, poses, dt=1 / 60):
    return [step(scene, state, orientation=quaternion_from_tilt(r, p), dt=dt) for r, p in poses]


@settings(max_examples=15, deadline=None)
@given(model=st.sampled_from(sorted(COLLAPSE_MODELS)), before=tilts, after=tilts)
def test_a_copied_state_stepped_with_the_same_poses_stays_bit_identical(model, before, after):
    scene = Scene.from_dict({"collapse_model": model, "resolution": 0.02})
    a = SimState.initial(scene)
    run(scene, a, before)
    b = a.copy()
    ra, rb = run(scene, a, after), run(scene, b, after)
    assert np.array_equal(a.h, b.h) and a.h is not b.h
    for name in ("spilled", "slide_speed", "time", "frame", "settled", "initial_volume"):
        assert getattr(a, name) == getattr(b, name), name
    assert [r.events for r in ra] == [r.events for r in rb]


def test_stepping_a_copy_leaves_the_original_as_it_was():
    scene = Scene.from_dict({"initial": {"preset": "spike", "volume": 3e-4}})
    a = SimState.initial(scene)
    run(scene, a, [(0.0, 0.0)])                   # a collapse is now in progress
    assert a.collapse.busy
    snap_h, snap_busy = a.h.copy(), len(a.collapse.active)
    b = a.copy()
    run(scene, b, [(0.0, 30.0)] * 20)
    assert np.array_equal(a.h, snap_h) and len(a.collapse.active) == snap_busy
    assert a.frame == 1 and b.frame == 21


def test_snapshot_and_restore_through_the_facade():
    sim = Simulator({"initial": {"preset": "spike", "volume": 3e-4}})
    sim.step()
    snap = sim.snapshot()
    first = [sim.step(orientation=quaternion_from_tilt(0, 20)).volume for _ in range(30)]
    h_first = np.array(sim.heights)
    sim.restore(snap)
    assert sim.frame == 1
    again = [sim.step(orientation=quaternion_from_tilt(0, 20)).volume for _ in range(30)]
    assert again == first and np.array_equal(sim.heights, h_first)
    with pytest.raises(ValueError, match="^state: "):
        sim.restore(SimState.initial(Scene.from_dict({"resolution": 0.02})))


def test_two_states_on_one_scene_are_independent():
    scene = Scene.from_dict({})
    level, tilted = SimState.initial(scene), SimState.initial(scene)
    run(scene, level, [(0, 0)] * 30)
    run(scene, tilted, [(0, 30)] * 30)
    alone = SimState.initial(scene)
    run(scene, alone, [(0, 0)] * 30)
    assert np.array_equal(level.h, alone.h) and not np.array_equal(level.h, tilted.h)


def test_rebuilt_keeps_heights_on_the_same_grid_and_not_on_another():
    sim = Simulator({"initial": {"preset": "spike", "volume": 3e-4}})
    for _ in range(30):
        sim.step(orientation=quaternion_from_tilt(0, 25))
    moved = np.array(sim.heights)
    same = sim.rebuilt({"initial": {"preset": "spike", "volume": 3e-4}, "material": "sand"})
    assert np.array_equal(same.heights, moved) and same.initial_volume == pytest.approx(sim.volume)
    assert same.spilled == 0.0 and np.allclose(same.gravity, sim.gravity)
    other_initial = sim.rebuilt({"initial": {"preset": "flat", "volume": 3e-4}})
    assert np.array_equal(other_initial.heights, other_initial.scene.initial)
    finer = sim.rebuilt({"resolution": 0.01, "initial": {"preset": "spike", "volume": 3e-4}})
    assert np.array_equal(finer.heights, finer.scene.initial)


class _Flatten:
    """A toy third model (the note shows it): sets every cell to the mean, in one frame."""

    name = "flatten"
    OPTIONS = (Option("fraction", 1.0, "Share of the way to the mean per frame.", lo=0.0, hi=1.0),)
    progress_option = "fraction"

    def __init__(self, container, material=None, options=None):
        self.fraction = float((options or {}).get("fraction", 1.0))
        self.cell_area = container.cell_area

    @staticmethod
    def new_state():
        return NoState()

    def step(self, h, frame, state):
        delta = self.fraction * (h.mean() - h)
        h += delta
        return CollapseOutput(moved=float(np.maximum(delta, 0).sum()) * self.cell_area)


def test_a_third_model_is_one_class_and_one_registry_line(monkeypatch):
    monkeypatch.setitem(COLLAPSE_MODELS, "flatten", _Flatten)
    sim = Simulator({"collapse_model": "flatten", "collapse_options": {"fraction": 0.5}})
    v0 = sim.volume
    for _ in range(40):
        sim.step()
    h = sim.container.cells.gather(np.array(sim.heights))
    assert np.ptp(h) < 1e-9 and sim.volume == pytest.approx(v0, rel=1e-12)
    with pytest.raises(Exception, match=r"^collapse_options.fraction: "):
        Scene.from_dict({"collapse_model": "flatten", "collapse_options": {"fraction": 2.0}})


@pytest.mark.parametrize("model", sorted(COLLAPSE_MODELS))
def test_options_are_validated_and_named(model):
    cls = COLLAPSE_MODELS[model]
    scene = Scene.from_dict({"collapse_model": model})
    assert set(scene.collapse_options) == {o.name for o in cls.OPTIONS}
    with pytest.raises(Exception, match=r"^collapse_options: unknown option"):
        Scene.from_dict({"collapse_model": model, "collapse_options": {"nope": 1}})
    knob = cls.progress_option
    for bad in (0, -1, 1.5, "3", True, float("nan")):
        with pytest.raises(Exception, match=rf"^collapse_options.{knob}: "):
            Scene.from_dict({"collapse_model": model, "collapse_options": {knob: bad}})


@pytest.mark.parametrize("a, b, same", [
    ({"preset": "spike", "volume": 3e-4}, {"preset": "spike", "volume": 3e-4}, True),
    ({"preset": "spike", "volume": 3e-4}, {"preset": "spike", "volume": 2e-4}, False),
    ({"preset": "spike"}, {"preset": "spike", "volume": 3e-4}, False),
    (np.ones((2, 3)), np.ones((2, 3)), True),
    (np.ones((2, 3)), np.ones((3, 2)), False),
    (np.ones((2, 3)), np.zeros((2, 3)), False),
    (np.ones(3), [1.0, 1.0, 1.0], False),
    ([1.0, 1.0, 1.0], np.ones(3), False),
    ({"heights": np.ones(3)}, {"heights": np.ones(3)}, True),
    ({"heights": np.ones(3)}, {"heights": [1.0, 1.0, 1.0]}, False),
    ([[0.0, 1.0], [2.0, 3.0]], [[0.0, 1.0], [2.0, 3.0]], True),
    ([[0.0, 1.0], [2.0, 3.0]], [[0.0, 1.0], [2.0, 4.0]], False),
    ([0.0, 1.0], [0.0, 1.0, 2.0], False),
    ([0.0, 1.0, 2.0], [0.0, 1.0], False),
    ("pile.npy", "pile.npy", True), ("pile.npy", "other.npy", False),
    (1, 1.0, False), (None, None, True), (None, {"preset": "none"}, False)])
def test_same_source_says_whether_two_initial_specs_name_the_same_heights(a, b, same):
    """What carry_state keeps the heights on (arrays compared by value, types must match)."""
    from gib_ros.core.state import same_source
    assert same_source(a, b) is same
    assert same_source(b, a) is same
