"""gib_simulator as its own process (console script, params file, SIGINT), start-up errors,
the demo end to end, and the installed (ament) layout."""
import json
import os
import shutil
import signal
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gib_ros.ros import convert  # noqa: E402
from gib_ros.ros.simulator_node import QOS_GRID_INFO  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / 'config' / 'params.yaml'
BIN = Path(sys.executable).parent


def script(name):
    path = BIN / name
    if not path.exists():
        found = shutil.which(name)
        if found is None:
            pytest.fail('console script %s not installed (pip install -e .)' % name)
        path = Path(found)
    return str(path)


def test_simulator_process_publishes_and_stops_cleanly_on_sigint(ros_context, executor,
                                                                 spin_until):
    proc = subprocess.Popen([script('gib_simulator'), '--ros-args', '--params-file',
                             str(PARAMS), '-r', '__ns:=/proc_test', '-p', 'frame_id:=pan'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        node = rclpy.create_node('listener', namespace='/proc_test', context=ros_context)
        executor.add_node(node)
        fields, infos = [], []
        node.create_subscription(Image, 'gib/height_field', fields.append, 10)
        node.create_subscription(String, 'gib/grid_info',
                                 lambda m: infos.append(json.loads(m.data)), QOS_GRID_INFO)
        assert spin_until(executor, lambda: (fields and infos) or proc.poll() is not None,
                          timeout=40)
        assert proc.poll() is None, proc.communicate()
        msg = fields[-1]
        assert msg.header.frame_id == 'pan' and infos[-1]['frame_id'] == 'pan'
        h = convert.image_to_heights(msg)
        assert (msg.height, msg.width) == (infos[-1]['height'], infos[-1]['width'])
        assert convert.field_volume(h, infos[-1]['resolution']) == pytest.approx(
            infos[-1]['initial_volume'], rel=1e-3)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'Traceback' not in out


@pytest.mark.parametrize('args, name', [
    (['-p', 'container.radius:=-0.2'], 'container.radius'),
    (['-p', 'collapse_model:=fast'], 'collapse_model'),
    (['-p', 'material:=gravel'], 'material'),
    (['-p', 'rate_hz:=fast'], 'rate_hz'),
    (['-p', 'initial_heights:=/no/such/file.npy'], 'initial_heights'),
])
def test_bad_parameter_at_start_up_is_one_line_and_non_zero(args, name):
    r = subprocess.run([script('gib_simulator'), '--ros-args', '--params-file', str(PARAMS)]
                       + args, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith('gib_simulator: error:') and name in lines[0]
    assert 'Traceback' not in r.stderr + r.stdout


def test_bridge_process_reads_piped_stdin_and_stops_cleanly(ros_context, executor,
                                                           spin_until):
    from geometry_msgs.msg import PoseStamped

    from gib_ros.core import gravity_from_quaternion, tilt_from_gravity
    proc = subprocess.Popen([script('wiimote_bridge'), '--ros-args', '-r', '__ns:=/bridge_p',
                             '-p', 'line_period_s:=0.0'], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        proc.stdin.write('0 0\nbad line\n12 -7\n')
        proc.stdin.close()                               # end of input: keeps the last pose
        proc.stdin = None                                # (so communicate() won't flush it)
        node = rclpy.create_node('pose_listener', namespace='/bridge_p', context=ros_context)
        executor.add_node(node)
        poses = []
        node.create_subscription(PoseStamped, 'container/pose', poses.append, 10)

        def tilted():
            if not poses:
                return False
            q = poses[-1].pose.orientation
            t = tilt_from_gravity(gravity_from_quaternion(q.x, q.y, q.z, q.w))
            return t == pytest.approx((12.0, -7.0), abs=1e-6)
        assert spin_until(executor, lambda: tilted() or proc.poll() is not None, timeout=40)
        assert proc.poll() is None and tilted()
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err
    assert 'line 2 skipped' in err + out


def test_demo_runs_end_to_end(tmp_path):
    r = subprocess.run([script('gib_demo'), '--out', str(tmp_path), '--line-period', '0.03',
                        '--settle', '1'], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / 'before.png').stat().st_size > 1000
    assert (tmp_path / 'after.png').stat().st_size > 1000
    assert 'before:' in r.stdout and 'after:' in r.stdout
    assert 'Traceback' not in r.stderr


def _copy_package(dst):
    ignore = shutil.ignore_patterns('__pycache__', '*.egg-info', '.*')
    for name in ('setup.py', 'setup.cfg', 'package.xml'):
        shutil.copy(REPO / name, dst / name)
    for name in ('resource', 'config', 'gib_ros'):
        shutil.copytree(REPO / name, dst / name, ignore=ignore)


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
    src = tmp_path / 'src'
    src.mkdir()
    _copy_package(src)
    prefix = tmp_path / 'install'
    r = subprocess.run([sys.executable, 'setup.py', '-q', 'build', '--build-base',
                        str(tmp_path / 'build'), 'install', '--prefix', str(prefix),
                        '--record', str(tmp_path / 'record.txt'),
                        '--single-version-externally-managed'],
                       cwd=src, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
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
    _copy_package(pkg)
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
