"""gib_record / gib_replay: the MCAP files (schemas, counts, two independent readers), the
core replay check (on the shipped demo session and on synthetic sessions whose truth is
known), and the console scripts against live processes."""
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('mcap_ros2')

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gib_ros.core import Simulator, gravity_from_quaternion, quaternion_from_tilt  # noqa: E402
from gib_ros.ros import convert, record  # noqa: E402
from children import script  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SESSION = REPO / record.TEST_SESSION
PARAMS = REPO / 'config' / 'params.yaml'


def summary(path):
    with open(path, 'rb') as f:
        reader = make_reader(f)
        s = reader.get_summary()
        header = reader.get_header()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    counts = {s.channels[cid].topic: n for cid, n in s.statistics.channel_message_counts.items()}
    types = {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}
    return header, s, counts, types, meta


# --- message definitions --------------------------------------------------------------------
def test_message_definition_is_the_msg_text_with_its_dependencies():
    text = record.message_definition('sensor_msgs/msg/Image')
    assert text.startswith(record.msg_file('sensor_msgs/msg/Image').read_text().rstrip('\n'))
    deps = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    assert deps == ['std_msgs/msg/Header', 'builtin_interfaces/msg/Time']
    assert text.count(record.DELIMITER + '\nMSG: ') == 2
    marker = record.message_definition('visualization_msgs/msg/MarkerArray')
    deps = {line[5:] for line in marker.splitlines() if line.startswith('MSG: ')}
    assert {'visualization_msgs/msg/Marker', 'geometry_msgs/msg/Pose', 'std_msgs/msg/ColorRGBA',
            'visualization_msgs/msg/UVCoordinate', 'visualization_msgs/msg/MeshFile',
            'sensor_msgs/msg/CompressedImage', 'builtin_interfaces/msg/Duration'} <= deps


@pytest.mark.parametrize('type_name', ['sensor_msgs/msg/Image', 'geometry_msgs/msg/PoseStamped',
                                       'visualization_msgs/msg/MarkerArray',
                                       'diagnostic_msgs/msg/DiagnosticArray'])
def test_message_definitions_parse_in_both_independent_readers(type_name):
    from mcap_ros2._dynamic import generate_dynamic
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.msg import get_types_from_msg
    text = record.message_definition(type_name)
    assert type_name in generate_dynamic(type_name, text)
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, type_name))   # fails on a missing dependency
    assert type_name in store.fielddefs


def test_unknown_type_names_the_type():
    with pytest.raises(FileNotFoundError, match='nosuch_msgs/msg/Thing.msg'):
        record.message_definition('nosuch_msgs/msg/Thing')
    with pytest.raises(ValueError, match='pkg/msg/Type'):
        record.split_type('Image')


# --- synthetic sessions: the node's publishing rule on the core, timing known exactly --------
P = 1.0 / 60.0
T0 = 1_700_000_000.0
# (from time s, roll deg, pitch deg); the change at 0.9 s comes while the heap slides, so a
# pose taken a step late changes a field the node published (the heap at rest publishes
# nothing until the next pose, and a late pose then replays the same)
TILTS = [(0.0, 0.0, 0.0), (0.6, 0.0, 25.0), (0.9, 0.0, 30.0), (1.6, 0.0, 0.0),
         (2.6, -20.0, 0.0), (3.4, 0.0, 0.0)]


def _time(t):
    sec = int(t)
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))


def make_synthetic_session(path, delay_steps=0, duration=4.2, ns='/syn', rate_in_info=True,
                           repeats=False):
    """A recording as the node would make it: a settled heap, poses at 30 Hz received 5 ms
    after a step, steps every P. The step i runs under the latest pose received before step
    i - delay_steps (delay 1: the executor ran the timer before a waiting pose).
    ``rate_in_info`` False: gib/grid_info without rate_hz, as older nodes sent it;
    ``repeats``: every field sent twice with its stamp, as the keep-alive while paused."""
    sim = Simulator({})
    sim.set_heights(record.settled_float32_heights(sim.scene, P))
    poses = []
    for j in range(int(duration * 30)):
        t = T0 + 0.005 + j / 30.0
        roll, pitch = [(r, p) for t_from, r, p in TILTS if t - T0 >= t_from][-1]
        poses.append((t, quaternion_from_tilt(roll, pitch)))
    with record.SessionWriter(path) as w:
        w.add_channel(ns + '/gib/grid_info', 'std_msgs/msg/String')
        w.add_channel(ns + '/gib/height_field', 'sensor_msgs/msg/Image')
        w.add_channel(ns + '/container/pose', 'geometry_msgs/msg/PoseStamped')
        info = convert.grid_info_dict(sim, 'container', 1.0 / P)
        if not rate_in_info:
            del info['rate_hz']
        info = convert.to_json(info)
        w.write(ns + '/gib/grid_info', serialize_message(String(data=info)), (T0 - 0.5) * 1e9)
        for t, q in poses:
            msg = convert.pose_stamped(q, _time(t), 'world')
            w.write(ns + '/container/pose', serialize_message(msg), t * 1e9)
        g_prev, last = (0.0, 0.0, -1.0), None
        n_changes = 0
        for i in range(int(duration / P)):
            t = T0 + i * P
            seen = [q for tp, q in poses if tp < T0 + (i - delay_steps) * P]
            g = tuple(float(c) for c in gravity_from_quaternion(*seen[-1])) if seen else g_prev
            changed = g != g_prev
            n_changes += changed
            g_prev = g
            res = sim.step(gravity=g, dt=P)
            if res.moved or changed or last is None or t - last >= 1.0:
                last = t
                img = convert.heights_to_image(convert.height_field_array(sim), _time(t))
                w.write(ns + '/gib/height_field', serialize_message(img), t * 1e9 + 2e5)
                if repeats:
                    w.write(ns + '/gib/height_field', serialize_message(img), t * 1e9 + 3e5)
        w.close({'namespace': ns})
    return n_changes


@pytest.fixture(scope='module')
def synthetic(tmp_path_factory):
    d = tmp_path_factory.mktemp('syn')
    out = {}
    for delay in (0, 1, 30):
        out[delay] = d / ('delay%d.mcap' % delay)
        changes = make_synthetic_session(out[delay], delay)
    out['changes'] = changes
    out['no_rate'] = d / 'no_rate.mcap'
    make_synthetic_session(out['no_rate'], 0, rate_in_info=False)
    out['repeats'] = d / 'repeats.mcap'
    make_synthetic_session(out['repeats'], 0, repeats=True)
    return out


def test_check_replays_a_synthetic_session_exactly(synthetic):
    r = record.check_session(synthetic[0])
    assert r['ok'], r
    assert r['fields_compared'] > 100 and r['steps_ambiguous'] == synthetic['changes'] > 3
    assert r['l1_max'] < 1e-6 and r['max_abs_dh_m'] < 1e-6     # float32 rounding only
    assert r['steps_attributed_late'] == 0
    assert r['rate_hz'] == 60.0 and r['rate_source'] == 'grid_info'
    assert r['start_field'] == 0 and r['spilled_replayed_m3'] >= 0.0


def test_check_reads_a_repeated_stamp_once(synthetic):
    """A field sent again with its stamp (the keep-alive while paused) is the same state,
    not another step."""
    once, twice = record.check_session(synthetic[0]), record.check_session(synthetic['repeats'])
    assert twice['ok'] and twice['l1_max'] < 1e-6, twice
    for k in ('fields_recorded', 'steps_replayed', 'steps_ambiguous', 'gaps_off_period'):
        assert twice[k] == once[k], k
    assert once['gaps_off_period'] == 0


def test_check_takes_the_rate_from_the_stamps_without_grid_info_rate(synthetic):
    """A recording of a node that did not send rate_hz: the rate comes from the stamps,
    rounded to the node's 60 exactly, and the replay is as exact."""
    r = record.check_session(synthetic['no_rate'])
    assert r['ok'] and r['l1_max'] < 1e-6, r
    assert r['rate_hz'] == 60.0 and r['rate_source'].startswith('stamps')


def test_check_finds_poses_the_node_took_a_step_late(synthetic):
    r = record.check_session(synthetic[1])
    assert r['ok'], r
    assert r['l1_max'] < 1e-6
    # the late ones that matter; a change that moves nothing either way stays on time
    assert 1 <= r['steps_attributed_late'] <= r['steps_ambiguous']


def test_check_fails_a_replay_that_goes_its_own_way(synthetic, tmp_path):
    # a node 30 steps (0.5 s) behind its poses: no attribution explains it (l1 0.27). Two
    # steps behind used to be enough; with the slide held by what holds it and the slide
    # and the avalanche paced by their own clocks, such a replay ends within l1 0.011 of
    # the recording, and 12 steps behind within 0.042, inside the tolerance (0.05).
    r = record.check_session(synthetic[30])
    assert not r['ok'] and r['l1_max'] > record.CHECK_L1, r
    p = subprocess.run([script('gib_replay'), '--check', str(synthetic[30])],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and json.loads(p.stdout)['ok'] is False


def test_synthetic_session_reads_back_in_both_readers(synthetic):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    header, s, counts, types, meta = summary(synthetic[0])
    assert header.profile == 'ros2'
    assert types == {'/syn/gib/grid_info': 'std_msgs/msg/String',
                     '/syn/gib/height_field': 'sensor_msgs/msg/Image',
                     '/syn/container/pose': 'geometry_msgs/msg/PoseStamped'}
    assert {sc.encoding for sc in s.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in s.channels.values()} == {'cdr'}
    assert meta['gib_record']['namespace'] == '/syn'
    decoded = {}
    with open(synthetic[0], 'rb') as f:
        for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            decoded.setdefault(ch.topic, []).append(m)
    with AnyReader([Path(synthetic[0])], default_typestore=get_typestore(Stores.EMPTY)) as r:
        # (a channel no message came on, tool/pose in this session, has no count in the
        # MCAP summary; rosbags lists it with 0)
        assert {c.topic: c.msgcount for c in r.connections if c.msgcount} == counts
        got = {}
        for conn, _, raw in r.messages():
            got.setdefault(conn.topic, []).append(r.deserialize(raw, conn.msgtype))
    for a, b in zip(decoded['/syn/container/pose'], got['/syn/container/pose']):
        assert (a.pose.orientation.x, a.pose.orientation.w, a.header.stamp.nanosec) == \
            (b.pose.orientation.x, b.pose.orientation.w, b.header.stamp.nanosec)
    img_a, img_b = decoded['/syn/gib/height_field'][-1], got['/syn/gib/height_field'][-1]
    assert bytes(img_a.data) == bytes(img_b.data) and img_b.encoding == '32FC1'
    assert json.loads(got['/syn/gib/grid_info'][0].data)['width'] == 20


def test_check_refuses_a_file_it_cannot_use(tmp_path):
    path = tmp_path / 'poses_only.mcap'
    with record.SessionWriter(path) as w:
        w.add_channel('/x/container/pose', 'geometry_msgs/msg/PoseStamped')
        w.write('/x/container/pose', serialize_message(PoseStamped()), 1e9)
    p = subprocess.run([script('gib_replay'), '--check', str(path)], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and 'no gib/grid_info' in p.stderr, p.stderr


# --- the shipped demo session ---------------------------------------------------------------
def test_shipped_session_is_a_ros2_mcap_both_readers_agree_on():
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    assert SESSION.stat().st_size < 400_000
    header, s, counts, types, meta = summary(SESSION)
    ns = meta['gib_record']['namespace']
    assert header.profile == 'ros2'
    assert types[ns + '/gib/height_field'] == 'sensor_msgs/msg/Image'
    assert types[ns + '/container/pose'] == 'geometry_msgs/msg/PoseStamped'
    assert types[ns + '/gib/grid_info'] == types[ns + '/gib/collapse_events'] == \
        'std_msgs/msg/String'
    assert counts[ns + '/gib/grid_info'] >= 1
    assert counts[ns + '/gib/height_field'] > 100 and counts[ns + '/container/pose'] > 100
    # (the script's tilts start no collapse of the settled heap: the slide packs it against
    # the wall and the avalanche takes its faces; events, when there are any, must decode)
    qos = s.channels[next(c for c, ch in s.channels.items()
                          if ch.topic == ns + '/gib/grid_info')].metadata
    assert 'durability: transient_local' in qos['offered_qos_profiles']
    with AnyReader([SESSION], default_typestore=get_typestore(Stores.EMPTY)) as r:
        # (a channel no message came on, tool/pose in this session, has no count in the
        # MCAP summary; rosbags lists it with 0)
        assert {c.topic: c.msgcount for c in r.connections if c.msgcount} == counts
        kinds = set()
        for conn, _, raw in r.messages(connections=[c for c in r.connections
                                                    if c.topic.endswith('collapse_events')]):
            kinds.add(json.loads(r.deserialize(raw, conn.msgtype).data)['kind'])
    assert kinds <= {'collapse', 'spill', 'push'}


def test_replay_check_of_the_shipped_session():
    p = subprocess.run([script('gib_replay'), '--check', str(SESSION)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    r = json.loads(p.stdout)
    assert r['ok'] and r['fields_compared'] > 100
    # pinned loosely: the core may change a little under this recording
    assert r['l1_max'] <= record.CHECK_L1 and r['max_abs_dh_m'] <= record.CHECK_MAX_DH
    assert r['grid'] == {'width': 20, 'height': 20, 'resolution': 0.013,
                         'collapse_model': 'ts', 'material': 'fried_rice'}
    # the node steps with a fixed dt: taking dt from each (jittering) stamp gap is worse
    jittered = record.check_session(SESSION, dt_mode='stamps')
    assert jittered['l1_max'] >= r['l1_max']


# --- live: gib_record against a running simulator, gib_replay into a subscriber ---------------
def _pose_publisher(ros_context, ns):
    node = rclpy.create_node('rec_test_pose', namespace=ns, context=ros_context)
    pub = node.create_publisher(PoseStamped, 'container/pose', 10)
    return node, pub


def test_gib_record_records_a_live_simulator_and_closes_on_sigint_or_duration(
        ros_context, executor, spin_until, tmp_path):
    ns = '/rec_test_%d' % os.getpid()
    ros = ['--ros-args', '-r', '__ns:=' + ns]
    sim = subprocess.Popen([script('gib_simulator'), '--ros-args', '--params-file',
                            str(PARAMS), '-r', '__ns:=' + ns],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    a, b = tmp_path / 'sigint.mcap', tmp_path / 'duration.mcap'
    rec_a = subprocess.Popen([script('gib_record'), str(a)] + ros, stderr=subprocess.PIPE,
                             text=True)
    rec_b = subprocess.Popen([script('gib_record'), str(b), '--duration', '6'] + ros,
                             stderr=subprocess.PIPE, text=True)
    node, pub = _pose_publisher(ros_context, ns)
    executor.add_node(node)
    try:
        spin_until(executor, lambda: pub.get_subscription_count() >= 3, timeout=20)
        q = quaternion_from_tilt(0.0, 25.0)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            pub.publish(convert.pose_stamped(q, node.get_clock().now().to_msg()))
            executor.spin_once(timeout_sec=0.05)
        rec_a.send_signal(signal.SIGINT)
        assert rec_a.wait(timeout=20) == 0
        assert rec_b.wait(timeout=30) == 0
    finally:
        for p in (rec_a, rec_b):
            if p.poll() is None:
                p.kill()
                p.wait()
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(timeout=20)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()
    assert 'wrote' in rec_a.stderr.read() and 'wrote' in rec_b.stderr.read()
    for path in (a, b):
        header, s, counts, types, meta = summary(path)      # the summary is there: closed
        assert meta['gib_record']['namespace'] == ns
        assert counts[ns + '/gib/grid_info'] == 1            # transient local: the latched one
        assert counts[ns + '/gib/height_field'] >= 1
        assert counts[ns + '/container/pose'] >= 5
        assert types[ns + '/gib/height_field'] == 'sensor_msgs/msg/Image'
        assert types[ns + '/gib/markers'] == 'visualization_msgs/msg/MarkerArray'
        assert counts[ns + '/gib/markers'] >= 1               # transient local too
        qos = next(ch.metadata for ch in s.channels.values()
                   if ch.topic == ns + '/gib/markers')['offered_qos_profiles']
        assert 'durability: transient_local' in qos and 'reliability: reliable' in qos


def test_gib_replay_publishes_the_recorded_poses_in_order(ros_context, executor, spin_until):
    ns = '/rep_test_%d' % os.getpid()
    recorded = [d for _, topic, _, d in record.replay_messages(SESSION)
                if topic == 'container/pose']
    node = rclpy.create_node('rep_test_sub', namespace=ns, context=ros_context)
    got = []
    node.create_subscription(PoseStamped, 'container/pose',
                             lambda data: got.append((time.monotonic(), data)),
                             rclpy.qos.QoSProfile(depth=1000), raw=True)
    executor.add_node(node)
    rate = 8.0
    proc = subprocess.Popen([script('gib_replay'), str(SESSION), '--rate', str(rate),
                             '--ros-args', '-r', '__ns:=' + ns],
                            stderr=subprocess.PIPE, text=True)
    try:
        spin_until(executor, lambda: len(got) >= len(recorded) or proc.poll() is not None,
                   timeout=60)
        spin_until(executor, lambda: len(got) >= len(recorded), timeout=5)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert 'published container/pose %d' % len(recorded) in proc.stderr.read()
    assert [d for _, d in got] == recorded          # the recorded bytes, in order
    with open(SESSION, 'rb') as f:
        logs = [m.log_time for _, ch, m in make_reader(f).iter_messages()
                if ch.topic.endswith('/container/pose')]
    recorded_span = (max(logs) - min(logs)) * 1e-9
    # the recorded timing, 8 times faster: it cannot play faster than scheduled
    assert got[-1][0] - got[0][0] >= 0.9 * recorded_span / rate
