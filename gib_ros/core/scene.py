"""A scene description: container, material, resolution, collapse model, initial heights.

``Scene.from_dict`` takes plain data (what a YAML file, a ROS parameter set or a test
writes), fills in the defaults (a round skillet of fried rice) and validates everything,
raising :class:`SceneError` that names the bad field. Lengths in metres, volumes in m^3,
angles in degrees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .collapse import resolve_options
from .collapse_models import COLLAPSE_MODELS, DEFAULT_COLLAPSE_MODEL
from .container import Container, regular_polygon
from .errors import SceneError
from .material import Material, material_from

#: The default scene: a 26 cm skillet with 5 cm walls and a 0.3 l heap of fried rice (about 180 g). At 13 mm
#: cells it has about the paper's 317 vertices (Table I), which the authors found natural.
DEFAULTS = {
    "container": {"shape": "circle", "radius": 0.13, "sides": 64},
    "wall_height": 0.05,
    "resolution": 0.013,
    "material": "fried_rice",
    "collapse_model": DEFAULT_COLLAPSE_MODEL,
    "collapse_options": {},
    "initial": {"preset": "pile", "volume": 3.0e-4},
}

INITIAL_PRESETS = ("pile", "column", "flat", "spike", "none")


def _number(name, value, lo=0.0, lo_open=True):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SceneError(name, f"must be a number, got {value!r}") from None
    if not math.isfinite(v) or (v <= lo if lo_open else v < lo):
        raise SceneError(name, f"must be a finite number {'>' if lo_open else '>='} {lo}, got {value!r}")
    return v


def build_container(spec, wall_height, resolution) -> Container:
    """Container from ``{"shape": "circle", "radius", "sides"}`` or ``{"shape": "polygon", "vertices"}``."""
    if not isinstance(spec, dict):
        raise SceneError("container", f"must be a mapping, got {type(spec).__name__}")
    shape = spec.get("shape", "polygon" if "vertices" in spec else "circle")
    if shape == "circle":
        unknown = set(spec) - {"shape", "radius", "sides", "centre"}
        vertices = regular_polygon(spec.get("radius", 0.13), spec.get("sides", 64), spec.get("centre", (0.0, 0.0)))
    elif shape == "polygon":
        unknown = set(spec) - {"shape", "vertices"}
        if "vertices" not in spec:
            raise SceneError("container.vertices", "is required for a polygon container")
        vertices = spec["vertices"]
        flat = np.asarray(vertices, dtype=object)
        if flat.ndim == 1 and len(flat) % 2 == 0 and all(not isinstance(a, (list, tuple)) for a in flat):
            vertices = np.asarray(vertices, dtype=float).reshape(-1, 2)     # [x0, y0, x1, y1, ...]
    else:
        raise SceneError("container.shape", f"must be 'circle' or 'polygon', got {shape!r}")
    if unknown:
        raise SceneError("container", f"unknown field(s) {sorted(unknown)}")
    return Container.build(vertices, wall_height, resolution)


def initial_heights(container: Container, spec, material: Material) -> np.ndarray:
    """Heights (m) for an ``initial`` spec: a preset dict, an array, or a .npy path.

    Presets (all centred on the container's centre unless ``centre`` is given):
    ``pile``: a cone of ``volume`` m^3 with flanks at ``angle_deg`` (default: 20 degrees
    steeper than the angle of repose, a heap just poured); ``column``: a cylinder of
    ``radius`` m (default 0.03) holding ``volume``; ``flat``: a level layer of ``volume``;
    ``spike``: all of ``volume`` on the cells nearest the centre; ``none``: empty.
    """
    if spec is None:
        spec = {"preset": "none"}
    if isinstance(spec, (str, Path)):
        path = Path(spec)
        try:
            arr = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise SceneError("initial_heights", f"cannot read {str(path)!r} as a .npy array: {exc}") from None
        return validate_heights(container, arr, "initial_heights")
    if isinstance(spec, np.ndarray) or (isinstance(spec, dict) and "heights" in spec):
        arr = spec if isinstance(spec, np.ndarray) else spec["heights"]
        return validate_heights(container, arr, "initial.heights")
    if not isinstance(spec, dict):
        raise SceneError("initial", f"must be a preset mapping, an array or a .npy path, got {type(spec).__name__}")
    preset = spec.get("preset", "pile")
    if preset not in INITIAL_PRESETS:
        raise SceneError("initial.preset", f"must be one of {', '.join(INITIAL_PRESETS)}, got {preset!r}")
    unknown = set(spec) - {"preset", "volume", "centre", "radius", "angle_deg"}
    if unknown:
        raise SceneError("initial", f"unknown field(s) {sorted(unknown)}")
    h = np.zeros(container.shape)
    if preset == "none":
        return h
    volume = _number("initial.volume", spec.get("volume", 5.0e-4))
    cx, cy = spec.get("centre", container.centre)
    X, Y = container.grid_xy()
    r = np.hypot(X - float(cx), Y - float(cy))
    mask = container.mask
    if preset == "pile":
        angle = _number("initial.angle_deg", spec.get("angle_deg", min(85.0, material.angle_of_repose_deg + 20.0)))
        if angle >= 90.0:
            raise SceneError("initial.angle_deg", f"must be below 90, got {angle}")
        # find the apex a of h = max(a - r tan(angle), 0) whose discrete volume is `volume`
        t = math.tan(math.radians(angle))
        lo, hi = 1e-6, 10.0
        for _ in range(100):
            a = 0.5 * (lo + hi)
            v = float(np.maximum(a - r[mask] * t, 0.0).sum()) * container.cell_area
            lo, hi = (a, hi) if v < volume else (lo, a)
        shape = np.maximum(a - r * t, 0.0)
    elif preset == "column":
        radius = _number("initial.radius", spec.get("radius", 0.03))
        shape = (r <= radius + 1e-12).astype(float)
    elif preset == "flat":
        shape = np.ones(container.shape)
    else:  # spike
        shape = (r <= float(r[mask].min()) + 1e-9 * container.resolution).astype(float)
    shape = np.where(mask, shape, 0.0)
    total = float(shape.sum())
    if total <= 0.0:
        raise SceneError("initial", f"the {preset} preset covers no cell of the container")
    return shape * (volume / (total * container.cell_area))


def validate_heights(container: Container, heights, name: str = "heights") -> np.ndarray:
    """A float64 copy of ``heights`` after checking shape, finiteness, sign and the outside."""
    try:
        arr = np.array(heights, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(name, "must be an array of numbers (m)") from None
    if arr.shape != container.shape:
        raise SceneError(name, f"must have the grid's shape (rows, columns) = {container.shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(name, f"contains {int(np.sum(~np.isfinite(arr)))} NaN or infinite value(s)")
    if np.any(arr < 0.0):
        raise SceneError(name, f"contains {int(np.sum(arr < 0.0))} negative height(s), min {float(arr.min())} m")
    outside = ~container.mask & (arr != 0.0)
    if np.any(outside):
        raise SceneError(name, f"has material in {int(outside.sum())} cell(s) outside the container")
    return arr


@dataclass(frozen=True, eq=False)
class Scene:
    """A validated scene. Build with :meth:`Scene.from_dict`; ``spec`` keeps the plain data.

    ``collapse_model`` names the collapse model (a key of COLLAPSE_MODELS) and
    ``collapse_options`` holds all of its options (defaults filled in); :attr:`collapse`
    is that model bound to this scene's container.
    """

    spec: dict
    container: Container
    material: Material
    collapse_model: str
    initial: np.ndarray = field(repr=False)
    collapse_options: dict = field(default_factory=dict)

    @cached_property
    def collapse(self):
        """The collapse model bound to this scene (built once, on first use)."""
        return COLLAPSE_MODELS[self.collapse_model](self.container, self.material,
                                                    self.collapse_options)

    @classmethod
    def from_dict(cls, data: dict | None = None) -> "Scene":
        data = dict(data or {})
        unknown = set(data) - set(DEFAULTS)
        if unknown:
            raise SceneError("scene", f"unknown field(s) {sorted(unknown)}; known: {sorted(DEFAULTS)}")
        spec = {**DEFAULTS, **data}
        if spec["resolution"] == "auto":
            raise SceneError("resolution", "'auto' is resolved before the scene is built: "
                                           "gib_ros.eval.auto_resolution.resolve(spec)")
        container = build_container(spec["container"], spec["wall_height"], spec["resolution"])
        material = material_from(spec["material"])
        model = spec["collapse_model"]
        if model not in COLLAPSE_MODELS:
            raise SceneError("collapse_model", f"must be one of {', '.join(COLLAPSE_MODELS)}, got {model!r}")
        options = resolve_options(COLLAPSE_MODELS[model], material, spec["collapse_options"])
        heights = initial_heights(container, spec["initial"], material)
        heights.setflags(write=False)
        return cls(spec=spec, container=container, material=material, collapse_model=model,
                   initial=heights, collapse_options=options)

    def to_dict(self) -> dict:
        """The plain data this scene was built from (with defaults filled in)."""
        return dict(self.spec)
