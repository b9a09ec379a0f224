"""Parameters of the gib_simulator node: one table, used to declare them (with ranges and
descriptions), to document them, and to turn their values into a core scene dict.

Plain Python (no rclpy), so tests and the bench can use it directly. Defaults and choices
that the core has are read from it (gib_ros.core.scene.DEFAULTS, COLLAPSE_MODELS,
gib_ros.core.gravity.STANDARD_GRAVITY), not copied.
"""
from dataclasses import dataclass, field
from pathlib import Path

from gib_ros.core.gravity import STANDARD_GRAVITY
from gib_ros.core.scene import COLLAPSE_MODELS, DEFAULTS
from gib_ros.core.tool import TOOL_RANGES, TOOL_SHAPES


@dataclass(frozen=True)
class Spec:
    name: str
    default: object
    description: str
    range: tuple = None          # (lo, hi) inclusive, for float and int parameters
    choices: tuple = ()          # allowed strings
    read_only: bool = False
    scene: bool = True           # does a change rebuild the simulator?
    extra: dict = field(default_factory=dict)


# Default vertices: used only when container.shape is 'polygon' (a 24 cm square pan).
_SQUARE = [-0.12, -0.12, 0.12, -0.12, 0.12, 0.12, -0.12, 0.12]
_CONTAINER = DEFAULTS['container']
_TOOL = DEFAULTS['tool']

SIMULATOR_PARAMS = (
    Spec('rate_hz', 60.0, 'Simulation steps per second (dt = 1 / rate_hz).',
         range=(1.0, 1000.0), scene=False),
    Spec('keepalive_s', 1.0, 'The height field is published when it changed or the pose '
         'changed, and at least every keepalive_s seconds.', range=(0.01, 3600.0),
         scene=False),
    Spec('marker_rate_hz', 10.0, 'gib/markers is published when the height field changed, '
         'at most this many times per second.', range=(0.1, 100.0), scene=False),
    Spec('frame_id', 'container', 'header.frame_id of gib/height_field, gib/markers and '
         'gib/grid_info.', scene=False),
    Spec('step_on_pose', False, 'Step once as soon as each pose arrives (latency '
         'benchmarks), in addition to the timer.', read_only=True, scene=False),
    Spec('start_paused', False, 'Start with stepping paused (gib/pause false resumes, '
         'gib/step steps once).', read_only=True, scene=False),
    Spec('container.shape', _CONTAINER['shape'], "Container bottom: 'circle' (a regular "
         "polygon of container.sides sides) or 'polygon' (container.vertices).",
         choices=('circle', 'polygon')),
    Spec('container.radius', float(_CONTAINER['radius']), 'Circle radius, m.',
         range=(0.005, 5.0)),
    Spec('container.sides', int(_CONTAINER['sides']), 'Sides of the regular polygon '
         'approximating the circle.', range=(3, 4096)),
    Spec('container.vertices', list(_SQUARE), 'Convex polygon (shape polygon), flat list '
         '[x0, y0, x1, y1, ...] in m, at least 3 vertices.'),
    Spec('container.wall_height', float(DEFAULTS['wall_height']), 'Side wall height, m; '
         'material above it spills.', range=(0.001, 2.0)),
    Spec('resolution', float(DEFAULTS['resolution']), 'Grid cell size, m.',
         range=(0.0005, 1.0)),
    Spec('resolution_auto', False, 'Ignore resolution and pick the coarsest grid whose '
         'settled shape is within 5 % of the reference (core resolution: auto; a second or '
         'so at start-up; needs the default scene, not initial_heights).'),
    Spec('material', DEFAULTS['material'], 'Material preset name (config/materials.yaml).'),
    Spec('collapse_model', DEFAULTS['collapse_model'], "Collapse model: 'ts' (paper section "
         "III) or 'local' (section II.C).", choices=tuple(COLLAPSE_MODELS)),
    Spec('initial_heights', '', "Path of a .npy float array (rows, cols) of heights in m "
         "(rows along y, row 0 = smallest y), or '' for the default scene (a skillet of "
         "fried rice)."),
    Spec('tool.shape', _TOOL['shape'], "The cookware driven by tool/pose: 'blade' (a "
         "spatula, tool.width x tool.thickness, upright on its lowest edge) or 'disc' (a "
         "ladle's back, tool.radius).", choices=TOOL_SHAPES),
    Spec('tool.width', float(_TOOL['width']), 'Blade width along its edge, m.',
         range=TOOL_RANGES['width']),
    Spec('tool.thickness', float(_TOOL['thickness']), 'Blade thickness, m (drawn at least '
         'a cell thick).', range=TOOL_RANGES['thickness']),
    Spec('tool.radius', float(_TOOL['radius']), 'Disc radius, m.', range=TOOL_RANGES['radius']),
    Spec('tool.timeout_s', 0.5, 'With no tool/pose for this long the tool is lifted out of '
         'the container, s.', range=(0.01, 3600.0), scene=False),
)
SPECS = {s.name: s for s in SIMULATOR_PARAMS}


def defaults():
    return {s.name: (list(s.default) if isinstance(s.default, list) else s.default)
            for s in SIMULATOR_PARAMS}


class ParamError(ValueError):
    """A parameter value that cannot be used; ``name`` is the parameter."""

    def __init__(self, name, reason):
        super().__init__('parameter %r: %s' % (name, reason))
        self.name = name
        self.reason = reason


def coerce(name, value, spec=None):
    """Cast a value to the declared type (an int for a float parameter, a tuple ...)."""
    spec = spec if spec is not None else SPECS.get(name)
    if spec is None:
        return value
    if isinstance(spec.default, bool):
        return bool(value)
    if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(spec.default, list) and isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    return value


def check(values):
    """Validate what the parameter table alone can (ranges, choices, shapes). Raises ParamError."""
    for name, value in values.items():
        spec = SPECS.get(name)
        if spec is None:
            continue
        if spec.range is not None:
            lo, hi = spec.range
            if not lo <= value <= hi:
                raise ParamError(name, 'must lie in [%g, %g], got %r' % (lo, hi, value))
        if spec.choices and value not in spec.choices:
            raise ParamError(name, 'must be one of %s, got %r'
                             % (', '.join(spec.choices), value))
    if not str(values.get('frame_id', 'x')).strip():
        raise ParamError('frame_id', 'must not be empty')
    if values.get('container.shape') == 'polygon':
        v = values['container.vertices']
        if len(v) % 2 or len(v) < 6:
            raise ParamError('container.vertices', 'needs an even count >= 6 of numbers '
                             '[x0, y0, x1, y1, ...], got %d' % len(v))


def scene_dict(values):
    """The core Scene.from_dict() input for these parameter values.

    A non-empty ``initial_heights`` is passed to the core as a path (``~`` expanded): the core
    loads and checks it (SceneError field ``initial_heights``); '' keeps the core's default
    initial scene.
    """
    if values['container.shape'] == 'circle':
        container = {'shape': 'circle', 'radius': float(values['container.radius']),
                     'sides': int(values['container.sides'])}
    else:
        v = [float(c) for c in values['container.vertices']]
        container = {'shape': 'polygon', 'vertices': [[v[i], v[i + 1]]
                                                      for i in range(0, len(v), 2)]}
    d = {'container': container,
         'wall_height': float(values['container.wall_height']),
         'resolution': 'auto' if values.get('resolution_auto') else float(values['resolution']),
         'material': values['material'],
         'collapse_model': values['collapse_model'],
         'tool': {'shape': values['tool.shape'], 'width': float(values['tool.width']),
                  'thickness': float(values['tool.thickness']),
                  'radius': float(values['tool.radius'])}}
    if values.get('initial_heights'):
        d['initial'] = str(Path(values['initial_heights']).expanduser())
    return d


def param_for_field(field):
    """The ROS parameter a core SceneError field (``SceneError.field``) belongs to."""
    field = str(field or '')
    if field.startswith('initial'):
        return 'initial_heights'
    if field.startswith('material'):
        return 'material'
    if field in ('wall_height', 'container.wall_height'):
        return 'container.wall_height'
    if field in SPECS:
        return field
    if field == 'container':
        return 'container.shape'
    return field or 'scene'


BRIDGE_PARAMS = (
    Spec('source', 'stdin', "Where tilts come from: 'stdin' (lines of 'roll pitch' in deg or "
         "'ax ay az', and 'tool x y [z [yaw]]' for tool/pose) or 'imu' (sensor_msgs/Imu on "
         "imu/data).", choices=('stdin', 'imu'), read_only=True),
    Spec('rate_hz', 30.0, 'container/pose messages per second.', range=(0.5, 1000.0)),
    Spec('max_tilt_deg', 60.0, 'Largest tilt published (angle between the container normal '
         'and the vertical); larger ones are clamped keeping their direction.',
         range=(0.0, 90.0)),
    Spec('frame_id', 'world', 'header.frame_id of container/pose (the z-up world frame).'),
    Spec('tool_frame_id', 'container', "header.frame_id of tool/pose: the simulator's "
         "frame_id (the container frame), which it requires."),
    Spec('line_period_s', 0.1, 'stdin pace: after each data line wait this long before '
         'reading the next, so a piped file plays back in time.', range=(0.0, 3600.0)),
    Spec('imu.lowpass_alpha', 0.3, 'Low-pass weight of a new accepted Imu reading '
         '(1 = no filtering).', range=(0.001, 1.0)),
    Spec('imu.tolerance', 0.15, 'Readings whose magnitude is off 1 g by more than this fraction '
         'are shaking and rejected.', range=(0.001, 10.0)),
    Spec('imu.axis_signs', [1.0, 1.0, 1.0], 'Sign applied to each accelerometer axis (x, y, '
         'z), each +1 or -1: Wiimote libraries disagree.'),
    Spec('imu.gravity', STANDARD_GRAVITY, 'Magnitude of 1 g in the Imu unit (m/s^2).',
         range=(0.001, 1000.0)),
)
BRIDGE_SPECS = {s.name: s for s in BRIDGE_PARAMS}


def check_bridge(values):
    """Validate the bridge parameters (ParamError naming the culprit)."""
    for name, value in values.items():
        spec = BRIDGE_SPECS.get(name)
        if spec is not None and spec.choices and value not in spec.choices:
            raise ParamError(name, 'must be one of %s, got %r' % (', '.join(spec.choices), value))
    signs = list(values.get('imu.axis_signs', [1.0, 1.0, 1.0]))
    if len(signs) != 3 or any(s not in (1.0, -1.0) for s in signs):
        raise ParamError('imu.axis_signs', 'needs 3 values, each 1.0 or -1.0, got %r' % signs)
