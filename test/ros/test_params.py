"""The parameter tables against params.yaml, the README and the core; conversion helpers."""
import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from gib_ros.core import Scene, Simulator
from gib_ros.core.gravity import STANDARD_GRAVITY
from gib_ros.core.scene import COLLAPSE_MODELS, DEFAULTS
from gib_ros.ros import convert, params

REPO = Path(__file__).resolve().parents[2]


def _flatten(d, prefix=''):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, prefix + k + '.'))
        else:
            out[prefix + k] = v
    return out


@pytest.mark.parametrize('node, specs', [('/**/gib_simulator', params.SIMULATOR_PARAMS),
                                         ('/**/wiimote_bridge', params.BRIDGE_PARAMS)])
def test_params_yaml_lists_every_parameter_with_its_default(node, specs):
    data = yaml.safe_load((REPO / 'config' / 'params.yaml').read_text())
    listed = _flatten(data[node]['ros__parameters'])
    assert set(listed) == {s.name for s in specs}
    for s in specs:
        assert listed[s.name] == s.default and type(listed[s.name]) is type(s.default), s.name


def readme_cell(value):
    """How the README tables show a default: floats with their point (``60.0``)."""
    if isinstance(value, bool):
        return '`%s`' % str(value).lower()
    if value == '':
        return '`""`'
    return '`%s`' % (value,)


def readme_range(spec):
    if spec.choices:
        return ' \\| '.join(spec.choices)
    if spec.range is not None:
        return '[%r, %r]' % spec.range
    return ''


def readme_rows(text, heading):
    """{name: [default, range/choices]} of the parameter table after ``heading``."""
    part = text.split(heading, 1)[1]
    rows = {}
    for line in part.splitlines():
        m = re.match(r'\| `([a-z_.]+)` \| (.*?) \| (.*?) \| ', line)
        if m:
            rows[m.group(1)] = [m.group(2), m.group(3).strip()]
        elif rows and not line.startswith('|'):
            break
    return rows


@pytest.mark.parametrize('heading, specs', [
    ('### Parameters of `gib_simulator`', params.SIMULATOR_PARAMS),
    ('## `wiimote_bridge`', params.BRIDGE_PARAMS)])
def test_readme_tables_match_the_spec_tables(heading, specs):
    rows = readme_rows((REPO / 'README.md').read_text(), heading)
    assert list(rows) == [s.name for s in specs]
    for s in specs:
        assert rows[s.name] == [readme_cell(s.default), readme_range(s)], s.name


def test_spec_defaults_and_choices_come_from_the_core():
    spec = params.SPECS
    c = DEFAULTS['container']
    assert (spec['container.shape'].default, spec['container.radius'].default,
            spec['container.sides'].default) == (c['shape'], c['radius'], c['sides'])
    assert spec['container.wall_height'].default == DEFAULTS['wall_height']
    assert spec['resolution'].default == DEFAULTS['resolution']
    assert spec['material'].default == DEFAULTS['material']
    assert spec['collapse_model'].default == DEFAULTS['collapse_model']
    assert spec['collapse_model'].choices == tuple(COLLAPSE_MODELS)
    assert params.BRIDGE_SPECS['imu.gravity'].default == STANDARD_GRAVITY


def test_check_names_the_parameter():
    v = params.defaults()
    params.check(v)
    for name, bad in (('container.radius', 0.0), ('container.shape', 'oval'),
                      ('collapse_model', 'x'), ('rate_hz', 5000.0), ('frame_id', ' ')):
        with pytest.raises(params.ParamError) as e:
            params.check(dict(v, **{name: bad}))
        assert e.value.name == name and name in str(e.value)
    with pytest.raises(params.ParamError, match='container.vertices'):
        params.check(dict(v, **{'container.shape': 'polygon',
                                'container.vertices': [0.0, 0.0, 1.0]}))


def test_scene_dict_polygon_and_field_mapping():
    v = dict(params.defaults(), **{'container.shape': 'polygon'})
    d = params.scene_dict(v)
    assert d['container'] == {'shape': 'polygon', 'vertices': [[-0.12, -0.12], [0.12, -0.12],
                                                               [0.12, 0.12], [-0.12, 0.12]]}
    assert Simulator(Scene.from_dict(d)).container.n_cells > 0
    assert params.param_for_field('initial.heights') == 'initial_heights'
    assert params.param_for_field('material.bulk_density') == 'material'
    assert params.param_for_field('container.vertices') == 'container.vertices'


@pytest.mark.parametrize('make, why', [
    (lambda p: None, 'No such file'),
    (lambda p: p.write_text('not numpy'), 'as a .npy array'),
    (lambda p: np.save(p, np.zeros(5)), 'shape'),
    (lambda p: np.save(p, -np.ones((20, 20))), 'negative'),
])
def test_initial_heights_file_errors_name_the_parameter(tmp_path, make, why):
    """The core loads the .npy; its SceneError becomes the initial_heights parameter's."""
    pytest.importorskip('rclpy')
    from gib_ros.ros.simulator_node import build_simulator
    path = tmp_path / 'h.npy'
    make(path)
    with pytest.raises(params.ParamError) as e:
        build_simulator(dict(params.defaults(), initial_heights=str(path)))
    assert e.value.name == 'initial_heights' and why in e.value.reason


def test_initial_heights_path_goes_to_the_core(tmp_path, monkeypatch):
    monkeypatch.setenv('HOME', str(tmp_path))
    d = params.scene_dict(dict(params.defaults(), initial_heights='~/pile.npy'))
    assert d['initial'] == str(tmp_path / 'pile.npy')
    assert 'initial' not in params.scene_dict(params.defaults())


def test_integers_are_taken_for_float_parameters():
    """ROS users write -p rate_hz:=30; only true integers become floats."""
    rclpy_parameter = pytest.importorskip('rclpy.parameter')
    from gib_ros.ros.rosutil import as_declared_type
    P = rclpy_parameter.Parameter
    rate = as_declared_type(P('rate_hz', value=30), params.SPECS['rate_hz'])
    assert rate.type_ == P.Type.DOUBLE and rate.value == 30.0 and type(rate.value) is float
    verts = as_declared_type(P('container.vertices', value=[0, 0, 1, 0, 0, 1]),
                             params.SPECS['container.vertices'])
    assert verts.type_ == P.Type.DOUBLE_ARRAY and list(verts.value) == [0, 0, 1, 0, 0, 1]
    for name, value in (('container.sides', 12), ('rate_hz', 'fast'), ('step_on_pose', True)):
        p = P(name, value=value)
        assert as_declared_type(p, params.SPECS[name]) is p
    assert params.coerce('rate_hz', 30) == 30.0 and params.coerce('rate_hz', True) is True


@pytest.fixture(scope='module')
def sim():
    return Simulator(Scene.from_dict(params.scene_dict(params.defaults())))


def test_height_field_array_orientation_and_nan(sim):
    a = convert.height_field_array(sim)
    assert a.dtype == np.dtype('<f4') and a.shape == (sim.container.ny, sim.container.nx)
    assert np.isnan(a[~sim.container.mask]).all()
    assert np.allclose(a[sim.container.mask], sim.heights[sim.container.mask], atol=1e-7)


def test_image_round_trip_is_little_endian_row_by_row():
    pytest.importorskip('sensor_msgs')
    h = np.arange(12, dtype=float).reshape(3, 4) / 100.0
    h[0, 0] = np.nan
    msg = convert.heights_to_image(h, frame_id='pan')
    assert (msg.height, msg.width, msg.step, msg.is_bigendian) == (3, 4, 16, 0)
    raw = bytes(msg.data)
    assert np.frombuffer(raw[16:20], '<f4')[0] == pytest.approx(0.04)   # row 1, col 0
    back = convert.image_to_heights(msg)
    assert np.isnan(back[0, 0]) and np.allclose(back[1:], h[1:])
    assert convert.field_volume(back, 0.1) == pytest.approx(np.nansum(h) * 0.01, rel=1e-6)


def test_event_dicts_are_strict_json():
    class Ev:
        def to_dict(self):
            return {'kind': 'collapse', 'x': np.float64(0.1), 'y': 0.0, 'apex_height': 0.05,
                    'radius': 0.02, 'ratio': float('nan'), 'volume': 1e-6, 'steps': 12,
                    'model': 'ts'}
    d = json.loads(convert.to_json(convert.collapse_event_dict(Ev(), 7, 12.5)))
    assert d['id'] == 7 and d['stamp'] == 12.5 and d['ratio'] is None and d['x'] == 0.1
    from gib_ros.core import SpillEvent
    s = json.loads(convert.to_json(convert.collapse_event_dict(
        SpillEvent(volume=2e-6, total_spilled=5e-6, model='local'), 8, 13.0)))
    assert s['kind'] == 'spill' and s['volume'] == 2e-6 and s['x'] is None
    assert s['total_spilled'] == 5e-6 and s['model'] == 'local' and s['steps'] == 1
    assert s['id'] == 8 and s['stamp'] == 13.0


def _image(h, bigendian, pad):
    from sensor_msgs.msg import Image
    msg = Image(height=h.shape[0], width=h.shape[1], encoding='32FC1',
                is_bigendian=int(bigendian), step=4 * h.shape[1] + pad)
    rows = [np.asarray(r, dtype='>f4' if bigendian else '<f4').tobytes() + b'\xab' * pad
            for r in h]
    msg.data = b''.join(rows)
    return msg


@pytest.mark.parametrize('bigendian', [False, True])
@pytest.mark.parametrize('pad', [0, 4, 5])
def test_image_to_heights_reads_either_byte_order_and_padded_rows(bigendian, pad):
    pytest.importorskip('sensor_msgs')
    h = np.array([[0.0, 0.25, 1.5], [-2.0, 3.0e-3, np.nan]])
    back = convert.image_to_heights(_image(h, bigendian, pad))
    assert back.shape == (2, 3) and back.dtype == np.float32
    assert np.array_equal(back, h.astype(np.float32), equal_nan=True)


def test_image_to_heights_refuses_a_size_that_does_not_add_up():
    pytest.importorskip('sensor_msgs')
    msg = _image(np.zeros((2, 3)), False, 0)
    msg.step = 8                                    # < 4 * width
    with pytest.raises(ValueError, match='step'):
        convert.image_to_heights(msg)
    msg = _image(np.zeros((2, 3)), False, 0)
    msg.data = bytes(msg.data)[:-1]
    with pytest.raises(ValueError, match='bytes'):
        convert.image_to_heights(msg)
    msg.encoding = 'mono8'
    with pytest.raises(ValueError, match='encoding'):
        convert.image_to_heights(msg)


def _round_trip(msg):
    from rclpy.serialization import deserialize_message, serialize_message
    return deserialize_message(serialize_message(msg), type(msg))


def _stamp():
    from builtin_interfaces.msg import Time
    return Time(sec=12, nanosec=34)


@pytest.mark.parametrize('build', [
    lambda: convert.pose_stamped((0, 0, 0, 1)),                      # ints given
    lambda: convert.pose_stamped(np.array([0.1, 0.2, 0.3, 0.9], dtype=np.float32),
                                 _stamp(), 'map'),
    lambda: convert.pose_stamped((np.int64(1), 0, 0, 0), _stamp()),
    lambda: convert.heights_to_image(np.arange(6).reshape(2, 3), _stamp(), 'pan'),  # ints
    lambda: convert.heights_to_image(np.array([[np.nan, 0.5]], dtype=np.float64)),
])
def test_message_builders_survive_serialization(build):
    """What a subscriber gets is what was built: every float64 field a Python float."""
    pytest.importorskip('rclpy')
    msg = build()
    back = _round_trip(msg)
    assert back == msg
    if hasattr(msg, 'pose'):
        o = msg.pose.orientation
        assert all(type(c) is float for c in (o.x, o.y, o.z, o.w))
