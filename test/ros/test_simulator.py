"""gib_simulator in one process: topics, events, parameters, bad poses, namespaces, reset."""
import json
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,  # noqa: E402
                       ReliabilityPolicy)
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from gib_ros.core import Scene, Simulator, quaternion_from_tilt  # noqa: E402
from gib_ros.ros import convert, params  # noqa: E402
from gib_ros.ros.simulator_node import GibSimulatorNode, make_simulator_node  # noqa: E402

# The tests' own QoS, as the README promises them to a user (not the module's constants).
FIELD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE)
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                        reliability=ReliabilityPolicy.RELIABLE)
GRID_INFO_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
POSE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)

EVENT_FIELDS = {'kind', 'id', 'stamp', 'x', 'y', 'apex_height', 'radius', 'ratio', 'volume',
                'steps', 'model'}


class Probe:
    """A node that publishes poses and records what the simulator publishes."""

    def __init__(self, ctx, executor, namespace=None, name='probe'):
        self.node = rclpy.create_node(name, namespace=namespace, context=ctx)
        executor.add_node(self.node)
        self.fields, self.events, self.infos = [], [], []
        self.node.create_subscription(Image, 'gib/height_field', self.fields.append,
                                      FIELD_QOS)
        self.node.create_subscription(String, 'gib/collapse_events',
                                      lambda m: self.events.append(json.loads(m.data)),
                                      EVENTS_QOS)
        self.pose_pub = self.node.create_publisher(PoseStamped, 'container/pose', POSE_QOS)

    def listen_grid_info(self):
        self.node.create_subscription(String, 'gib/grid_info',
                                      lambda m: self.infos.append(json.loads(m.data)),
                                      GRID_INFO_QOS)

    def send(self, q):
        self.pose_pub.publish(convert.pose_stamped(q))


def centroid_x(heights, info):
    xs = info['origin'][0] + info['resolution'] * np.arange(info['width'])
    h = np.nan_to_num(np.asarray(heights, dtype=float))
    return float((h * xs[None, :]).sum() / h.sum())


@pytest.fixture(scope='module')
def default_sim():
    return Simulator(Scene.from_dict(params.scene_dict(params.defaults())))


@pytest.fixture
def layer_file(tmp_path, default_sim):
    """A flat 1 cm layer over the -x half of the default pan: at rest when level, slides to +x
    when tilted past the friction angle (a layer over the whole bottom is held by the wall
    and does not slide)."""
    path = tmp_path / 'layer.npy'
    c = default_sim.container
    x, _ = c.grid_xy()
    np.save(path, np.where(c.mask & (x < c.centre[0]), 0.01, 0.0))
    return str(path)


def test_height_field_volume_matches_the_core(ros_context, executor, spin_until, default_sim):
    node = make_simulator_node({'rate_hz': 100}, context=ros_context)
    executor.add_node(node)
    probe = Probe(ros_context, executor)
    assert spin_until(executor, lambda: probe.fields)
    msg = probe.fields[0]
    assert (msg.encoding, msg.is_bigendian, msg.header.frame_id) == ('32FC1', 0, 'container')
    c = node.simulator.container
    assert (msg.height, msg.width, msg.step) == (c.ny, c.nx, 4 * c.nx)
    assert msg.header.stamp.sec > 0
    h = convert.image_to_heights(msg)
    assert np.isnan(h[~c.mask]).all() and np.isfinite(h[c.mask]).all()
    assert convert.field_volume(h, c.resolution) == pytest.approx(default_sim.volume, rel=1e-6)


def test_a_tilt_moves_the_material(ros_context, executor, spin_until, layer_file):
    node = make_simulator_node({'rate_hz': 100, 'initial_heights': layer_file},
                               context=ros_context)
    executor.add_node(node)
    probe = Probe(ros_context, executor)
    assert spin_until(executor, lambda: probe.fields)
    info = convert.grid_info_dict(node.simulator, 'container', 100.0)
    level = convert.image_to_heights(probe.fields[-1])
    assert centroid_x(level, info) < -0.03
    # Pitch 25 deg (past the friction angle) lowers the +x edge: the layer slides to +x.
    q = quaternion_from_tilt(0.0, 25.0)
    assert spin_until(executor, lambda: (probe.send(q) or True) and node.gravity[0] > 0.4)
    steps = node.steps
    assert spin_until(executor, lambda: node.steps > steps + 40)
    n = len(probe.fields)
    assert spin_until(executor, lambda: len(probe.fields) > n)
    tilted = convert.image_to_heights(probe.fields[-1])
    assert centroid_x(tilted, info) > centroid_x(level, info) + 0.01
    assert not np.allclose(np.nan_to_num(tilted), np.nan_to_num(level))


def test_grid_info_reaches_a_late_subscriber(ros_context, executor, spin_until):
    node = make_simulator_node({'frame_id': 'pan', 'material': 'dry_rice'}, context=ros_context)
    executor.add_node(node)
    assert spin_until(executor, lambda: node.steps > 5)   # published long before we listen
    late = Probe(ros_context, executor, name='late')
    late.listen_grid_info()
    assert spin_until(executor, lambda: late.infos)
    info = late.infos[-1]
    c = node.simulator.container
    assert info['frame_id'] == 'pan'
    assert (info['width'], info['height'], info['resolution']) == (c.nx, c.ny, c.resolution)
    assert info['origin'] == pytest.approx(list(c.origin))
    assert np.asarray(info['polygon']) == pytest.approx(np.asarray(c.vertices))
    assert info['wall_height'] == pytest.approx(c.wall_height)
    assert info['material']['name'] == 'dry_rice'
    assert info['material']['angle_of_repose_deg'] == pytest.approx(
        node.simulator.material.angle_of_repose_deg)
    assert info['collapse_model'] == 'ts'
    assert info['rate_hz'] == 60.0 and type(info['rate_hz']) is float
    # re-sent on change
    n = len(late.infos)
    assert node.set_parameters([Parameter('collapse_model', value='local')])[0].successful
    assert spin_until(executor, lambda: len(late.infos) > n)
    assert late.infos[-1]['collapse_model'] == 'local'
    n = len(late.infos)
    assert node.set_parameters([Parameter('rate_hz', value=90)])[0].successful
    assert spin_until(executor, lambda: len(late.infos) > n)
    assert late.infos[-1]['rate_hz'] == 90.0


@pytest.fixture
def spike_file(tmp_path, default_sim):
    c = default_sim.container
    h = np.zeros((c.ny, c.nx))
    h[c.ny // 2, c.nx // 2] = 0.05
    path = tmp_path / 'spike.npy'
    np.save(path, h)
    return path, h


def test_spike_from_initial_heights_collapses_with_full_events(ros_context, executor,
                                                               spin_until, spike_file):
    path, h = spike_file
    node = make_simulator_node({'initial_heights': str(path)}, context=ros_context)
    probe = Probe(ros_context, executor)
    executor.add_node(node)
    assert node.simulator.heights.max() == pytest.approx(0.05)
    assert spin_until(executor, lambda: probe.events)
    ev = probe.events[0]
    assert EVENT_FIELDS <= set(ev)
    assert ev['kind'] == 'collapse' and ev['model'] == 'ts'
    assert ev['apex_height'] == pytest.approx(0.05)
    assert ev['ratio'] < 1.0 and ev['volume'] > 0 and ev['steps'] >= 1 and ev['radius'] > 0
    assert isinstance(ev['id'], int) and ev['stamp'] > 0
    c = node.simulator.container
    i, j = np.unravel_index(np.argmax(h), h.shape)
    assert ev['x'] == pytest.approx(c.origin[0] + j * c.resolution, abs=c.resolution)
    assert ev['y'] == pytest.approx(c.origin[1] + i * c.resolution, abs=c.resolution)


def test_spill_events_when_poured(ros_context, executor, spin_until):
    node = make_simulator_node({}, context=ros_context)
    probe = Probe(ros_context, executor)
    executor.add_node(node)
    q = quaternion_from_tilt(0.0, 75.0)          # well past the angle of repose: it pours
    assert spin_until(executor, lambda: (probe.send(q) or True)
                      and any(e['kind'] == 'spill' for e in probe.events), timeout=20)
    spill = next(e for e in probe.events if e['kind'] == 'spill')
    assert EVENT_FIELDS <= set(spill)
    assert spill['volume'] > 0 and spill['x'] is None and spill['ratio'] is None
    ids = [e['id'] for e in probe.events]
    assert ids == sorted(set(ids))


@pytest.mark.parametrize('name, value', [
    ('container.radius', -0.1), ('resolution', 0.0), ('rate_hz', 0.0),
    ('container.shape', 'hexagon'), ('collapse_model', 'fast'), ('material', 'gravel'),
    ('container.vertices', [0.0, 0.0, 0.1, 0.0]), ('initial_heights', '/no/such.npy'),
    ('frame_id', ''), ('step_on_pose', True)])
def test_bad_parameters_are_refused_at_run_time(ros_context, executor, name, value):
    node = make_simulator_node({}, context=ros_context)
    executor.add_node(node)
    sim, before = node.simulator, node.values
    heights = np.array(sim.heights)
    shape_first = ([Parameter('container.shape', value='polygon')]
                   if name == 'container.vertices' else [])
    results = node.set_parameters_atomically(shape_first + [Parameter(name, value=value)])
    assert not results.successful
    assert name in results.reason or name == 'step_on_pose'
    assert node.simulator is sim and node.values == before
    assert np.array_equal(sim.heights, heights)
    assert node.get_parameter(name).value == before[name]


def test_non_convex_polygon_refused_naming_vertices(ros_context, executor):
    node = make_simulator_node({}, context=ros_context)
    executor.add_node(node)
    bad = [0.0, 0.0, 0.2, 0.0, 0.02, 0.02, 0.0, 0.2]     # a dart: not convex
    r = node.set_parameters_atomically([Parameter('container.shape', value='polygon'),
                                        Parameter('container.vertices', value=bad)])
    assert not r.successful and 'container.vertices' in r.reason


def test_good_parameter_changes_apply(ros_context, executor):
    node = make_simulator_node({}, context=ros_context)
    executor.add_node(node)
    for _ in range(3):
        node.step_once()
    h = np.array(node.simulator.heights)
    assert node.set_parameters([Parameter('material', value='sand')])[0].successful
    assert node.simulator.material.name == 'sand'
    assert np.array_equal(node.simulator.heights, h)        # same grid: heights kept
    square = [-0.1, -0.1, 0.1, -0.1, 0.1, 0.1, -0.1, 0.1]
    r = node.set_parameters_atomically([Parameter('container.shape', value='polygon'),
                                        Parameter('container.vertices', value=square),
                                        Parameter('resolution', value=0.01)])
    assert r.successful, r.reason
    c = node.simulator.container
    assert (c.nx, c.ny, c.n_cells) == (20, 20, 400)
    assert node.set_parameters([Parameter('rate_hz', value=200.0)])[0].successful


def test_bad_quaternions_are_skipped_with_a_warning(ros_context, executor, spin_until):
    node = make_simulator_node({'rate_hz': 100}, context=ros_context)
    probe = Probe(ros_context, executor)
    executor.add_node(node)
    logs = []
    probe.node.create_subscription(Log, '/rosout', logs.append, 100)
    good = quaternion_from_tilt(0.0, 5.0)
    assert spin_until(executor, lambda: (probe.send(good) or True) and node.gravity[0] > 0.05)
    g = node.gravity
    probe.send((float('nan'), 0.0, 0.0, 1.0))
    probe.send((0.0, 0.0, 0.0, 0.0))
    assert spin_until(executor, lambda: node.bad_poses >= 2)
    steps = node.steps
    assert spin_until(executor, lambda: node.steps > steps + 10)     # keeps stepping
    assert node.gravity == g                                         # pose unchanged
    assert spin_until(executor, lambda: any('quaternion' in m.msg and m.level == 30
                                            for m in logs))


def test_two_namespaces_are_independent(ros_context, executor, spin_until, layer_file):
    layer = {'initial_heights': layer_file}
    a = make_simulator_node(layer, namespace='/left', context=ros_context)
    b = make_simulator_node(layer, namespace='/right', context=ros_context)
    executor.add_node(a)
    executor.add_node(b)
    pa = Probe(ros_context, executor, namespace='/left')
    pb = Probe(ros_context, executor, namespace='/right')
    q = quaternion_from_tilt(0.0, 25.0)
    assert spin_until(executor, lambda: (pa.send(q) or True) and a.gravity[0] > 0.4)
    steps = a.steps
    assert spin_until(executor, lambda: a.steps > steps + 20 and pa.fields and pb.fields)
    assert b.gravity == (0.0, 0.0, -1.0)
    assert not np.array_equal(a.simulator.heights, b.simulator.heights)
    assert np.array_equal(b.simulator.heights, b.simulator.scene.initial)   # untouched
    assert pb.fields[-1].header.frame_id == 'container'
    assert pa.node.count_publishers('/left/gib/height_field') == 1


def test_reset_service_restores_the_initial_heights(ros_context, executor, spin_until):
    node = make_simulator_node({}, context=ros_context)
    executor.add_node(node)
    client_node = rclpy.create_node('reset_client', context=ros_context)
    executor.add_node(client_node)
    initial = np.array(node.simulator.heights)
    probe = Probe(ros_context, executor)
    q = quaternion_from_tilt(0.0, 30.0)
    assert spin_until(executor, lambda: (probe.send(q) or True) and node.gravity[0] > 0.3)
    steps = node.steps
    assert spin_until(executor, lambda: node.steps > steps + 20)
    assert not np.array_equal(node.simulator.heights, initial)
    probe.send((0.0, 0.0, 0.0, 1.0))
    assert spin_until(executor, lambda: node.gravity == pytest.approx((0.0, 0.0, -1.0)))
    client = client_node.create_client(Trigger, 'gib/reset')
    assert spin_until(executor, client.service_is_ready)
    future = client.call_async(Trigger.Request())
    assert spin_until(executor, future.done)
    assert future.result().success
    assert node.simulator.volume == pytest.approx(node.simulator.initial_volume)
    assert node.simulator.spilled == 0.0


def test_keepalive_republishes_an_unchanged_field(ros_context, executor, spin_until,
                                                  layer_file):
    node = make_simulator_node({'initial_heights': layer_file, 'keepalive_s': 0.2,
                                'rate_hz': 100}, context=ros_context)   # level: never moves
    probe = Probe(ros_context, executor)
    executor.add_node(node)
    assert spin_until(executor, lambda: probe.fields)
    t0, n0, s0 = time.monotonic(), len(probe.fields), node.steps
    assert spin_until(executor, lambda: node.steps >= s0 + 100)
    elapsed = time.monotonic() - t0
    sent = len(probe.fields) - n0
    # nothing moves and the pose never changes: one field per keepalive_s, not one per step
    assert sent >= 1
    assert sent <= elapsed / 0.2 + 2 and sent < (node.steps - s0) / 2


def test_resolution_auto_picks_the_cores_choice(ros_context):
    node = make_simulator_node({'resolution_auto': True}, context=ros_context)
    try:
        from gib_ros.eval.auto_resolution import resolve
        expected = resolve({'resolution': 'auto'})['resolution']
        assert node.simulator.container.resolution == pytest.approx(expected)
        assert node.simulator.container.resolution != pytest.approx(0.013)
    finally:
        node.destroy_node()


def test_publishers_have_the_documented_qos(ros_context, executor, spin_until):
    node = make_simulator_node({}, context=ros_context, namespace='/qos')
    executor.add_node(node)
    want = {'/qos/gib/height_field': (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 5),
            '/qos/gib/grid_info': (ReliabilityPolicy.RELIABLE,
                                   DurabilityPolicy.TRANSIENT_LOCAL, 1),
            '/qos/gib/collapse_events': (ReliabilityPolicy.RELIABLE,
                                         DurabilityPolicy.VOLATILE, 200)}
    for topic, (rel, dur, depth) in want.items():
        assert spin_until(executor, lambda: node.get_publishers_info_by_topic(topic))
        q = node.get_publishers_info_by_topic(topic)[0].qos_profile
        assert (q.reliability, q.durability) == (rel, dur), topic
        assert q.history in (HistoryPolicy.KEEP_LAST, HistoryPolicy.UNKNOWN)
    subs = node.get_subscriptions_info_by_topic
    assert spin_until(executor, lambda: subs('/qos/container/pose'))
    sub = subs('/qos/container/pose')[0].qos_profile
    assert sub.reliability == ReliabilityPolicy.BEST_EFFORT


@pytest.fixture
def south_file(tmp_path, default_sim):
    """A 5 mm layer on the rows of smallest y only (y < -0.04 m): level it stays put, and
    flipped rows would put it north."""
    c = default_sim.container
    ys = c.origin[1] + c.resolution * np.arange(c.ny)
    h = np.where(c.mask & (ys[:, None] < -0.04), 0.005, 0.0)
    path = tmp_path / 'south.npy'
    np.save(path, h)
    return str(path), h


def _raw_rows(msg):
    """The image as rows of float32, read here from the bytes (not with convert)."""
    assert msg.encoding == '32FC1' and not msg.is_bigendian
    rows = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)
    return rows[:, :4 * msg.width].copy().view('<f4')


def test_image_row_0_is_the_smallest_y(ros_context, executor, spin_until, south_file):
    path, h = south_file
    node = make_simulator_node({'initial_heights': path}, context=ros_context)
    probe = Probe(ros_context, executor)
    probe.listen_grid_info()
    executor.add_node(node)
    assert spin_until(executor, lambda: probe.fields and probe.infos)
    img, info = _raw_rows(probe.fields[-1]), probe.infos[-1]
    c = node.simulator.container
    assert np.array_equal(np.nan_to_num(img), h.astype('<f4'))
    assert np.isnan(img[~c.mask]).all()
    ys = info['origin'][1] + info['resolution'] * np.arange(info['height'])
    mass = np.nan_to_num(img).sum(axis=1)
    assert (mass * ys).sum() / mass.sum() < -0.04      # the layer is where y is smallest


def test_integers_for_float_parameters_at_start_up(ros_context):
    """parameter_overrides as rclpy gets them from a params file: plain ints."""
    node = GibSimulatorNode(context=ros_context, parameter_overrides=[
        Parameter('rate_hz', value=30), Parameter('keepalive_s', value=2),
        Parameter('container.shape', value='polygon'),
        Parameter('container.vertices', value=[-3, -3, 3, -3, 3, 3, -3, 3]),
        Parameter('resolution', value=1)])
    try:
        v = node.values
        assert v['rate_hz'] == 30.0 and type(v['rate_hz']) is float
        assert type(node.get_parameter('keepalive_s').value) is float
        assert node.get_parameter('container.vertices').type_ == Parameter.Type.DOUBLE_ARRAY
        assert node.simulator.container.n_cells == 36
    finally:
        node.destroy_node()


def test_integers_for_float_parameters_at_run_time(ros_context, executor, spin_until):
    node = make_simulator_node({}, context=ros_context, namespace='/ints')
    executor.add_node(node)
    assert node.set_parameters([Parameter('rate_hz', value=120)])[0].successful
    assert node.get_parameter('rate_hz').value == 120.0
    assert type(node.values['rate_hz']) is float
    assert not node.set_parameters([Parameter('rate_hz', value=5000)])[0].successful
    assert not node.set_parameters([Parameter('container.sides', value=8.0)])[0].successful
    # over the wire, as `ros2 param set /ints/gib_simulator keepalive_s 3` sends it
    client_node = rclpy.create_node('param_client', context=ros_context)
    executor.add_node(client_node)
    client = client_node.create_client(SetParameters, '/ints/gib_simulator/set_parameters')
    assert spin_until(executor, client.service_is_ready)
    req = SetParameters.Request(parameters=[ParameterMsg(
        name='keepalive_s', value=ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                                 integer_value=3))])
    future = client.call_async(req)
    assert spin_until(executor, future.done)
    assert future.result().results[0].successful, future.result().results[0].reason
    assert node.values['keepalive_s'] == 3.0 and type(node.values['keepalive_s']) is float


def test_initial_heights_changed_at_run_time_replace_the_heights(ros_context, executor,
                                                                 layer_file, south_file):
    node = make_simulator_node({}, context=ros_context)
    executor.add_node(node)
    for _ in range(3):
        node.step_once()
    assert node.set_parameters([Parameter('initial_heights', value=layer_file)])[0].successful
    assert np.array_equal(node.simulator.heights, np.load(layer_file))      # same grid
    path, h = south_file
    assert node.set_parameters([Parameter('initial_heights', value=path)])[0].successful
    assert np.array_equal(node.simulator.heights, h)
    node.step_once()
    assert node.set_parameters([Parameter('initial_heights', value='')])[0].successful
    assert node.simulator.volume == pytest.approx(Simulator(Scene.from_dict(
        params.scene_dict(params.defaults()))).volume)


def test_a_bad_scene_is_refused_with_the_cores_reason(ros_context, executor, tmp_path):
    node = make_simulator_node({}, context=ros_context)
    executor.add_node(node)
    sim = node.simulator
    np.save(tmp_path / 'neg.npy', -np.ones(sim.heights.shape))
    r = node.set_parameters([Parameter('initial_heights', value=str(tmp_path / 'neg.npy'))])[0]
    assert not r.successful and 'initial_heights' in r.reason and 'negative' in r.reason
    assert node.simulator is sim and node.get_parameter('initial_heights').value == ''


def test_a_rate_change_retimes_the_timer(ros_context, executor, spin_until):
    node = make_simulator_node({'rate_hz': 1.0}, context=ros_context)
    executor.add_node(node)
    assert node.set_parameters([Parameter('rate_hz', value=500.0)])[0].successful
    assert node._timer.timer_period_ns == 2_000_000        # as rcl has it
    s0 = node.steps
    # at the old 1 Hz this would take 30 s; the timeout only bounds a broken build
    assert spin_until(executor, lambda: node.steps >= s0 + 30, timeout=8)


def test_a_rate_change_restarts_a_paused_timer(ros_context, executor, spin_until):
    node = make_simulator_node({'rate_hz': 200.0}, context=ros_context)
    executor.add_node(node)
    node.pause_timer()
    assert node.set_parameters([Parameter('rate_hz', value=400.0)])[0].successful
    s0 = node.steps
    assert spin_until(executor, lambda: node.steps >= s0 + 5)


def test_a_frame_change_resends_grid_info(ros_context, executor, spin_until):
    node = make_simulator_node({}, context=ros_context)
    probe = Probe(ros_context, executor)
    probe.listen_grid_info()
    executor.add_node(node)
    assert spin_until(executor, lambda: probe.infos)
    assert probe.infos[-1]['frame_id'] == 'container'
    assert node.set_parameters([Parameter('frame_id', value='skillet')])[0].successful
    assert spin_until(executor, lambda: probe.infos[-1]['frame_id'] == 'skillet')
    assert spin_until(executor, lambda: probe.fields
                      and probe.fields[-1].header.frame_id == 'skillet')


@pytest.mark.parametrize('on_pose', [True, False])
def test_step_on_pose(ros_context, executor, spin_until, on_pose):
    node = make_simulator_node({'step_on_pose': on_pose}, context=ros_context)
    node.pause_timer()
    probe = Probe(ros_context, executor)
    executor.add_node(node)
    q = quaternion_from_tilt(0.0, 10.0)
    assert spin_until(executor, lambda: (probe.send(q) or True) and node.gravity[0] > 0.1)
    s0 = node.steps
    for _ in range(5):
        probe.send(quaternion_from_tilt(0.0, 10.0))
    if on_pose:
        assert spin_until(executor, lambda: node.steps >= s0 + 3)
    else:                           # the timer is paused: a pose alone never steps
        end = time.monotonic() + 0.5
        spin_until(executor, lambda: time.monotonic() > end)
        assert node.steps == s0 == 0


def test_kernels_are_warmed_up_before_the_pose_subscription(ros_context, monkeypatch):
    from gib_ros.ros import simulator_node
    order = []
    real_warm_up, real_subscribe = simulator_node.warm_up, GibSimulatorNode.create_subscription

    def warm_up():
        order.append('warm_up')
        return real_warm_up()

    def create_subscription(self, msg_type, topic, *args, **kwargs):
        order.append(topic)
        return real_subscribe(self, msg_type, topic, *args, **kwargs)

    monkeypatch.setattr(simulator_node, 'warm_up', warm_up)
    monkeypatch.setattr(GibSimulatorNode, 'create_subscription', create_subscription)
    node = make_simulator_node({}, context=ros_context)
    try:
        assert order[:2] == ['warm_up', 'container/pose']
    finally:
        node.destroy_node()
