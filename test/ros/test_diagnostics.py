"""StepStats and the /diagnostics message, driven by synthetic timings (no clock, no ROS
for the stats)."""
import time

import pytest

from gib_ros.ros import diagnostics
from gib_ros.ros.diagnostics import OK, WARN, StepStats


def run_steps(stats, t0, seconds, hz, duration_s=0.001, **kw):
    """Steps at ``hz`` from t0 for ``seconds``; returns the time of the last one."""
    n = int(round(seconds * hz))
    t = t0
    for i in range(1, n + 1):
        t = t0 + i / hz
        stats.record_step(t, duration_s, **kw)
    return t


def test_on_rate_is_ok_and_reports_the_figures():
    s = StepStats(60.0, 0.0)
    t = run_steps(s, 0.0, 2.0, 60.0, volume=3e-4, spilled=1e-6, collapses=0)
    s.record_step(t + 1 / 60, 0.002, collapses=2)
    r = s.report(t + 1 / 60)
    assert r.level == OK and r.message == 'ok'
    assert r.achieved_hz == pytest.approx(60.0, abs=1.5)
    assert r.steps == 121 and r.collapses == 2
    assert r.volume == 3e-4 and r.spilled == 1e-6
    values = dict(r.values())
    assert values['achieved rate'].endswith(' steps/s')
    assert values['target rate'] == '60 steps/s'
    assert values['volume'] == '3.0000e-04 m^3'
    assert values['step time p50'] == '1.000 ms'


def test_slow_stepping_warns_and_recovers():
    s = StepStats(60.0, 0.0)
    t = run_steps(s, 0.0, 2.0, 50.0)                  # 50 < 0.9 * 60
    r = s.report(t)
    assert r.level == WARN and 'below 90 %' in r.message
    t = run_steps(s, t, 1.5, 56.0)                    # 56 > 54: within 90 %
    r = s.report(t)
    assert r.level == OK, r.message
    assert r.achieved_hz == pytest.approx(56.0, abs=1.5)


def test_a_stall_warns():
    s = StepStats(60.0, 0.0)
    t = run_steps(s, 0.0, 1.0, 60.0)
    r = s.report(t + 0.5)                             # nothing for half a second
    assert r.level == WARN and r.achieved_hz == pytest.approx(30.0, abs=1.5)
    assert s.report(t + 5.0).achieved_hz == 0.0


def test_rejected_poses_warn_once_per_report():
    s = StepStats(60.0, 0.0)
    t = run_steps(s, 0.0, 1.0, 60.0)
    s.record_rejected_pose()
    s.record_rejected_pose()
    r = s.report(t)
    assert r.level == WARN and '2 pose(s) rejected' in r.message
    assert r.poses_rejected == 2 and r.poses_rejected_recent == 2
    t = run_steps(s, t, 1.0, 60.0)
    r = s.report(t)
    assert r.level == OK and r.poses_rejected == 2 and r.poses_rejected_recent == 0


def test_start_up_and_pause_are_not_warnings():
    s = StepStats(60.0, 10.0)
    r = s.report(10.0)
    assert r.level == OK and r.achieved_hz is None and r.step_p50_s is None
    t = run_steps(s, 10.0, 0.25, 60.0)                # a quarter second in: 60 Hz so far
    assert s.report(t).level == OK
    s.set_paused(True, t)
    r = s.report(t + 3.0)
    assert r.level == OK and r.message == 'paused' and r.paused
    s.set_paused(False, t + 3.0)                      # the window starts afresh
    t2 = run_steps(s, t + 3.0, 0.3, 60.0)
    r = s.report(t2)
    assert r.level == OK and r.achieved_hz == pytest.approx(60.0, abs=4.0)


def test_new_target_rate():
    s = StepStats(60.0, 0.0)
    t = run_steps(s, 0.0, 1.0, 60.0)
    s.set_rate(120.0, t)
    t = run_steps(s, t, 1.0, 60.0)                    # still 60 Hz: half the new target
    r = s.report(t)
    assert r.level == WARN and r.rate_hz == 120.0
    with pytest.raises(ValueError, match='rate_hz'):
        s.set_rate(0.0, t)


def test_step_time_percentiles_come_from_a_bounded_window():
    s = StepStats(100.0, 0.0, time_window=100)
    for i in range(1, 101):
        s.record_step(i / 100.0, i * 1e-3)            # 1 .. 100 ms
    r = s.report(1.0)
    assert r.step_p50_s == pytest.approx(50.5e-3)
    assert r.step_p99_s == pytest.approx(99.01e-3)
    for i in range(101, 201):
        s.record_step(i / 100.0, 1e-3)                # the old, slow ones fall out
    r = s.report(2.0)
    assert r.step_p99_s == pytest.approx(1e-3)


def test_diagnostic_array_message():
    pytest.importorskip('diagnostic_msgs')
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import deserialize_message, serialize_message
    s = StepStats(60.0, 0.0)
    t = run_steps(s, 0.0, 1.0, 30.0, volume=2e-4, spilled=0.0)
    msg = diagnostics.diagnostic_array(s.report(t), '/skillet/gib_simulator',
                                       stamp=Time(sec=5, nanosec=7))
    back = deserialize_message(serialize_message(msg), DiagnosticArray)
    assert back.header.stamp.sec == 5 and back.header.stamp.nanosec == 7
    (status,) = back.status
    assert status.level == DiagnosticStatus.WARN
    assert status.name == '/skillet/gib_simulator' and 'below 90 %' in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values['achieved rate'] == '30.0 steps/s'
    assert values['spilled'] == '0.0000e+00 m^3'
    assert all(isinstance(v, str) and v for v in values.values())
    s2 = StepStats(60.0, 0.0)
    t = run_steps(s2, 0.0, 1.0, 60.0)
    ok = diagnostics.diagnostic_array(s2.report(t), 'gib_simulator')
    assert ok.status[0].level == DiagnosticStatus.OK


# --- through the node, in its own process ----------------------------------------------------
def test_node_diagnostics_warn_when_starved_and_come_back_to_ok(
        ros_context, executor, spin_until):
    """rate_hz 1000 on a fine grid whose pile keeps moving: more than the host can step, so
    /diagnostics warns; at rate_hz 20 it is OK again; a rejected pose warns once. The grid
    has 0.8 mm cells (about 83,000): on 1.5 mm cells a fast host kept up 1,000 steps/s
    for the 90 s the test waits (at 63196bd, whose jammed heap costs a 1 ms step less than
    the levelled layer did), and on 0.8 mm cells it reached 468 to 502."""
    import math
    import signal

    rclpy = pytest.importorskip('rclpy')
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from gib_ros.core import quaternion_from_tilt
    from gib_ros.ros import convert

    from children import Child, script

    ns = '/diag_proc'
    name = ns + '/gib_simulator'
    argv = [script('gib_simulator'), '--ros-args', '-r', '__ns:=' + ns, '-p',
            'resolution:=0.0008', '-p', 'rate_hz:=1000.0', '-p', 'marker_rate_hz:=1.0']
    with Child(argv) as proc:
        node = rclpy.create_node('diag_client', namespace=ns, context=ros_context)
        executor.add_node(node)
        statuses = []
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if s.name == name), 10)
        pub = node.create_publisher(PoseStamped, 'container/pose', 10)
        t0 = time.monotonic()

        def slosh():              # +-25 deg every 0.3 s: the pile never comes to rest
            pitch = 25.0 if int((time.monotonic() - t0) / 0.3) % 2 else -25.0
            pub.publish(convert.pose_stamped(quaternion_from_tilt(0.0, pitch)))
            return True

        def seen(level, target, since=0, text=''):
            return any(s.level == level and text in s.message
                       and {kv.key: kv.value for kv in s.values}['target rate'] == target
                       for s in statuses[since:])

        warn = DiagnosticStatus.WARN
        starved = lambda: seen(warn, '1000 steps/s', 0, 'below 90 %')  # noqa: E731
        assert spin_until(executor, lambda: (slosh() and starved())
                          or proc.proc.poll() is not None, timeout=90), (proc.err, statuses)
        s = next(s for s in statuses if s.level == warn)
        values = {kv.key: kv.value for kv in s.values}
        assert float(values['achieved rate'].split()[0]) < 900.0, values
        assert values['step time p99'].endswith(' ms') and values['volume'].endswith('m^3')
        client = node.create_client(SetParameters, name + '/set_parameters')
        assert spin_until(executor, client.service_is_ready, timeout=30)
        future = client.call_async(SetParameters.Request(parameters=[Parameter(
            name='rate_hz', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                 double_value=20.0))]))
        assert spin_until(executor, future.done, timeout=30)
        assert future.result().results[0].successful
        n = len(statuses)
        assert spin_until(executor, lambda: seen(DiagnosticStatus.OK, '20 steps/s', n),
                          timeout=60), [(s.level, s.message) for s in statuses[n:]]
        pub.publish(convert.pose_stamped((math.nan, 0.0, 0.0, 1.0)))
        n = len(statuses)
        assert spin_until(executor, lambda: seen(warn, '20 steps/s', n, 'pose(s) rejected'),
                          timeout=30)
        n = len(statuses)
        assert spin_until(executor, lambda: seen(DiagnosticStatus.OK, '20 steps/s', n),
                          timeout=30)
        assert {kv.key: kv.value for kv in statuses[-1].values}['poses rejected'] == '1'
        assert proc.stop(signal.SIGINT) == 0, proc.err
