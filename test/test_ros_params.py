"""The parameter tables against params.yaml and the README; conversion helpers."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gib_ros.core import Scene, Simulator
from gib_ros.ros import convert, params

REPO = Path(__file__).resolve().parents[1]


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


def test_readme_documents_every_parameter():
    readme = (REPO / 'README.md').read_text()
    for s in params.SIMULATOR_PARAMS + params.BRIDGE_PARAMS:
        assert '| `%s` |' % s.name in readme, s.name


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


def test_initial_heights_file_errors(tmp_path):
    with pytest.raises(params.ParamError, match='no such file'):
        params.load_initial_heights(tmp_path / 'missing.npy')
    (tmp_path / 'junk.npy').write_text('not numpy')
    with pytest.raises(params.ParamError, match='initial_heights'):
        params.load_initial_heights(tmp_path / 'junk.npy')
    np.save(tmp_path / 'v.npy', np.zeros(5))
    with pytest.raises(params.ParamError, match='2-D'):
        params.load_initial_heights(tmp_path / 'v.npy')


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
    s = json.loads(convert.to_json(convert.spill_event_dict(2e-6, 5e-6, 'local', 8, 13.0)))
    assert s['kind'] == 'spill' and s['volume'] == 2e-6 and s['x'] is None
    assert s['total_spilled'] == 5e-6 and s['model'] == 'local'
