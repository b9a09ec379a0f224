"""Shared test set-up. DDS is confined before any test can initialise rclpy: UDP on localhost
only, and a ROS_DOMAIN_ID of this run's own (from the pid) so parallel runs never cross."""
import os
import time

import pytest
from hypothesis import settings

# Hypothesis: deterministic in CI (CI=true), exploring locally. No deadline either way: the
# machines are shared and speed belongs in benchmarks.
settings.register_profile('ci', derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile('dev', deadline=None)
settings.load_profile('ci' if os.environ.get('CI', '').lower() in ('1', 'true', 'yes') else 'dev')

os.environ['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(100 + os.getpid() % 100)


def _spin_until(executor, predicate, timeout=10.0):
    """Spin ``executor`` until ``predicate()`` is true; returns its last value.

    The timeout only bounds a hung test; no test asserts on how long this takes.
    """
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            return predicate()
        executor.spin_once(timeout_sec=0.02)
    return True


@pytest.fixture(scope='module')
def ros_context():
    """One rclpy Context per test module (initialised here, shut down after the module)."""
    rclpy = pytest.importorskip('rclpy')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def executor(ros_context):
    """The nodes' executor (:func:`gib_ros.ros.rosutil.make_executor`) on the module's
    context; its nodes are destroyed after."""
    from gib_ros.ros.rosutil import make_executor
    ex = make_executor(ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


@pytest.fixture
def spin_until():
    """``spin_until(executor, predicate, timeout=10.0)``: spin until predicate() holds."""
    return _spin_until


# Under mutmut (MUTANT_UNDER_TEST names the mutant) a test that pytest-timeout stopped is a
# timeout, not a kill: the run exits with mutmut's timeout code, so its report keeps the two
# apart (setup.cfg, [mutmut]). Outside mutmut this changes nothing.
MUTMUT_TIMEOUT_EXIT = 36
_timed_out = []


def pytest_sessionstart(session):
    _timed_out.clear()          # mutmut runs several sessions in one process


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.failed and 'from pytest-timeout' in str(report.longrepr):
        _timed_out.append(item.nodeid)


def pytest_sessionfinish(session, exitstatus):
    if _timed_out and os.environ.get('MUTANT_UNDER_TEST'):
        session.exitstatus = MUTMUT_TIMEOUT_EXIT
