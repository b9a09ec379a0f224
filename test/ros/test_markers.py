"""gib/markers builders: the surface mesh follows the field, the rim follows the polygon, and
the messages survive serialization with every float intact."""
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gib_ros.core import Simulator
from gib_ros.ros import convert, markers

pytest.importorskip('visualization_msgs')
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402


def _brute_force_triangles(heights, mask):
    """The drawing rule written out square by square (an independent oracle)."""
    h = np.where(mask, heights, 0.0)
    full = mask & (h > 0)
    rows, cols = h.shape

    def near_full(r, c):
        return any(full[rr, cc] for rr in range(max(0, r - 1), min(rows, r + 2))
                   for cc in range(max(0, c - 1), min(cols, c + 2)))

    vertex = {(r, c) for r in range(rows) for c in range(cols)
              if mask[r, c] and (full[r, c] or near_full(r, c))}
    tris = set()
    for r in range(rows - 1):
        for c in range(cols - 1):
            a, b, cc, d = (r, c), (r, c + 1), (r + 1, c + 1), (r + 1, c)
            there = [p for p in (a, b, cc, d) if p in vertex]
            if len(there) == 4:
                cand = [(a, b, cc), (a, cc, d)]
            elif len(there) == 3:
                cand = [tuple(there)]
            else:
                cand = []
            for t in cand:
                if any(full[p] for p in t):
                    tris.add(frozenset(t))
    return tris


def _signed_area(tri, res=1.0):
    (r0, c0), (r1, c1), (r2, c2) = tri
    return 0.5 * ((c1 - c0) * (r2 - r0) - (c2 - c0) * (r1 - r0)) * res * res


def test_one_heap_cell_makes_a_pyramid_down_to_the_bottom():
    h = np.zeros((5, 5))
    h[2, 2] = 0.01
    tris = markers.surface_triangles(h)
    # the 3 x 3 block around it: 4 squares, 8 triangles of which 6 touch the heap cell (the
    # other 2 would lie flat on the bottom)
    assert markers.surface_triangle_count(h) == 6 == len(tris)
    assert all((2, 2) in map(tuple, t) for t in tris)
    pts = markers.surface_mesh(h, (0.0, 0.0), 1.0)
    z = pts[:, 2]
    assert set(np.round(z, 12)) == {0.0, 0.01}          # rim cells sit on the bottom
    top = pts[z > 0]
    assert np.allclose(top[:, :2], [2.0, 2.0])            # x = col, y = row
    assert np.all(np.abs(pts[:, :2] - 2.0) <= 1.0)


def test_full_rectangle_is_two_triangles_per_square():
    h = np.full((4, 7), 0.02)
    assert markers.surface_triangle_count(h) == 2 * 3 * 6


def test_three_inside_corners_make_one_triangle():
    h = np.array([[0.01, 0.01], [0.01, np.nan]])         # upper right outside
    tris = markers.surface_triangles(h)
    assert len(tris) == 1
    assert {tuple(p) for p in tris[0]} == {(0, 0), (0, 1), (1, 0)}
    assert _signed_area(tris[0]) > 0


def test_empty_field_deletes_the_surface_and_keeps_the_rim():
    sim = Simulator({'initial': {'preset': 'none'}})
    c = sim.container
    h = convert.height_field_array(sim)
    assert markers.surface_triangle_count(h) == 0
    ma = markers.marker_array(h, c.origin, c.resolution, c.vertices, c.wall_height)
    surface, rim = ma.markers
    assert (surface.ns, surface.id, surface.action) == (markers.NS_SURFACE, 0, Marker.DELETE)
    assert (rim.ns, rim.id, rim.action) == (markers.NS_RIM, 0, Marker.ADD)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 7), st.integers(1, 7)),
              elements=st.sampled_from([0.0, 0.0, 0.003, 0.02, np.nan])))
def test_mesh_matches_the_rule_square_by_square(h):
    mask = np.isfinite(h)
    tris = markers.surface_triangles(h)
    got = {frozenset(map(tuple, t)) for t in tris}
    assert len(got) == len(tris)                          # no triangle twice
    assert got == _brute_force_triangles(np.nan_to_num(h), mask)
    full = mask & (np.nan_to_num(h) > 0)
    for t in tris:
        assert _signed_area(t) == pytest.approx(0.5)      # counter-clockwise from +z
        assert all(mask[r, c] for r, c in t)              # only inside cells
        assert any(full[r, c] for r, c in t)              # each touches the material


def test_default_scene_surface_follows_the_field():
    sim = Simulator({})
    c = sim.container
    h = convert.height_field_array(sim)
    m = markers.surface_marker(h, c.origin, c.resolution, c.wall_height, frame_id='pan')
    assert m.type == Marker.TRIANGLE_LIST and m.action == Marker.ADD
    assert m.header.frame_id == 'pan'
    n = markers.surface_triangle_count(h)
    assert n > 0 and len(m.points) == 3 * n == len(m.colors)
    pts = np.array([(p.x, p.y, p.z) for p in m.points])
    col = np.array([(k.r, k.g, k.b, k.a) for k in m.colors])
    # every vertex is a cell centre at that cell's height
    cols = np.rint((pts[:, 0] - c.origin[0]) / c.resolution).astype(int)
    rows = np.rint((pts[:, 1] - c.origin[1]) / c.resolution).astype(int)
    assert np.all(c.mask[rows, cols])
    assert np.allclose(pts[:, 2], sim.heights[rows, cols])
    # every cell with material is drawn
    assert {(r, cc) for r, cc in zip(rows, cols)} >= set(zip(*np.nonzero(sim.heights > 0)))
    # colours: a fixed ramp, brighter with height, the same height the same colour
    assert np.allclose(col, markers.height_colors(pts[:, 2], c.wall_height), atol=1e-6)
    order = np.argsort(pts[:, 2], kind='stable')
    assert np.all(np.diff(col[order, :3], axis=0) >= -1e-6)
    assert col[order[-1], 0] > col[order[0], 0]
    lo, hi = markers.HEIGHT_RAMP[0], markers.HEIGHT_RAMP[-1]
    assert np.allclose(markers.height_colors([0.0, c.wall_height, 9.0], c.wall_height)[:, :3],
                       [lo[1:], hi[1:], hi[1:]])


def test_rim_is_the_closed_polygon_at_the_wall_height():
    sim = Simulator({'container': {'shape': 'polygon',
                                   'vertices': [[-0.1, -0.05], [0.1, -0.05], [0.1, 0.05],
                                                [-0.1, 0.05]]},
                     'wall_height': 0.04})
    c = sim.container
    m = markers.rim_marker(c.vertices, c.wall_height, frame_id='pan')
    assert m.type == Marker.LINE_STRIP and m.scale.x == markers.RIM_LINE_WIDTH
    pts = np.array([(p.x, p.y, p.z) for p in m.points])
    assert len(pts) == len(c.vertices) + 1
    assert np.allclose(pts[:-1, :2], c.vertices) and np.allclose(pts[-1], pts[0])
    assert np.all(pts[:, 2] == 0.04)
    with pytest.raises(ValueError, match='polygon'):
        markers.rim_marker([[0.0, 0.0], [1.0, 0.0]], 0.04)


def test_serialize_round_trip_keeps_every_float():
    sim = Simulator({})
    c = sim.container
    h = convert.height_field_array(sim)
    ma = markers.marker_array(h, c.origin, c.resolution, c.vertices, c.wall_height,
                              frame_id='pan')
    back = deserialize_message(serialize_message(ma), MarkerArray)
    assert [(m.ns, m.id, m.type, m.action) for m in back.markers] == \
        [(m.ns, m.id, m.type, m.action) for m in ma.markers]
    for a, b in zip(ma.markers, back.markers):
        assert [(p.x, p.y, p.z) for p in a.points] == [(p.x, p.y, p.z) for p in b.points]
        assert b.pose.orientation.w == 1.0 and b.header.frame_id == 'pan'
    assert back.markers[0].scale.x == 1.0 and back.markers[1].scale.x == markers.RIM_LINE_WIDTH


def test_integer_inputs_do_not_turn_into_denormals():
    h = np.zeros((3, 3), dtype=np.int64)
    h[1, 1] = 1
    ma = markers.marker_array(h, (1, 2), 1, [[0, 0], [2, 0], [2, 2], [0, 2]], 3,
                              frame_id='f')
    back = deserialize_message(serialize_message(ma), MarkerArray)
    surface, rim = back.markers
    xs = sorted({p.x for p in surface.points})
    assert xs == [1.0, 2.0, 3.0]
    assert max(p.z for p in surface.points) == 1.0
    assert {p.z for p in rim.points} == {3.0}
    assert rim.points[1].x == 2.0


def test_from_grid_info_matches_the_array_call():
    sim = Simulator({})
    c = sim.container
    h = convert.height_field_array(sim)
    info = convert.grid_info_dict(sim, 'pan', 60.0)
    a = markers.marker_array_from_grid_info(h, info)
    b = markers.marker_array(h, c.origin, c.resolution, c.vertices, c.wall_height,
                             mask=c.mask, frame_id='pan')

    def content(ma):     # field by field: serialized bytes may differ in their padding
        return [(m.header.frame_id, m.ns, m.id, m.type, m.action, m.scale.x,
                 [(p.x, p.y, p.z) for p in m.points],
                 [(k.r, k.g, k.b, k.a) for k in m.colors]) for m in ma.markers]

    assert content(a) == content(b)
    assert content(a)[0][0] == 'pan' and len(content(a)[0][6]) > 0


# --- through the node: gib/markers as a subscriber gets it ----------------------------------
SQUARE = [-0.1, -0.08, 0.1, -0.08, 0.1, 0.08, -0.1, 0.08]


def _stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def test_node_markers_follow_the_field_and_the_rim_follows_the_polygon(ros_context, executor,
                                                                       spin_until):
    import json

    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    from gib_ros.core import quaternion_from_tilt
    from gib_ros.ros.simulator_node import make_simulator_node

    latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE)
    node = make_simulator_node({'container.shape': 'polygon', 'container.vertices': SQUARE,
                                'container.wall_height': 0.03, 'frame_id': 'pan',
                                'marker_rate_hz': 5, 'rate_hz': 60}, context=ros_context,
                               namespace='/mk')
    executor.add_node(node)
    probe = rclpy.create_node('marker_probe', namespace='/mk', context=ros_context)
    executor.add_node(probe)
    arrays, fields, infos, n_fields = [], {}, [], []

    def on_field(m):
        fields.setdefault(_stamp_ns(m.header), m)
        n_fields.append(1)
    probe.create_subscription(MarkerArray, 'gib/markers', arrays.append, latched)
    probe.create_subscription(Image, 'gib/height_field', on_field, reliable)
    probe.create_subscription(String, 'gib/grid_info', lambda m: infos.append(json.loads(m.data)),
                              latched)
    pub = probe.create_publisher(PoseStamped, 'container/pose', 10)
    assert spin_until(executor, lambda: arrays and infos)
    info = infos[-1]
    # tilt past the friction angle for 2 s: the pile slides, the field changes every step
    q = quaternion_from_tilt(0.0, 30.0)
    t_start = node.get_clock().now().nanoseconds
    n0 = len(arrays)
    end = time.monotonic() + 2.0
    spin_until(executor, lambda: (pub.publish(convert.pose_stamped(q)) or True)
               and time.monotonic() > end, timeout=20)
    moving = arrays[n0:]
    elapsed = (node.get_clock().now().nanoseconds - t_start) * 1e-9
    assert 3 <= len(moving) <= elapsed * 5 + 2            # at most marker_rate_hz
    for ma in arrays:
        surface, rim = ma.markers
        assert surface.header.frame_id == rim.header.frame_id == 'pan'
        field = fields[_stamp_ns(surface.header)]       # the field it was drawn from
        h = convert.image_to_heights(field)
        n = markers.surface_triangle_count(h)
        assert n > 0 and len(surface.points) == 3 * n == len(surface.colors)
        pts = np.array([(p.x, p.y, p.z) for p in surface.points])
        col = np.array([(k.r, k.g, k.b, k.a) for k in surface.colors])
        cols = np.rint((pts[:, 0] - info['origin'][0]) / info['resolution']).astype(int)
        rows = np.rint((pts[:, 1] - info['origin'][1]) / info['resolution']).astype(int)
        assert np.allclose(pts[:, 2], np.nan_to_num(h[rows, cols]), atol=1e-7)
        assert np.allclose(col, markers.height_colors(pts[:, 2], 0.03), atol=1e-6)
        ring = np.array([(p.x, p.y, p.z) for p in rim.points])
        assert np.allclose(ring[:-1, :2], np.reshape(SQUARE, (-1, 2)))
        assert np.allclose(ring[-1], ring[0]) and np.all(ring[:, 2] == 0.03)
    # each one shows a new state of the field
    assert len({_stamp_ns(ma.markers[0].header) for ma in moving}) == len(moving)
    # the field stops changing (paused): keep-alive fields go on, no new markers
    node.set_paused(True)
    spin_until(executor, lambda: False, timeout=0.3)
    n1, f1 = len(arrays), len(n_fields)
    assert not spin_until(executor, lambda: len(arrays) > n1, timeout=2.5)
    assert len(n_fields) > f1
    # a late joiner gets the picture of the latest field (transient local)
    late = []
    probe.create_subscription(MarkerArray, 'gib/markers', late.append, latched)
    assert spin_until(executor, lambda: late)
    assert _stamp_ns(late[-1].markers[0].header) == _stamp_ns(arrays[-1].markers[0].header)


def test_surface_marker_is_surface_mesh():
    """The marker's points are surface_mesh's, in order, and its colours height_colors' of
    them (float32, as ColorRGBA holds them)."""
    sim = Simulator({'initial': {'preset': 'pile', 'volume': 4e-4}})
    c = sim.container
    h = convert.height_field_array(sim)
    m = markers.surface_marker(h, c.origin, c.resolution, c.wall_height, mask=c.mask)
    pts = np.array([(p.x, p.y, p.z) for p in m.points])
    assert np.array_equal(pts, markers.surface_mesh(h, c.origin, c.resolution, c.mask))
    col = np.array([(k.r, k.g, k.b, k.a) for k in m.colors])
    assert np.array_equal(col, markers.height_colors(pts[:, 2], c.wall_height)
                          .astype(np.float32))
    assert len({tuple(k) for k in col}) <= markers.COLOR_LEVELS


def test_colours_are_the_ramp_at_the_nearest_level():
    wall = 0.05
    z = np.linspace(-0.01, 0.06, 1001)
    got = markers.height_colors(z, wall)
    stops = np.array(markers.HEIGHT_RAMP)
    t = np.clip(z / wall, 0.0, 1.0)
    exact = np.column_stack([np.interp(t, stops[:, 0], stops[:, k]) for k in (1, 2, 3)])
    slope = np.max(np.abs(np.diff(stops[:, 1:], axis=0)) / np.diff(stops[:, :1], axis=0))
    assert np.max(np.abs(got[:, :3] - exact)) <= slope * 0.5 / (markers.COLOR_LEVELS - 1) + 1e-12
    assert len({tuple(r) for r in got}) <= markers.COLOR_LEVELS
    assert np.all(got[:, 3] == 1.0)


def test_a_fine_field_is_drawn_on_a_coarser_grid_of_at_most_max_surface_cells():
    from gib_ros.ros import markers as m
    rows, cols = 145, 131
    h = np.fromfunction(lambda r, c: 0.001 * (r + 2 * c), (rows, cols))
    small, res, mask = m.display_grid(h, 0.002, np.ones((rows, cols), dtype=bool))
    assert small.size <= m.MAX_SURFACE_CELLS and mask.shape == small.shape
    k = round(res / 0.002)
    assert k > 1 and np.array_equal(small, h[::k, ::k])           # cell [0, 0] stays
    bigger = -(-rows // (k - 1)) * -(-cols // (k - 1))
    assert bigger > m.MAX_SURFACE_CELLS                             # the smallest such k
    same, res1, _ = m.display_grid(h[:40, :40], 0.002)
    assert res1 == 0.002 and same.shape == (40, 40)
    arr = m.marker_array(h, (0.0, 0.0), 0.002, [(0, 0), (1, 0), (1, 1)], 0.05)
    surface = arr.markers[0]
    assert len(surface.points) <= 6 * m.MAX_SURFACE_CELLS
