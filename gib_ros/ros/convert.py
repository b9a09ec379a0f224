"""Message conversion between the core's Simulator and the ROS interface.

The dict/array helpers are plain Python; the message builders (``heights_to_image``,
``pose_stamped``) import their message packages lazily, so the module imports without ROS.
Every float64 field a builder fills gets a Python float: in these rosidl wheels an ``int``
(or a numpy float32) in a float64 field serializes as garbage (``Vector3(x=30)`` arrives as
``x=5e-324``).

Conventions: gib/height_field is a 32FC1 (REP 118: a depth-like float image in metres)
little-endian image, one image row per grid row, **row 0 = the smallest y, column 0 = the
smallest x** (the core's heights array as it is; x = origin_x + col * resolution, y =
origin_y + row * resolution), NaN outside the container. This is not grid_map's order
(grid_map's row index runs along -x): a grid_map consumer must transpose and flip.
"""
import json
import math

import numpy as np

ENCODING = '32FC1'


def height_field_array(sim):
    """float32 (ny, nx) copy of the heights, NaN where the cell centre is outside."""
    a = np.asarray(sim.heights, dtype='<f4').copy()
    a[~np.asarray(sim.container.mask, dtype=bool)] = np.nan
    return a


def heights_to_image(heights, stamp=None, frame_id='container'):
    """sensor_msgs/Image (32FC1, little-endian) from a (rows, cols) array, NaN kept."""
    from sensor_msgs.msg import Image
    a = np.ascontiguousarray(heights, dtype='<f4')
    msg = Image()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = ENCODING
    msg.is_bigendian = 0
    msg.step = 4 * msg.width
    msg.data = a.tobytes()
    return msg


def pose_stamped(q, stamp=None, frame_id='world'):
    """geometry_msgs/PoseStamped with orientation ``q`` = (x, y, z, w), position 0."""
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    return msg


def tool_pose_stamped(x, y, z, yaw_deg, stamp=None, frame_id='container'):
    """geometry_msgs/PoseStamped of a tool pose (issue 11): position x, y, z (m, container
    frame; z the tool's lowest edge above the bottom), orientation the yaw (deg, about z)."""
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    p = msg.pose.position
    p.x, p.y, p.z = float(x), float(y), float(z)
    half = math.radians(float(yaw_deg)) / 2.0
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, math.sin(half), math.cos(half)
    return msg


def tool_pose_from_msg(msg):
    """(x, y, z in m, yaw in deg) of a tool/pose PoseStamped: the position, and the yaw of
    its orientation about the container's z (its roll and pitch are not used: the blade
    stands upright on its edge). ValueError for a non-finite number or a zero quaternion."""
    p, q = msg.pose.position, msg.pose.orientation
    values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        raise ValueError('non-finite position or orientation %r' % (values,))
    if q.x == q.y == q.z == q.w == 0.0:
        raise ValueError('zero quaternion')
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return float(p.x), float(p.y), float(p.z), math.degrees(yaw)


def image_to_heights(msg):
    """(rows, cols) float32 array (native byte order) from a 32FC1 sensor_msgs/Image of
    either byte order (``is_bigendian``) and any row padding (``step`` >= 4 * width bytes).
    ValueError for another encoding or a size that does not add up."""
    if msg.encoding != ENCODING:
        raise ValueError('expected encoding %s, got %r' % (ENCODING, msg.encoding))
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = bytes(msg.data)
    if step < 4 * w or len(data) < h * step:
        raise ValueError('a %d x %d 32FC1 image needs step >= %d and %d bytes, got step %d '
                         'and %d bytes' % (h, w, 4 * w, h * step, step, len(data)))
    dtype = np.dtype('>f4' if msg.is_bigendian else '<f4')
    rows = np.frombuffer(data[:h * step], dtype=np.uint8).reshape(h, step)
    return rows[:, :4 * w].copy().view(dtype).astype(np.float32).reshape(h, w)


def field_volume(heights, resolution):
    """m^3 in a height field with NaN outside: sum of the finite cells * resolution^2."""
    return float(np.nansum(np.asarray(heights, dtype=float)) * resolution * resolution)


def grid_info_dict(sim, frame_id, rate_hz):
    """The gib/grid_info payload: the geometry a consumer of gib/height_field needs, and the
    node's ``rate_hz`` (steps/s; dt = 1 / rate_hz s), which a replay needs to the bit."""
    c = sim.container
    m = sim.material
    return {
        'frame_id': frame_id,
        'rate_hz': float(rate_hz),
        'encoding': ENCODING,
        'resolution': float(c.resolution),
        'width': int(c.nx),
        'height': int(c.ny),
        'origin': [float(c.origin[0]), float(c.origin[1])],
        'polygon': [[float(x), float(y)] for x, y in np.asarray(c.vertices, dtype=float)],
        'wall_height': float(c.wall_height),
        'n_cells': int(c.n_cells),
        'material': {'name': m.name, 'angle_of_repose_deg': float(m.angle_of_repose_deg)},
        'collapse_model': sim.collapse_model,
        'initial_volume': float(sim.initial_volume),
    }


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def collapse_event_dict(event, event_id, stamp_s):
    """gib/collapse_events payload for a core event (CollapseEvent, SpillEvent or PushEvent,
    ``kind`` collapse, spill or push: the core owns each kind's fields; this adds the node's
    id and stamp)."""
    d = {k: _plain(v) for k, v in event.to_dict().items()}
    d.setdefault('kind', 'collapse')
    d['id'] = int(event_id)
    d['stamp'] = float(stamp_s)
    return d


def _finite_or_none(v):
    if isinstance(v, dict):
        return {k: _finite_or_none(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_or_none(x) for x in v]
    v = _plain(v)                  # numpy scalars (a float32 too) become Python numbers
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


def to_json(d):
    """Strict JSON (a NaN or infinity becomes null)."""
    return json.dumps(_finite_or_none(d), allow_nan=False, separators=(',', ':'))
