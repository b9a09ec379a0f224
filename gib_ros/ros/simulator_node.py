"""gib_simulator: the ROS 2 node around gib_ros.core.Simulator (thin: messages <-> core calls).

Interface (all names relative, so ``--ros-args -r __ns:=/skillet`` moves them, except the
absolute ``/diagnostics``):

* sub ``container/pose`` geometry_msgs/PoseStamped: orientation of the container in a z-up
  world (best-effort, depth 10; matches reliable publishers too). Level until the first one;
  a NaN or zero quaternion is skipped with a throttled warning. Taken while paused too: the
  next step uses the latest one.
* sub ``tool/pose`` geometry_msgs/PoseStamped (best-effort, depth 10): the cookware (issue
  11, gib_ros.core.tool; its geometry in the ``tool.*`` parameters) in the container frame:
  position x, y of its centre and z of its lowest edge (m), the yaw of the orientation its
  normal. A pose whose header.frame_id is not the node's ``frame_id`` (an empty one too), or
  with a non-finite number, is skipped with a throttled warning. With no pose for
  ``tool.timeout_s`` the tool is lifted out. Its pushes are events of kind ``push``.
* pub ``gib/height_field`` sensor_msgs/Image 32FC1 (reliable, keep_last 5): published after a
  step that moved material or followed a new pose, after every ``gib/step``, a reset or a
  scene change, and at least every ``keepalive_s``. Its stamp is the time of the step it
  shows (a keep-alive while paused repeats the last one).
* pub ``gib/markers`` visualization_msgs/MarkerArray (reliable, transient_local, keep_last 1):
  the surface, the rim and the tool (:mod:`gib_ros.ros.markers`) when the field changed, at
  most ``marker_rate_hz`` times a second, stamped like the field they show. Published as
  CDR bytes written from numpy arrays (:func:`markers.marker_array_cdr`), not message
  objects (no Python object per vertex on the executor).
* pub ``gib/grid_info`` std_msgs/String JSON (reliable, transient_local, keep_last 1).
* pub ``gib/collapse_events`` std_msgs/String JSON, one per event (reliable, keep_last 200):
  kinds collapse, spill and push (a frame in which the tool moved material: volume, spilled,
  the tool's x, y, z, yaw_deg).
* pub ``/diagnostics`` diagnostic_msgs/DiagnosticArray at 1 Hz (reliable, keep_last 10): one
  status named after the node (:mod:`gib_ros.ros.diagnostics`).
* srv ``gib/reset`` std_srvs/Trigger: back to the initial heights.
* srv ``gib/pause`` std_srvs/SetBool: true pauses stepping, false resumes (parameter
  ``start_paused`` starts paused); the reply says the state.
* srv ``gib/step`` std_srvs/Trigger: one step while paused; refused while running.

For benchmarks: :func:`make_simulator_node` builds the node from a dict of parameters, and
:meth:`GibSimulatorNode.step_once` runs one step synchronously (or set ``step_on_pose``).
"""
import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from gib_ros.core import Scene, SceneError, Simulator, gravity_from_quaternion, warm_up
from gib_ros.core.gravity import LEVEL_GRAVITY
from gib_ros.eval.auto_resolution import resolve

from . import convert, diagnostics, markers
from .params import (SIMULATOR_PARAMS, SPECS, ParamError, check, param_for_field,
                     scene_dict)
from .rosutil import accept_integers_for_floats, declare_specs, overrides, run_node

NODE_NAME = 'gib_simulator'

QOS_POSE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.BEST_EFFORT)
QOS_FIELD = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                       reliability=ReliabilityPolicy.RELIABLE)
QOS_GRID_INFO = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
QOS_EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                        reliability=ReliabilityPolicy.RELIABLE)
QOS_MARKERS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
QOS_DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)
#: /diagnostics is published this often (s).
DIAGNOSTICS_PERIOD_S = 1.0


def build_simulator(values):
    """A core Simulator for these parameter values; ParamError naming the culprit.

    The core loads ``initial_heights`` itself; its SceneError's field is mapped to the
    parameter (:func:`gib_ros.ros.params.param_for_field`).
    """
    check(values)
    try:
        return Simulator(Scene.from_dict(resolve(scene_dict(values))))
    except SceneError as exc:
        raise ParamError(param_for_field(getattr(exc, 'field', '')),
                         getattr(exc, 'reason', str(exc))) from None


def _scene_key(values):
    return tuple((s.name, tuple(values[s.name]) if isinstance(values[s.name], list)
                  else values[s.name]) for s in SIMULATOR_PARAMS if s.scene)


class GibSimulatorNode(Node):
    """The simulator node. Raises ParamError (or an rclpy ParameterException) on bad params."""

    def __init__(self, node_name=NODE_NAME, *, namespace=None, context=None,
                 parameter_overrides=None):
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides)
        try:
            self._lock = threading.RLock()
            self._values = declare_specs(self, SIMULATOR_PARAMS)
            self._sim = build_simulator(self._values)
        except Exception:
            self.destroy_node()
            raise
        # Compile (or load from numba's cache) every kernel a frame uses before the first
        # pose can arrive, so the first steps do not stall (once per process).
        took = warm_up()
        self.get_logger().info('gib_simulator: kernels ready in %.2f s (%s)'
                               % (took, 'compiled or loaded from the cache' if took
                                  else 'already in this process'))
        self._gravity = LEVEL_GRAVITY
        self._pose_changed = True      # publish the first step
        self._last_field_ns = None     # when the height field was last published (node clock)
        self._field_stamp = self.get_clock().now()   # of the state gib/height_field shows
        self._markers_due = True       # the field changed since gib/markers was published
        self._event_id = 0
        self._paused = bool(self._values['start_paused'])
        self._stats = diagnostics.StepStats(self._values['rate_hz'], time.monotonic())
        self._stats.set_paused(self._paused, time.monotonic())
        self.steps = 0                 # steps run since start (for tests and the bench)
        self.bad_poses = 0             # poses skipped (NaN or zero quaternion)
        self.bad_tool_poses = 0        # tool/pose messages skipped (frame, NaN, range)
        self._tool_seen = None         # monotonic time of the last tool/pose taken
        self._tool_shown = False       # gib/markers carries the tool (ADD or DELETE)
        self.last_result = None

        self._field_pub = self.create_publisher(Image, 'gib/height_field', QOS_FIELD)
        self._markers_pub = self.create_publisher(MarkerArray, 'gib/markers', QOS_MARKERS)
        self._info_pub = self.create_publisher(String, 'gib/grid_info', QOS_GRID_INFO)
        self._event_pub = self.create_publisher(String, 'gib/collapse_events', QOS_EVENTS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               QOS_DIAGNOSTICS)
        self._pose_sub = self.create_subscription(PoseStamped, 'container/pose',
                                                  self._on_pose, QOS_POSE)
        self._tool_sub = self.create_subscription(PoseStamped, 'tool/pose',
                                                  self._on_tool_pose, QOS_POSE)
        self._reset_srv = self.create_service(Trigger, 'gib/reset', self._on_reset)
        self._pause_srv = self.create_service(SetBool, 'gib/pause', self._on_pause)
        self._step_srv = self.create_service(Trigger, 'gib/step', self._on_step)
        self._timer = self.create_timer(1.0 / self._values['rate_hz'], self._on_timer)
        self._markers_timer = self.create_timer(1.0 / self._values['marker_rate_hz'],
                                                self.publish_markers_if_due)
        self._diag_timer = self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        self._validated = None         # (scene key, simulator) of the last dry-run build
        accept_integers_for_floats(self, SPECS)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.publish_grid_info()
        self.get_logger().info(
            'gib_simulator: %d x %d grid, %d cells, %s, model %s, %.0f Hz%s'
            % (self._sim.container.nx, self._sim.container.ny, self._sim.container.n_cells,
               self._sim.material.name, self._sim.collapse_model, self._values['rate_hz'],
               ', paused' if self._paused else ''))

    # --- read-only views for tests and the bench -------------------------------------------
    @property
    def simulator(self):
        return self._sim

    @property
    def gravity(self):
        return self._gravity

    @property
    def values(self):
        return dict(self._values)

    @property
    def paused(self):
        """Is stepping paused (gib/pause, start_paused)?"""
        return self._paused

    # --- core calls ------------------------------------------------------------------------
    def _retime(self):
        """The step timer at the current ``rate_hz``, restarted (also after pause_timer)."""
        self._timer.timer_period_ns = round(1e9 / self._values['rate_hz'])
        self._timer.reset()

    def pause_timer(self):
        """Stop stepping on the timer (benchmarks step with ``step_on_pose`` or ``step_once``);
        a later change of ``rate_hz`` starts it again. Unlike gib/pause this also stops the
        keep-alive."""
        self._timer.cancel()

    def _on_timer(self):
        if self._paused:
            self._keepalive()
        else:
            self.step_once()

    def step_once(self, *, publish=False):
        """Run one simulation step now and publish what it produced (the height field always
        if ``publish``); returns the StepResult."""
        with self._lock:
            if self._tool_seen is not None:
                self._lift_tool_if_stale()
            t0 = time.perf_counter()
            res = self._sim.step(gravity=self._gravity, dt=1.0 / self._values['rate_hz'])
            took = time.perf_counter() - t0
            self.steps += 1
            self.last_result = res
            now = self.get_clock().now()
            stamp_s = now.nanoseconds * 1e-9
            collapses = 0
            for ev in res.events:          # collapse and spill events, in the core's order
                d = convert.collapse_event_dict(ev, self._event_id, stamp_s)
                collapses += d['kind'] == 'collapse'
                self._publish_event(d)
            self._stats.record_step(time.monotonic(), took, volume=res.volume,
                                    spilled=self._sim.spilled, collapses=collapses)
            if res.moved:
                self._markers_due = True
            if publish or res.moved or self._pose_changed or self._keepalive_due(now):
                self._publish_field(now, now)
            return res

    def _lift_tool_if_stale(self):
        """No tool/pose for tool.timeout_s: take the tool out (under the lock)."""
        quiet = time.monotonic() - self._tool_seen
        if quiet > self._values['tool.timeout_s']:
            self._sim.lift_tool()
            self._tool_seen = None
            self._markers_due = True
            self.get_logger().info('tool lifted out: no tool/pose for %.2f s' % quiet)

    def _keepalive_due(self, now):
        return (self._last_field_ns is None
                or now.nanoseconds - self._last_field_ns >= self._values['keepalive_s'] * 1e9)

    def _keepalive(self):
        """While paused: the last field again (its stamp: the step it shows) when due."""
        with self._lock:
            now = self.get_clock().now()
            if self._keepalive_due(now):
                self._publish_field(now, self._field_stamp)

    def _publish_event(self, d):
        self._event_id += 1
        self._event_pub.publish(String(data=convert.to_json(d)))

    def _publish_field(self, now, stamp):
        """gib/height_field of the current heights, stamped ``stamp`` (the step they are the
        result of), published at ``now``."""
        self._pose_changed = False
        self._last_field_ns = now.nanoseconds
        self._field_stamp = stamp
        self._field_pub.publish(convert.heights_to_image(
            convert.height_field_array(self._sim), stamp.to_msg(), self._values['frame_id']))

    def _field_replaced(self):
        """The heights changed outside a step (reset, scene change): publish them now."""
        self._markers_due = True
        now = self.get_clock().now()
        self._publish_field(now, now)

    def marker_array_cdr(self):
        """The gib/markers message of the current heights, serialized (what
        publish_markers_if_due publishes: :func:`markers.marker_array_cdr`)."""
        with self._lock:
            c = self._sim.container
            tool = (self._sim.tool, self._sim.tool_pose) if self._tool_shown else None
            return markers.marker_array_cdr(
                convert.height_field_array(self._sim), c.origin, c.resolution, c.vertices,
                c.wall_height, mask=c.mask, frame_id=self._values['frame_id'],
                stamp=self._field_stamp.to_msg(), tool=tool)

    def marker_array(self):
        """The same as a visualization_msgs/MarkerArray, as a subscriber gets it."""
        return deserialize_message(self.marker_array_cdr(), MarkerArray)

    def publish_markers_if_due(self):
        """gib/markers, if the field changed since it was last published (the marker
        timer runs at ``marker_rate_hz``)."""
        with self._lock:
            if not self._markers_due:
                return
            self._markers_due = False
            data = self.marker_array_cdr()
        self._markers_pub.publish(data)

    def diagnostics_report(self):
        """The diagnostics.Report of now (starts a new 'since last report' period)."""
        with self._lock:
            return self._stats.report(time.monotonic())

    def publish_diagnostics(self):
        self._diag_pub.publish(diagnostics.diagnostic_array(
            self.diagnostics_report(), self.get_fully_qualified_name(),
            stamp=self.get_clock().now().to_msg(), hardware_id=NODE_NAME))

    def publish_grid_info(self):
        with self._lock:
            d = convert.grid_info_dict(self._sim, self._values['frame_id'],
                                       self._values['rate_hz'])
        self._info_pub.publish(String(data=convert.to_json(d)))

    def set_paused(self, paused):
        """Pause (True) or resume (False) stepping; returns whether it was paused before."""
        with self._lock:
            was = self._paused
            self._paused = bool(paused)
            self._stats.set_paused(self._paused, time.monotonic())
        if was != self._paused:
            self.get_logger().info('%s at step %d' % ('paused' if paused else 'resumed',
                                                      self.steps))
        return was

    # --- callbacks -------------------------------------------------------------------------
    def _on_pose(self, msg):
        q = msg.pose.orientation
        try:
            g = tuple(float(c) for c in gravity_from_quaternion(q.x, q.y, q.z, q.w))
            if not all(math.isfinite(c) for c in g):
                raise ValueError('non-finite gravity')
        except ValueError as exc:
            with self._lock:
                self.bad_poses += 1
                self._stats.record_rejected_pose()
            self.get_logger().warning(
                'skipping container/pose with unusable quaternion (%g, %g, %g, %g): %s'
                % (q.x, q.y, q.z, q.w, exc), throttle_duration_sec=2.0)
            return
        with self._lock:
            if g != self._gravity:
                self._gravity = g
                self._pose_changed = True
        if self._values['step_on_pose'] and not self._paused:
            self.step_once()

    def _on_tool_pose(self, msg):
        frame = msg.header.frame_id
        try:
            if frame != self._values['frame_id']:
                raise ValueError('frame_id %r is not the container frame %r'
                                 % (frame, self._values['frame_id']))
            pose = convert.tool_pose_from_msg(msg)
            with self._lock:
                before = self._sim.tool_pose
                self._sim.set_tool_pose(*pose)      # the core's check (finite, in range)
                self._tool_seen = time.monotonic()
                self._tool_shown = True
                if self._sim.tool_pose != before:
                    self._markers_due = True
        except ValueError as exc:
            with self._lock:
                self.bad_tool_poses += 1
            self.get_logger().warning('skipping tool/pose: %s' % exc,
                                      throttle_duration_sec=2.0)

    def _on_reset(self, request, response):
        with self._lock:
            self._sim.reset()
            self._field_replaced()
            response.success = True
            response.message = 'reset: %.6g m^3 in the container' % self._sim.volume
        return response

    def _on_pause(self, request, response):
        was = self.set_paused(request.data)
        state = 'paused' if self._paused else 'running'
        response.success = True
        response.message = '%s%s at step %d' % ('' if was != self._paused else 'already ',
                                                state, self.steps)
        return response

    def _on_step(self, request, response):
        with self._lock:
            if not self._paused:
                response.success = False
                response.message = ('refused: the simulation is running; pause it first '
                                    '(gib/pause true)')
                return response
            res = self.step_once(publish=True)
            response.success = True
            response.message = ('step %d: %s, %d event(s), %.6g m^3 in the container'
                                % (self.steps, 'moved' if res.moved else 'nothing moved',
                                   len(res.events), res.volume))
        return response

    def _candidate(self, params):
        """(values, changed names) if ``params`` were applied to the current values."""
        values = dict(self._values)
        for p in params:
            if p.name in SPECS:
                values[p.name] = p.value
        changed = [n for n in SPECS if values[n] != self._values[n]]
        return values, changed

    def _validate_parameters(self, params):
        """on-set callback: only validates. A scene change is dry-run built, so a bad scene is
        refused with the core's reason; nothing in the node changes here."""
        values, changed = self._candidate(params)
        try:
            check(values)
            if any(SPECS[n].scene for n in changed):
                self._validated = (_scene_key(values), build_simulator(values))
        except ParamError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        """post-set callback: applies what was validated: the new simulator (its state carried
        by :meth:`gib_ros.core.Simulator.rebuilt`, the field published at once), the timers
        on ``rate_hz`` and ``marker_rate_hz``, grid_info on a frame, rate or scene change."""
        values, changed = self._candidate(params)
        if not changed:
            return
        new_sim = None
        if any(SPECS[n].scene for n in changed):
            key = _scene_key(values)
            if self._validated is not None and self._validated[0] == key:
                new_sim = self._validated[1]
            else:                     # not validated by us (cannot happen via rclpy)
                new_sim = build_simulator(values)
            self._validated = None
        with self._lock:
            self._values = values
            if new_sim is not None:            # the core's rule: heights kept on the same
                self._sim = self._sim.rebuilt(new_sim.scene)  # grid from the same source
                self._pose_changed = True
                self._field_replaced()
            elif 'frame_id' in changed:
                self._markers_due = True
            if 'rate_hz' in changed:
                self._retime()
                self._stats.set_rate(values['rate_hz'], time.monotonic())
            if 'marker_rate_hz' in changed:
                self._markers_timer.timer_period_ns = round(1e9 / values['marker_rate_hz'])
                self._markers_timer.reset()
        if new_sim is not None or 'frame_id' in changed or 'rate_hz' in changed:
            self.publish_grid_info()
        self.get_logger().info('parameters changed: ' + ', '.join(changed))


def make_simulator_node(params=None, *, namespace=None, context=None, node_name=NODE_NAME):
    """Build a GibSimulatorNode from a plain dict of parameter values, e.g.
    ``make_simulator_node({'resolution': 0.0065, 'step_on_pose': True}, context=ctx)``.
    Ints given for float parameters are cast. Raises ParamError on a bad value."""
    return GibSimulatorNode(node_name, namespace=namespace, context=context,
                            parameter_overrides=overrides(params, SPECS))


def main(args=None):
    return run_node(GibSimulatorNode, NODE_NAME, args)


if __name__ == '__main__':
    raise SystemExit(main())
