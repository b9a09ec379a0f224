"""gib_record, gib_replay: a session of the simulator to an MCAP file and back.

* ``gib_record OUT.mcap [--duration S] [--topic NAME ...]`` subscribes to the session's
  topics (names relative to the node's namespace, so ``--ros-args -r __ns:=/x`` moves them):
  container/pose, tool/pose, gib/height_field, gib/grid_info, gib/collapse_events and
  gib/markers. Each topic is subscribed as soon as a publisher shows up, with that
  publisher's type and a QoS that matches it (reliable only if every publisher is, transient
  local only if every publisher is, as rosbag2 does), as serialized messages. The file is
  an MCAP file of the ``ros2`` profile, as ``ros2 bag record -s mcap`` writes it: CDR
  messages, ``ros2msg`` schemas (the .msg text of the type followed by every type it uses,
  each after a line of 80 ``=`` and ``MSG: pkg/msg/Type``), the publishers'
  ``offered_qos_profiles`` on each channel, log time = reception time and publish time =
  the sender's time stamp (ns), zstd chunks. Ends on SIGINT / SIGTERM or after ``--duration``
  seconds and closes the file properly (summary and index written).
* ``gib_replay IN.mcap [--rate X]`` publishes the recorded container/pose and tool/pose
  into a running simulator (relative names again) with the recorded timing, ``X`` times
  faster.
* ``gib_replay --check IN.mcap`` needs no ROS: it runs the recorded poses through the core
  (:func:`check_session`) and prints how far the replayed height fields are from the
  recorded ones as JSON; exit code 1 beyond the tolerance, 2 for a file it cannot use.
* ``python -m gib_ros.ros.record --make-test-session PATH`` records the demo (simulator and
  bridge playing config/tilt_script.txt, as gib_demo runs them) into PATH: the session the
  tests replay (test/data/demo_session.mcap).
"""
import argparse
import importlib
import json
import os
import re
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

DEFAULT_TOPICS = ('container/pose', 'tool/pose', 'gib/height_field', 'gib/grid_info',
                  'gib/collapse_events', 'gib/markers')
#: What gib_replay publishes (the inputs of a session).
REPLAY_TOPICS = ('container/pose', 'tool/pose')
#: The session's own metadata record in the MCAP file (namespace, topics).
METADATA_NAME = 'gib_record'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
DELIMITER = '=' * 80
#: Default tolerances of ``gib_replay --check`` (see check_session).
CHECK_L1 = 0.05
CHECK_MAX_DH = 0.02
#: --check: a tilt change is tried at the step after its reception and one step later,
#: each over this many recorded fields (at most).
ATTRIBUTION_HORIZON = 30
#: ... and taken late only when that halves the summed L1 over them and saves more than
#: this much of it: a tilt that changes nothing for a while is not evidence.
ATTRIBUTION_MARGIN = 1e-4
#: The test session: the demo on the default skillet (see make_test_session).
TEST_SESSION = Path('test') / 'data' / 'demo_session.mcap'

_PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8',
                         'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string',
                         'wstring'))
_ARRAY = re.compile(r'\[[^\]]*\]$')
_BOUND = re.compile(r'<=\d+$')


# --- message definitions (ROS-free: the .msg files the interface packages install) ----------
def _share_dirs():
    dirs = [Path(p) / 'share' for p in
            filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep))]
    dirs.append(Path(sys.prefix) / 'share')
    return dirs


def split_type(type_name):
    """('pkg', 'Type') of 'pkg/msg/Type' or 'pkg/Type'; ValueError otherwise."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError('not a message type name (pkg/msg/Type): %r' % type_name)


def msg_file(type_name):
    """Path of the .msg file of a message type under share/<pkg>/msg of $AMENT_PREFIX_PATH
    or sys.prefix (where the interface wheels and colcon put them); FileNotFoundError."""
    pkg, name = split_type(type_name)
    for share in _share_dirs():
        path = share / pkg / 'msg' / (name + '.msg')
        if path.is_file():
            return path
    raise FileNotFoundError('no %s/msg/%s.msg under %s' % (
        pkg, name, ', '.join(str(d) for d in _share_dirs())))


def field_types(text, pkg):
    """The non-primitive types ('pkg/msg/Type') the fields of a .msg text use, in order."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        base = _BOUND.sub('', _ARRAY.sub('', line.split()[0]))
        if base in _PRIMITIVES:
            continue
        dep_pkg, dep = split_type(base) if '/' in base else (pkg, base)
        full = '%s/msg/%s' % (dep_pkg, dep)
        if full not in out:
            out.append(full)
    return out


def message_definition(type_name):
    """The ros2msg schema text of a type, as rosbag2 writes it: the type's .msg text, then
    each type it depends on (recursively, once each) after the delimiter line and
    ``MSG: pkg/msg/Type``."""
    pkg, name = split_type(type_name)
    top = msg_file(type_name).read_text()
    parts = [top.rstrip('\n')]
    seen = {'%s/msg/%s' % (pkg, name)}
    todo = field_types(top, pkg)
    while todo:
        dep = todo.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = msg_file(dep).read_text()
        parts.append('%s\nMSG: %s\n%s' % (DELIMITER, dep, text.rstrip('\n')))
        todo.extend(t for t in field_types(text, split_type(dep)[0]) if t not in seen)
    return '\n'.join(parts) + '\n'


def qos_yaml(profiles):
    """offered_qos_profiles (YAML text, rosbag2's format) of rclpy QoSProfiles."""
    import yaml

    def duration(d):
        ns = int(d.nanoseconds)
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    items = [{'history': q.history.name.lower(), 'depth': int(q.depth),
              'reliability': q.reliability.name.lower(),
              'durability': q.durability.name.lower(),
              'deadline': duration(q.deadline), 'lifespan': duration(q.lifespan),
              'liveliness': q.liveliness.name.lower(),
              'liveliness_lease_duration': duration(q.liveliness_lease_duration),
              'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)}
             for q in profiles]
    return yaml.safe_dump(items, sort_keys=False) if items else ''


def relative_topic(topic, namespace):
    """A recorded (absolute) topic name relative to the recording's namespace."""
    ns = namespace.rstrip('/') + '/'
    return topic[len(ns):] if topic.startswith(ns) else topic.lstrip('/')


# --- writing ---------------------------------------------------------------------------------
class SessionWriter:
    """An MCAP file of the ros2 profile that takes serialized (CDR) messages; no ROS needed.

    ``add_channel(topic, type_name, offered_qos)`` once per topic, then ``write``; ``close``
    writes the summary (call it, or use ``with``).
    """

    def __init__(self, path):
        from mcap.writer import CompressionType, Writer
        self.path = Path(path)
        self._file = open(self.path, 'wb')
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='gib_ros gib_record')
        self._schemas = {}
        self._channels = {}
        self.counts = Counter()
        self.closed = False

    def add_channel(self, topic, type_name, offered_qos=''):
        if topic in self._channels:
            return self._channels[topic]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, SCHEMA_ENCODING, message_definition(type_name).encode())
        cid = self._writer.register_channel(topic, MESSAGE_ENCODING, self._schemas[type_name],
                                            {'offered_qos_profiles': offered_qos})
        self._channels[topic] = cid
        return cid

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """One serialized message (bytes with the CDR encapsulation header, as rclpy's raw
        subscriptions and serialize_message give them) on a registered topic."""
        log_time_ns = int(log_time_ns)
        self._writer.add_message(self._channels[topic], log_time_ns, bytes(data),
                                 int(publish_time_ns or log_time_ns),
                                 sequence=self.counts[topic])
        self.counts[topic] += 1

    def close(self, metadata=None):
        if self.closed:
            return
        self.closed = True
        try:
            if metadata:
                self._writer.add_metadata(METADATA_NAME, {k: str(v) for k, v in metadata.items()})
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --- reading ---------------------------------------------------------------------------------
def session_namespace(reader):
    """The namespace a session was recorded in: from its metadata, else from the topic of
    gib/height_field or container/pose, else '/'."""
    for md in reader.iter_metadata():
        if md.name == METADATA_NAME and 'namespace' in md.metadata:
            return md.metadata['namespace']
    summary = reader.get_summary()
    topics = [c.topic for c in summary.channels.values()] if summary else []
    for t in topics:
        for rel in ('gib/height_field', 'container/pose'):
            if t.endswith('/' + rel):
                return t[:-len(rel) - 1] or '/'
    return '/'


def read_session(path, topics):
    """Decoded messages of some relative topics: {topic: [(log_time_ns, publish_time_ns,
    message)]} in log-time order (mcap_ros2's dynamic decoder: no ROS needed)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {t: [] for t in topics}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        ns = session_namespace(reader)
        for _, channel, message, decoded in reader.iter_decoded_messages():
            rel = relative_topic(channel.topic, ns)
            if rel in out:
                out[rel].append((message.log_time, message.publish_time, decoded))
    return out


def _image_heights(msg):
    if msg.encoding != '32FC1':
        raise ValueError('gib/height_field: expected encoding 32FC1, got %r' % msg.encoding)
    dtype = np.dtype('>f4' if msg.is_bigendian else '<f4')
    rows = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)
    return rows[:, :4 * msg.width].copy().view(dtype).reshape(msg.height, msg.width)


def _stamp_ns(header):
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


# --- the check -------------------------------------------------------------------------------
class SessionError(ValueError):
    """A recording that --check cannot use (says why)."""


def scene_from_grid_info(info, heights):
    """Core scene dict for a gib/grid_info dict and the starting heights (NaN = outside)."""
    return {'container': {'shape': 'polygon', 'vertices': info['polygon']},
            'wall_height': info['wall_height'], 'resolution': info['resolution'],
            'material': info['material']['name'], 'collapse_model': info['collapse_model'],
            'initial': {'heights': np.nan_to_num(np.asarray(heights, dtype=float), nan=0.0)}}


def load_session(path):
    """What --check needs from a recording: (grid_info dict, [(stamp_ns, heights float32
    (rows, cols), NaN outside)] sorted by stamp, one per stamp, [(log_time_ns, unit gravity
    tuple)] of the usable container/pose messages). SessionError when it cannot be used."""
    from gib_ros.core import gravity_from_quaternion
    msgs = read_session(path, ('gib/grid_info', 'gib/height_field', 'container/pose'))
    if not msgs['gib/grid_info']:
        raise SessionError('%s: no gib/grid_info recorded' % path)
    infos = [json.loads(m.data) for _, _, m in msgs['gib/grid_info']]
    if any(i != infos[0] for i in infos[1:]):
        raise SessionError('%s: gib/grid_info changes during the session; --check replays '
                           'one scene' % path)
    info = infos[0]
    fields = sorted(((_stamp_ns(m.header), _image_heights(m))
                     for _, _, m in msgs['gib/height_field']), key=lambda f: f[0])
    # a stamp seen before is the same state again (a keep-alive while paused)
    fields = [f for i, f in enumerate(fields) if i == 0 or f[0] != fields[i - 1][0]]
    if len(fields) < 2:
        raise SessionError('%s: fewer than 2 gib/height_field messages' % path)
    shape = (info['height'], info['width'])
    if any(h.shape != shape for _, h in fields):
        raise SessionError('%s: a height field is not %d x %d as gib/grid_info says'
                           % ((path,) + shape))
    poses = []
    for log_ns, _, m in msgs['container/pose']:
        q = m.pose.orientation
        try:
            poses.append((log_ns, tuple(float(c) for c in
                                        gravity_from_quaternion(q.x, q.y, q.z, q.w))))
        except ValueError:
            pass                       # the node skips an unusable pose as well
    poses.sort(key=lambda p: p[0])
    return info, fields, poses


def node_rate_hz(info, stamps, steps):
    """The node's rate_hz (steps/s) and where it came from: gib/grid_info's ``rate_hz`` if
    it has one; else the stamps: time from the first to the last over the number of steps
    between them (``steps`` per gap; the node's timer keeps its period on average, so this
    beats the median gap, which carries the timer's jitter), rounded to the fewest decimals
    (0 to 3) that stay within twice the largest jitter over the span. The core is sensitive
    to dt to the last bit (it breaks ties between equal heights), so 60.00001 will not do
    for a node that ran at 60."""
    if info.get('rate_hz'):
        return float(info['rate_hz']), 'grid_info'
    span = float(stamps[-1] - stamps[0])
    estimate = float(np.sum(steps)) * 1e9 / span
    jitter = float(np.max(np.abs(np.diff(stamps) - steps * 1e9 / estimate)))
    for decimals in range(4):
        rounded = round(estimate, decimals)
        if rounded > 0 and abs(rounded - estimate) <= 2.0 * jitter / span * estimate:
            return rounded, 'stamps, rounded to %d decimals' % decimals
    return estimate, 'stamps'


def settled_float32_heights(scene, dt, max_steps=1000):
    """Heights (m, float64) of the scene's initial heap settled on a level container and
    exactly representable in float32, as gib/height_field carries them: a start the node
    and a replay from its first recorded field share to the bit."""
    from gib_ros.core import Simulator
    sim = Simulator(scene)
    level = (0.0, 0.0, -1.0)
    for _ in range(max_steps):
        if sim.step(gravity=level, dt=dt).idle:
            break
    for _ in range(max_steps):
        sim.set_heights(sim.heights.astype(np.float32).astype(float))
        if not sim.step(gravity=level, dt=dt).moved:
            return np.array(sim.heights)
    raise RuntimeError('the heap did not settle in float32 within %d steps' % max_steps)


class _Replay:
    """Runs the core over recorded fields k0 + 1 .. k_end - 1 from a checkpoint (k0, heights,
    gravity), a state the heights describe completely (the start, or a settled step)."""

    def __init__(self, scene, fields, plan, dt_of):
        self.scene, self.fields, self.plan, self.dt_of = scene, fields, plan, dt_of
        self.start_volume = scene.container.volume(scene.initial)

    def run(self, ckpt, k_end, late):
        """[(k, l1, max |dh|)] of each field, the last settled checkpoint, the simulator.
        ``late``: the ambiguous steps whose pose is taken to have come after them."""
        from gib_ros.core import Simulator
        k0, heights, g_prev = ckpt
        sim = Simulator(self.scene, heights=heights)
        mask, cell_area = sim.container.mask, sim.container.cell_area
        v0 = self.start_volume
        out = []
        for k in range(k0 + 1, k_end):
            n, g_early, g_late = self.plan[k]
            g = g_late if k in late else g_early
            dt = self.dt_of(k, n)
            for _ in range(n - 1):
                sim.step(gravity=g_prev, dt=dt)
            sim.step(gravity=g, dt=dt)
            g_prev = g
            rec = np.nan_to_num(self.fields[k][1].astype(float), nan=0.0)
            diff = np.abs(np.where(mask, sim.heights - rec, 0.0))
            out.append((k, float(diff.sum()) * cell_area / v0 if v0 > 0 else 0.0,
                        float(diff.max())))
            if sim.settled:
                ckpt = (k, sim.heights.copy(), g)
        return out, ckpt, sim


def check_session(path, *, l1_tolerance=CHECK_L1, dh_tolerance=CHECK_MAX_DH, dt_mode='period'):
    """Replay a recording through the core and compare: the report as a dict.

    The scene is rebuilt from the recorded gib/grid_info (polygon, wall height, resolution,
    material, collapse model) and starts from a recorded height field: the first one after
    which the node stayed quiet for more than 1.5 step periods (a settled pile, whose state
    is all in the heights; the first field if there is none). The step period is P = 1 /
    rate_hz (:func:`node_rate_hz`). Between two recorded fields k-1 and k the node ran
    n = max(1, round((t_k - t_{k-1}) / P)) steps, the unpublished ones idle (the node
    publishes every step that moved material or followed a new pose), so those run under
    the gravity of step k-1 and step k under that of the latest container/pose received by
    t_k (``gib_ros.core.gravity_from_quaternion``). dt is the node's 1.0 / rate_hz
    (``dt_mode='period'``) or (t_k - t_{k-1}) / n (``'stamps'``: a worse replay, as it adds
    the timer's jitter to every step).

    The recording cannot say exactly when the node took a new pose: one received between
    the stamps of fields k-1 and k reached the node before step k or, when the node's
    executor was late for step k's timer and ran it first, only before step k+1. For every
    such step both are run over the next fields (up to the next tilt change, at most
    ATTRIBUTION_HORIZON fields) and the late one is kept only if it is clearly closer: it
    halves the summed L1 and saves more than ATTRIBUTION_MARGIN (``steps_ambiguous``
    counts the tilt changes, ``steps_attributed_late`` the late ones).

    The step count between two fields comes from their stamps, so the replay assumes the
    node stepped on its timer throughout: not paused (a pause is a gap of idle steps to
    it; a field repeated with its stamp, the keep-alive while paused, is read once) and
    not starved. When the node's executor falls behind by more than a period, rcl skips
    the missed timer calls, and a late step cannot be told from a skipped one;
    ``gaps_off_period`` counts the gaps more than a quarter period off a whole number of
    periods, the sign of such a recording.

    Each replayed field is compared with the recorded one: L1 = sum |dh| * cell area /
    the volume at the start (the error metric of gib_ros.core.metrics.shape_error) and
    max |dh| (m). ``ok`` when the largest L1 is within ``l1_tolerance`` and the largest
    |dh| within ``dh_tolerance``. The core breaks ties between equal heights, so a replay
    is exact only from an exact start: the demo session (whose heap starts settled and
    float32-exact, see make_test_session) replays to L1 3e-8 and 2 nm, float32 rounding;
    a session whose start field was rounded from float64 drifts to about 0.015 and 6 mm;
    a tilt change one step late costs about 0.15 and 18 mm. The defaults (0.05, 20 mm)
    pass the second and catch the third.
    """
    from gib_ros.core import Scene
    if dt_mode not in ('period', 'stamps'):
        raise ValueError("dt_mode must be 'period' or 'stamps', got %r" % (dt_mode,))
    info, fields, poses = load_session(path)
    pose_t = np.array([p[0] for p in poses], dtype=np.int64)

    def gravity_at(t_ns):
        i = int(np.searchsorted(pose_t, t_ns, side='right')) - 1
        return poses[i][1] if i >= 0 else (0.0, 0.0, -1.0)

    stamps = np.array([f[0] for f in fields], dtype=np.int64)
    gaps = np.diff(stamps)
    if not np.any(gaps > 0):
        raise SessionError('%s: the height-field stamps do not advance' % path)
    steps = np.maximum(1, np.rint(gaps / float(np.median(gaps[gaps > 0]))))
    rate_hz, rate_source = node_rate_hz(info, stamps, steps)
    period_ns = 1e9 / rate_hz
    quiet = np.nonzero(gaps > 1.5 * period_ns)[0]
    start = int(quiet[0]) if len(quiet) else 0
    plan = {}                          # k: (steps, gravity if on time, gravity if late)
    off_period = 0
    for k in range(start + 1, len(fields)):
        ratio = (stamps[k] - stamps[k - 1]) / period_ns
        off_period += abs(ratio - round(ratio)) > 0.25
        n = max(1, int(round(ratio)))
        plan[k] = (n, gravity_at(stamps[k]), gravity_at(stamps[k - 1]))
    node_dt = 1.0 / rate_hz            # the node's dt, to the bit

    def dt_of(k, n):
        return node_dt if dt_mode == 'period' else (stamps[k] - stamps[k - 1]) * 1e-9 / n

    h0 = np.nan_to_num(fields[start][1].astype(float), nan=0.0)
    scene = Scene.from_dict(scene_from_grid_info(info, h0))
    if scene.container.shape != fields[0][1].shape \
            or not np.allclose(scene.container.origin, info['origin']):
        raise SessionError('%s: the grid rebuilt from gib/grid_info differs from the recorded '
                           'one' % path)
    replay = _Replay(scene, fields, plan, dt_of)
    ambiguous = [k for k in sorted(plan) if plan[k][1] != plan[k][2]]
    late = set()
    ckpt = (start, h0, gravity_at(stamps[start]))
    for i, k in enumerate(ambiguous):
        nxt = ambiguous[i + 1] if i + 1 < len(ambiguous) else len(fields)
        end = min(nxt, k + ATTRIBUTION_HORIZON)
        scores = {}
        for option in (False, True):
            trial = late | {k} if option else late
            out, _, _ = replay.run(ckpt, end, trial)
            scores[option] = sum(l1 for kk, l1, _ in out if kk >= k)
        if scores[True] < 0.5 * scores[False] - ATTRIBUTION_MARGIN:
            late.add(k)
        _, ckpt, _ = replay.run(ckpt, nxt, late)   # the last settled state before nxt
    out, _, sim = replay.run((start, h0, gravity_at(stamps[start])), len(fields), late)
    l1s = [l1 for _, l1, _ in out]
    dhs = [dh for _, _, dh in out]
    mask = scene.container.mask
    rec_final = np.nan_to_num(fields[-1][1].astype(float), nan=0.0)
    l1_max = max(l1s) if l1s else 0.0
    dh_max = max(dhs) if dhs else 0.0
    return {
        'file': str(path),
        'fields_recorded': len(fields), 'fields_compared': len(l1s),
        'poses': len(poses), 'steps_replayed': int(sum(p[0] for p in plan.values())),
        'steps_ambiguous': len(ambiguous), 'steps_attributed_late': len(late),
        'gaps_off_period': int(off_period),
        'start_field': start, 'start_time_s': float(stamps[start] - stamps[0]) * 1e-9,
        'duration_s': float(stamps[-1] - stamps[start]) * 1e-9,
        'rate_hz': rate_hz, 'rate_source': rate_source, 'dt_mode': dt_mode,
        'grid': {'width': info['width'], 'height': info['height'],
                 'resolution': info['resolution'], 'collapse_model': info['collapse_model'],
                 'material': info['material']['name']},
        'start_volume_m3': replay.start_volume,
        'l1_final': l1s[-1] if l1s else 0.0, 'l1_mean': float(np.mean(l1s)) if l1s else 0.0,
        'l1_max': l1_max, 'max_abs_dh_m': dh_max,
        'volume_recorded_final_m3': scene.container.volume(np.where(mask, rec_final, 0.0)),
        'volume_replayed_final_m3': sim.volume, 'spilled_replayed_m3': sim.spilled,
        'tolerance': {'l1': l1_tolerance, 'max_abs_dh_m': dh_tolerance},
        'ok': bool(l1_max <= l1_tolerance and dh_max <= dh_tolerance),
    }


# --- ROS side: recorder node, replay -----------------------------------------------------------
def import_message(type_name):
    """The rosidl Python class of 'pkg/msg/Type'."""
    pkg, name = split_type(type_name)
    return getattr(importlib.import_module(pkg + '.msg'), name)


def matching_qos(profiles):
    """A subscription QoS that matches every offered profile: reliable and transient_local
    only where all publishers offer them; keep_last 100."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


def make_recorder_node(writer, topics=DEFAULT_TOPICS, *, context=None, namespace=None,
                       poll_s=0.2):
    """A node that subscribes to ``topics`` (relative names) as their publishers appear and
    writes what arrives to ``writer`` (a SessionWriter)."""
    from functools import partial

    from rclpy.node import Node

    class RecorderNode(Node):
        def __init__(self):
            super().__init__('gib_record', namespace=namespace, context=context)
            self.writer = writer
            self.wanted = [self.resolve_topic_name(t) for t in topics]
            self.subscribed = {}
            self.last_message_s = None
            self.create_timer(poll_s, self.discover)
            self.discover()

        def discover(self):
            types = dict(self.get_topic_names_and_types())
            for topic in self.wanted:
                if topic in self.subscribed or topic not in types:
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                if not infos:
                    continue
                type_name = types[topic][0]
                try:
                    cls = import_message(type_name)
                    profiles = [i.qos_profile for i in infos]
                    self.writer.add_channel(topic, type_name, qos_yaml(profiles))
                except (ImportError, AttributeError, OSError, ValueError) as exc:
                    self.get_logger().warning('not recording %s (%s): %s'
                                              % (topic, type_name, exc),
                                              throttle_duration_sec=10.0)
                    continue
                self.subscribed[topic] = self.create_subscription(
                    cls, topic, partial(self.on_message, topic), matching_qos(profiles),
                    raw=True)
                self.get_logger().info('recording %s (%s)' % (topic, type_name))

        def on_message(self, topic, data, info):
            log_ns = info.get('received_timestamp') or time.time_ns()
            self.writer.write(topic, data, log_ns, info.get('source_timestamp') or log_ns)
            self.last_message_s = time.monotonic()

    return RecorderNode()


def _split_args(prog, argv):
    """(full argv for rclpy.init, the non-ROS arguments) of a console script."""
    full = [prog] + list(sys.argv[1:] if argv is None else argv)
    from rclpy.utilities import remove_ros_args
    return full, remove_ros_args(args=full)[1:]


def record_main(argv=None):
    from .rosutil import TEARDOWN_GRACE_S, exit_guard
    ap = argparse.ArgumentParser(prog='gib_record', description='Record a gib_ros session '
                                 'to an MCAP file (ROS 2 profile; names are relative, '
                                 'use --ros-args -r __ns:=/x to move them).')
    ap.add_argument('out', help='the .mcap file to write (replaced if it exists)')
    ap.add_argument('--duration', type=float, default=None,
                    help='stop after this many seconds (default: until SIGINT)')
    ap.add_argument('--topic', action='append', default=None,
                    help='record this topic (relative name) instead of the default set; '
                         'repeat for several (default: %s)' % ', '.join(DEFAULT_TOPICS))
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    full, rest = _split_args('gib_record', argv)
    args = ap.parse_args(rest)
    if args.duration is not None and not args.duration > 0:
        ap.error('--duration must be > 0')
    try:
        rclpy.init(args=full)
    except Exception as exc:
        print('gib_record: error: %s' % ' '.join(str(exc).split()), file=sys.stderr)
        return 2
    writer = None
    node = None
    code = 0
    try:
        writer = SessionWriter(args.out)
        node = make_recorder_node(writer, tuple(args.topic or DEFAULT_TOPICS))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        end = None if args.duration is None else time.monotonic() + args.duration
        print('gib_record: recording %s to %s' % (', '.join(node.wanted), args.out),
              file=sys.stderr, flush=True)
        while rclpy.ok() and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except OSError as exc:
        print('gib_record: error: %s' % exc, file=sys.stderr)
        code = 2
    finally:
        if writer is not None:
            ns = node.get_namespace() if node is not None else '/'
            writer.close({'namespace': ns, 'topics': ' '.join(args.topic or DEFAULT_TOPICS)})
            print('gib_record: wrote %s (%d bytes): %s' % (
                args.out, os.path.getsize(args.out),
                ', '.join('%s %d' % kv for kv in sorted(writer.counts.items())) or 'nothing'),
                file=sys.stderr)
        exit_guard(TEARDOWN_GRACE_S, code)           # the file is closed: bound the rest
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def replay_messages(path, topics=REPLAY_TOPICS):
    """[(log_time_ns, relative topic, type name, serialized bytes)] of ``topics``."""
    from mcap.reader import make_reader
    out = []
    with open(path, 'rb') as f:
        reader = make_reader(f)
        ns = session_namespace(reader)
        for schema, channel, message in reader.iter_messages():
            rel = relative_topic(channel.topic, ns)
            if rel in topics and schema is not None:
                out.append((message.log_time, rel, schema.name, bytes(message.data)))
    out.sort(key=lambda m: m[0])
    return out


def replay_main(argv=None):
    ap = argparse.ArgumentParser(prog='gib_replay', description='Publish the poses of a '
                                 'gib_record session into a running simulator, or --check '
                                 'it against the core.')
    ap.add_argument('file', help='an .mcap file written by gib_record')
    ap.add_argument('--rate', type=float, default=1.0,
                    help='playback speed factor (default 1: the recorded timing)')
    ap.add_argument('--wait', type=float, default=5.0,
                    help='seconds to wait for a subscriber of container/pose before '
                         'playing (default 5)')
    ap.add_argument('--check', action='store_true',
                    help='no ROS: replay the poses through the core, print the distance '
                         'to the recorded height fields as JSON, exit 1 beyond tolerance')
    ap.add_argument('--l1-tolerance', type=float, default=CHECK_L1,
                    help='--check: largest L1 / volume allowed (default %g)' % CHECK_L1)
    ap.add_argument('--dh-tolerance', type=float, default=CHECK_MAX_DH,
                    help='--check: largest |dh| allowed, m (default %g)' % CHECK_MAX_DH)
    ap.add_argument('--dt', choices=('period', 'stamps'), default='period',
                    help="--check: step dt = the median stamp spacing ('period', the node's "
                         "fixed 1/rate_hz) or each stamp difference ('stamps')")
    if '--check' in (sys.argv[1:] if argv is None else argv):
        args = ap.parse_args(argv)
        try:
            report = check_session(args.file, l1_tolerance=args.l1_tolerance,
                                   dh_tolerance=args.dh_tolerance, dt_mode=args.dt)
        except (OSError, SessionError) as exc:
            print('gib_replay: error: %s' % exc, file=sys.stderr)
            return 2
        print(json.dumps(report, indent=1))
        return 0 if report['ok'] else 1
    full, rest = _split_args('gib_replay', argv)
    args = ap.parse_args(rest)
    if not args.rate > 0:
        ap.error('--rate must be > 0')
    try:
        messages = replay_messages(args.file)
    except OSError as exc:
        print('gib_replay: error: %s' % exc, file=sys.stderr)
        return 2
    return _publish(full, messages, args)


def _publish(full, messages, args):
    from .rosutil import TEARDOWN_GRACE_S, exit_guard
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    try:
        rclpy.init(args=full)
    except Exception as exc:
        print('gib_replay: error: %s' % ' '.join(str(exc).split()), file=sys.stderr)
        return 2
    node = rclpy.create_node('gib_replay')
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE)
    pubs = {}
    sent = Counter()
    try:
        for _, topic, type_name, _ in messages:
            if topic not in pubs:
                pubs[topic] = node.create_publisher(import_message(type_name), topic, qos)
        main = pubs.get('container/pose') or next(iter(pubs.values()), None)
        end = time.monotonic() + args.wait
        while main is not None and main.get_subscription_count() == 0 \
                and time.monotonic() < end and rclpy.ok():
            time.sleep(0.05)
        if main is not None and main.get_subscription_count() == 0:
            print('gib_replay: no subscriber of %s after %g s, playing anyway'
                  % (main.topic_name, args.wait), file=sys.stderr)
        if messages:
            t0, log0 = time.monotonic(), messages[0][0]
            for log_ns, topic, _, data in messages:
                delay = t0 + (log_ns - log0) * 1e-9 / args.rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if not rclpy.ok():
                    break
                pubs[topic].publish(data)
                sent[topic] += 1
            time.sleep(0.5)            # let the reliable writers deliver the last ones
        done = ', '.join('%s %d' % kv for kv in sorted(sent.items()))
        print('gib_replay: published %s' % (done or 'nothing'), file=sys.stderr)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        exit_guard(TEARDOWN_GRACE_S, 0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# --- the test session ------------------------------------------------------------------------
def make_test_session(path, *, line_period=0.2, settle=2.0, sim_args=(),
                      topics=tuple(t for t in DEFAULT_TOPICS if t != 'gib/markers'),
                      timeout=30.0):
    """Record the demo into ``path``: gib_simulator and wiimote_bridge as two processes
    with config/params.yaml (as gib_demo starts them), the recorder in this process. The
    simulator starts from the default heap already settled and rounded to float32
    (:func:`settled_float32_heights`, passed as ``initial_heights``), so the first recorded
    field is its state to the bit and ``--check`` can replay it exactly; the recording waits
    until the simulator is quiet, then pipes config/tilt_script.txt into the bridge at
    ``line_period`` s a line and stops ``settle`` s after the script. gib/markers is left
    out (it is drawn from the height field, and would be most of the file). Returns
    {topic: count}."""
    import subprocess

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gib_ros.core.config_files import config_path

    from .demo import _stop, dds_env
    from .tilt import count_tilt_lines

    import tempfile

    from gib_ros.core import Scene

    ns = '/gib_session'
    env = dict(os.environ, **dds_env())
    os.environ.update(dds_env(int(env['ROS_DOMAIN_ID'])))
    tmp = tempfile.TemporaryDirectory(prefix='gib_session_')
    heap = Path(tmp.name) / 'settled_heap.npy'
    np.save(heap, settled_float32_heights(Scene.from_dict({}), 1.0 / 60.0))
    ros_args = ['--ros-args', '--params-file', str(config_path('params.yaml')),
                '-r', '__ns:=' + ns]
    sim_args = ['-p', 'initial_heights:=%s' % heap] + list(sim_args)
    text = config_path('tilt_script.txt').read_text()
    n_lines = count_tilt_lines(text)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    writer = SessionWriter(path)
    node = make_recorder_node(writer, topics, context=ctx, namespace=ns)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin(seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if until is not None and until():
                return True
            ex.spin_once(timeout_sec=0.02)
        return until is None

    sim = bridge = None
    try:
        sim = subprocess.Popen([sys.executable, '-m', 'gib_ros.ros.simulator_node']
                               + ros_args + list(sim_args), env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        field = ns + '/gib/height_field'
        if not spin(timeout, lambda: writer.counts[field] > 0
                    and writer.counts[ns + '/gib/grid_info'] > 0):
            raise RuntimeError('no height field from the simulator within %g s' % timeout)
        # settled: no new height field for half a second (the keep-alive is 1 s)
        spin(timeout, lambda: node.last_message_s is not None
             and time.monotonic() - node.last_message_s > 0.5)
        bridge = subprocess.Popen([sys.executable, '-m', 'gib_ros.ros.wiimote_bridge']
                                  + ros_args + ['-p', 'line_period_s:=%g' % line_period],
                                  env=env, stdin=subprocess.PIPE,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if not spin(timeout, lambda: writer.counts[ns + '/container/pose'] > 0):
            raise RuntimeError('no container/pose from the bridge within %g s' % timeout)
        bridge.stdin.write(text.encode())
        bridge.stdin.close()
        spin(n_lines * line_period + settle)
    finally:
        for proc, name in ((bridge, 'wiimote_bridge'), (sim, 'gib_simulator')):
            if proc is not None:
                _stop(proc, name)
        writer.close({'namespace': ns, 'topics': ' '.join(topics),
                      'made_by': 'python -m gib_ros.ros.record --make-test-session'})
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        tmp.cleanup()
    return {relative_topic(t, ns): n for t, n in writer.counts.items()}


def main(argv=None):
    """``python -m gib_ros.ros.record``: gib_record, or --make-test-session [PATH]."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == '--make-test-session':
        ap = argparse.ArgumentParser(prog='python -m gib_ros.ros.record --make-test-session')
        ap.add_argument('path', nargs='?', default=str(TEST_SESSION))
        ap.add_argument('--line-period', type=float, default=0.2)
        ap.add_argument('--sim-arg', action='append', default=[],
                        help="extra simulator --ros-args, e.g. --sim-arg=-p "
                             "--sim-arg=resolution:=0.02")
        args = ap.parse_args(argv[1:])
        Path(args.path).parent.mkdir(parents=True, exist_ok=True)
        counts = make_test_session(args.path, line_period=args.line_period,
                                   sim_args=args.sim_arg)
        print('wrote %s (%d bytes): %s' % (args.path, os.path.getsize(args.path),
                                           json.dumps(counts, sort_keys=True)))
        report = check_session(args.path)
        print('check: l1_max %.4g, max |dh| %.4g m, ok %s'
              % (report['l1_max'], report['max_abs_dh_m'], report['ok']))
        return 0
    return record_main(argv)


if __name__ == '__main__':
    raise SystemExit(main())
