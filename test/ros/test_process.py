"""The console scripts as their own processes (params file, signals, start-up errors, stdin
bytes), the demo end to end, and the installed (ament) layout.

Every child is started through :class:`Child`: its pipes are drained by reader threads and
it is killed (its whole process group, for the demo) whatever happens to the test.
"""
import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import time
import warnings
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,  # noqa: E402
                       ReliabilityPolicy)
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gib_ros.core import gravity_from_quaternion, tilt_from_gravity  # noqa: E402
from gib_ros.ros import convert  # noqa: E402

from children import Child, copy_package, gone, install_package, script  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / 'config' / 'params.yaml'
GRID_INFO_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE)


def test_simulator_process_publishes_and_stops_cleanly_on_sigint(ros_context, executor,
                                                                 spin_until):
    argv = [script('gib_simulator'), '--ros-args', '--params-file', str(PARAMS), '-r',
            '__ns:=/proc_test', '-p', 'frame_id:=pan', '-p', 'rate_hz:=30']   # an int
    with Child(argv) as proc:
        node = rclpy.create_node('listener', namespace='/proc_test', context=ros_context)
        executor.add_node(node)
        fields, infos = [], []
        node.create_subscription(Image, 'gib/height_field', fields.append, RELIABLE_QOS)
        node.create_subscription(String, 'gib/grid_info',
                                 lambda m: infos.append(json.loads(m.data)), GRID_INFO_QOS)
        assert spin_until(executor, lambda: (fields and infos) or proc.proc.poll() is not None,
                          timeout=40)
        assert proc.proc.poll() is None, proc.err
        msg = fields[-1]
        assert msg.header.frame_id == 'pan' and infos[-1]['frame_id'] == 'pan'
        h = convert.image_to_heights(msg)
        assert (msg.height, msg.width) == (infos[-1]['height'], infos[-1]['width'])
        assert convert.field_volume(h, infos[-1]['resolution']) == pytest.approx(
            infos[-1]['initial_volume'], rel=1e-3)
        rc = proc.stop(signal.SIGINT)
        assert rc == 0, proc.err
        assert '30 Hz' in proc.err + proc.out
        assert re.search(r'kernels ready in \d+\.\d\d s', proc.err + proc.out)
        assert 'Traceback' not in proc.err and 'Traceback' not in proc.out


@pytest.mark.parametrize('args, name', [
    (['-p', 'container.radius:=-0.2'], 'container.radius'),
    (['-p', 'collapse_model:=fast'], 'collapse_model'),
    (['-p', 'material:=gravel'], 'material'),
    (['-p', 'rate_hz:=fast'], 'rate_hz'),
    (['-p', 'initial_heights:=/no/such/file.npy'], 'initial_heights'),
])
def test_bad_parameter_at_start_up_is_one_line_and_non_zero(args, name):
    with Child([script('gib_simulator'), '--ros-args', '--params-file', str(PARAMS)]
               + args) as proc:
        assert proc.wait(60) == 2
        lines = proc.err.strip().splitlines()
        assert len(lines) == 1, proc.err
        assert lines[0].startswith('gib_simulator: error:') and name in lines[0]
        assert 'Traceback' not in proc.err + proc.out


BUGGY_NODE = """
import sys
from rclpy.node import Node
from gib_ros.ros.rosutil import run_node


class Buggy(Node):
    def __init__(self):
        super().__init__('buggy')
        self.create_timer(0.01, self.tick)

    def tick(self):
        raise ValueError('a bug in a callback')


sys.exit(run_node(Buggy, 'buggy'))
"""


def test_a_bug_in_a_callback_keeps_its_traceback():
    """Only start-up parameter errors become one-line errors; a ValueError from a callback
    is a bug and shows where it is."""
    with Child([sys.executable, '-c', BUGGY_NODE]) as proc:
        assert proc.wait(60) == 1
        assert 'Traceback' in proc.err and 'a bug in a callback' in proc.err
        assert 'buggy: error:' not in proc.err


def _pose_tilt(poses):
    if not poses:
        return None
    q = poses[-1].pose.orientation
    return tilt_from_gravity(gravity_from_quaternion(q.x, q.y, q.z, q.w))


def test_bridge_process_reads_any_stdin_bytes_and_stops_cleanly(ros_context, executor,
                                                                spin_until):
    """Bad lines of every kind, under a strict UTF-8 stdin: skipped, and the last line
    applies. (1e200 squared overflows; 0xff is not UTF-8.)"""
    env = dict(os.environ, PYTHONIOENCODING='utf-8:strict')
    argv = [script('wiimote_bridge'), '--ros-args', '-r', '__ns:=/bridge_p', '-p',
            'line_period_s:=0.0']
    with Child(argv, stdin=True, env=env) as proc:
        proc.write(b'0 0\nbad line\n1e200 1e200 1e200\n\xff\xfe\n0 0 1e308\n12 -7\n')
        proc.close_stdin()                     # end of input: keeps the last pose
        node = rclpy.create_node('pose_listener', namespace='/bridge_p', context=ros_context)
        executor.add_node(node)
        poses = []
        node.create_subscription(PoseStamped, 'container/pose', poses.append, RELIABLE_QOS)

        def tilted():
            t = _pose_tilt(poses)
            return t is not None and t == pytest.approx((12.0, -7.0), abs=1e-6)
        assert spin_until(executor, lambda: tilted() or proc.proc.poll() is not None,
                          timeout=40)
        assert proc.proc.poll() is None and tilted(), proc.err
        assert proc.wait_for('end of input after 4 tilt lines', timeout=10), proc.err
        assert proc.stop(signal.SIGINT) == 0, proc.err
        assert 'Traceback' not in proc.err
        assert 'line 2 skipped' in proc.err + proc.out


TRIES = 6
SIGNALS = (signal.SIGTERM, signal.SIGINT)
#: Bound on a signalled node's exit (s): its teardown is bounded by TEARDOWN_GRACE_S (10 s)
#: after the signal is handled; on a loaded host handling it can take a while too.
EXIT_BOUND_S = 60.0
#: What faulthandler writes when the exit guard had to end a hung teardown.
GUARD_REPORT = 'most recent call first'


def test_signals_under_load_exit_cleanly():
    """SIGTERM and SIGINT while the simulator steps at 500 Hz and takes a pose every 2 ms
    (from a bridge publishing at 500 Hz), the pair signalled at once: exit 0 and no traceback,
    TRIES times for each signal, each try in fresh processes. Without run_node's handling
    some tries ended with exit 1 and a traceback: rclpy's shutdown race (an RCLError, "failed
    to initialize wait set" or a publish on the dead context) or a KeyboardInterrupt inside
    rclpy's internals. Some did not end at all: Fast DDS's participant teardown spins for
    good when a peer leaves at that moment (rosutil.exit_guard); the guard ends those within
    TEARDOWN_GRACE_S, so every exit here is bounded. A pair per signal runs at the same
    time: four busy processes."""
    failures, tries = [], {sig.name: 0 for sig in SIGNALS}
    guarded = []
    for i in range(TRIES):
        with contextlib.ExitStack() as stack:
            pairs = []
            for sig in SIGNALS:
                ns = '__ns:=/load_%s' % sig.name.lower()
                sim = stack.enter_context(Child([script('gib_simulator'), '--ros-args', '-r',
                                                 ns, '-p', 'rate_hz:=500.0']))
                bridge = stack.enter_context(Child(
                    [script('wiimote_bridge'), '--ros-args', '-r', ns, '-p', 'rate_hz:=500.0',
                     '-p', 'line_period_s:=0.0'], stdin=True))
                bridge.write(b'0 30\n')              # tilted: the pile moves, fields flow
                pairs.append((sig, sim, bridge))
            for sig, sim, bridge in pairs:
                assert sim.wait_for(r'gib_simulator: \d+ x \d+ grid'), sim.err
                assert bridge.wait_for('wiimote_bridge: source stdin'), bridge.err
            time.sleep(0.3 + 0.1 * (i % 3))           # well into stepping and publishing
            for sig, sim, bridge in pairs:
                assert sim.proc.poll() is None and bridge.proc.poll() is None
                sim.proc.send_signal(sig)
                bridge.proc.send_signal(sig)
            for sig, sim, bridge in pairs:
                tries[sig.name] += 1
                for name, child in (('gib_simulator', sim), ('wiimote_bridge', bridge)):
                    rc = child.wait(EXIT_BOUND_S)     # fails the test if it does not exit
                    if rc != 0 or 'Traceback' in child.err:
                        failures.append((sig.name, i, name, rc,
                                         child.err.strip().splitlines()[-2:]))
                    if GUARD_REPORT in child.err:
                        guarded.append((sig.name, i, name))
    assert tries == {sig.name: TRIES for sig in SIGNALS}
    assert not failures, failures
    if guarded:                 # exited as they must, but through the guard: worth knowing
        warnings.warn('the exit guard ended a hung DDS teardown: %s' % (guarded,))


GUARD_CHILD = """
import ctypes, sys
from gib_ros.ros.rosutil import exit_guard
armed = exit_guard(float(sys.argv[1]), int(sys.argv[2]))
print('armed' if armed else 'faulthandler only', flush=True)
ctypes.PyDLL(None).sleep(60)     # blocked in C holding the GIL, like the DDS teardown
print('not reached', flush=True)
"""


@pytest.mark.parametrize('code', [0, 3])
def test_exit_guard_ends_a_process_stuck_in_c_holding_the_gil(code):
    """What the guard does when the teardown hangs: the stacks on stderr, then the exit
    code it was given, though no Python thread can run."""
    with Child([sys.executable, '-c', GUARD_CHILD, '0.5', str(code)]) as proc:
        rc = proc.wait(EXIT_BOUND_S)            # the sleep alone would take 60 s
    assert 'not reached' not in proc.out
    assert GUARD_REPORT in proc.err and 'Timeout (' in proc.err, proc.err
    if 'armed' in proc.out:
        assert rc == code
    else:                                       # no POSIX timer here: faulthandler's exit
        assert rc == 1


def test_demo_runs_end_to_end_and_records_its_session(tmp_path):
    session = tmp_path / 'demo.mcap'
    with Child([script('gib_demo'), '--out', str(tmp_path), '--line-period', '0.03',
                '--settle', '1', '--record', str(session)], group=True) as demo:
        assert demo.wait(120) == 0, demo.out + demo.err
        assert (tmp_path / 'before.png').stat().st_size > 1000
        assert (tmp_path / 'after.png').stat().st_size > 1000
        assert 'before:' in demo.out and 'after:' in demo.out
        assert 'Traceback' not in demo.err
    assert 'gib_demo: recorded %s' % session in demo.out
    from mcap.reader import make_reader
    from gib_ros.ros import record
    with open(session, 'rb') as f:
        reader = make_reader(f)
        s = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
    ns = meta[record.METADATA_NAME]['namespace']
    assert meta[record.METADATA_NAME]['made_by'] == 'gib_demo --record'
    for topic in ('gib/height_field', 'gib/grid_info', 'gib/markers', 'container/pose'):
        assert counts.get(ns + '/' + topic, 0) >= 1, (topic, counts)
    assert counts[ns + '/gib/height_field'] > 10 and counts[ns + '/container/pose'] > 10
    # a file --check can use: the rate comes from gib/grid_info
    info, fields, poses = record.load_session(session)
    assert info['rate_hz'] == 60.0 and len(fields) > 10 and len(poses) > 10


def _node_pids(demo):
    m = demo.wait_for(r'gib_simulator pid (\d+), wiimote_bridge pid (\d+)')
    assert m, demo.out + demo.err
    return int(m.group(1)), int(m.group(2))


def test_demo_stops_its_nodes_on_its_own_timeout(tmp_path):
    with Child([script('gib_demo'), '--out', str(tmp_path), '--discovery-timeout', '0'],
               group=True) as demo:
        pids = _node_pids(demo)
        assert demo.wait(60) == 1
        assert 'no height field' in demo.err
        assert all(gone(p) for p in pids), pids


def test_demo_stops_its_nodes_on_sigterm(tmp_path):
    with Child([script('gib_demo'), '--out', str(tmp_path)], group=True) as demo:
        pids = _node_pids(demo)
        assert demo.wait_for('playing', timeout=60), demo.out + demo.err
        demo.proc.send_signal(signal.SIGTERM)
        assert demo.wait(60) == 128 + signal.SIGTERM
        assert all(gone(p) for p in pids), pids
        assert 'Traceback' not in demo.err


def _check_layout(prefix):
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'gib_ros'
    assert marker.is_file()
    share = prefix / 'share' / 'gib_ros'
    for f in ('package.xml', 'config/params.yaml', 'config/materials.yaml',
              'config/tilt_script.txt'):
        assert (share / f).is_file(), f
    for exe in ('gib_simulator', 'wiimote_bridge', 'gib_demo'):
        path = prefix / 'lib' / 'gib_ros' / exe      # where `ros2 run gib_ros <exe>` looks
        assert path.is_file() and os.access(path, os.X_OK), path


def test_installed_layout_setup_py_install(tmp_path):
    """What colcon's ament_python build does: setup.py install into a prefix."""
    pytest.importorskip('setuptools')
    prefix = tmp_path / 'install'
    install_package(prefix, tmp_path, timeout=120)
    _check_layout(prefix)
    # The installed executable runs from the install prefix and finds its share/ config.
    site = sysconfig.get_path('purelib', vars={'base': str(prefix), 'platbase': str(prefix)})
    env = dict(os.environ, PYTHONPATH=site, AMENT_PREFIX_PATH=str(prefix))
    r = subprocess.run([str(prefix / 'lib' / 'gib_ros' / 'gib_simulator'), '--ros-args',
                        '-p', 'material:=gravel'], capture_output=True, text=True,
                       timeout=60, env=env, cwd=tmp_path)
    assert r.returncode == 2 and "'material'" in r.stderr and 'fried_rice' in r.stderr, \
        r.stderr


@pytest.mark.skipif(shutil.which('colcon') is None, reason='colcon is not installed '
                    '(pip install colcon-common-extensions to run this check)')
def test_installed_layout_colcon_build(tmp_path):
    ws = tmp_path / 'ws'
    pkg = ws / 'src' / 'gib_ros'
    pkg.mkdir(parents=True)
    copy_package(pkg)
    r = subprocess.run(['colcon', 'build', '--packages-select', 'gib_ros'], cwd=ws,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run(['colcon', 'list', '--names-only'], cwd=ws, capture_output=True,
                       text=True, timeout=60)
    _check_layout(ws / 'install' / 'gib_ros')
    # the type colcon saw: ament_python, i.e. catkin_pkg accepted package.xml
    r = subprocess.run(['colcon', 'list', '--base-paths', 'src'], cwd=ws, capture_output=True,
                       text=True, timeout=60)
    assert 'ros.ament_python' in r.stdout, r.stdout
