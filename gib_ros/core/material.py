"""The GIB's material: angle of repose, bottom friction, density and the collapse knob.

Presets live in ``config/materials.yaml`` (fried rice, dry rice, sand, sugar), each value
with its source or marked as an estimate. Angles are degrees here (the interface) and
radians in the ``*_rad`` / ``tan_*`` properties the physics uses.

The progress knob (§III.B, Figs. 19 and 20): a collapse of the proposed model is spread
over ``collapse_steps`` frames. The paper says the material (density, viscosity) sets it;
we read that as ``collapse_steps = round(STEPS_PER_VISCOSITY * viscosity)`` with a
relative viscosity (1 = a dry free-flowing grain), unless ``collapse_steps`` is given.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import yaml

from .config_files import config_path
from .errors import SceneError

#: Frames per collapse of a material of relative viscosity 1 (§III.B reading, see above).
STEPS_PER_VISCOSITY = 4.0

DEFAULT_MATERIAL = "fried_rice"


@dataclass(frozen=True)
class Material:
    """A GIB material. Angles in degrees, density in kg/m^3.

    ``angle_of_repose_deg`` (0, 90): the steepest slope a pile keeps, against true
    horizontal. ``friction_angle_deg`` [0, 90): the bottom tilt past which the GIB slides.
    ``viscosity`` > 0 (relative) sets ``collapse_steps`` >= 1, the frames a collapse of the
    proposed model takes. ``local_passes`` >= 1: passes per frame of the conventional model.
    """

    name: str = "custom"
    angle_of_repose_deg: float = 40.0
    friction_angle_deg: float = 18.0
    bulk_density: float = 550.0
    viscosity: float = 3.0
    collapse_steps: int = 0          # 0: derive from viscosity
    local_passes: int = 4
    sources: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        def number(key, lo, hi, lo_open=True, hi_open=True):
            value = getattr(self, key)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise SceneError(f"material.{key}", f"must be a number, got {value!r}") from None
            ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
            if not ok:
                raise SceneError(f"material.{key}", f"must be in {'(' if lo_open else '['}{lo}, "
                                                    f"{hi}{')' if hi_open else ']'}, got {value!r}")
            object.__setattr__(self, key, v)

        number("angle_of_repose_deg", 0.0, 90.0)
        number("friction_angle_deg", 0.0, 90.0, lo_open=False)
        number("bulk_density", 0.0, math.inf)
        number("viscosity", 0.0, math.inf)
        for key in ("collapse_steps", "local_passes"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) \
                    or value < (0 if key == "collapse_steps" else 1) or value > 100_000:
                raise SceneError(f"material.{key}", f"must be a whole number in "
                                 f"[{0 if key == 'collapse_steps' else 1}, 100000], got {value!r}")
            object.__setattr__(self, key, int(value))
        if self.collapse_steps == 0:
            object.__setattr__(self, "collapse_steps",
                               max(1, int(round(STEPS_PER_VISCOSITY * self.viscosity))))

    @property
    def repose_rad(self) -> float:
        """Angle of repose (rad)."""
        return math.radians(self.angle_of_repose_deg)

    @property
    def tan_repose(self) -> float:
        """tan(angle of repose): the steepest stable slope, dimensionless."""
        return math.tan(self.repose_rad)

    @property
    def tan_friction(self) -> float:
        """tan(bottom-friction angle): the Coulomb friction coefficient mu of the bottom."""
        return math.tan(math.radians(self.friction_angle_deg))

    def with_overrides(self, **changes) -> "Material":
        """A copy with some fields changed (validated); ``collapse_steps`` follows a new viscosity."""
        if "viscosity" in changes and "collapse_steps" not in changes:
            changes["collapse_steps"] = 0
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain dict (degrees, SI), as in the YAML presets."""
        return asdict(self)


_PRESET_CACHE: dict = {}


def load_material_presets(path=None) -> dict:
    """Materials from ``config/materials.yaml`` (or ``path``) as {name: Material}."""
    key = str(path) if path else None
    if key not in _PRESET_CACHE:
        with open(path or config_path("materials.yaml"), encoding="utf-8") as f:
            raw = yaml.safe_load(f) or {}
        _PRESET_CACHE[key] = {name: Material(name=name, **values) for name, values in raw.items()}
    return dict(_PRESET_CACHE[key])


def material_from(spec) -> Material:
    """A Material from a preset name, a dict (optionally with ``preset`` to start from) or a Material."""
    if isinstance(spec, Material):
        return spec
    presets = load_material_presets()
    if spec is None:
        spec = DEFAULT_MATERIAL
    if isinstance(spec, str):
        if spec not in presets:
            raise SceneError("material", f"unknown preset {spec!r}; known: {', '.join(sorted(presets))}")
        return presets[spec]
    if isinstance(spec, dict):
        spec = dict(spec)
        base = spec.pop("preset", None)
        known = set(Material.__dataclass_fields__)
        unknown = set(spec) - known
        if unknown:
            raise SceneError("material", f"unknown field(s) {sorted(unknown)}; known: {sorted(known)}")
        if base is not None:
            return material_from(base).with_overrides(**spec)
        return Material(**spec)
    raise SceneError("material", f"must be a preset name or a mapping, got {type(spec).__name__}")
