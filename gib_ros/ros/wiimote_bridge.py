"""wiimote_bridge: publishes ``container/pose`` (geometry_msgs/PoseStamped) from stdin lines or
from a Wiimote's sensor_msgs/Imu (as joystick_drivers/wiimote ``wiimote_node`` publishes it).

* ``source: stdin`` - each line is ``roll pitch`` (deg, REP 103) or ``ax ay az`` (an
  accelerometer reading; its direction is the tilt). Blank lines and ``#`` comments are
  skipped; a bad line is logged with its number and skipped. Lines are consumed at one per
  ``line_period_s``; at end of input the last pose keeps being published.
* ``source: imu`` - subscribes ``imu/data``: linear_acceleration in m/s^2 including gravity
  (flat at rest z ~ +9.81), orientation ignored (the driver does not estimate it). Shaking
  (|a| off 1 g by more than ``imu.tolerance``) is rejected; the direction is low-pass
  filtered (``imu.lowpass_alpha``); ``imu.axis_signs`` fixes each axis' sign.

The pose is published at ``rate_hz`` (level until the first input), tilt clamped to
``max_tilt_deg``. See gib_ros.ros.tilt for the arithmetic.
"""
import sys
import threading

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

from . import convert, tilt
from .params import BRIDGE_PARAMS, BRIDGE_SPECS, check_bridge
from .rosutil import declare_specs, overrides, run_node

NODE_NAME = 'wiimote_bridge'
QOS_POSE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)
QOS_IMU = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.BEST_EFFORT)


class WiimoteBridgeNode(Node):
    """The bridge. ``stream`` replaces sys.stdin (tests); None = sys.stdin."""

    def __init__(self, node_name=NODE_NAME, *, namespace=None, context=None,
                 parameter_overrides=None, stream=None):
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides)
        self._stop = threading.Event()
        try:
            self._values = declare_specs(self, BRIDGE_PARAMS)
            check_bridge(self._values)
        except Exception:
            self.destroy_node()
            raise
        v = self._values
        self._lock = threading.Lock()
        self._up = tilt.LEVEL
        self.accepted = 0          # input lines / Imu readings used
        self.bad_inputs = 0        # lines / readings skipped
        self.end_of_input = False  # stdin source: the stream ended
        self._pub = self.create_publisher(PoseStamped, 'container/pose', QOS_POSE)
        self._timer = self.create_timer(1.0 / v['rate_hz'], self.publish_pose)
        self._thread = None
        self.filter = None
        if v['source'] == 'stdin':
            self._stream = sys.stdin if stream is None else stream
            self._thread = threading.Thread(target=self._read_stream, name='stdin-reader',
                                            daemon=True)
            self._thread.start()
        else:
            self.filter = tilt.ImuTiltFilter(v['imu.lowpass_alpha'], v['imu.tolerance'],
                                             v['imu.axis_signs'], v['imu.gravity'])
            self._sub = self.create_subscription(Imu, 'imu/data', self._on_imu, QOS_IMU)
        self.get_logger().info('wiimote_bridge: source %s, %.0f Hz, max tilt %.0f deg'
                               % (v['source'], v['rate_hz'], v['max_tilt_deg']))

    @property
    def up(self):
        """The (clamped) up vector currently published, container frame."""
        with self._lock:
            return self._up

    def _set_up(self, up):
        with self._lock:
            self._up = tilt.clamp_up(up, self._values['max_tilt_deg'])

    def publish_pose(self):
        self._pub.publish(convert.pose_stamped(tilt.quaternion_from_up(self.up),
                                               self.get_clock().now().to_msg(),
                                               self._values['frame_id']))

    # --- stdin -----------------------------------------------------------------------------
    def _on_line(self, parsed):
        self._set_up(parsed.up())
        self.accepted += 1

    def _on_bad_line(self, lineno, reason):
        self.bad_inputs += 1
        self.get_logger().warning('stdin line %d skipped: %s' % (lineno, reason),
                                  throttle_duration_sec=1.0)

    def _read_stream(self):
        try:
            n = tilt.play_lines(self._stream, self._on_line, self._on_bad_line,
                                self._values['line_period_s'], sleep=self._stop.wait,
                                should_stop=self._stop.is_set)
        except (OSError, ValueError) as exc:  # closed or undecodable stream
            self.get_logger().warning('stdin unreadable, holding the last pose: %s' % exc)
            n = self.accepted
        self.end_of_input = True
        if not self._stop.is_set():
            self.get_logger().info('end of input after %d tilt lines; holding the last pose'
                                   % n)

    # --- imu -------------------------------------------------------------------------------
    def _on_imu(self, msg):
        a = msg.linear_acceleration
        reason = self.filter.update(a.x, a.y, a.z)
        if reason is not None:
            self.bad_inputs += 1
            self.get_logger().warning('imu/data reading skipped: ' + reason,
                                      throttle_duration_sec=1.0)
            return
        self._set_up(self.filter.up)
        self.accepted += 1

    def destroy_node(self):
        self._stop.set()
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
