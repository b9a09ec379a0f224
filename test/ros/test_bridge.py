"""wiimote_bridge in one process: stdin lines (text or any bytes), the pace, end of input,
the reader thread's life, the Imu path."""
import io
import math
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from gib_ros.core import gravity_from_quaternion, tilt_from_gravity  # noqa: E402
from gib_ros.core.gravity import clamp_tilt  # noqa: E402
from gib_ros.ros import tilt  # noqa: E402
from gib_ros.ros.params import ParamError  # noqa: E402
from gib_ros.ros.wiimote_bridge import JOIN_TIMEOUT_S, make_bridge_node  # noqa: E402

from test_tilt import SENTINEL, _is_blank, stdin_bytes  # noqa: E402

# The tests' own QoS (not the module's constants): what a user's subscriber would ask for.
POSE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                      reliability=ReliabilityPolicy.RELIABLE)
IMU_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.BEST_EFFORT)


class SlowStream:
    """A stdin stand-in whose lines become readable only when released (like a pipe)."""

    def __init__(self):
        self._lines = []
        self._cv = threading.Condition()
        self._closed = False

    def feed(self, *lines, close=False):
        with self._cv:
            self._lines.extend(line + '\n' for line in lines)
            self._closed = self._closed or close
            self._cv.notify_all()

    def __iter__(self):
        return self

    def __next__(self):
        with self._cv:
            self._cv.wait_for(lambda: self._lines or self._closed, timeout=30)
            if self._lines:
                return self._lines.pop(0)
            raise StopIteration


class PoseProbe:
    def __init__(self, ctx, executor, namespace=None):
        self.node = rclpy.create_node('pose_probe', namespace=namespace, context=ctx)
        executor.add_node(self.node)
        self.poses = []
        self.node.create_subscription(PoseStamped, 'container/pose', self.poses.append,
                                      POSE_QOS)

    def tilt(self):
        q = self.poses[-1].pose.orientation
        return tilt_from_gravity(gravity_from_quaternion(q.x, q.y, q.z, q.w))

    def gravity(self):
        q = self.poses[-1].pose.orientation
        return gravity_from_quaternion(q.x, q.y, q.z, q.w)


def test_stdin_lines_become_poses_and_the_last_one_is_held(ros_context, executor, spin_until):
    lines = '# a script\n\n0 0\nnot a tilt\n10 -5\n1 2 3 4\n0 -0.5 0.866\n0 70\n'
    bridge = make_bridge_node({'rate_hz': 50.0, 'line_period_s': 0.0, 'max_tilt_deg': 40.0,
                               'frame_id': 'map'}, context=ros_context,
                              stream=io.StringIO(lines))
    executor.add_node(bridge)
    probe = PoseProbe(ros_context, executor)
    assert spin_until(executor, lambda: bridge.end_of_input and probe.poses)
    assert (bridge.accepted, bridge.bad_inputs) == (4, 2)
    # the last line asked for 70 deg: clamped to 40 deg, direction kept
    n = len(probe.poses)
    assert spin_until(executor, lambda: len(probe.poses) > n + 5)   # still publishing
    assert probe.tilt() == pytest.approx((0.0, 40.0), abs=1e-6)
    assert probe.poses[-1].header.frame_id == 'map'


def test_each_line_form_reaches_the_pose(ros_context, executor, spin_until):
    stream = SlowStream()
    bridge = make_bridge_node({'rate_hz': 100.0, 'line_period_s': 0.0}, context=ros_context,
                              stream=stream)
    executor.add_node(bridge)
    probe = PoseProbe(ros_context, executor)
    assert spin_until(executor, lambda: probe.poses)
    assert probe.tilt() == pytest.approx((0.0, 0.0))          # level before any input
    stream.feed('10 -5')
    assert spin_until(executor, lambda: probe.poses
                      and probe.tilt() == pytest.approx((10.0, -5.0), abs=1e-6))
    stream.feed('0.3 -0.2 9.7')                               # accelerometer: its direction
    a = (0.3, -0.2, 9.7)
    na = math.sqrt(sum(c * c for c in a))
    assert spin_until(executor, lambda: list(probe.gravity())
                      == pytest.approx([-c / na for c in a], abs=1e-9))
    stream.feed(close=True)
    assert spin_until(executor, lambda: bridge.end_of_input)


def test_piped_lines_play_at_the_line_period(ros_context, executor, spin_until):
    """Ten lines at 0.2 s each: part way through, only some have been consumed."""
    text = ''.join('%d 0\n' % (i + 1) for i in range(10))
    bridge = make_bridge_node({'line_period_s': 0.2}, context=ros_context,
                              stream=io.StringIO(text))
    executor.add_node(bridge)
    assert spin_until(executor, lambda: bridge.accepted >= 2)
    assert not bridge.end_of_input and bridge.accepted < 10      # not all at once
    assert spin_until(executor, lambda: bridge.end_of_input, timeout=15)
    assert bridge.accepted == 10


def _imu(ax, ay, az):
    m = Imu()
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = ax, ay, az
    m.orientation_covariance[0] = -1.0          # as wiimote_node: orientation not estimated
    return m


@pytest.fixture
def imu_rig(ros_context, executor):
    def make(**params):
        base = {'source': 'imu', 'rate_hz': 100.0}
        base.update(params)
        bridge = make_bridge_node(base, context=ros_context)
        executor.add_node(bridge)
        probe = PoseProbe(ros_context, executor)
        pub = probe.node.create_publisher(Imu, 'imu/data', IMU_QOS)
        return bridge, probe, pub
    return make


def _s(deg):
    return 9.81 * math.sin(math.radians(deg)), 9.81 * math.cos(math.radians(deg))


def test_imu_tilt_with_filter_and_shaking_rejected(imu_rig, executor, spin_until):
    bridge, probe, pub = imu_rig(**{'imu.lowpass_alpha': 1.0})
    s, c = _s(20)
    pub.publish(_imu(-s, 0.0, c))                            # pitch +20 deg
    assert spin_until(executor, lambda: bridge.accepted == 1)
    assert spin_until(executor, lambda: probe.poses
                      and probe.tilt() == pytest.approx((0.0, 20.0), abs=1e-6))
    pub.publish(_imu(0.0, 0.0, 25.0))                        # 2.5 g: shaking
    pub.publish(_imu(float('nan'), 0.0, 9.8))
    assert spin_until(executor, lambda: bridge.bad_inputs == 2)
    n = len(probe.poses)
    assert spin_until(executor, lambda: len(probe.poses) > n + 2)
    assert probe.tilt() == pytest.approx((0.0, 20.0), abs=1e-6)   # unchanged


def test_imu_low_pass_filter(imu_rig, executor, spin_until):
    bridge, probe, pub = imu_rig(**{'imu.lowpass_alpha': 0.5})
    pub.publish(_imu(0.0, 0.0, 9.81))
    assert spin_until(executor, lambda: bridge.accepted == 1)
    s, c = _s(30)
    pub.publish(_imu(-s, 0.0, c))
    assert spin_until(executor, lambda: bridge.accepted == 2)
    n = len(probe.poses)
    assert spin_until(executor, lambda: len(probe.poses) > n + 1)
    assert 10.0 < probe.tilt()[1] < 20.0                      # half way: filtered


def test_imu_axis_signs(imu_rig, executor, spin_until):
    bridge, probe, pub = imu_rig(**{'imu.lowpass_alpha': 1.0, 'imu.axis_signs': [-1, 1, -1]})
    s, c = _s(15)
    pub.publish(_imu(-s, 0.0, -c))        # a driver with x and z flipped, pitch +15 deg
    assert spin_until(executor, lambda: bridge.accepted == 1)
    n = len(probe.poses)
    assert spin_until(executor, lambda: len(probe.poses) > n + 1)
    assert probe.tilt() == pytest.approx((0.0, -15.0), abs=1e-6)


def test_bad_bridge_parameters_are_refused(ros_context):
    with pytest.raises(ParamError, match='imu.axis_signs'):
        make_bridge_node({'imu.axis_signs': [1.0, 2.0, 1.0]}, context=ros_context,
                         stream=io.StringIO(''))
    with pytest.raises(Exception, match='source'):
        make_bridge_node({'source': 'joystick'}, context=ros_context, stream=io.StringIO(''))


def _bytes_stream(data, chunk=7):
    """stdin as the node reads it: byte chunks split into lines by tilt.iter_lines."""
    buf = io.BytesIO(data)
    return tilt.iter_lines(lambda: buf.read(chunk))


def _wait_reader(bridge):
    bridge._thread.join(timeout=10)
    assert not bridge._thread.is_alive()


def test_huge_readings_and_invalid_utf8_do_not_end_the_reading(ros_context):
    """1e200 squared overflows and a 0xff byte is not UTF-8: the lines after still apply."""
    data = b'0 10\n1e200 1e200 1e200\n\xff\xfe 1 2\n0 0 1e308\n1e999 0 1\n0 20\n'
    bridge = make_bridge_node({'line_period_s': 0.0}, context=ros_context,
                              stream=_bytes_stream(data))
    try:
        _wait_reader(bridge)
        assert bridge.end_of_input
        assert (bridge.accepted, bridge.bad_inputs) == (4, 2)
        assert tilt_from_gravity(bridge.gravity) == pytest.approx((0.0, 20.0), abs=1e-9)
    finally:
        bridge.destroy_node()


def test_an_exception_while_applying_a_line_is_skipped(ros_context, monkeypatch):
    bridge = make_bridge_node({'line_period_s': 0.0}, context=ros_context,
                              stream=SlowStream())
    try:
        real = bridge._accept

        def flaky(g):
            if abs(tilt_from_gravity(g)[0] - 5.0) < 1e-9:
                raise RuntimeError('a bug in applying one line')
            real(g)
        monkeypatch.setattr(bridge, '_accept', flaky)
        bridge._stream.feed('5 0', '0 7', close=True)
        _wait_reader(bridge)
        assert (bridge.accepted, bridge.bad_inputs) == (1, 1)
        assert tilt_from_gravity(bridge.gravity) == pytest.approx((0.0, 7.0), abs=1e-9)
    finally:
        bridge.destroy_node()


@settings(max_examples=30, deadline=None)
@given(stdin_bytes(), st.integers(1, 64))
def test_the_reader_thread_survives_any_stdin(ros_context, data, chunk):
    """Whatever the bytes, the reader reaches the end and the last (valid) line is the pose;
    every line is counted once, as accepted or as bad."""
    lines = list(_bytes_stream(data, chunk))
    bridge = make_bridge_node({'line_period_s': 0.0, 'max_tilt_deg': 60.0},
                              context=ros_context, stream=_bytes_stream(data, chunk))
    try:
        _wait_reader(bridge)
        assert bridge.end_of_input
        blank = sum(1 for ln in lines if _is_blank(ln))
        assert bridge.accepted + bridge.bad_inputs + blank == len(lines)
        want = clamp_tilt(tilt.parse_tilt_line(SENTINEL).gravity(), 60.0)
        assert bridge.gravity == pytest.approx(tuple(want), abs=1e-12)
    finally:
        bridge.destroy_node()


def test_destroy_node_joins_the_reader(ros_context):
    """The reader waits out line_period_s on the stop event: destroy_node ends it and waits."""
    bridge = make_bridge_node({'line_period_s': 30.0}, context=ros_context,
                              stream=io.StringIO('0 5\n0 6\n'))
    assert bridge._thread.is_alive()
    bridge.destroy_node()
    assert not bridge._thread.is_alive()
    assert bridge.accepted == 1                 # the stop came before the second line


def test_destroy_node_does_not_hang_on_a_blocked_read(ros_context):
    """A read that never returns cannot be interrupted: the daemon reader is left behind
    after JOIN_TIMEOUT_S, and destroy_node returns."""
    stream = SlowStream()
    bridge = make_bridge_node({'line_period_s': 0.0}, context=ros_context, stream=stream)
    t = threading.Thread(target=bridge.destroy_node)
    t.start()
    t.join(timeout=JOIN_TIMEOUT_S + 10)
    alive = t.is_alive()
    stream.feed(close=True)                     # let the reader go
    assert not alive and bridge._thread.daemon


def test_counters_are_exact_under_concurrent_updates(ros_context):
    bridge = make_bridge_node({'source': 'imu'}, context=ros_context)
    try:
        g = (0.0, 0.0, -1.0)

        def work():
            for _ in range(2000):
                bridge._accept(g)
                bridge._count_bad()
        threads = [threading.Thread(target=work) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert (bridge.accepted, bridge.bad_inputs) == (8000, 8000)
    finally:
        bridge.destroy_node()


def test_a_failing_imu_reading_is_skipped_not_fatal(imu_rig, executor, spin_until,
                                                    monkeypatch):
    bridge, probe, pub = imu_rig(**{'imu.lowpass_alpha': 1.0})

    def broken(*a):
        raise ZeroDivisionError('a bug in the filter')
    monkeypatch.setattr(bridge.filter, 'update', broken)
    pub.publish(_imu(0.0, 0.0, 9.81))
    assert spin_until(executor, lambda: bridge.bad_inputs == 1)
    n = len(probe.poses)
    assert spin_until(executor, lambda: len(probe.poses) > n + 2)     # still publishing


@pytest.mark.parametrize('line', ['0 0', '30 -20', '0 0 1', '1 2 3', '0 90', '0 0 -1'])
def test_the_pose_message_survives_serialization(ros_context, line):
    """Every field a float64 on the wire (an int there would arrive as a denormal)."""
    bridge = make_bridge_node({'line_period_s': 0.0, 'max_tilt_deg': 90.0},
                              context=ros_context, stream=[line])
    try:
        _wait_reader(bridge)
        msg = bridge.pose_message()
        back = deserialize_message(serialize_message(msg), PoseStamped)
        assert back == msg
        q = back.pose.orientation
        assert list(gravity_from_quaternion(q.x, q.y, q.z, q.w)) == pytest.approx(
            list(bridge.gravity), abs=1e-12)
    finally:
        bridge.destroy_node()
