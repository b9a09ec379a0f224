"""gib/pause, gib/step and start_paused: Gazebo-style control of the simulation, as a client
sees it (services over DDS; the start_paused scene in a separate process)."""
import json
import signal

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from gib_ros.core import gravity_from_quaternion, quaternion_from_tilt  # noqa: E402
from gib_ros.ros import convert, params  # noqa: E402
from gib_ros.ros.simulator_node import build_simulator, make_simulator_node  # noqa: E402

from children import Child, script  # noqa: E402

RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                      reliability=ReliabilityPolicy.RELIABLE)
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                        reliability=ReliabilityPolicy.RELIABLE)
#: what a core event and a gib/collapse_events message share
EVENT_KEYS = ('kind', 'x', 'y', 'apex_height', 'radius', 'ratio', 'volume', 'steps', 'model')


@pytest.fixture
def spikes_file(tmp_path):
    """A loaded spike: a 5 cm central spike and ten lower ones around it (several collapse
    events in the first steps, all over before a client that joins late could hear them)."""
    c = build_simulator(params.defaults()).container
    h = np.zeros((c.ny, c.nx))
    h[c.ny // 2, c.nx // 2] = 0.05
    rng = np.random.default_rng(3)
    inside = np.argwhere(c.mask)
    for k in rng.choice(len(inside), 10, replace=False):
        h[tuple(inside[k])] = rng.uniform(0.02, 0.06)
    path = tmp_path / 'spikes.npy'
    np.save(path, h)
    return str(path)


def core_run(values, settle_steps=120, max_steps=5000):
    """What the core does with these node parameters on a level pan, stepped at the node's
    dt: (events as dicts, heights once it has been idle ``settle_steps`` steps)."""
    sim = build_simulator(dict(params.defaults(), **values))
    dt = 1.0 / sim_rate(values)
    events, idle = [], 0
    for _ in range(max_steps):
        res = sim.step(gravity=(0.0, 0.0, -1.0), dt=dt)
        events += [e.to_dict() for e in res.events]
        idle = idle + 1 if res.idle else 0
        if idle >= settle_steps:
            return events, np.array(sim.heights)
    raise AssertionError('the core did not settle in %d steps' % max_steps)


def sim_rate(values):
    return float(values.get('rate_hz', params.SPECS['rate_hz'].default))


def same_event(got, want):
    for k in EVENT_KEYS:
        if isinstance(want[k], float):
            if not got[k] == pytest.approx(want[k], rel=1e-12, abs=1e-15):
                return False
        elif got[k] != want[k]:
            return False
    return True


def call(executor, spin_until, client, request, timeout=20.0):
    assert spin_until(executor, client.service_is_ready, timeout=timeout)
    future = client.call_async(request)
    assert spin_until(executor, future.done, timeout=timeout)
    return future.result()


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_a_client_of_a_start_paused_process_gets_every_collapse_event(
        ros_context, executor, spin_until, spikes_file):
    """The node starts paused in its own process; a client subscribes, unpauses, and gets
    every event the core produces from those heights at that dt, in order, then the
    settled field the core ends on."""
    values = {'initial_heights': spikes_file}
    want, settled = core_run(values)
    assert len(want) >= 3 and [e['kind'] for e in want].count('collapse') >= 3
    ns = '/paused_proc'
    argv = [script('gib_simulator'), '--ros-args', '-r', '__ns:=' + ns, '-p',
            'start_paused:=true', '-p', 'initial_heights:=' + spikes_file, '-p',
            'keepalive_s:=0.2']
    with Child(argv) as proc:
        node = rclpy.create_node('paused_client', namespace=ns, context=ros_context)
        executor.add_node(node)
        events, fields = [], []
        sub = node.create_subscription(String, 'gib/collapse_events',
                                       lambda m: events.append(json.loads(m.data)),
                                       EVENTS_QOS)
        node.create_subscription(Image, 'gib/height_field', fields.append, RELIABLE)
        pause = node.create_client(SetBool, 'gib/pause')
        # connected: the events publisher matched, the paused node's keep-alive arrives
        assert spin_until(executor, lambda: (sub.get_publisher_count() >= 1 and fields)
                          or proc.proc.poll() is not None, timeout=60), proc.err
        assert proc.proc.poll() is None, proc.err
        assert events == []                        # paused: nothing has happened yet
        first = convert.image_to_heights(fields[0])
        assert np.array_equal(np.nan_to_num(first),
                              np.load(spikes_file).astype(np.float32))
        reply = call(executor, spin_until, pause, SetBool.Request(data=False))
        assert reply.success and reply.message == 'running at step 0', reply.message

        def settled_field():
            return fields and np.array_equal(
                np.nan_to_num(convert.image_to_heights(fields[-1])),
                settled.astype(np.float32))
        assert spin_until(executor, lambda: len(events) >= len(want) and settled_field(),
                          timeout=60), (len(events), len(want))
        assert proc.stop(signal.SIGINT) == 0, proc.err
    assert len(events) == len(want)
    assert [e['id'] for e in events] == list(range(len(want)))
    for got, w in zip(events, want):
        assert same_event(got, w), (got, w)


@pytest.fixture
def paused_node(ros_context, executor, spikes_file):
    node = make_simulator_node({'start_paused': True, 'initial_heights': spikes_file,
                                'keepalive_s': 0.1, 'rate_hz': 50}, context=ros_context,
                               namespace='/paused')
    executor.add_node(node)
    return node


class Client:
    def __init__(self, ros_context, executor, spin_until, ns):
        self.ex, self.spin_until = executor, spin_until
        self.node = rclpy.create_node('control_client', namespace=ns, context=ros_context)
        executor.add_node(self.node)
        self.fields = []
        self.node.create_subscription(Image, 'gib/height_field', self.fields.append, RELIABLE)
        self.pose_pub = self.node.create_publisher(PoseStamped, 'container/pose', RELIABLE)
        self.pause_cli = self.node.create_client(SetBool, 'gib/pause')
        self.step_cli = self.node.create_client(Trigger, 'gib/step')

    def pause(self, data):
        return call(self.ex, self.spin_until, self.pause_cli, SetBool.Request(data=data))

    def step(self):
        return call(self.ex, self.spin_until, self.step_cli, Trigger.Request())

    def new_field_after(self, stamp):
        """Spin until a field stamped after ``stamp`` (ns) arrives; return it."""
        def newer():
            return [f for f in self.fields if stamp_ns(f) > stamp]
        assert self.spin_until(self.ex, newer)
        return newer()[0]


def test_step_while_paused_advances_exactly_one_step(ros_context, executor, spin_until,
                                                     paused_node, spikes_file):
    node = paused_node
    client = Client(ros_context, executor, spin_until, '/paused')
    core = build_simulator(dict(params.defaults(), initial_heights=spikes_file))
    dt = 1.0 / 50
    assert spin_until(executor, lambda: len(client.fields) >= 3)    # keep-alive while paused
    assert node.steps == 0 and node.paused
    assert len({stamp_ns(f) for f in client.fields}) == 1           # one state, one stamp
    last = stamp_ns(client.fields[-1])
    for k in range(1, 4):
        reply = client.step()
        assert reply.success and reply.message.startswith('step %d:' % k), reply.message
        assert node.steps == k
        core.step(gravity=(0.0, 0.0, -1.0), dt=dt)
        field = client.new_field_after(last)
        assert np.array_equal(np.nan_to_num(convert.image_to_heights(field)),
                              core.heights.astype(np.float32))
        last = stamp_ns(field)
        # the keep-alive goes on with that stamp, and no more steps happen
        n = len(client.fields)
        assert spin_until(executor, lambda: len(client.fields) >= n + 2)
        assert {stamp_ns(f) for f in client.fields[n:]} == {last}
        assert node.steps == k


def test_poses_are_taken_while_paused_and_used_by_the_next_step(
        ros_context, executor, spin_until, paused_node, spikes_file):
    node = paused_node
    client = Client(ros_context, executor, spin_until, '/paused')
    q = quaternion_from_tilt(0.0, 30.0)
    g = tuple(float(c) for c in gravity_from_quaternion(*q))
    assert spin_until(executor, lambda: (client.pose_pub.publish(convert.pose_stamped(q))
                                         or True) and node.gravity == g)
    assert node.steps == 0
    assert spin_until(executor, lambda: client.fields)
    before = stamp_ns(client.fields[-1])
    core = build_simulator(dict(params.defaults(), initial_heights=spikes_file))
    core.step(gravity=g, dt=1.0 / 50)
    assert client.step().success
    field = client.new_field_after(before)
    assert np.array_equal(np.nan_to_num(convert.image_to_heights(field)),
                          core.heights.astype(np.float32))


def test_step_is_refused_while_running_and_pause_says_the_state(
        ros_context, executor, spin_until, paused_node):
    node = paused_node
    client = Client(ros_context, executor, spin_until, '/paused')
    reply = client.pause(True)
    assert reply.success and reply.message == 'already paused at step 0'
    reply = client.pause(False)
    assert reply.success and reply.message == 'running at step 0' and not node.paused
    assert spin_until(executor, lambda: node.steps >= 5)
    reply = client.step()
    assert not reply.success and 'running' in reply.message and 'gib/pause' in reply.message
    reply = client.pause(True)
    assert reply.success and reply.message.startswith('paused at step ') and node.paused
    n = node.steps
    assert reply.message == 'paused at step %d' % n
    s0 = len(client.fields)
    assert spin_until(executor, lambda: len(client.fields) >= s0 + 3)   # keep-alive only
    assert node.steps == n
    assert client.step().success and node.steps == n + 1


def test_start_paused_is_read_only(paused_node):
    r = paused_node.set_parameters([Parameter('start_paused', value=False)])[0]
    assert not r.successful and paused_node.paused


def test_reset_while_paused_publishes_the_initial_heights_and_steps_nothing(
        ros_context, executor, spin_until, paused_node, spikes_file):
    node = paused_node
    client = Client(ros_context, executor, spin_until, '/paused')
    for _ in range(3):
        assert client.step().success
    assert spin_until(executor, lambda: client.fields)
    last = max(stamp_ns(f) for f in client.fields)
    reset = client.node.create_client(Trigger, 'gib/reset')
    assert call(executor, spin_until, reset, Trigger.Request()).success
    field = client.new_field_after(last)               # a new state: a new stamp
    assert np.array_equal(np.nan_to_num(convert.image_to_heights(field)),
                          np.load(spikes_file).astype(np.float32))
    assert node.steps == 3 and node.paused


def test_step_on_pose_does_not_step_while_paused(ros_context, executor, spin_until):
    node = make_simulator_node({'start_paused': True, 'step_on_pose': True},
                               context=ros_context, namespace='/paused_sop')
    executor.add_node(node)
    client = Client(ros_context, executor, spin_until, '/paused_sop')
    q = quaternion_from_tilt(0.0, 10.0)
    assert spin_until(executor, lambda: (client.pose_pub.publish(convert.pose_stamped(q))
                                         or True) and node.gravity[0] > 0.1)
    for _ in range(5):
        client.pose_pub.publish(convert.pose_stamped(q))
    spin_until(executor, lambda: False, timeout=0.5)
    assert node.steps == 0
    assert client.pause(False).success
    client.pose_pub.publish(convert.pose_stamped(q))
    assert spin_until(executor, lambda: node.steps > 0)
