"""gib_ros.ros.convert: the height-field image both ways, the grid_info and event payloads,
strict JSON, and the message builders' float64 fields (no node is spun here)."""
import json

import numpy as np
import pytest

from gib_ros.core import Scene, Simulator
from gib_ros.ros import convert, params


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


def test_grid_info_is_enough_to_place_and_weigh_the_field(sim):
    """A gib/height_field consumer rebuilds cell centres, the mask and the volume from
    gib/grid_info alone (the payload round-trips through strict JSON)."""
    info = json.loads(convert.to_json(convert.grid_info_dict(sim, 'pan', 30)))
    c = sim.container
    a = convert.height_field_array(sim)
    assert (info['height'], info['width']) == a.shape
    assert info['frame_id'] == 'pan' and info['rate_hz'] == 30.0
    assert info['encoding'] == convert.ENCODING and info['resolution'] == c.resolution
    assert info['origin'] == [float(c.origin[0]), float(c.origin[1])]
    assert np.array_equal(np.array(info['polygon']), np.asarray(c.vertices, dtype=float))
    assert info['n_cells'] == int(np.count_nonzero(~np.isnan(a))) == c.n_cells
    assert info['wall_height'] == c.wall_height
    assert info['material'] == {'name': sim.material.name,
                                'angle_of_repose_deg': sim.material.angle_of_repose_deg}
    assert info['collapse_model'] == sim.collapse_model
    assert info['initial_volume'] == pytest.approx(
        convert.field_volume(a, info['resolution']), rel=1e-6)


def test_an_event_without_a_kind_is_a_collapse():
    class Ev:
        def to_dict(self):
            return {'x': 0.0, 'volume': 1e-6}
    d = convert.collapse_event_dict(Ev(), 3, 1.5)
    assert d == {'x': 0.0, 'volume': 1e-6, 'kind': 'collapse', 'id': 3, 'stamp': 1.5}


def test_to_json_turns_every_non_finite_number_into_null_numpy_scalars_too():
    import json
    import numpy as np
    from gib_ros.ros.convert import to_json
    d = {"a": np.float32("nan"), "b": [np.float64("inf"), np.float32(1.5)], "c": np.int64(3),
         "d": float("-inf"), "e": {"f": np.float32(-np.inf)}, "g": True, "h": None}
    assert json.loads(to_json(d)) == {"a": None, "b": [None, 1.5], "c": 3, "d": None,
                                      "e": {"f": None}, "g": True, "h": None}
