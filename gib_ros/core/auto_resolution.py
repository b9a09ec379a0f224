"""``resolution: auto``: the coarsest grid whose settled shape is accurate enough (issue 4).

For a scene whose ``resolution`` is ``"auto"``, try grids from coarse to fine (by vertex
count inside the container: 100, 200, and the paper's Table I sizes 317, 529, 901, 1343,
then 2000) and keep the first whose settled-shape error against the reference
(:func:`gib_ros.core.metrics.error_against_reference`: the L1 height difference times cell
area over the volume, the metric of the speed-against-accuracy chart) is at most
``auto_error_target`` (default 0.05, i.e. 5 % of the volume in the wrong place). The test
is the scene's own initial heights settling in the level container. If none passes, the
finest is used. Results are cached per scene description.
"""
from __future__ import annotations

import json
import math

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
    from .metrics import error_against_reference
    from .scene import Scene, build_container

    key = json.dumps({k: v for k, v in spec.items() if k != "resolution"}, sort_keys=True, default=str) \
        + f"|{target}"
    if key in _CACHE:
        return _CACHE[key]
    probe = build_container(spec["container"], spec["wall_height"], 1.0e3)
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
