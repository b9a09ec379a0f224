"""The ROS-free GIB simulator core (numpy only; never imports rclpy).

Where each part of the paper lives:

* §II.A container and grid, eq. 1: :mod:`gib_ros.core.container`
* §II.B manipulation TS under tilt: :mod:`gib_ros.core.manipulation_ts`
  (orientation and the tilted bottom: :mod:`gib_ros.core.gravity`)
* §II.C conventional collapse: :mod:`gib_ros.core.local_collapse`
* §III proposed collapse (eqs. 2-5, Gaussian TS): :mod:`gib_ros.core.ts_collapse`
* materials and presets: :mod:`gib_ros.core.material`; scenes: :mod:`gib_ros.core.scene`
* the facade: :mod:`gib_ros.core.simulator`
"""
from .container import Container, regular_polygon
from .errors import SceneError
from .events import CollapseEvent, StepResult
from .gravity import (gravity_from_quaternion, quaternion_from_tilt, tilt_angle_deg,
                      tilt_from_gravity, unit_gravity)
from .material import Material, load_material_presets, material_from
from .scene import Scene, validate_heights
from .simulator import Simulator

__all__ = [
    "CollapseEvent", "Container", "Material", "Scene", "SceneError", "Simulator", "StepResult",
    "gravity_from_quaternion", "load_material_presets", "material_from", "quaternion_from_tilt",
    "regular_polygon", "tilt_angle_deg", "tilt_from_gravity", "unit_gravity", "validate_heights",
]
