"""§II.A container, materials, scenes: validation names the bad field, the outside stays empty."""
import math
import time

import numpy as np
import pytest

from gib_ros.core.ts_collapse import steps_for
from hypothesis import given, settings, strategies as st

from gib_ros.core import (Container, Scene, SceneError, Simulator, load_material_presets,
                          material_from)
from gib_ros.core.container import MAX_GRID_CELLS, regular_polygon
from gib_ros.core.gravity import gravity_from_quaternion, unit_gravity
from gib_ros.core.material import MAX_VISCOSITY, Material
from gib_ros.core.scene import DEFAULTS, INITIAL_VOLUME, MIN_CELLS_ACROSS
from gib_ros.core.validate import (finite_number, gravity_vector, orientation_quaternion,
                                   time_step, vector2)

SQUARE = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]


def test_bad_polygons_are_refused_by_name():
    with pytest.raises(SceneError, match=r"container\.vertices.*not convex"):
        Container.build([[0, 0], [0.2, 0], [0.05, 0.05], [0.2, 0.2], [0, 0.2]], 0.04, 0.01)
    with pytest.raises(SceneError, match=r"container\.vertices.*at least 3"):
        Container.build([[0, 0], [1, 0]], 0.04, 0.01)
    with pytest.raises(SceneError, match=r"container\.vertices.*NaN"):
        Container.build([[0, 0], [1, 0], [float("nan"), 1]], 0.04, 0.01)
    with pytest.raises(SceneError, match=r"container\.vertices.*degenerate"):
        Container.build([[0, 0], [1, 0], [2, 0]], 0.04, 0.01)
    with pytest.raises(SceneError, match=r"container\.vertices.*repeated"):
        Container.build([[0, 0], [0, 0], [1, 0], [0, 1]], 0.04, 0.01)


@pytest.mark.parametrize("value", [-0.01, 0.0, float("nan"), float("inf"), "abc"])
def test_bad_resolution_is_refused_by_name(value):
    with pytest.raises(SceneError, match=r"^resolution: "):
        Scene.from_dict({"resolution": value})


def test_bad_wall_height_is_refused_by_name():
    with pytest.raises(SceneError, match=r"^wall_height: "):
        Scene.from_dict({"wall_height": -1})


def test_a_grid_too_large_is_refused_with_its_cell_count():
    with pytest.raises(SceneError) as err:
        Scene.from_dict({"resolution": 1e-5})
    assert "cells" in str(err.value) and str(MAX_GRID_CELLS) in str(err.value)
    assert any(ch.isdigit() for ch in str(err.value).split("=")[1])


def test_nan_or_negative_initial_heights_are_refused_by_name():
    scene = Scene.from_dict({})
    bad = np.array(scene.initial)
    bad[10, 10] = np.nan
    with pytest.raises(SceneError, match=r"^initial\.heights: .*NaN"):
        Scene.from_dict({"initial": {"heights": bad}})
    bad[10, 10] = -0.01
    with pytest.raises(SceneError, match=r"^initial\.heights: .*negative"):
        Scene.from_dict({"initial": {"heights": bad}})
    with pytest.raises(SceneError, match=r"^initial\.heights: .*shape"):
        Scene.from_dict({"initial": {"heights": np.zeros((3, 3))}})
    outside = np.zeros(scene.container.shape)
    outside[0, 0] = 0.01                          # a corner of the box, outside the circle
    assert not scene.container.mask[0, 0]
    with pytest.raises(SceneError, match=r"outside the container"):
        Scene.from_dict({"initial": {"heights": outside}})


def test_unknown_fields_and_models_are_refused():
    with pytest.raises(SceneError, match=r"^scene: unknown"):
        Scene.from_dict({"resolutoin": 0.01})
    with pytest.raises(SceneError, match=r"^collapse_model: "):
        Scene.from_dict({"collapse_model": "magic"})
    with pytest.raises(SceneError, match=r"^material: unknown preset"):
        Scene.from_dict({"material": "lava"})
    with pytest.raises(SceneError, match=r"^material\.angle_of_repose_deg: "):
        Scene.from_dict({"material": {"preset": "sand", "angle_of_repose_deg": 95}})
    with pytest.raises(SceneError, match=r"^initial\.preset: "):
        Scene.from_dict({"initial": {"preset": "volcano"}})


def test_npy_initial_heights(tmp_path):
    scene = Scene.from_dict({})
    path = tmp_path / "h.npy"
    np.save(path, scene.initial * 0.5)
    loaded = Scene.from_dict({"initial": str(path)})
    assert np.allclose(loaded.initial, scene.initial * 0.5)
    with pytest.raises(SceneError, match=r"^initial_heights: cannot read"):
        Scene.from_dict({"initial": str(tmp_path / "missing.npy")})


def test_presets_carry_a_source_for_every_value():
    presets = load_material_presets()
    assert {"fried_rice", "dry_rice", "sand", "sugar"} <= set(presets)
    for name, m in presets.items():
        for key in ("angle_of_repose_deg", "friction_angle_deg", "bulk_density", "viscosity"):
            assert m.sources.get(key), f"{name}.{key} has no source"
        assert steps_for(m) >= 1 and 0 < m.angle_of_repose_deg < 90
    assert material_from(None).name == "fried_rice"
    slow = material_from({"preset": "sand", "viscosity": 10.0})
    assert steps_for(slow) > steps_for(presets["sand"])
    scene = Scene.from_dict({"material": {"preset": "sand", "viscosity": 10.0}})
    assert scene.collapse_options["steps"] == steps_for(slow) == 40


def test_default_skillet_is_about_the_papers_317_vertices():
    c = Scene.from_dict({}).container
    assert abs(c.n_cells - 317) <= 5
    assert c.origin == (float(c.x[0]), float(c.y[0]))
    assert c.x[0] < c.x[-1] and c.y[0] < c.y[-1]            # row 0 at the smallest y


convex = st.builds(
    lambda n, rx, ry, rot: [[rx * math.cos(rot + 2 * math.pi * k / n),
                             ry * math.sin(rot + 2 * math.pi * k / n)]
                            for k in range(n)],
    st.integers(3, 12), st.floats(0.05, 0.2), st.floats(0.05, 0.2), st.floats(0, math.pi))


@settings(max_examples=40, deadline=None)
@given(convex, st.sampled_from(["pile", "column", "flat", "spike"]))
def test_presets_put_nothing_outside_and_hold_their_volume(vertices, preset):
    try:
        scene = Scene.from_dict({"container": {"shape": "polygon", "vertices": vertices},
                                 "resolution": 0.008,
                                 "initial": {"preset": preset, "volume": 2e-4}})
    except SceneError as err:                  # a column may miss every cell of a thin polygon
        assert err.field == "initial"
        return
    c = scene.container
    assert np.all(scene.initial[~c.mask] == 0.0)
    assert c.volume(scene.initial) == pytest.approx(2e-4, rel=1e-9)
    # an independent oracle (matplotlib's ray casting) away from the edges, where a
    # centre on the boundary may go either way
    from matplotlib.path import Path
    X, Y = c.grid_xy()
    points = np.column_stack([X.ravel(), Y.ravel()])
    path = Path(np.asarray(c.vertices))
    a = path.contains_points(points, radius=1e-7).reshape(X.shape)
    b = path.contains_points(points, radius=-1e-7).reshape(X.shape)
    clear = a == b
    # (most centres are clear of the edges; a polygon whose edges run along rows of cell
    # centres, a square turned 45 deg on the grid's diagonals, leaves a tenth of its box
    # on them)
    assert np.array_equal(c.mask[clear], a[clear]) and clear.mean() >= 0.8


def test_circle_mask_is_symmetric():
    c = Container.build(regular_polygon(0.13, 64), 0.04, 0.0065)
    assert np.array_equal(c.mask, c.mask[::-1]) and np.array_equal(c.mask, c.mask.T)


def test_flat_vertex_list_from_ros_parameters():
    flat = [v for xy in SQUARE for v in xy]
    a = Scene.from_dict({"container": {"shape": "polygon", "vertices": flat}, "resolution": 0.01})
    b = Scene.from_dict({"container": {"shape": "polygon", "vertices": SQUARE},
                         "resolution": 0.01})
    assert a.container.n_cells == b.container.n_cells == 400


def test_set_heights_refuses_bad_arrays_and_keeps_the_state():
    sim = Simulator()
    before = sim.heights.copy()
    for bad in (np.full(sim.container.shape, np.nan), -np.ones(sim.container.shape),
                np.zeros((2, 2))):
        with pytest.raises(SceneError):
            sim.set_heights(bad)
        assert np.array_equal(sim.heights, before)
    with pytest.raises(ValueError):
        sim.heights[0, 0] = 1.0                 # the view is read-only


# -- issue 7: every input checked, in one place ------------------------------------------
NAN, INF = float("nan"), float("inf")


def refused(data, field, match=None):
    """Scene.from_dict(data) raises SceneError naming ``field`` at once and leaves data alone."""
    before = repr(data)
    start = time.perf_counter()
    with pytest.raises(SceneError) as err:
        Scene.from_dict(data)
    assert time.perf_counter() - start < 2.0          # a hang guard, not a speed target
    assert err.value.field == field, str(err.value)
    assert str(err.value).startswith(field + ": ")
    if match:
        assert any(m in str(err.value) for m in match.split("|")), str(err.value)
    assert repr(data) == before
    return str(err.value)


@pytest.mark.parametrize("data, field, match", [
    ({"initial": {"preset": "flat", "volume": 1e308}}, "initial.volume", "float range"),
    ({"initial": {"preset": "pile", "volume": 1e308}}, "initial.volume", "float range"),
    ({"initial": {"preset": "pile", "centre": [NAN, 0]}}, "initial.centre", "finite"),
    ({"initial": {"preset": "column", "centre": [0, INF]}}, "initial.centre", "finite"),
    ({"initial": {"centre": "ab"}}, "initial.centre", "pair"),
    ({"initial": {"centre": 5}}, "initial.centre", "pair"),
    ({"initial": {"volume": "3e-4"}}, "initial.volume", "string"),
    ({"initial": {"volume": True}}, "initial.volume", "boolean"),
    ({"initial": {"angle_deg": 90}}, "initial.angle_deg", "(0, 90)"),
    ({"initial": {"preset": "column", "radius": -1}}, "initial.radius", "> 0"),
    ({"initial": {"preset": ["pile"]}}, "initial.preset", "one of"),
    ({"initial": {"preset": "flat", "colour": 1}}, "initial", "unknown"),
    ({"initial": {"heights": np.zeros((20, 20)), "volume": 1}}, "initial", "unknown"),
    ({"initial": {"heights": [["a"] * 20] * 20}}, "initial.heights", "numbers"),
    ({"initial": {"heights": np.ones((20, 20), dtype=bool)}}, "initial.heights", "numbers"),
    ({"initial": [1, 2]}, "initial", "mapping"),
    ({"container": {"sides": "many"}}, "container.sides", "[3, 4096]"),
    ({"container": {"sides": 5000}}, "container.sides", "[3, 4096]"),
    ({"container": {"sides": 3.5}}, "container.sides", "whole"),
    ({"container": {"sides": True}}, "container.sides", "boolean"),
    ({"container": {"centre": "ab"}}, "container.centre", "pair"),
    ({"container": {"centre": 5}}, "container.centre", "pair"),
    ({"container": {"centre": [0.1]}}, "container.centre", "pair"),
    ({"container": {"radius": 1e300}}, "container.radius", "too large"),
    ({"container": {"radius": 0.1, "centre": [1e200, 0]}}, "container.centre", "too far"),
    ({"container": {"shape": 3}}, "container.shape", "circle"),
    ({"container": [0.13]}, "container", "mapping"),
    ({"container": {"radius": 0.13, "vertices": SQUARE}}, "container", "unknown"),
    ({"container": {"shape": "polygon", "vertices": [0, 0, 1, 0, 0, True]}},
     "container.vertices", "numbers"),
    ({"container": {"shape": "polygon", "vertices": [["0", 0], [1, 0], [0, 1]]}},
     "container.vertices", "numbers"),
    ({"container": {"shape": "polygon", "vertices": [[0, 0], [1e200, 0], [0, 1e200]]}},
     "container.vertices", "overflow"),
    ({"container": {"shape": "polygon", "vertices": "abc"}}, "container.vertices", "pairs"),
    ({"resolution": 5e-324}, "resolution", "limit"),
    ({"resolution": 1e-6}, "resolution", "limit"),
    ({"resolution": "0.01"}, "resolution", "string"),
    ({"resolution": True}, "resolution", "boolean"),
    ({"resolution": 10 ** 400}, "resolution", "too large for a float"),
    ({"resolution": [0.01]}, "resolution", "finite number"),
    ({"resolution": 0.1}, "resolution", "at least 3 cells across"),
    ({"container": {"radius": 0.001}}, "resolution", "at least 3 cells across"),
    ({"wall_height": "0.05"}, "wall_height", "string"),
    ({"wall_height": NAN}, "wall_height", "finite"),
    ({"collapse_model": ["ts"]}, "collapse_model", "one of"),
    ({"collapse_options": {"surface": None}}, "collapse_options.surface", "one of"),
    ({"collapse_options": [1]}, "collapse_options", "mapping"),
    ({"material": ["sand"]}, "material", "mapping"),
    ({"material": {"preset": 5}}, "material.preset", "preset name"),
    ({"material": {"preset": "sand", "viscosity": 1e308}}, "material.viscosity", "25000]"),
    ({"material": {"preset": "sand", "collapse_steps": 4}}, "material", "unknown"),
    ({"collapse_options": {"steps": NAN}}, "collapse_options.steps", "whole"),
    ({"material": {1: 2}}, "material", "unknown"),
    ({5: 1}, "scene", "unknown"),
])
def test_bad_scene_input_is_refused_by_name_at_once(data, field, match):
    refused(data, field, match)


@pytest.mark.parametrize("data", [[1, 2], "abc", 5])
def test_a_scene_must_be_a_mapping(data):
    refused(data, "scene", "mapping")


def test_the_cell_count_is_checked_before_anything_is_allocated():
    message = refused({"resolution": 1e-6}, "resolution")
    assert "260000 x 260000" in message and str(MAX_GRID_CELLS) in message


def test_three_cells_across_is_the_coarsest_grid():
    ok = Scene.from_dict({"container": {"shape": "polygon", "vertices": SQUARE},
                          "resolution": 0.2 / MIN_CELLS_ACROSS, "initial": {"preset": "flat"}})
    assert ok.container.shape == (MIN_CELLS_ACROSS, MIN_CELLS_ACROSS)
    refused({"container": {"shape": "polygon", "vertices": SQUARE}, "resolution": 0.2 / 2.9},
            "resolution", "at least 3 cells across")


def test_a_preset_without_a_volume_gets_the_default_scenes_volume():
    assert DEFAULTS["initial"]["volume"] == INITIAL_VOLUME
    for preset in ("pile", "column", "flat", "spike"):
        scene = Scene.from_dict({"initial": {"preset": preset}})
        assert scene.container.volume(scene.initial) == pytest.approx(INITIAL_VOLUME, rel=1e-12)
    assert Scene.from_dict({}).container.volume(Scene.from_dict({}).initial) \
        == pytest.approx(INITIAL_VOLUME, rel=1e-12)


def test_building_a_scene_changes_neither_its_input_nor_the_defaults():
    before = repr(DEFAULTS)
    data = {"container": {"radius": 0.1}, "initial": {"preset": "flat", "volume": 1e-4}}
    scene = Scene.from_dict(data)
    assert data == {"container": {"radius": 0.1}, "initial": {"preset": "flat", "volume": 1e-4}}
    Scene.from_dict({}).spec["container"]["radius"] = 5.0      # a copy, not DEFAULTS itself
    scene.spec["material"] = "sand"
    assert repr(DEFAULTS) == before


def test_number_validator_refuses_bools_strings_and_overflow_and_says_the_range():
    assert finite_number("f", 3) == 3.0 and finite_number("f", np.float32(0.5)) == 0.5
    assert finite_number("f", np.int64(7), lo=3, hi=10, integer=True) == 7
    assert finite_number("f", 64.0, integer=True) == 64
    for bad in (True, np.bool_(False), "1", None, [1.0], NAN, INF, -INF, 10 ** 400):
        with pytest.raises(SceneError, match=r"^f: must be "):
            finite_number("f", bad)
    with pytest.raises(SceneError, match=r"in \(0, 90\)"):
        finite_number("f", 90, lo=0, hi=90, lo_open=True, hi_open=True)
    with pytest.raises(SceneError, match=r"in \[0, 90\]"):
        finite_number("f", -1, lo=0, hi=90)
    assert vector2("c", (1, 2.5)) == (1.0, 2.5) and vector2("c", np.array([0.0, 1.0])) == (0, 1)
    for bad in ("ab", 5, [0.1], [0.1, "x"], [True, 0.0], [NAN, 0.0], [0, 1, 2], {"x": 1}):
        with pytest.raises(SceneError, match=r"^c: must be a pair"):
            vector2("c", bad)


@pytest.mark.parametrize("field, value", [
    ("angle_of_repose_deg", True), ("angle_of_repose_deg", "40"), ("friction_angle_deg", False),
    ("bulk_density", "550"), ("viscosity", True), ("viscosity", "3"), ("name", 5),
    ("sources", "paper")])
def test_material_refuses_booleans_and_strings(field, value):
    with pytest.raises(SceneError) as err:
        Material(**{field: value})
    assert err.value.field == f"material.{field}"
    with pytest.raises(SceneError) as err:
        material_from({"preset": "sand", field: value})
    assert err.value.field == f"material.{field}"


def test_step_inputs_raise_value_error_not_type_error():
    for bad in (5.0, None, "abc", (0, 0), (0, 0, 0, 1), [0, NAN, -1], [True, 0, -1],
                np.array([0, 0, -1], dtype=bool), {0: 0, 1: 0, 2: -1}, (0, 0, 0), (0, 0, 1e-12)):
        with pytest.raises(ValueError) as err:
            gravity_vector(bad)
        assert type(err.value) is ValueError and "gravity" in str(err.value)
        with pytest.raises(ValueError):
            unit_gravity(bad)
    assert gravity_vector(np.array([0, 0, -2])) == (0.0, 0.0, -2.0)
    assert unit_gravity((0, 3e300, -4e300)) == pytest.approx([0.0, 0.6, -0.8])
    for bad in (5.0, (0, 0, 1), (0, 0, 0, 0), ("a", 0, 0, 1), (NAN, 0, 0, 1), (0, 0, 0, True)):
        with pytest.raises(ValueError) as err:
            orientation_quaternion(bad)
        assert type(err.value) is ValueError and "orientation" in str(err.value)
        with pytest.raises(ValueError):
            gravity_from_quaternion(*(bad if isinstance(bad, tuple) else (bad,)))
    assert gravity_from_quaternion((0, 0, 0, 2)) == pytest.approx([0, 0, -1])
    for bad in (0, -1, NAN, INF, True, "0.1", None, [0.1]):
        with pytest.raises(ValueError) as err:
            time_step(bad)
        assert type(err.value) is ValueError and "dt" in str(err.value)
    assert time_step(np.float32(0.5)) == 0.5


def test_simulator_step_refuses_a_scalar_gravity_or_a_short_quaternion():
    sim = Simulator()
    before = sim.heights.copy()
    with pytest.raises(ValueError):
        sim.step(gravity=5.0)
    with pytest.raises(ValueError):
        sim.step(orientation=(0, 0, 1))
    assert np.array_equal(sim.heights, before) and sim.frame == 0


def test_a_missing_config_file_names_where_it_looked(monkeypatch, tmp_path):
    from gib_ros.core import config_files
    monkeypatch.setattr(config_files, "config_dirs", lambda: [])
    with pytest.raises(FileNotFoundError, match=r"\(no config directory found\)"):
        config_files.config_path("nope.yaml")
    monkeypatch.setattr(config_files, "config_dirs", lambda: [tmp_path])
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        config_files.config_path("nope.yaml")


@pytest.mark.parametrize("field, value, ok", [
    ("angle_of_repose_deg", 0.0, False), ("angle_of_repose_deg", 1e-9, True),
    ("angle_of_repose_deg", 90.0, False), ("angle_of_repose_deg", 89.9, True),
    ("friction_angle_deg", 0.0, True), ("friction_angle_deg", 90.0, False),
    ("bulk_density", 0.0, False), ("bulk_density", 1e-6, True),
    ("viscosity", 0.0, False), ("viscosity", MAX_VISCOSITY, True),
    ("viscosity", MAX_VISCOSITY * (1 + 1e-9), False)])
def test_material_ranges_are_open_or_closed_as_documented(field, value, ok):
    """Material's docstring: repose (0, 90), friction [0, 90), density > 0, viscosity
    (0, MAX_VISCOSITY]; a refusal names the field and shows the value."""
    if ok:
        assert getattr(Material(**{field: value}), field) == value
        return
    with pytest.raises(SceneError) as err:
        Material(**{field: value})
    assert err.value.field == f"material.{field}" and str(value) in err.value.reason


def test_a_material_name_must_be_a_string_and_the_message_shows_it():
    with pytest.raises(SceneError, match=r"^material\.name: must be a string, got 5$"):
        Material(name=5)


def test_a_scene_and_a_material_rebuild_from_their_dicts():
    scene = Scene.from_dict({"resolution": 0.02, "collapse_model": "local",
                             "initial": {"preset": "spike", "volume": 2e-4}})
    d = scene.to_dict()
    assert d["resolution"] == 0.02 and d["collapse_model"] == "local"
    again = Scene.from_dict(d)
    assert again.container.shape == scene.container.shape
    assert np.array_equal(again.initial, scene.initial)
    assert again.to_dict() == d and d is not scene.spec
    m = scene.material
    assert Material(**m.to_dict()) == m and m.to_dict()["name"] == m.name


def test_set_heights_names_the_heights_and_takes_nested_lists():
    sim = Simulator({"resolution": 0.02})
    shape = sim.container.shape
    for bad, why in ((np.full(shape, np.nan), "NaN"), (-np.ones(shape), "negative"),
                     (np.zeros((2, 2)), "shape"), ([["a"]], "array of numbers")):
        with pytest.raises(SceneError) as err:
            sim.set_heights(bad)
        assert err.value.field == "heights" and why in err.value.reason
    huge = np.where(sim.container.mask, 1e308, 0.0)
    with pytest.raises(SceneError, match=r"^heights: is too large: the volume"):
        sim.set_heights(huge)
    flat = np.where(sim.container.mask, 0.01, 0.0)
    sim.set_heights(flat.tolist())
    assert sim.volume == pytest.approx(0.01 * sim.container.n_cells * sim.container.cell_area)


def test_no_initial_heights_is_an_empty_container():
    assert not Scene.from_dict({"initial": None}).initial.any()


def test_a_preset_that_covers_no_cell_is_refused_by_name():
    with pytest.raises(SceneError) as err:
        Scene.from_dict({"initial": {"preset": "column", "radius": 1e-5,
                                     "centre": [0.0025, 0.0025]}})
    assert err.value.field == "initial" and "column preset covers no cell" in err.value.reason


def test_the_ratio_tolerance_option_decides_which_piles_collapse():
    """§III.E: an area collapses when R < 1 - ratio_tolerance; a pile at 48 degrees
    (repose 40) has R about 0.87."""
    spec = {"avalanche": False, "initial": {"preset": "pile", "volume": 3e-4, "angle_deg": 48}}
    strict = Simulator({**spec, "collapse_options": {"ratio_tolerance": 0.01}}).step()
    lax = Simulator({**spec, "collapse_options": {"ratio_tolerance": 0.3}}).step()
    assert [e.ratio > 0.7 for e in strict.events] == [True] and lax.events == []


@pytest.mark.parametrize("volume", [0.0, -1e-4])
def test_a_preset_volume_must_be_positive(volume):
    with pytest.raises(SceneError) as err:
        Scene.from_dict({"initial": {"preset": "pile", "volume": volume}})
    assert err.value.field == "initial.volume" and "> 0" in err.value.reason


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_the_avalanche_switch_must_be_a_boolean(value):
    with pytest.raises(SceneError, match=r"^avalanche: must be true or false, got ") as err:
        Scene.from_dict({"avalanche": value})
    assert err.value.field == "avalanche" and repr(value) in str(err.value)


def test_a_too_coarse_grid_says_the_coarsest_resolution_that_works():
    with pytest.raises(SceneError) as err:
        Scene.from_dict({"container": {"shape": "polygon", "vertices": SQUARE},
                         "resolution": 0.1})
    assert err.value.field == "resolution"
    assert err.value.reason.endswith(f"<= {0.2 / MIN_CELLS_ACROSS:.4g} m")


def test_an_unreadable_heights_file_is_named_with_its_path(tmp_path):
    bad = tmp_path / "broken.npy"
    bad.write_bytes(b"not an array")
    with pytest.raises(SceneError) as err:
        Scene.from_dict({"initial": str(bad)})
    assert err.value.field == "initial_heights" and repr(str(bad)) in err.value.reason


def test_material_presets_from_a_given_file(tmp_path):
    path = tmp_path / "materials.yaml"
    path.write_text("grit:\n  angle_of_repose_deg: 35.0\n  friction_angle_deg: 25.0\n")
    presets = load_material_presets(path)
    assert list(presets) == ["grit"] and presets["grit"].angle_of_repose_deg == 35.0
    assert presets["grit"].name == "grit"
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert load_material_presets(empty) == {}


def test_vertices_as_a_flat_numpy_array_are_pairs():
    flat = np.array(SQUARE, dtype=float).reshape(-1)
    a = Scene.from_dict({"container": {"shape": "polygon", "vertices": flat}, "resolution": 0.01})
    assert a.container.n_cells == 400
    assert np.array_equal(a.container.vertices, np.array(SQUARE))


def test_too_many_vertices_are_refused_by_name():
    from gib_ros.core.container import MAX_POLYGON_SIDES, polygon_vertices
    for many in ([0.0] * (2 * MAX_POLYGON_SIDES + 2), [[0.0, 0.0]] * (MAX_POLYGON_SIDES + 1)):
        with pytest.raises(SceneError, match="more than") as err:
            polygon_vertices(many)
        assert err.value.field == "container.vertices"


@pytest.mark.parametrize("vertices, reason", [
    ([[0, 0], [1, 0], [float("nan"), 1]], "contains a NaN or infinite coordinate"),
    ([[0, 0], [1, 0], [2, 0]], "is degenerate: the polygon has no area"),
    ([[0, 0], [0.2, 0], [0.05, 0.05], [0.2, 0.2], [0, 0.2]], "is not convex"),
    ([[math.cos(a), math.sin(a)] for a in np.arange(5) * 4 * math.pi / 5],
     "is not a simple convex polygon (it winds more than once)"),
    (np.zeros((4, 3)), "must be a list of [x, y] pairs, got an array of shape (4, 3)"),
    ([0.0, 0.0, 1.0, 0.0, 1.0], "must be a flat list of an even count of numbers"),
    ([[0, 0], [1, 0], "x"], "must be a list of [x, y] pairs of numbers in metres (or a flat "
                            "list of an even count of numbers); item 2 is 'x'")])
def test_a_bad_polygon_says_what_is_wrong_with_it(vertices, reason):
    with pytest.raises(SceneError) as err:
        Container.build(vertices, 0.04, 0.01)
    assert err.value.field == "container.vertices" and err.value.reason.startswith(reason)


def test_a_convex_polygon_with_a_vertex_on_an_edge_is_accepted():
    c = Container.build([[0, 0], [0.1, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], 0.04, 0.01)
    assert c.n_cells == 400


def test_the_centre_is_the_polygons_centroid_wherever_it_lies():
    """The centre (§II.C's "container centre", the pivot of the tilted bottom) is the area
    centroid, not the origin nor the box centre."""
    tri = Container.build([[0.1, 0.2], [0.4, 0.2], [0.1, 0.5]], 0.04, 0.005)
    assert tri.centre == pytest.approx((0.2, 0.3), abs=1e-12)
    box = Container.build([[0.3, -0.1], [0.5, -0.1], [0.5, 0.0], [0.3, 0.0]], 0.04, 0.01)
    assert box.centre == pytest.approx((0.4, -0.05), abs=1e-12)
    xs, ys = box.cells.x, box.cells.y                    # the grid covers the box, centred
    assert box.n_cells == 200
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == pytest.approx(
        (0.305, 0.495, -0.095, -0.005), abs=1e-12)


def test_a_containers_arrays_are_read_only():
    c = Container.build(SQUARE, 0.04, 0.01)
    for arr in (c.vertices, c.mask, c.x, c.y):
        with pytest.raises(ValueError):
            arr.flat[0] = arr.flat[0]


def test_the_range_a_number_must_lie_in_is_spelled_out():
    for kwargs, text in (({}, "a finite number"), ({"lo": 0.0}, "a finite number >= 0"),
                         ({"lo": 0.0, "lo_open": True}, "a finite number > 0"),
                         ({"hi": 5.0}, "a finite number <= 5"),
                         ({"hi": 5.0, "hi_open": True}, "a finite number < 5"),
                         ({"lo": 0.0, "hi": 90.0}, "a finite number in [0, 90]"),
                         ({"lo": 0.0, "hi": 90.0, "lo_open": True, "hi_open": True},
                          "a finite number in (0, 90)"),
                         ({"lo": 1, "hi": 9, "integer": True}, "a whole number in [1, 9]")):
        with pytest.raises(SceneError, match=r"^f: must be (.*), got ") as err:
            finite_number("f", float("nan"), **kwargs)
        assert err.value.reason == f"must be {text}, got nan"
    assert finite_number("f", 90, lo=0, hi=90) == 90.0 and finite_number("f", 0, lo=0) == 0.0
    for bad, got in (([1], "list [1]"), (10 ** 400, "a number too large for a float")):
        with pytest.raises(SceneError) as err:
            finite_number("f", bad)
        assert err.value.reason == f"must be a finite number, got {got}"


def test_a_bad_gravity_says_what_a_gravity_is():
    sim = Simulator({"resolution": 0.02})
    for bad in ("x", (0.0, 1.0), (0.0, float("nan"), -1.0)):
        with pytest.raises(ValueError, match=r"^gravity must be 3 finite numbers \(x, y, z\)"):
            sim.step(gravity=bad)


def test_the_brim_is_the_wall_height_at_the_rim_and_inf_inside():
    """Container.brim, the one height above which a cell pours over the wall, which the
    slide and the avalanche both read: wall_height on the rim cells, inf on the others,
    read-only."""
    c = Container.build(regular_polygon(0.12, 6), wall_height=0.03, resolution=0.01)
    brim, cells = c.brim, c.cells
    assert brim.shape == (cells.n,) and not brim.flags.writeable
    rim = np.zeros(cells.n, dtype=bool)
    rim[cells.rim] = True
    assert rim.any() and not rim.all()
    assert np.all(brim[rim] == 0.03) and np.all(np.isinf(brim[~rim]))
    assert c.brim is brim                                   # cached: a container is frozen
