"""``resolution: auto``: the coarsest grid whose settled shape is accurate enough.

A step before :meth:`gib_ros.core.scene.Scene.from_dict`: :func:`resolve` turns a scene dict
whose ``resolution`` is ``"auto"`` into one with a number (the ROS node calls it when its
parameter ``resolution_auto`` is set). It tries grids from coarse to fine (by vertex
count inside the container: 100, 200, and the paper's Table I sizes 317, 529, 901, 1343,
then 2000) and keep the first whose settled-shape error against the reference
(:func:`gib_ros.eval.metrics.error_against_reference`: the L1 height difference times cell
area over the volume, the metric of the speed-against-accuracy chart) is at most
``target`` (default 0.05, i.e. 5 % of the volume in the wrong place). The test
is the scene's own initial heights settling in the level container. If none passes, the
finest is used. Results are cached per scene description.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ..core.errors import SceneError
from ..core.scene import Scene, build_container
from .metrics import error_against_reference

VERTEX_STEPS = (100, 200, 317, 529, 901, 1343, 2000)
DEFAULT_ERROR_TARGET = 0.05

_CACHE: dict = {}


def _polygon_area(vertices) -> float:
    x = [float(v[0]) for v in vertices]
    y = [float(v[1]) for v in vertices]
    n = len(x)
    return abs(sum(x[i] * y[(i + 1) % n] - x[(i + 1) % n] * y[i] for i in range(n))) / 2.0


def pick_resolution(spec: dict, target: float = DEFAULT_ERROR_TARGET) -> dict:
    """{"resolution", "vertices", "error", "tried": [{"resolution", "vertices", "error"}]}
    for a scene dict (every field but ``resolution`` as Scene.from_dict takes it)."""
    key = json.dumps({k: v for k, v in spec.items() if k != "resolution"},
                     sort_keys=True, default=str) + f"|{target}"
    if key in _CACHE:
        return _CACHE[key]
    probe = build_container(spec.get("container", {}), spec.get("wall_height", 0.05), 1.0e3)
    area = _polygon_area(probe.vertices)
    tried = []
    choice = None
    for n in VERTEX_STEPS:
        dx = math.sqrt(area / n)
        scene = Scene.from_dict({**spec, "resolution": dx})
        error = float(error_against_reference(scene))
        tried.append({"resolution": dx, "vertices": scene.container.n_cells, "error": error})
        if error <= target:
            choice = tried[-1]
            break
    if choice is None:
        choice = tried[-1]
    result = {**choice, "target": target, "tried": tried}
    _CACHE[key] = result
    return result


def resolve(spec: dict, target: float = DEFAULT_ERROR_TARGET) -> dict:
    """``spec`` with ``resolution: "auto"`` replaced by :func:`pick_resolution`'s cell size
    (m); any other spec is returned unchanged. SceneError when the initial heights are an
    array or a file: those belong to one grid."""
    if spec.get("resolution") != "auto":
        return spec
    initial = spec.get("initial")
    if (isinstance(initial, (str, np.ndarray))
            or (isinstance(initial, dict) and "heights" in initial)):
        raise SceneError("resolution", "'auto' needs a preset initial scene: a heights array "
                                       "belongs to one grid")
    return {**spec, "resolution": pick_resolution(spec, target)["resolution"]}
