"""gib_ros.ros.cdr and markers.marker_array_cdr: byte for byte what rclpy's serialize_message
makes of the same message (the markers' built here as message objects, field by field, from
what the markers module docstring says they are). rclpy leaves the alignment padding as
whatever was in its buffer, so the padding is told apart (our bytes written again with 0xff
padding: where the two differ) and only there may the bytes differ."""
import functools
import math
import struct
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gib_ros.core import Simulator
from gib_ros.core.gravity import gravity_from_quaternion, quaternion_from_tilt
from gib_ros.core.tool import Tool, ToolPose
from gib_ros.ros import cdr, convert, markers

pytest.importorskip('visualization_msgs')
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from std_msgs.msg import ColorRGBA  # noqa: E402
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


# --- gib/markers: the expected messages, field by field --------------------------------------
SQUARE = [[-0.1, -0.08], [0.1, -0.08], [0.1, 0.08], [-0.1, 0.08]]


def _marker(ns, frame_id, stamp):
    m = Marker(ns=ns, id=0)
    m.header.frame_id = frame_id
    if stamp is not None:
        m.header.stamp = stamp
    return m


def expected_surface(h, origin, resolution, wall, mask, frame_id, stamp):
    m = _marker(markers.NS_SURFACE, frame_id, stamp)
    m.type = Marker.TRIANGLE_LIST
    xyz = markers.surface_mesh(h, origin, resolution, mask)
    if len(xyz) == 0:
        m.action = Marker.DELETE
        return m
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    m.points = _points(xyz)
    m.colors = [ColorRGBA(r=r, g=g, b=b, a=a)
                for r, g, b, a in markers.height_colors(xyz[:, 2], wall).tolist()]
    return m


def expected_rim(polygon, wall, frame_id, stamp):
    m = _marker(markers.NS_RIM, frame_id, stamp)
    m.type = Marker.LINE_STRIP
    m.scale.x = markers.RIM_LINE_WIDTH
    m.color = ColorRGBA(**dict(zip('rgba', markers.RIM_COLOR)))
    m.points = _points([(x, y, wall) for x, y in list(polygon) + [polygon[0]]])
    return m


def expected_tool(tool, pose, wall, frame_id, stamp):
    m = _marker(markers.NS_TOOL, frame_id, stamp)
    if pose is None:
        m.action = Marker.DELETE
        return m
    z0 = max(pose.z, 0.0)
    if tool.shape == 'disc':
        m.type = Marker.CYLINDER
        m.scale.x = m.scale.y = 2.0 * tool.radius
        m.scale.z = markers.DISC_MARKER_THICKNESS
    else:
        m.type = Marker.CUBE
        m.scale.x, m.scale.y, m.scale.z = tool.thickness, tool.width, max(wall - z0, 0.01)
    m.pose.position = Point(x=pose.x, y=pose.y, z=z0 + m.scale.z / 2)
    m.pose.orientation.z = math.sin(math.radians(pose.yaw_deg) / 2)
    m.pose.orientation.w = math.cos(math.radians(pose.yaw_deg) / 2)
    m.color = ColorRGBA(**dict(zip('rgba', markers.TOOL_COLOR)))
    return m


def expected_array(h, origin, resolution, polygon, wall, *, mask=None, frame_id='container',
                   stamp=None, tool=None):
    h, resolution, mask = markers.display_grid(h, resolution, mask)
    out = [expected_surface(h, origin, resolution, wall, mask, frame_id, stamp),
           expected_rim(polygon, wall, frame_id, stamp)]
    if tool is not None:
        out.append(expected_tool(tool[0], tool[1], wall, frame_id, stamp))
    return MarkerArray(markers=out)


def _ours(*args, **kwargs):
    return _padded(lambda: markers.marker_array_cdr(*args, **kwargs))


def _check(*args, **kwargs):
    """marker_array_cdr against the expected message and against marker_array's objects
    serialized by rclpy (the deserialize round trip)."""
    ours = _ours(*args, **kwargs)
    assert_same_cdr(ours, expected_array(*args, **kwargs))
    assert_same_cdr(ours, markers.marker_array(*args, **kwargs))
    return deserialize_message(ours[0], MarkerArray)


def _tilted_heap(steps=40, tilt_deg=35.0):
    sim = Simulator({})
    g = gravity_from_quaternion(*quaternion_from_tilt(0.0, tilt_deg))
    for _ in range(steps):
        sim.step(gravity=g)
    return sim


def test_a_tilted_heap_is_byte_for_byte_rclpys():
    sim = _tilted_heap()
    c = sim.container
    h = convert.height_field_array(sim)
    assert not np.allclose(h[c.mask], Simulator({}).heights[c.mask])      # it slid
    back = _check(h, c.origin, c.resolution, c.vertices, c.wall_height, mask=c.mask,
                  frame_id='pan', stamp=Time(sec=1_700_000_000, nanosec=123_456_789))
    surface, rim = back.markers
    assert surface.action == Marker.ADD and len(surface.points) > 300
    assert (surface.header.stamp.sec, surface.header.stamp.nanosec) == (1_700_000_000,
                                                                        123_456_789)
    pts = np.array([(p.x, p.y, p.z) for p in surface.points])
    assert np.array_equal(pts, markers.surface_mesh(h, c.origin, c.resolution, c.mask))
    col = np.array([(k.r, k.g, k.b, k.a) for k in surface.colors])
    assert np.array_equal(col, markers.height_colors(pts[:, 2], c.wall_height)
                          .astype(np.float32))


def test_an_empty_field_deletes_the_surface():
    sim = Simulator({'initial': {'preset': 'none'}})
    c = sim.container
    back = _check(convert.height_field_array(sim), c.origin, c.resolution, c.vertices,
                  c.wall_height, mask=c.mask)
    assert back.markers[0].action == Marker.DELETE and not back.markers[0].points
    assert back.markers[1].action == Marker.ADD


@pytest.mark.parametrize('tool, pose', [
    (Tool(), ToolPose(0.01, -0.02, 0.003, 30.0)),
    (Tool(), ToolPose(-0.03, 0.0, 0.2, -95.0)),                  # above the rim: 1 cm tall
    (Tool(shape='disc', radius=0.035), ToolPose(0.02, 0.01, -0.01, 10.0)),
    (Tool(shape='disc'), None),                                  # lifted out: DELETE
])
def test_the_tool_marker(tool, pose):
    sim = _tilted_heap(steps=5)
    c = sim.container
    back = _check(convert.height_field_array(sim), c.origin, c.resolution, c.vertices,
                  c.wall_height, mask=c.mask, frame_id='skillet_link', tool=(tool, pose))
    m = back.markers[2]
    assert m.ns == markers.NS_TOOL
    assert m.action == (Marker.DELETE if pose is None else Marker.ADD)


def test_a_decimated_large_field():
    rows, cols = 145, 145
    h = np.fromfunction(lambda r, c: 0.0002 * (r + 2 * c) % 0.03, (rows, cols))
    h[:3] = np.nan
    mask = np.isfinite(h)
    back = _check(h, (-0.145, -0.145), 0.002, SQUARE, 0.05, mask=mask, frame_id='c')
    coarse, _, coarse_mask = markers.display_grid(h, 0.002, mask)
    assert coarse.shape == (49, 49)                                  # every third cell
    assert len(back.markers[0].points) == 3 * markers.surface_triangle_count(coarse,
                                                                             coarse_mask)


_FRAME_IDS = st.text(st.sampled_from('abcxyz_/0189'), max_size=13)
_STAMPS = st.one_of(st.none(), st.builds(Time, sec=st.integers(0, 2**31 - 1),
                                         nanosec=st.integers(0, 999_999_999)))
_TOOLS = st.one_of(st.none(), st.tuples(
    st.builds(Tool, shape=st.sampled_from(['blade', 'disc'])),
    st.one_of(st.none(), st.builds(ToolPose, st.floats(-0.1, 0.1), st.floats(-0.1, 0.1),
                                   st.floats(-0.01, 0.1), st.floats(-180, 180)))))


@settings(max_examples=80, deadline=None)
@given(h=arrays(np.float64, st.tuples(st.integers(1, 7), st.integers(1, 7)),
                elements=st.sampled_from([0.0, 0.0, 0.003, 0.02, 0.0417, np.nan])),
       polygon=st.integers(3, 8), frame_id=_FRAME_IDS, stamp=_STAMPS, tool=_TOOLS,
       origin=st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_random_fields_frames_stamps_and_tools(h, polygon, frame_id, stamp, tool, origin):
    """Every length of frame id (so every alignment of what follows a string), odd and even
    point counts (triangles, rim vertices), with and without a stamp and a tool."""
    angles = np.linspace(0.0, 2 * np.pi, polygon, endpoint=False)
    ring = np.column_stack([0.1 * np.cos(angles), 0.07 * np.sin(angles)])
    back = _check(h, origin, 0.0065, ring, 0.04, frame_id=frame_id, stamp=stamp, tool=tool)
    assert {m.header.frame_id for m in back.markers} == {frame_id}
    assert len(back.markers[1].points) == polygon + 1
    assert len(back.markers[0].points) == 3 * markers.surface_triangle_count(h)


def test_the_comparison_can_fail():
    """A byte of data changed, or a different message: assert_same_cdr says so."""
    sim = Simulator({})
    c = sim.container
    args = (convert.height_field_array(sim), c.origin, c.resolution, c.vertices,
            c.wall_height)
    data, ones, pad = _ours(*args, mask=c.mask)
    ref = expected_array(*args, mask=c.mask)
    assert_same_cdr((data, ones, pad), ref)
    # a data byte: the top byte of the rim's first x (its last point's, the same value)
    k = data.rfind(struct.pack('<d', c.vertices[0][0])) + 7
    assert k > 7 and not pad[k] and data[k] != 0
    bad = bytearray(data)
    bad[k] ^= 0x40
    with pytest.raises(AssertionError, match='differ'):
        assert_same_cdr((bytes(bad), ones, pad), ref)
    with pytest.raises(AssertionError):
        assert_same_cdr((data, ones, pad), expected_array(*args, mask=c.mask, frame_id='cont'))
    # a writer that took a data byte for padding (0 in one copy, 0xff in the other): the
    # bytes compare equal but there, and the 0xff copy reads back as another message
    zeroed, ones_too, pad_too = bytearray(data), bytearray(ones), pad.copy()
    zeroed[k], ones_too[k], pad_too[k] = 0, 0xff, True
    with pytest.raises(AssertionError):
        assert_same_cdr((bytes(zeroed), bytes(ones_too), pad_too), ref)
