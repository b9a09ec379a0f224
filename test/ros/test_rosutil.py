"""rosutil's executor: the EventsExecutor where rclpy has it, and a spin that ends when the
context shuts down (the EventsExecutor's own spin() of rclpy 9.1.2 never did)."""
import threading

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.executors import ExternalShutdownException  # noqa: E402

from gib_ros.ros.rosutil import make_executor, spin  # noqa: E402


def test_make_executor_gives_the_events_executor_even_under_a_captured_stderr(capsys):
    """pytest's captured stderr has no file descriptor, which the EventsExecutor's
    faulthandler.enable() needs; make_executor hands it the process's own."""
    pytest.importorskip('rclpy.experimental')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    try:
        ex = make_executor(ctx)
        assert type(ex).__name__ == 'EventsExecutor'
        ex.shutdown()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_spin_runs_the_callbacks_and_returns_when_the_context_shuts_down():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    node = rclpy.create_node('spin_probe', context=ctx)
    ticks = []
    node.create_timer(0.01, lambda: ticks.append(1))
    ex = make_executor(ctx)
    ex.add_node(node)
    ended = []

    def run():
        try:
            spin(ex, ctx)
        except ExternalShutdownException:
            pass
        ended.append(True)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    stop = threading.Timer(0.5, rclpy.try_shutdown, kwargs={'context': ctx})
    stop.start()
    thread.join(timeout=20.0)
    stop.join()
    assert ended, 'spin did not return after the shutdown'
    assert len(ticks) >= 5                     # the timer ran meanwhile
    ex.shutdown()
    node.destroy_node()
