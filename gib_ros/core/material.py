"""The GIB's material: angle of repose, bottom friction, density and viscosity (physics only).

Presets live in ``config/materials.yaml`` (fried rice, dry rice, sand, sugar), each value
with its source or marked as an estimate. Angles are degrees here (the interface) and
radians in the ``*_rad`` / ``tan_*`` properties the physics uses. The collapse models'
knobs are their own options (:mod:`gib_ros.core.collapse`); the relative viscosity sets
the default of the proposed model's ``steps`` (§III.B, :func:`gib_ros.core.ts_collapse.steps_for`).
"""
from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace

import yaml

from .config_files import config_path
from .errors import SceneError
from .validate import finite_number, mapping, short_repr

DEFAULT_MATERIAL = "fried_rice"

#: Largest relative viscosity accepted (a collapse of the proposed model then takes
#: 4 * 25000 = 100000 frames by default, the most its ``steps`` option allows).
MAX_VISCOSITY = 25_000.0


@dataclass(frozen=True)
class Material:
    """A GIB material. Angles in degrees, density in kg/m^3.

    ``angle_of_repose_deg`` (0, 90): the steepest slope a pile keeps, against true
    horizontal. ``friction_angle_deg`` [0, 90): the bottom tilt past which the GIB slides.
    ``viscosity`` (0, MAX_VISCOSITY] (relative, 1 = a dry free-flowing grain) sets how
    slowly a collapse runs.
    """

    name: str = "custom"
    angle_of_repose_deg: float = 40.0
    friction_angle_deg: float = 18.0
    bulk_density: float = 550.0
    viscosity: float = 3.0
    sources: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise SceneError("material.name", f"must be a string, got {short_repr(self.name)}")
        if not isinstance(self.sources, Mapping):
            raise SceneError("material.sources", f"must be a mapping, got "
                                                 f"{type(self.sources).__name__}")
        for key, lo, hi, lo_open in (("angle_of_repose_deg", 0.0, 90.0, True),
                                     ("friction_angle_deg", 0.0, 90.0, False),
                                     ("bulk_density", 0.0, None, True),
                                     ("viscosity", 0.0, MAX_VISCOSITY, True)):
            object.__setattr__(self, key, finite_number(
                f"material.{key}", getattr(self, key), lo=lo, hi=hi, lo_open=lo_open,
                hi_open=key != "viscosity"))

    # cached: a material is frozen, and the frame reads these every pass
    @functools.cached_property
    def repose_rad(self) -> float:
        """Angle of repose (rad)."""
        return math.radians(self.angle_of_repose_deg)

    @functools.cached_property
    def tan_repose(self) -> float:
        """tan(angle of repose): the steepest stable slope, dimensionless."""
        return math.tan(self.repose_rad)

    @functools.cached_property
    def tan_friction(self) -> float:
        """tan(bottom-friction angle): the Coulomb friction coefficient mu of the bottom."""
        return math.tan(math.radians(self.friction_angle_deg))

    def with_overrides(self, **changes) -> "Material":
        """A copy with some fields changed (validated)."""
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
    """A Material from a preset name, a mapping (optionally with ``preset`` to start from) or
    a Material; SceneError naming ``material`` or ``material.<field>`` otherwise."""
    if isinstance(spec, Material):
        return spec
    presets = load_material_presets()
    if spec is None:
        spec = DEFAULT_MATERIAL
    if isinstance(spec, str):
        if spec not in presets:
            raise SceneError("material", f"unknown preset {spec!r}; known: "
                                         f"{', '.join(sorted(presets))}")
        return presets[spec]
    if isinstance(spec, Mapping):
        known = set(Material.__dataclass_fields__)
        spec = dict(mapping("material", spec, known | {"preset"}))
        base = spec.pop("preset", None)
        if base is not None:
            if not isinstance(base, str):
                raise SceneError("material.preset", f"must be a preset name, got "
                                                    f"{short_repr(base)}")
            return material_from(base).with_overrides(**spec)
        return Material(**spec)
    raise SceneError("material", f"must be a preset name or a mapping, got {type(spec).__name__}")
