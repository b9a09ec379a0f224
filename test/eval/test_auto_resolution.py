"""``resolution: auto`` (gib_ros.eval.auto_resolution): a step before Scene.from_dict."""
import numpy as np
import pytest

from gib_ros.core import Scene, SceneError
from gib_ros.eval import auto_resolution
from gib_ros.eval.metrics import error_against_reference


def test_auto_resolution_picks_the_coarsest_grid_under_the_error_target():
    spec = auto_resolution.resolve({"resolution": "auto"})
    dx = spec["resolution"]
    assert isinstance(dx, float) and dx > 0
    # judged afresh (not through the cache): the chosen grid meets the target ...
    assert error_against_reference(Scene.from_dict({"resolution": dx})) <= 0.05
    # ... and the next coarser grid of the ladder does not
    area = np.pi * 0.13 ** 2 * (64 / (2 * np.pi)) * np.sin(2 * np.pi / 64)   # the 64-gon
    steps = [np.sqrt(area / n) for n in auto_resolution.VERTEX_STEPS]
    k = int(np.argmin([abs(s - dx) for s in steps]))
    assert k > 0 and abs(steps[k] - dx) < 1e-12
    assert error_against_reference(Scene.from_dict({"resolution": steps[k - 1]})) > 0.05


def test_auto_is_refused_by_the_scene_and_for_a_heights_array():
    with pytest.raises(SceneError, match=r"^resolution: 'auto' is resolved before"):
        Scene.from_dict({"resolution": "auto"})
    with pytest.raises(SceneError, match=r"^resolution: 'auto' needs a preset"):
        auto_resolution.resolve({"resolution": "auto", "initial": {"heights": np.zeros((3, 3))}})
    assert auto_resolution.resolve({"resolution": 0.01}) == {"resolution": 0.01}
