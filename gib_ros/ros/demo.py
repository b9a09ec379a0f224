"""gib_demo: the simulator and the Wiimote bridge as two processes talking over DDS.

Pipes the bundled tilt script (config/tilt_script.txt) into the bridge, prints collapse and
spill events as they arrive, saves the height field before and after as PNGs, and exits by
itself (about 14 s of script plus discovery and settling) with code 0. ``--record OUT.mcap``
also records the session as gib_record does (every topic of gib_ros.ros.record's
DEFAULT_TOPICS, gib/markers included), for gib_replay and Foxglove.

The two nodes never outlive the demo: however it ends (done, a timeout, an exception,
Ctrl-C, SIGTERM) it stops them (SIGINT, then SIGKILL if they outlive their own bound on
their teardown), and on Linux they get SIGTERM from the kernel if the demo itself is killed
outright.

``--spatula`` plays config/spatula_script.txt instead (issue 11): the spatula pushes the rice
of the level skillet to one side in three passes (``tool x y [z [yaw]]`` lines on
``tool/pose``), is taken out, and the pan is tilted; the push events are printed too.
"""
import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from gib_ros.core.config_files import config_path

from .tilt import count_tilt_lines

NAMESPACE = '/gib_demo'


def dds_env(domain_id=None):
    """Environment for DDS children: UDP on localhost only, a domain of our own."""
    if domain_id is None:
        domain_id = 10 + os.getpid() % 90
    return {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_DOMAIN_ID': str(domain_id)}


def save_height_png(heights, info, path, title):
    """PNG of a height field (mm) with the container outline; returns the path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    r = info['resolution']
    x0, y0 = info['origin']
    extent = [x0 - r / 2, x0 + (info['width'] - 0.5) * r,
              y0 - r / 2, y0 + (info['height'] - 0.5) * r]
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=100)
    im = ax.imshow(np.asarray(heights) * 1000.0, origin='lower', extent=extent,
                   cmap='YlOrBr', interpolation='nearest')
    poly = np.asarray(info['polygon'] + info['polygon'][:1])
    ax.plot(poly[:, 0], poly[:, 1], 'k-', lw=1)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label='height (mm)')
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def format_event(d, t0):
    if d.get('kind') == 'push':
        return ('[%6.2f s] push     #%d  %.2f cm^3 by the tool at (%+.3f, %+.3f) m, edge '
                '%.1f mm%s' % (d['stamp'] - t0, d['id'], d['volume'] * 1e6, d['x'], d['y'],
                               d['z'] * 1000, ', %.2f cm^3 over the rim' % (d['spilled'] * 1e6)
                               if d.get('spilled') else ''))
    if d.get('kind') == 'spill':
        return ('[%6.2f s] spill    #%d  %.2f cm^3 over the rim (total %.2f cm^3)'
                % (d['stamp'] - t0, d['id'], d['volume'] * 1e6,
                   (d.get('total_spilled') or 0.0) * 1e6))
    ratio = d.get('ratio')
    return ('[%6.2f s] collapse #%d at (%+.3f, %+.3f) m  apex %.1f mm  r %.1f mm  R %s  '
            '%.2f cm^3 over %s steps (%s)'
            % (d['stamp'] - t0, d['id'], d['x'], d['y'], d['apex_height'] * 1000,
               d['radius'] * 1000, 'n/a' if ratio is None else '%.2f' % ratio,
               d['volume'] * 1e6, d['steps'], d['model']))


def _stop(proc, name, timeout=None):
    """SIGINT, then SIGKILL after ``timeout`` s (default: the child's own bound on its
    teardown, gib_ros.ros.rosutil.TEARDOWN_GRACE_S, plus 5 s); returns the exit code."""
    if timeout is None:
        from .rosutil import TEARDOWN_GRACE_S
        timeout = TEARDOWN_GRACE_S + 5.0
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        print('gib_demo: %s did not stop on SIGINT, killing it' % name, file=sys.stderr)
        proc.kill()
        return proc.wait()


def _die_with_parent():
    """preexec_fn of the children (Linux): SIGTERM them when the demo dies, even by SIGKILL."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class _Terminated(Exception):
    """SIGTERM reached the demo: stop the children and exit 128 + 15."""


_terminated = []       # the SIGTERM that came, if one did


def _on_sigterm(signum, frame):
    """Only note the signal: raised from here, _Terminated could surface inside rclpy's C++
    code (taking a message), which turns it into a RuntimeError and a traceback."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)     # once: let the clean-up finish
    _terminated.append(signum)


def _raise_if_terminated():
    if _terminated:
        raise _Terminated()


def _start(stack, name, argv, env, log, stdin=None):
    """A child node whose stop (SIGINT, then kill) is registered on ``stack`` first thing."""
    proc = subprocess.Popen(argv, env=env, stdin=stdin, stdout=log, stderr=subprocess.STDOUT,
                            preexec_fn=_die_with_parent if sys.platform == 'linux' else None)
    rcs = {}
    stack.callback(lambda: rcs.setdefault(name, _stop(proc, name)))
    return proc, rcs


def main(argv=None):
    ap = argparse.ArgumentParser(prog='gib_demo', description=__doc__.splitlines()[0])
    ap.add_argument('--out', default='demo_out', help='directory for the PNGs and logs '
                    '(default ./demo_out)')
    ap.add_argument('--script', default=None, help='tilt script (default: the bundled '
                    'config/tilt_script.txt)')
    ap.add_argument('--spatula', action='store_true', help='play the bundled '
                    'config/spatula_script.txt: push the rice to one side, then tilt')
    ap.add_argument('--line-period', type=float, default=0.2,
                    help='seconds per tilt line (default 0.2)')
    ap.add_argument('--settle', type=float, default=2.0,
                    help='seconds to wait after the script (default 2)')
    ap.add_argument('--discovery-timeout', type=float, default=30.0)
    ap.add_argument('--record', metavar='OUT.mcap', default=None,
                    help='also record the session to this MCAP file (as gib_record does)')
    args = ap.parse_args(argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.script and args.spatula:
        ap.error('give --script or --spatula, not both')
    script = (Path(args.script) if args.script
              else config_path('spatula_script.txt' if args.spatula else 'tilt_script.txt'))
    params = config_path('params.yaml')
    text = script.read_text()
    n_lines = count_tilt_lines(text)
    env = dict(os.environ, **dds_env())
    os.environ.update(dds_env(int(env['ROS_DOMAIN_ID'])))   # for this process' rclpy too
    ros_args = ['--ros-args', '--params-file', str(params), '-r', '__ns:=' + NAMESPACE]
    print('gib_demo: ROS_DOMAIN_ID=%s, logs and pictures in %s/' % (env['ROS_DOMAIN_ID'], out))
    _terminated.clear()
    signal.signal(signal.SIGTERM, _on_sigterm)
    rcs = {}
    rc = 1
    try:
        with contextlib.ExitStack() as stack:
            sim_log = stack.enter_context(open(out / 'gib_simulator.log', 'w'))
            bridge_log = stack.enter_context(open(out / 'wiimote_bridge.log', 'w'))
            sim, sim_rc = _start(stack, 'gib_simulator',
                                 [sys.executable, '-m', 'gib_ros.ros.simulator_node'] + ros_args,
                                 env, sim_log)
            bridge, bridge_rc = _start(
                stack, 'wiimote_bridge', [sys.executable, '-m', 'gib_ros.ros.wiimote_bridge']
                + ros_args + ['-p', 'line_period_s:=%g' % args.line_period], env, bridge_log,
                stdin=subprocess.PIPE)
            stack.callback(_close_quietly, bridge.stdin)
            # registered last, so it runs first: no SIGTERM cuts the clean-up short
            stack.callback(signal.signal, signal.SIGTERM, signal.SIG_IGN)
            print('gib_demo: gib_simulator pid %d, wiimote_bridge pid %d'
                  % (sim.pid, bridge.pid), flush=True)
            try:
                _raise_if_terminated()
                rc = _watch(args, out, text, n_lines, sim, bridge)
                _raise_if_terminated()
            except KeyboardInterrupt:
                print('gib_demo: interrupted', file=sys.stderr)
                rc = 130
        rcs = dict(sim_rc, **bridge_rc)
    except _Terminated:
        print('gib_demo: terminated (SIGTERM); the nodes were stopped', file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if rc == 0 and any(rcs.values()):
        print('gib_demo: children exited with %s (see the logs)' % (rcs,), file=sys.stderr)
        rc = 1
    return rc


def _close_quietly(f):
    try:
        f.close()
    except OSError:
        pass


def _watch(args, out, text, n_lines, sim, bridge):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    from . import convert
    from .simulator_node import QOS_EVENTS, QOS_FIELD, QOS_GRID_INFO

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    node = rclpy.create_node('gib_demo_monitor', namespace=NAMESPACE, context=ctx)
    state = {'field': None, 'info': None, 'pose': False, 'events': [], 't0': None}

    def on_field(msg):
        state['field'] = convert.image_to_heights(msg)

    def on_event(msg):
        d = json.loads(msg.data)
        state['events'].append(d)
        print(format_event(d, state['t0'] if state['t0'] is not None else d['stamp']),
              flush=True)

    node.create_subscription(Image, 'gib/height_field', on_field, QOS_FIELD)
    node.create_subscription(String, 'gib/grid_info',
                             lambda m: state.update(info=json.loads(m.data)), QOS_GRID_INFO)
    node.create_subscription(String, 'gib/collapse_events', on_event, QOS_EVENTS)
    node.create_subscription(PoseStamped, 'container/pose',
                             lambda m: state.update(pose=True), 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    writer = recorder = None
    if args.record:
        from .record import DEFAULT_TOPICS, SessionWriter, make_recorder_node
        writer = SessionWriter(args.record)
        recorder = make_recorder_node(writer, DEFAULT_TOPICS, context=ctx, namespace=NAMESPACE)
        executor.add_node(recorder)
        print('gib_demo: recording the session to %s' % args.record, flush=True)

    def spin_for(seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            _raise_if_terminated()
            if until is not None and until():
                return True
            if sim.poll() is not None or bridge.poll() is not None:
                return False
            try:
                executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:     # rclpy's signal handler shut us down
                _raise_if_terminated()
                raise KeyboardInterrupt from None
        return until is None

    try:
        ok = spin_for(args.discovery_timeout, lambda: state['field'] is not None
                      and state['info'] is not None and state['pose'])
        if not ok:
            print('gib_demo: no height field / pose within %.0f s (simulator rc %s, bridge '
                  'rc %s); see the logs in %s' % (args.discovery_timeout, sim.poll(),
                                                  bridge.poll(), out), file=sys.stderr)
            return 1
        info = state['info']
        before = state['field'].copy()
        v0 = convert.field_volume(before, info['resolution'])
        state['t0'] = node.get_clock().now().nanoseconds * 1e-9
        p = save_height_png(before, info, out / 'before.png',
                            'before: %s, %.1f cm^3' % (info['material']['name'], v0 * 1e6))
        print('gib_demo: before: %.2f cm^3 of %s on a %d x %d grid -> %s'
              % (v0 * 1e6, info['material']['name'], info['width'], info['height'], p))
        print('gib_demo: playing %d tilt lines at %.2f s each' % (n_lines, args.line_period),
              flush=True)
        bridge.stdin.write(text.encode())
        bridge.stdin.close()
        if not spin_for(n_lines * args.line_period + args.settle):
            print('gib_demo: a child died early (simulator rc %s, bridge rc %s)'
                  % (sim.poll(), bridge.poll()), file=sys.stderr)
            return 1
        after = state['field']
        v1 = convert.field_volume(after, info['resolution'])
        p = save_height_png(after, info, out / 'after.png', 'after: %.1f cm^3, %d events'
                            % (v1 * 1e6, len(state['events'])))
        kinds = [e.get('kind') for e in state['events']]
        # spilled as the node reported it (the images are float32: v0 - v1 rounds)
        spilled = sum(e.get('volume') or 0.0 for e in state['events'] if e.get('kind') == 'spill')
        print('gib_demo: after: %.2f cm^3 in the container (%.2f cm^3 spilled), %d collapse '
              'and %d spill events -> %s'
              % (v1 * 1e6, spilled * 1e6, kinds.count('collapse'), kinds.count('spill'), p))
        if 'push' in kinds:
            print('gib_demo: %d push events, %.2f cm^3 carried by the tool'
                  % (kinds.count('push'), 1e6 * sum(e['volume'] for e in state['events']
                                                    if e.get('kind') == 'push')))
        return 0
    finally:
        try:
            if writer is not None:
                _close_recording(writer, args.record)
            executor.shutdown()
            node.destroy_node()
            if recorder is not None:
                recorder.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)


def _close_recording(writer, path):
    from .record import DEFAULT_TOPICS
    writer.close({'namespace': NAMESPACE, 'topics': ' '.join(DEFAULT_TOPICS),
                  'made_by': 'gib_demo --record'})
    counts = ', '.join('%s %d' % (t[len(NAMESPACE) + 1:], n)
                       for t, n in sorted(writer.counts.items()))
    print('gib_demo: recorded %s (%d bytes): %s'
          % (path, os.path.getsize(path), counts or 'nothing'), flush=True)


if __name__ == '__main__':
    raise SystemExit(main())
