"""A scene description: container, material, resolution, collapse model, initial heights.

``Scene.from_dict`` takes plain data (what a YAML file, a ROS parameter set or a test
writes), fills in the defaults (a round skillet of fried rice) and validates everything,
raising :class:`SceneError` that names the bad field. Lengths in metres, volumes in m^3,
angles in degrees.
"""
from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .avalanche import Avalanche
from .collapse import resolve_options
from .collapse_models import COLLAPSE_MODELS, DEFAULT_COLLAPSE_MODEL
from .container import Container, regular_polygon
from .errors import SceneError
from .material import Material, material_from
from .tool import TOOL_DEFAULTS, Tool, tool_from
from .validate import choice, finite_number, mapping, short_repr, vector2

#: Volume (m^3) of a preset initial scene that gives none (0.3 l, about 180 g of fried rice).
INITIAL_VOLUME = 3.0e-4

#: The default scene: a 26 cm skillet with 5 cm walls and a 0.3 l heap of fried rice (about
#: 180 g). At 13 mm cells it has about the paper's 317 vertices (Table I), which the authors
#: found natural.
DEFAULTS = {
    "container": {"shape": "circle", "radius": 0.13, "sides": 64},
    "wall_height": 0.05,
    "resolution": 0.013,
    "material": "fried_rice",
    "collapse_model": DEFAULT_COLLAPSE_MODEL,
    "collapse_options": {},
    "avalanche": True,
    "initial": {"preset": "pile", "volume": INITIAL_VOLUME},
    "tool": dict(TOOL_DEFAULTS),
}

INITIAL_PRESETS = ("pile", "column", "flat", "spike", "none")
#: Fields of a circle container, a polygon container and a preset initial scene.
CIRCLE_FIELDS = ("shape", "radius", "sides", "centre")
POLYGON_FIELDS = ("shape", "vertices")
PRESET_FIELDS = ("preset", "volume", "centre", "radius", "angle_deg")
#: A preset's cells across the container's bounding box, at least, in each direction.
MIN_CELLS_ACROSS = 3


def build_container(spec, wall_height, resolution) -> Container:
    """Container from ``{"shape": "circle", "radius", "sides", "centre"}`` or
    ``{"shape": "polygon", "vertices"}`` (pairs or a flat [x0, y0, x1, y1, ...] list)."""
    spec = mapping("container", spec)
    shape = spec.get("shape", "polygon" if "vertices" in spec else "circle")
    shape = choice("container.shape", shape, ("circle", "polygon"))
    if shape == "circle":
        mapping("container", spec, CIRCLE_FIELDS)
        vertices = regular_polygon(spec.get("radius", 0.13), spec.get("sides", 64),
                                   spec.get("centre", (0.0, 0.0)))
    else:
        mapping("container", spec, POLYGON_FIELDS)
        if "vertices" not in spec:
            raise SceneError("container.vertices", "is required for a polygon container")
        vertices = spec["vertices"]
    return Container.build(vertices, wall_height, resolution)


def check_cells_across(container: Container) -> None:
    """SceneError naming ``resolution`` unless a cell is at most 1/MIN_CELLS_ACROSS of the
    container's bounding box in each direction (a cell larger than the container)."""
    w, h = np.ptp(container.vertices, axis=0)
    dx = container.resolution
    if min(w, h) / dx < MIN_CELLS_ACROSS * (1.0 - 1e-9):
        raise SceneError("resolution", f"{dx} m is too coarse: the container ({w:.4g} x {h:.4g} "
                                       f"m) needs at least {MIN_CELLS_ACROSS} cells across in "
                                       f"each direction, i.e. a resolution <= "
                                       f"{min(w, h) / MIN_CELLS_ACROSS:.4g} m")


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
        except (OSError, ValueError, EOFError) as exc:
            raise SceneError("initial_heights", f"cannot read {str(path)!r} as a .npy array: "
                                                f"{exc}") from None
        return validate_heights(container, arr, "initial_heights")
    if isinstance(spec, np.ndarray):
        return validate_heights(container, spec, "initial.heights")
    if isinstance(spec, Mapping) and "heights" in spec:
        mapping("initial", spec, ("heights",))
        return validate_heights(container, spec["heights"], "initial.heights")
    if not isinstance(spec, Mapping):
        raise SceneError("initial", f"must be a preset mapping, an array or a .npy path, "
                                    f"got {type(spec).__name__}")
    preset = choice("initial.preset", spec.get("preset", "pile"), INITIAL_PRESETS)
    mapping("initial", spec, PRESET_FIELDS)
    h = np.zeros(container.shape)
    if preset == "none":
        return h
    volume = finite_number("initial.volume", spec.get("volume", INITIAL_VOLUME),
                           lo=0.0, lo_open=True)
    cx, cy = vector2("initial.centre", spec.get("centre", container.centre))
    X, Y = container.grid_xy()
    with np.errstate(over="ignore", invalid="ignore"):
        h = _preset_heights(container, preset, spec, material, volume, X, Y, cx, cy)
        finite = bool(np.all(np.isfinite(h))) and math.isfinite(container.volume(h))
    if not finite:
        raise SceneError("initial.volume" if "volume" in spec else "initial",
                         f"the {preset} preset of {volume!r} m^3 gives heights or a volume "
                         f"beyond the float range on this grid")
    return h


def _preset_heights(container, preset, spec, material, volume, X, Y, cx, cy) -> np.ndarray:
    """The heights of a preset (see :func:`initial_heights`), all inputs checked but the
    preset's own numbers (angle_deg, radius)."""
    r = np.hypot(X - cx, Y - cy)
    mask = container.mask
    if preset == "pile":
        default_angle = min(85.0, material.angle_of_repose_deg + 20.0)
        angle = finite_number("initial.angle_deg", spec.get("angle_deg", default_angle),
                              lo=0.0, hi=90.0, lo_open=True, hi_open=True)
        # find the apex a of h = max(a - r tan(angle), 0) whose discrete volume is `volume`
        t = math.tan(math.radians(angle))
        lo, hi = 1e-6, 10.0
        for _ in range(100):
            a = 0.5 * (lo + hi)
            v = float(np.maximum(a - r[mask] * t, 0.0).sum()) * container.cell_area
            lo, hi = (a, hi) if v < volume else (lo, a)
        shape = np.maximum(a - r * t, 0.0)
    elif preset == "column":
        radius = finite_number("initial.radius", spec.get("radius", 0.03), lo=0.0, lo_open=True)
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
    """A float64 copy of ``heights`` (m) after checking type, shape, finiteness, sign, the
    outside and that their volume fits in a float; SceneError naming ``name`` otherwise."""
    try:
        raw = heights if isinstance(heights, np.ndarray) else np.asarray(heights)
    except (TypeError, ValueError, OverflowError):
        raw = None
    if raw is None or raw.dtype.kind not in "fiu":
        kind = "no array" if raw is None else f"an array of {raw.dtype}"
        raise SceneError(name, f"must be an array of numbers (m), got {kind}")
    arr = np.array(raw, dtype=float)
    if arr.shape != container.shape:
        raise SceneError(name, f"must have the grid's shape (rows, columns) = {container.shape}, "
                               f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(name, f"contains {int(np.sum(~np.isfinite(arr)))} NaN or infinite "
                               f"value(s)")
    if np.any(arr < 0.0):
        raise SceneError(name, f"contains {int(np.sum(arr < 0.0))} negative height(s), "
                               f"min {float(arr.min())} m")
    outside = ~container.mask & (arr != 0.0)
    if np.any(outside):
        raise SceneError(name, f"has material in {int(outside.sum())} cell(s) outside the "
                               f"container")
    with np.errstate(over="ignore"):
        volume = container.volume(arr)
    if not math.isfinite(volume):
        raise SceneError(name, "is too large: the volume of these heights overflows a float")
    return arr


@dataclass(frozen=True, eq=False)
class Scene:
    """A validated scene. Build with :meth:`Scene.from_dict`; ``spec`` keeps the plain data.

    ``collapse_model`` names the collapse model (a key of COLLAPSE_MODELS) and
    ``collapse_options`` holds all of its options (defaults filled in); :attr:`collapse`
    is that model bound to this scene's container. ``avalanche_enabled`` (scene field
    ``avalanche``, default true) adds the avalanche stage after the collapse model
    (:attr:`avalanche`); false leaves the paper's model on its own. ``tool``: the
    cookware's geometry (:class:`gib_ros.core.tool.Tool`, scene field ``tool``, a mapping
    of shape, width, thickness, radius); its pose is part of the state.
    """

    spec: dict
    container: Container
    material: Material
    collapse_model: str
    initial: np.ndarray = field(repr=False)
    collapse_options: dict = field(default_factory=dict)
    avalanche_enabled: bool = True
    tool: Tool = field(default_factory=Tool)

    @cached_property
    def collapse(self):
        """The collapse model bound to this scene (built once, on first use)."""
        return COLLAPSE_MODELS[self.collapse_model](self.container, self.material,
                                                    self.collapse_options)

    @cached_property
    def avalanche(self):
        """The avalanche stage bound to this scene (:mod:`gib_ros.core.avalanche`), or None
        when the scene turns it off (the paper's models on their own)."""
        if not self.avalanche_enabled:
            return None
        return Avalanche(self.container, self.material.tan_repose, pours_at_rim=True)

    @classmethod
    def from_dict(cls, data: dict | None = None) -> "Scene":
        """Fill in DEFAULTS and validate; SceneError naming the first bad field (``data``
        is not changed)."""
        data = dict(mapping("scene", {} if data is None else data, DEFAULTS))
        spec = {**copy.deepcopy(DEFAULTS), **data}
        if isinstance(spec["resolution"], str) and spec["resolution"] == "auto":
            raise SceneError("resolution", "'auto' is resolved before the scene is built: "
                                           "gib_ros.eval.auto_resolution.resolve(spec)")
        wall_height = finite_number("wall_height", spec["wall_height"], lo=0.0, lo_open=True)
        model = choice("collapse_model", spec["collapse_model"], COLLAPSE_MODELS)
        container = build_container(spec["container"], wall_height, spec["resolution"])
        check_cells_across(container)
        material = material_from(spec["material"])
        options = resolve_options(COLLAPSE_MODELS[model], material, spec["collapse_options"])
        avalanche = spec["avalanche"]
        if not isinstance(avalanche, (bool, np.bool_)):
            raise SceneError("avalanche", f"must be true or false, got {short_repr(avalanche)}")
        tool = tool_from(spec["tool"])
        heights = initial_heights(container, spec["initial"], material)
        heights.setflags(write=False)
        return cls(spec=spec, container=container, material=material, collapse_model=model,
                   initial=heights, collapse_options=options, avalanche_enabled=bool(avalanche),
                   tool=tool)

    def to_dict(self) -> dict:
        """The plain data this scene was built from (with defaults filled in)."""
        return dict(self.spec)
