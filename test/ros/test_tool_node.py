"""The tool through the node and the bridge (issue 11): tool/pose, push events, the
timeout, the tool.* parameters, the marker, and the bridge's 'tool x y [z [yaw]]' lines."""
import io
import json
import math

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from gib_ros.core import Scene, Simulator  # noqa: E402
from gib_ros.core.tool import ToolPose  # noqa: E402
from gib_ros.ros import convert, markers, params, tilt  # noqa: E402
from gib_ros.ros.simulator_node import make_simulator_node  # noqa: E402
from gib_ros.ros.wiimote_bridge import make_bridge_node  # noqa: E402

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                 reliability=ReliabilityPolicy.RELIABLE)
EVENT_FIELDS = {'kind', 'id', 'stamp', 'x', 'y', 'apex_height', 'radius', 'ratio', 'volume',
                'steps', 'model'}


@pytest.fixture
def layer_file(tmp_path):
    sim = Simulator(Scene.from_dict(params.scene_dict(params.defaults())))
    path = tmp_path / 'layer.npy'
    np.save(path, np.where(sim.container.mask, 0.01, 0.0))
    return str(path)


class ToolProbe:
    def __init__(self, ctx, executor):
        self.node = rclpy.create_node('tool_probe', context=ctx)
        executor.add_node(self.node)
        self.events = []
        self.tool_poses = []
        self.logs = []
        self.node.create_subscription(String, 'gib/collapse_events',
                                      lambda m: self.events.append(json.loads(m.data)), QOS)
        self.node.create_subscription(PoseStamped, 'tool/pose', self.tool_poses.append, QOS)
        self.node.create_subscription(Log, '/rosout', self.logs.append, 100)
        self.pub = self.node.create_publisher(PoseStamped, 'tool/pose', QOS)

    def send(self, x, y, z=0.0, yaw=0.0, frame='container'):
        self.pub.publish(convert.tool_pose_stamped(x, y, z, yaw, frame_id=frame))


def _place(node, probe, executor, spin_until, pose):
    """Publish ``pose`` until the node holds it."""
    def there():
        p = node.simulator.tool_pose
        return p is not None and np.allclose((p.x, p.y, p.z, p.yaw_deg), pose, atol=1e-9)

    return spin_until(executor, lambda: (probe.send(*pose) or True) and there())


def test_tool_poses_push_the_rice_and_push_events_arrive(ros_context, executor, spin_until,
                                                         layer_file):
    node = make_simulator_node({'initial_heights': layer_file, 'tool.timeout_s': 100.0},
                               context=ros_context)
    node.pause_timer()
    executor.add_node(node)
    probe = ToolProbe(ros_context, executor)
    sim = node.simulator
    v0 = sim.volume
    X, Y = sim.container.grid_xy()
    pushed = 0
    for k in range(13):
        x = -0.09 + 0.01 * k
        assert _place(node, probe, executor, spin_until, (x, 0.0, 0.0, 0.0))
        pushed += node.step_once().pushed_volume > 0.0
    assert pushed >= 6                                          # 1 cm moves on 13 mm cells
    assert spin_until(executor, lambda: len([e for e in probe.events
                                             if e['kind'] == 'push']) == pushed)
    pushes = [e for e in probe.events if e['kind'] == 'push']
    assert all(EVENT_FIELDS <= set(e) for e in pushes)
    assert all(e['volume'] > 0.0 and e['apex_height'] is None for e in pushes)
    assert pushes[-1]['x'] == pytest.approx(0.03) and pushes[-1]['y'] == 0.0
    strip = sim.container.mask & (np.abs(Y) < 0.03) & (X > -0.08) & (X < 0.02)
    assert node.simulator.heights[strip].max() < 0.01         # swept down from 1 cm
    s = node.simulator
    assert abs(s.volume + s.spilled - v0) / v0 < 1e-9


@pytest.mark.parametrize('frame', ['', 'world'])
def test_a_tool_pose_in_another_frame_is_refused(ros_context, executor, spin_until, frame):
    node = make_simulator_node({'rate_hz': 100}, context=ros_context)
    executor.add_node(node)
    probe = ToolProbe(ros_context, executor)
    assert spin_until(executor, lambda: (probe.send(0.0, 0.0, frame=frame) or True)
                      and node.bad_tool_poses >= 2)
    assert node.simulator.tool_pose is None
    assert spin_until(executor, lambda: any('tool/pose' in m.msg and m.level == 30
                                            for m in probe.logs))
    steps = node.steps
    assert spin_until(executor, lambda: node.steps > steps + 5)    # it keeps stepping


def test_a_non_finite_tool_pose_is_refused(ros_context, executor, spin_until):
    node = make_simulator_node({'rate_hz': 100}, context=ros_context)
    executor.add_node(node)
    probe = ToolProbe(ros_context, executor)
    assert _place(node, probe, executor, spin_until, (0.01, 0.0, 0.0, 0.0))
    msg = convert.tool_pose_stamped(0.0, 0.0, 0.0, 0.0)
    msg.pose.position.x = float('nan')
    assert spin_until(executor, lambda: (probe.pub.publish(msg) or True)
                      and node.bad_tool_poses >= 1)
    far = convert.tool_pose_stamped(5e6, 0.0, 0.0, 0.0)        # beyond the core's range
    assert spin_until(executor, lambda: (probe.pub.publish(far) or True)
                      and node.bad_tool_poses >= 2)
    assert node.simulator.tool_pose == ToolPose(0.01, 0.0, 0.0, 0.0)


def test_no_tool_pose_for_the_timeout_lifts_the_tool(ros_context, executor, spin_until):
    node = make_simulator_node({'rate_hz': 100, 'tool.timeout_s': 0.2}, context=ros_context)
    executor.add_node(node)
    probe = ToolProbe(ros_context, executor)
    assert _place(node, probe, executor, spin_until, (0.0, 0.0, 0.0, 0.0))
    assert spin_until(executor, lambda: node.simulator.tool_pose is None)
    assert not node.simulator.tool_cells.any() or node.steps > 0
    assert spin_until(executor, lambda: any('tool lifted out' in m.msg for m in probe.logs))


def test_the_markers_show_the_tool_and_delete_it_when_lifted(ros_context, executor,
                                                             spin_until):
    node = make_simulator_node({'rate_hz': 100, 'tool.timeout_s': 0.3}, context=ros_context)
    executor.add_node(node)
    assert len(node.marker_array().markers) == 2              # no tool yet: as before
    probe = ToolProbe(ros_context, executor)
    assert _place(node, probe, executor, spin_until, (0.02, -0.01, 0.001, 90.0))
    tool = node.marker_array().markers[-1]
    assert (tool.ns, tool.type, tool.action) == (markers.NS_TOOL, Marker.CUBE, Marker.ADD)
    assert (tool.pose.position.x, tool.pose.position.y) == (0.02, -0.01)
    assert tool.scale.y == pytest.approx(node.simulator.tool.width)
    assert tool.pose.orientation.z == pytest.approx(math.sin(math.radians(45.0)))
    assert spin_until(executor, lambda: node.simulator.tool_pose is None)
    assert node.marker_array().markers[-1].action == Marker.DELETE


def test_tool_parameters_are_validated_and_applied(ros_context, executor, spin_until):
    node = make_simulator_node({'rate_hz': 100, 'tool.timeout_s': 100.0}, context=ros_context)
    executor.add_node(node)
    probe = ToolProbe(ros_context, executor)
    assert _place(node, probe, executor, spin_until, (0.0, 0.0, 0.0, 0.0))
    for name, value in [('tool.width', 0.0), ('tool.width', 2.0), ('tool.radius', -1.0),
                        ('tool.thickness', 0.5), ('tool.shape', 'spoon'),
                        ('tool.timeout_s', 0.0)]:
        before = node.simulator
        r = node.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and name in r.reason
        assert node.simulator is before
    assert node.set_parameters([Parameter('tool.shape', value='disc'),
                                Parameter('tool.radius', value=0.03)])[0].successful
    assert spin_until(executor, lambda: node.simulator.tool.shape == 'disc')
    assert node.simulator.tool.radius == 0.03
    assert node.simulator.tool_pose == ToolPose(0.0, 0.0, 0.0, 0.0)   # the pose is kept
    assert node.set_parameters([Parameter('tool.timeout_s', value=5.0)])[0].successful


def test_tool_pose_messages_round_trip():
    msg = convert.tool_pose_stamped(0.01, -0.02, 0.003, -120.0)
    assert convert.tool_pose_from_msg(msg) == pytest.approx((0.01, -0.02, 0.003, -120.0))
    msg.pose.orientation.w = msg.pose.orientation.z = 0.0
    with pytest.raises(ValueError, match='zero quaternion'):
        convert.tool_pose_from_msg(msg)


# -- the bridge ------------------------------------------------------------------------------

@pytest.mark.parametrize('line,pose', [
    ('tool 0.01 -0.02', ToolPose(0.01, -0.02, 0.0, 0.0)),
    ('tool 0.01, -0.02, 0.005', ToolPose(0.01, -0.02, 0.005, 0.0)),
    ('TOOL 0 0 0 90  # comment', ToolPose(0.0, 0.0, 0.0, 90.0)),
    ('tool off', None)])
def test_tool_lines_parse(line, pose):
    parsed = tilt.parse_tilt_line(line)
    assert parsed.kind == 'tool' and parsed.pose == pose


@pytest.mark.parametrize('line,reason', [
    ('tool', 'tool x y'), ('tool 1', 'tool x y'), ('tool 1 2 3 4 5', 'tool x y'),
    ('tool a b', 'not a number'), ('tool nan 0', 'tool.x'), ('tool 0 inf', 'tool.y'),
    ('tool 0 0 2e6', 'tool.z')])
def test_bad_tool_lines_are_refused_with_the_reason(line, reason):
    with pytest.raises(ValueError, match=reason.replace('.', r'\.')):
        tilt.parse_tilt_line(line)


def test_tool_lines_count_as_data_lines():
    assert tilt.count_tilt_lines('0 0\ntool 0 0\n# x\ntool off\nbad\n') == 3


def test_the_bridge_publishes_tool_lines_on_tool_pose(ros_context, executor, spin_until):
    lines = '0 10\ntool 0.01 0.02 0.003 30\ntool 1 2 3 4 5\ntool nan 0\n'
    bridge = make_bridge_node({'rate_hz': 50.0, 'line_period_s': 0.0}, context=ros_context,
                              stream=io.StringIO(lines))
    executor.add_node(bridge)
    probe = ToolProbe(ros_context, executor)
    assert spin_until(executor, lambda: bridge.end_of_input and probe.tool_poses)
    assert (bridge.accepted, bridge.bad_inputs) == (2, 2)
    msg = probe.tool_poses[-1]
    assert msg.header.frame_id == 'container'
    assert convert.tool_pose_from_msg(msg) == pytest.approx((0.01, 0.02, 0.003, 30.0))
    n = len(probe.tool_poses)
    assert spin_until(executor, lambda: len(probe.tool_poses) > n + 3)   # held, repeated


def test_tool_off_stops_the_tool_poses(ros_context, executor, spin_until):
    bridge = make_bridge_node({'rate_hz': 50.0, 'line_period_s': 0.0}, context=ros_context,
                              stream=io.StringIO('tool 0 0\ntool off\n'))
    executor.add_node(bridge)
    assert spin_until(executor, lambda: bridge.end_of_input)
    assert bridge.tool is None and bridge.tool_message() is None


def test_a_script_tilts_and_pushes_through_both_nodes(ros_context, executor, spin_until,
                                                      layer_file):
    node = make_simulator_node({'rate_hz': 100, 'initial_heights': layer_file},
                               context=ros_context)
    script = ''.join('tool %.3f 0 0 0\n' % (-0.08 + 0.01 * k) for k in range(12)) + '0 5\n'
    bridge = make_bridge_node({'rate_hz': 100.0, 'line_period_s': 0.05}, context=ros_context,
                              stream=io.StringIO(script))
    probe = ToolProbe(ros_context, executor)
    executor.add_node(node)
    executor.add_node(bridge)
    assert spin_until(executor, lambda: bridge.end_of_input
                      and node.simulator.tool_pose == ToolPose(0.03, 0.0, 0.0, 0.0)
                      and node.gravity[0] > 0.05, timeout=20)
    assert spin_until(executor, lambda: any(e['kind'] == 'push' for e in probe.events))
    s = node.simulator
    assert abs(s.volume + s.spilled - s.initial_volume) / s.initial_volume < 1e-9


def test_the_spatula_script_pushes_the_rice_to_one_side_then_tilts():
    """config/spatula_script.txt replayed on the core as the demo plays it (0.2 s a line at
    60 Hz): every line parses, the rice ends up on the +x side, volume is exact."""
    from gib_ros.core.config_files import config_path
    from gib_ros.core.gravity import LEVEL_GRAVITY
    text = config_path('spatula_script.txt').read_text()
    sim = Simulator(Scene.from_dict(params.scene_dict(params.defaults())))
    X = sim.container.grid_xy()[0]

    def centroid():
        h = sim.heights
        return float((h * X).sum() / h.sum())

    assert abs(centroid()) < 1e-9
    g, pushed, tilted, pushed_x = LEVEL_GRAVITY, 0.0, False, None
    for raw in text.splitlines():
        line = tilt.parse_tilt_line(raw)            # a bad line would raise here
        if line is None:
            continue
        if line.kind == 'tool':
            if line.pose is None:
                sim.lift_tool()
                pushed_x = centroid()
            else:
                sim.set_tool_pose(line.pose.x, line.pose.y, line.pose.z, line.pose.yaw_deg)
        else:
            g = line.gravity()
            tilted = tilted or g[0] != 0.0
        for _ in range(12):
            res = sim.step(gravity=g)
            pushed += res.pushed_volume
    assert tilted and pushed > 0.0
    assert pushed_x > 0.03                          # pushed to the +x side
    assert centroid() < pushed_x                    # the tilt to -x brought some back
    assert abs(sim.volume + sim.spilled - sim.initial_volume) / sim.initial_volume < 1e-9
