"""§II.A container, materials, scenes: validation names the bad field, the outside stays empty."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gib_ros.core import Container, Scene, SceneError, Simulator, load_material_presets, material_from
from gib_ros.core.container import MAX_GRID_CELLS, points_in_convex_polygon, regular_polygon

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
        assert m.collapse_steps >= 1 and 0 < m.angle_of_repose_deg < 90
    assert material_from(None).name == "fried_rice"
    slow = material_from({"preset": "sand", "viscosity": 10.0})
    assert slow.collapse_steps > presets["sand"].collapse_steps


def test_default_skillet_is_about_the_papers_317_vertices():
    c = Scene.from_dict({}).container
    assert abs(c.n_cells - 317) <= 5
    assert c.origin == (float(c.x[0]), float(c.y[0]))
    assert c.x[0] < c.x[-1] and c.y[0] < c.y[-1]            # row 0 at the smallest y


convex = st.builds(
    lambda n, rx, ry, rot: [[rx * math.cos(rot + 2 * math.pi * k / n), ry * math.sin(rot + 2 * math.pi * k / n)]
                            for k in range(n)],
    st.integers(3, 12), st.floats(0.05, 0.2), st.floats(0.05, 0.2), st.floats(0, math.pi))


@settings(max_examples=40, deadline=None)
@given(convex, st.sampled_from(["pile", "column", "flat", "spike"]))
def test_presets_put_nothing_outside_and_hold_their_volume(vertices, preset):
    try:
        scene = Scene.from_dict({"container": {"shape": "polygon", "vertices": vertices},
                                 "resolution": 0.008, "initial": {"preset": preset, "volume": 2e-4}})
    except SceneError as err:                  # a column may miss every cell of a thin polygon
        assert err.field == "initial"
        return
    c = scene.container
    assert np.all(scene.initial[~c.mask] == 0.0)
    assert c.volume(scene.initial) == pytest.approx(2e-4, rel=1e-9)
    X, Y = c.grid_xy()
    assert np.array_equal(c.mask, points_in_convex_polygon(c.vertices, X, Y))


def test_circle_mask_is_symmetric():
    c = Container.build(regular_polygon(0.13, 64), 0.04, 0.0065)
    assert np.array_equal(c.mask, c.mask[::-1]) and np.array_equal(c.mask, c.mask.T)


def test_flat_vertex_list_from_ros_parameters():
    flat = [v for xy in SQUARE for v in xy]
    a = Scene.from_dict({"container": {"shape": "polygon", "vertices": flat}, "resolution": 0.01})
    b = Scene.from_dict({"container": {"shape": "polygon", "vertices": SQUARE}, "resolution": 0.01})
    assert a.container.n_cells == b.container.n_cells == 400


def test_set_heights_refuses_bad_arrays_and_keeps_the_state():
    sim = Simulator()
    before = sim.heights.copy()
    for bad in (np.full(sim.container.shape, np.nan), -np.ones(sim.container.shape), np.zeros((2, 2))):
        with pytest.raises(SceneError):
            sim.set_heights(bad)
        assert np.array_equal(sim.heights, before)
    with pytest.raises(ValueError):
        sim.heights[0, 0] = 1.0                 # the view is read-only


def test_auto_resolution_picks_the_coarsest_grid_under_the_error_target():
    from gib_ros.core.auto_resolution import pick_resolution
    from gib_ros.core.scene import DEFAULTS
    scene = Scene.from_dict({"resolution": "auto"})
    choice = pick_resolution({k: v for k, v in DEFAULTS.items() if k not in ("resolution", "auto_error_target")})
    assert scene.container.resolution == pytest.approx(choice["resolution"])
    assert choice["error"] <= 0.05
    coarser = [t for t in choice["tried"] if t["vertices"] < choice["vertices"]]
    assert all(t["error"] > 0.05 for t in coarser)
    with pytest.raises(SceneError, match=r"^resolution: 'auto' needs a preset"):
        Scene.from_dict({"resolution": "auto", "initial": {"heights": np.zeros((3, 3))}})
