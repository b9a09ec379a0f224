"""gib_ros.ros.cdr: byte for byte what rclpy's serialize_message makes of the same message.
rclpy leaves the alignment padding as whatever was in its buffer, so the padding is told
apart (our bytes written again with 0xff padding: where the two differ) and only there may
the bytes differ."""
import functools
from unittest import mock

import numpy as np
import pytest

from gib_ros.ros import cdr

pytest.importorskip('visualization_msgs')
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from visualization_msgs.msg import ImageMarker, Marker, MarkerArray  # noqa: E402

_SERIALIZE = cdr.serialize


# --- comparing bytes -------------------------------------------------------------------------
def _padded(make):
    """make()'s bytes, the same with 0xff padding (make() again, cdr.serialize padding with
    0xff) and the mask of the padding bytes (where the two differ)."""
    zeros = make()
    with mock.patch.object(cdr, 'serialize', functools.partial(_SERIALIZE, pad=b'\xff')):
        ones = make()
    assert len(ones) == len(zeros)
    return zeros, ones, np.frombuffer(zeros, np.uint8) != np.frombuffer(ones, np.uint8)


def assert_same_cdr(ours, ref_msg, cls=MarkerArray):
    """``ours`` = (bytes, the same with 0xff padding, padding mask) is ``ref_msg`` serialized
    by rclpy: the same length, the same bytes but in the padding, the padding zeros and only
    padding (the 0xff copy reads back as the same message)."""
    data, ones, pad = ours
    ref = serialize_message(ref_msg)
    assert ref[:4] == cdr.ENCAPSULATION == data[:4]
    assert len(data) == len(ref)
    o, r = np.frombuffer(data, np.uint8), np.frombuffer(ref, np.uint8)
    differ = np.nonzero((o != r) & ~pad)[0]
    assert differ.size == 0, 'bytes differ at %s (of %d)' % (differ[:8].tolist(), len(o))
    assert not o[pad].any()
    assert deserialize_message(ones, cls) == deserialize_message(ref, cls)


def _points(xyz):
    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(xyz, dtype=float).tolist()]


# --- the writer ------------------------------------------------------------------------------
def test_writer_rejects_a_wrong_block_field_or_number():
    with pytest.raises(ValueError, match='Point block'):
        cdr.serialize(Marker, {'points': np.zeros((2, 2))})
    with pytest.raises(ValueError, match='ColorRGBA has no field alpha'):
        cdr.serialize(Marker, {'color': {'r': 1.0, 'alpha': 0.5}})
    with pytest.raises(TypeError):
        cdr.serialize(Marker, {'id': 2.7})


def test_writer_takes_defaults_attributes_and_lists_alike():
    """A message object, a dict with a nested message, a list of dicts: the same bytes;
    None is every default (an identity orientation)."""
    m = Marker(ns='n', id=7, points=[Point(x=1.0), Point(y=2.0, z=3.0)])
    m.header.stamp = Time(sec=3, nanosec=4)
    as_dict = {'header': {'stamp': Time(sec=3, nanosec=4)}, 'ns': 'n', 'id': 7,
               'points': [{'x': 1}, {'y': 2.0, 'z': 3}]}
    as_array = dict(as_dict, points=np.array([[1, 0, 0], [0, 2, 3]]))
    assert cdr.serialize(Marker, m) == cdr.serialize(Marker, as_dict) == \
        cdr.serialize(Marker, as_array)
    assert deserialize_message(cdr.serialize(Marker, m), Marker) == m
    assert deserialize_message(cdr.serialize(Marker, None), Marker) == Marker()
    assert Marker().pose.orientation.w == 1.0


def test_an_empty_sequence_is_its_count_alone():
    """ImageMarker's points count ends 4 bytes past an 8-byte boundary: a Point needs 4 bytes
    of padding first, no Point (an empty sequence) none, as Fast CDR writes it."""
    padding = []
    for n in (0, 1, 2):
        points = np.arange(3.0 * n).reshape(n, 3)
        ours = _padded(lambda: cdr.serialize(ImageMarker, {'points': points}))
        assert_same_cdr(ours, ImageMarker(points=_points(points)), ImageMarker)
        padding.append(int(ours[2].sum()))
    assert padding[1] == padding[2] == padding[0] + 4


def test_sequences_of_strings_and_doubles_read_back():
    """(rclpy's own bytes of these carry a few more after the message: its size estimate
    counts alignment before an empty sequence of doubles, so they are not compared.)"""
    from sensor_msgs.msg import JointState
    for fid, position in (('', []), ('a', [1.0]), ('abcd', [0.5, -2.0])):
        m = JointState(name=['j%d' % i for i in range(len(position))], position=position)
        m.header.frame_id = fid
        assert deserialize_message(cdr.serialize(JointState, m), JointState) == m
