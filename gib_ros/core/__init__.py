"""The ROS-free GIB simulator core (numpy, and numba for the per-frame loops; never imports
rclpy, nor gib_ros.eval, gib_ros.bench or gib_ros.ros).

The fixed model is a :class:`Scene`; the changing state a :class:`SimState`; one frame is
:func:`step` (orient -> tool -> slide -> collapse -> avalanche -> pour -> settle);
:class:`Simulator` is the facade over the two. Where each part of the paper lives:

* §II.A container and grid, eq. 1: :mod:`gib_ros.core.container`
* §II.B orientation and the tilted bottom: :mod:`gib_ros.core.gravity`; the manipulation
  TS (slide) and pouring over the rim: :mod:`gib_ros.core.manipulation_ts` (its loops:
  :mod:`gib_ros.core.manipulation_kernels`)
* §I, §IV cookware (the spatula): :mod:`gib_ros.core.tool`
* §II.C conventional collapse: :mod:`gib_ros.core.local_collapse`
* §III proposed collapse (eqs. 2-5; the TS turns an area into the equal-volume cone at the
  angle of repose, or the paper's Gaussians as an option): :mod:`gib_ros.core.ts_collapse`
  (its loops: :mod:`gib_ros.core.ts_search`)
* the avalanche (no face steeper than repose against the current gravity):
  :mod:`gib_ros.core.avalanche`
* the collapse-model interface and registry: :mod:`gib_ros.core.collapse`,
  :mod:`gib_ros.core.collapse_models`
* materials: :mod:`gib_ros.core.material`; scenes: :mod:`gib_ros.core.scene`; the state:
  :mod:`gib_ros.core.state`; the frame: :mod:`gib_ros.core.step`; the facade:
  :mod:`gib_ros.core.simulator`; the stages' wall time (profiling):
  :mod:`gib_ros.core.stage_clock`
* the compiled kernels' options: :mod:`gib_ros.core.compiled`; compiling (or loading) them
  before the first frame: :mod:`gib_ros.core.warmup`
"""
from .collapse_models import COLLAPSE_MODELS
from .container import Container, regular_polygon
from .errors import SceneError
from .events import CollapseEvent, SpillEvent, StepResult
from .gravity import (gravity_from_quaternion, quaternion_from_tilt, tilt_angle_deg,
                      tilt_from_gravity, unit_gravity)
from .material import Material, load_material_presets, material_from
from .scene import Scene, validate_heights
from .simulator import Simulator
from .stage_clock import STAGES, StageClock
from .state import SimState, carry_state
from .step import step
from .warmup import warm_up

__all__ = [
    "COLLAPSE_MODELS", "CollapseEvent", "Container", "Material", "STAGES", "Scene",
    "SceneError", "SimState", "Simulator", "SpillEvent", "StageClock", "StepResult",
    "carry_state", "gravity_from_quaternion", "load_material_presets", "material_from",
    "quaternion_from_tilt", "regular_polygon", "step", "tilt_angle_deg", "tilt_from_gravity",
    "unit_gravity", "validate_heights", "warm_up",
]
