"""The parameter tables against params.yaml, the README and the core (the conversion helpers:
test_convert.py)."""
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from gib_ros.core import Scene, Simulator
from gib_ros.core.gravity import STANDARD_GRAVITY
from gib_ros.core.scene import COLLAPSE_MODELS, DEFAULTS
from gib_ros.ros import params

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
