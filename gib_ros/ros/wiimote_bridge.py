"""wiimote_bridge: publishes ``container/pose`` (geometry_msgs/PoseStamped) from stdin lines or
from a Wiimote's sensor_msgs/Imu (as joystick_drivers/wiimote ``wiimote_node`` publishes it).

* ``source: stdin`` - each line is ``roll pitch`` (deg, REP 103) or ``ax ay az`` (an
  accelerometer reading; its direction is the tilt). Blank lines and ``#`` comments are
  skipped; a bad line (not numbers, invalid UTF-8, too long, anything that fails) is logged
  with its number (throttled) and skipped, and reading goes on. stdin is read as bytes from
  its file descriptor. Lines are consumed at one per ``line_period_s``; at end of input the
  last pose keeps being published. A line ``tool x y [z [yaw]]`` (m, m, m, deg) puts the
  tool there: from then on ``tool/pose`` (frame ``tool_frame_id``, the container frame) is
  published at ``rate_hz`` too, until ``tool off``.
* ``source: imu`` - subscribes ``imu/data``: linear_acceleration in m/s^2 including gravity
  (flat at rest z ~ +9.81), orientation ignored (the driver does not estimate it). Shaking
  (|a| off 1 g by more than ``imu.tolerance``) is rejected; the direction is low-pass
  filtered (``imu.lowpass_alpha``); ``imu.axis_signs`` fixes each axis' sign.

The pose is published at ``rate_hz`` (level until the first input), tilt clamped to
``max_tilt_deg``. Parsing, the pace and the Imu filter are gib_ros.ros.tilt; the tilt maths
(clamp, orientation) is the core's gib_ros.core.gravity.
"""
import functools
import os
import sys
import threading

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

from gib_ros.core.gravity import LEVEL_GRAVITY, clamp_tilt, quaternion_from_gravity

from . import convert, tilt
from .params import BRIDGE_PARAMS, BRIDGE_SPECS, check_bridge
from .rosutil import declare_specs, one_line, overrides, run_node

NODE_NAME = 'wiimote_bridge'
QOS_POSE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)
QOS_IMU = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
#: How long destroy_node() waits for the stdin reader (a blocking read cannot be interrupted,
#: so the reader is a daemon thread and is left behind after this).
JOIN_TIMEOUT_S = 1.0
_READ_CHUNK = 65536


def stdin_lines():
    """Lines of the process' stdin as bytes, read from the file descriptor (no text decoding,
    no Python-level buffer lock: a strict-UTF-8 stdin or a read left blocked at exit cannot
    break it). None if the process has no stdin."""
    try:
        fd = sys.stdin.fileno()
    except (AttributeError, OSError, ValueError):
        return None
    return tilt.iter_lines(functools.partial(os.read, fd, _READ_CHUNK))


class WiimoteBridgeNode(Node):
    """The bridge. ``stream`` (an iterable of str or bytes lines) replaces stdin (tests)."""

    def __init__(self, node_name=NODE_NAME, *, namespace=None, context=None,
                 parameter_overrides=None, stream=None):
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides)
        self._stop = threading.Event()
        self._thread = None
        try:
            self._values = declare_specs(self, BRIDGE_PARAMS)
            check_bridge(self._values)
        except Exception:
            self.destroy_node()
            raise
        v = self._values
        self._lock = threading.Lock()
        self._gravity = clamp_tilt(LEVEL_GRAVITY, v['max_tilt_deg'])
        self._accepted = 0          # input lines / Imu readings used
        self._bad_inputs = 0        # lines / readings skipped
        self.end_of_input = False   # stdin source: the stream ended
        self._tool = None           # the last tool line's pose (None: not publishing)
        self._pub = self.create_publisher(PoseStamped, 'container/pose', QOS_POSE)
        self._tool_pub = self.create_publisher(PoseStamped, 'tool/pose', QOS_POSE)
        self._timer = self.create_timer(1.0 / v['rate_hz'], self.publish_pose)
        self.filter = None
        self.get_logger().info('wiimote_bridge: source %s, %.0f Hz, max tilt %.0f deg'
                               % (v['source'], v['rate_hz'], v['max_tilt_deg']))
        if v['source'] == 'stdin':
            self._stream = stdin_lines() if stream is None else stream
            self._thread = threading.Thread(target=self._read_stream, name='stdin-reader',
                                            daemon=True)
            self._thread.start()
        else:
            self.filter = tilt.ImuTiltFilter(v['imu.lowpass_alpha'], v['imu.tolerance'],
                                             v['imu.axis_signs'], v['imu.gravity'])
            self._sub = self.create_subscription(Imu, 'imu/data', self._on_imu, QOS_IMU)

    @property
    def gravity(self):
        """The (clamped) unit gravity currently published, container frame."""
        with self._lock:
            return tuple(float(c) for c in self._gravity)

    @property
    def accepted(self):
        """Input lines / Imu readings used so far."""
        with self._lock:
            return self._accepted

    @property
    def bad_inputs(self):
        """Input lines / Imu readings skipped so far."""
        with self._lock:
            return self._bad_inputs

    def _accept(self, g):
        g = clamp_tilt(g, self._values['max_tilt_deg'])
        with self._lock:
            self._gravity = g
            self._accepted += 1

    def _count_bad(self):
        with self._lock:
            self._bad_inputs += 1

    def pose_message(self):
        """The container/pose message for the current tilt (what publish_pose sends)."""
        return convert.pose_stamped(quaternion_from_gravity(self.gravity),
                                    self.get_clock().now().to_msg(), self._values['frame_id'])

    @property
    def tool(self):
        """The tool pose published on tool/pose (gib_ros.core.tool.ToolPose), or None."""
        with self._lock:
            return self._tool

    def tool_message(self):
        """The tool/pose message for the current tool pose, or None when there is none."""
        t = self.tool
        if t is None:
            return None
        return convert.tool_pose_stamped(t.x, t.y, t.z, t.yaw_deg,
                                         self.get_clock().now().to_msg(),
                                         self._values['tool_frame_id'])

    def publish_pose(self):
        self._pub.publish(self.pose_message())
        tool = self.tool_message()
        if tool is not None:
            self._tool_pub.publish(tool)

    # --- stdin -----------------------------------------------------------------------------
    def _on_line(self, parsed):
        if parsed.kind == 'tool':
            with self._lock:
                self._tool = parsed.pose
                self._accepted += 1
            return
        self._accept(parsed.gravity())

    def _on_bad_line(self, lineno, reason):
        self._count_bad()
        self.get_logger().warning('stdin line %d skipped: %s' % (lineno, reason),
                                  throttle_duration_sec=1.0)

    def _read_stream(self):
        if self._stream is None:
            self.get_logger().warning('no stdin: holding the level pose')
            self.end_of_input = True
            return
        try:
            n = tilt.play_lines(self._stream, self._on_line, self._on_bad_line,
                                self._values['line_period_s'], sleep=self._stop.wait,
                                should_stop=self._stop.is_set)
        except Exception as exc:  # noqa: BLE001 - the stream itself broke (EIO, closed fd)
            self.get_logger().warning('stdin unreadable, holding the last pose: %s'
                                      % one_line(exc))
            n = self.accepted
        self.end_of_input = True
        if not self._stop.is_set():
            self.get_logger().info('end of input after %d tilt lines; holding the last pose'
                                   % n)

    # --- imu -------------------------------------------------------------------------------
    def _on_imu(self, msg):
        a = msg.linear_acceleration
        try:
            reason = self.filter.update(a.x, a.y, a.z)
            if reason is None:
                self._accept(self.filter.gravity)
        except Exception as exc:  # noqa: BLE001 - a reading must never stop the node
            reason = one_line(exc)
        if reason is not None:
            self._count_bad()
            self.get_logger().warning('imu/data reading skipped: ' + reason,
                                      throttle_duration_sec=1.0)

    def destroy_node(self):
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=JOIN_TIMEOUT_S)
        return super().destroy_node()


def make_bridge_node(params=None, *, namespace=None, context=None, stream=None,
                     node_name=NODE_NAME):
    """Build a WiimoteBridgeNode from a plain dict of parameter values."""
    return WiimoteBridgeNode(node_name, namespace=namespace, context=context,
                             parameter_overrides=overrides(params, BRIDGE_SPECS),
                             stream=stream)


def main(args=None):
    return run_node(WiimoteBridgeNode, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
