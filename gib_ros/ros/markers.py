"""RViz2 / Foxglove view of the simulator: visualization_msgs/MarkerArray builders.

Pure functions of plain arrays (no node, no core object): the height field (rows, cols) in m
with row 0 = smallest y and column 0 = smallest x (the layout of gib/height_field, §II.A of
the paper: f(x, y) on a square grid), the grid origin (x, y of the centre of cell [0, 0], m),
the cell size (m), the mask of inside cells, the container polygon and its wall height.

Two markers, with stable namespaces and ids so that RViz replaces them in place:

* ``gib/surface`` id 0, TRIANGLE_LIST: the rice surface. Its vertices are the centres of the
  cells that hold material (h > 0) at their height, plus the *rim*: the empty inside cells
  next to them (8-neighbourhood) at z = 0, so the surface comes down to the bottom. Each grid
  square between four vertices is two triangles (diagonal from its lower-left to its upper-
  right corner); a square with only three vertices (at the container's edge, at the rim) is
  the one triangle of those three; a triangle is drawn only if one of its corners holds
  material. Counter-clockwise seen from +z (normals up). Per-vertex colours by height on a
  fixed scale, 0 to the wall height, in COLOR_LEVELS steps (:func:`height_colors`), so a
  colour means the same height in every frame. An empty field sends this marker with
  action DELETE.
* ``gib/rim`` id 0, LINE_STRIP: the container's rim, the polygon at the wall height, closed
  (the first vertex repeated at the end).

* ``gib/tool`` id 0 (only when the node has a tool): the cookware (issue 11), a CUBE for a
  blade (thickness x width, standing from its lowest edge up to the wall height) or a thin
  CYLINDER for a disc, at the tool's pose; DELETE once it is lifted out.

All are in ``frame_id`` (the container frame of gib/height_field, z along the walls) with
an identity pose (the tool: its own).

How it is built: each marker is first a dict of its field values (``_surface``, ``_rim``,
``_tool``; the surface's points are :func:`surface_mesh`'s (N, 3) array, its colours
:func:`height_colors`' (N, 4)), which :func:`gib_ros.ros.cdr.serialize` writes as the
message's CDR bytes, the arrays as numpy blocks: no Python object per vertex.
:func:`marker_array_cdr` is those bytes, what the node publishes on gib/markers
(``Publisher.publish`` takes serialized bytes as they are; its cost is in the README's
"See it in RViz2 / Foxglove"). The message objects (:func:`marker_array`,
:func:`surface_marker`...) are the same bytes read back with ``deserialize_message``, so
there is one implementation and they are exactly what a subscriber gets; reading back costs
far more than writing, so they are for tests and for drawing a recorded field, not for the
node. The writer converts every number to its field's type (an
int input is an exact float64; these rosidl wheels had serialized an int set on a float64
field as a denormal).
"""
import numpy as np

from . import cdr

NS_SURFACE = 'gib/surface'
NS_RIM = 'gib/rim'
NS_TOOL = 'gib/tool'
#: RGBA of the tool (brushed steel).
TOOL_COLOR = (0.62, 0.64, 0.68, 0.9)
#: Thickness (m) of the disc drawn for a ladle's back.
DISC_MARKER_THICKNESS = 0.004
MARKER_ID = 0
#: Line width of the rim, m.
RIM_LINE_WIDTH = 0.003
#: RGBA of the rim line.
RIM_COLOR = (0.25, 0.25, 0.28, 1.0)
#: Colour ramp of the surface: (fraction of the wall height, r, g, b); linear between stops,
#: clamped outside [0, 1]. Dark toasted brown at the bottom to pale rice at the rim height.
HEIGHT_RAMP = ((0.0, 0.42, 0.25, 0.10),
               (0.5, 0.86, 0.62, 0.28),
               (1.0, 1.00, 0.97, 0.86))
#: The ramp is sampled at this many heights, 0 to the wall height (a display's 8 bits a
#: channel show no more), so a surface has at most this many distinct colours.
COLOR_LEVELS = 256
#: The surface marker shows at most this many grid cells (a 64 x 64 grid): a finer height
#: field is drawn on every k-th row and column; a display needs no more. (Set when one
#: vertex was Python objects and a 145 x 145 field's marker stalled the node by about
#: 100 ms; as CDR bytes that full surface would be about 2 ms but 0.7 MB a message, the
#: 64 x 64 one 0.09 MB.)
MAX_SURFACE_CELLS = 64 * 64

# Corners of the grid square whose lower-left cell is (r, c), as (drow, dcol):
# a = (0, 0), b = (0, 1), c = (1, 1), d = (1, 0); x grows with the column, y with the row.
_A, _B, _C, _D = (0, 0), (0, 1), (1, 1), (1, 0)
# The triangles of a square, counter-clockwise seen from +z, and the corner that must be
# missing for the triangle to stand in for the square (None: drawn whenever its 3 corners
# are there). Four corners: abc + acd; d missing: abc; b missing: acd; a: bcd; c: abd.
_TRIANGLES = (((_A, _B, _C), None), ((_A, _C, _D), None),
              ((_B, _C, _D), _A), ((_A, _B, _D), _C))


def _dilate8(a):
    """a or any of its 8 neighbours (bool, same shape)."""
    p = np.pad(a, 1)
    out = np.zeros_like(a)
    rows, cols = a.shape
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            out |= p[dr:dr + rows, dc:dc + cols]
    return out


def _cells(heights, mask):
    """(h, inside, full): float heights (0 where not inside), inside and holding cells."""
    h = np.asarray(heights, dtype=float)
    if h.ndim != 2:
        raise ValueError('heights must be a (rows, cols) array, got shape %s' % (h.shape,))
    inside = np.isfinite(h)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != h.shape:
            raise ValueError('mask must have the shape of heights %s, got %s'
                             % (h.shape, m.shape))
        inside &= m
    h = np.where(inside, h, 0.0)
    return h, inside, inside & (h > 0.0)


def surface_triangles(heights, mask=None):
    """Triangles of the surface mesh: int array (T, 3, 2) of (row, col) corners, each
    triangle counter-clockwise seen from +z.

    ``heights`` (rows, cols) m, NaN = outside; ``mask`` (rows, cols) bool of inside cells
    (None: the finite cells). See the module docstring for which triangles are drawn.
    """
    return _triangles(*_cells(heights, mask))


def _triangles(h, inside, full):
    """:func:`surface_triangles` of what :func:`_cells` gives."""
    vertex = full | (inside & _dilate8(full))
    rows, cols = h.shape
    found = []
    if rows >= 2 and cols >= 2:
        def corner(a, off):
            return a[off[0]:off[0] + rows - 1, off[1]:off[1] + cols - 1]

        for tri, missing in _TRIANGLES:
            ok = corner(vertex, tri[0]) & corner(vertex, tri[1]) & corner(vertex, tri[2])
            if missing is not None:
                ok &= ~corner(vertex, missing)
            ok &= corner(full, tri[0]) | corner(full, tri[1]) | corner(full, tri[2])
            # the squares' lower-left cells in row-major order, plus the triangle's corners
            found.append(np.argwhere(ok)[:, None, :] + np.array(tri)[None, :, :])
    if not found:
        return np.zeros((0, 3, 2), dtype=int)
    return np.concatenate(found, axis=0).astype(int)


def surface_triangle_count(heights, mask=None):
    """How many triangles the ``gib/surface`` marker of this field has (0: it is deleted)."""
    return int(len(surface_triangles(heights, mask)))


def surface_mesh(heights, origin, resolution, mask=None):
    """Vertex positions of the surface: float array (3 T, 3) of x, y, z in m, three per
    triangle (TRIANGLE_LIST order). x = origin_x + col * resolution, y = origin_y + row *
    resolution, z = the cell's height (0 for the rim)."""
    h, inside, full = _cells(heights, mask)
    tri = _triangles(h, inside, full).reshape(-1, 2)
    r, c = tri[:, 0], tri[:, 1]
    return np.column_stack([float(origin[0]) + c * float(resolution),
                            float(origin[1]) + r * float(resolution), h[r, c]])


def color_levels(z, wall_height):
    """Index 0 .. COLOR_LEVELS - 1 of the ramp sample of heights ``z`` (m): the height as a
    fraction of ``wall_height``, clamped to [0, 1], to the nearest level."""
    t = np.clip(np.asarray(z, dtype=float) / float(wall_height), 0.0, 1.0)
    return np.rint(t * (COLOR_LEVELS - 1)).astype(int)


def height_colors(z, wall_height):
    """RGBA (N, 4) in [0, 1] for heights ``z`` (m) on the fixed ramp HEIGHT_RAMP, 0 to
    ``wall_height``, sampled at the nearest of COLOR_LEVELS heights; alpha 1."""
    stops = np.array(HEIGHT_RAMP, dtype=float)
    t = color_levels(z, wall_height) / float(COLOR_LEVELS - 1)
    rgb = [np.interp(t, stops[:, 0], stops[:, k]) for k in (1, 2, 3)]
    return np.column_stack(rgb + [np.ones_like(t)])


def _marker(ns, frame_id, stamp, **fields):
    """The field values of one Marker (the form :func:`gib_ros.ros.cdr.serialize` takes):
    ``ns`` id MARKER_ID in ``frame_id``, stamped ``stamp`` (None: zero), with ``fields``;
    every other field at its default (the pose: identity, a Quaternion's default w = 1)."""
    return dict(header={'stamp': stamp, 'frame_id': frame_id}, ns=ns, id=MARKER_ID, **fields)


def _xyz(x, y, z):
    return {'x': x, 'y': y, 'z': z}


def _rgba(rgba):
    return dict(zip('rgba', rgba))


def _message(fields):
    """The visualization_msgs/Marker of ``fields``: their serialized bytes read back, so it
    is what a subscriber gets."""
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import Marker
    return deserialize_message(cdr.serialize(Marker, fields), Marker)


def _surface(heights, origin, resolution, wall_height, mask, frame_id, stamp):
    from visualization_msgs.msg import Marker
    points = surface_mesh(heights, origin, resolution, mask)
    if len(points) == 0:
        return _marker(NS_SURFACE, frame_id, stamp, type=Marker.TRIANGLE_LIST,
                       action=Marker.DELETE)
    return _marker(NS_SURFACE, frame_id, stamp, type=Marker.TRIANGLE_LIST, action=Marker.ADD,
                   scale=_xyz(1.0, 1.0, 1.0), color=_rgba((1.0, 1.0, 1.0, 1.0)),
                   points=points, colors=height_colors(points[:, 2], wall_height))


def _rim(polygon, wall_height, frame_id, stamp):
    from visualization_msgs.msg import Marker
    v = np.asarray(polygon, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError('polygon must be a list of at least 3 [x, y] pairs, got shape %s'
                         % (v.shape,))
    ring = np.vstack([v, v[:1]])
    return _marker(NS_RIM, frame_id, stamp, type=Marker.LINE_STRIP, action=Marker.ADD,
                   scale=_xyz(RIM_LINE_WIDTH, 0.0, 0.0), color=_rgba(RIM_COLOR),
                   points=np.column_stack([ring, np.full(len(ring), float(wall_height))]))


def _tool(tool, pose, wall_height, frame_id, stamp):
    import math
    from visualization_msgs.msg import Marker
    if pose is None:
        return _marker(NS_TOOL, frame_id, stamp, action=Marker.DELETE)
    z0 = max(float(pose.z), 0.0)
    if tool.shape == 'disc':
        kind = Marker.CYLINDER
        scale = _xyz(2.0 * tool.radius, 2.0 * tool.radius, DISC_MARKER_THICKNESS)
    else:
        kind = Marker.CUBE
        scale = _xyz(tool.thickness, tool.width, max(float(wall_height) - z0, 0.01))
    half = math.radians(float(pose.yaw_deg)) / 2.0
    return _marker(NS_TOOL, frame_id, stamp, type=kind, action=Marker.ADD,
                   pose={'position': _xyz(pose.x, pose.y, z0 + 0.5 * scale['z']),
                         'orientation': {'z': math.sin(half), 'w': math.cos(half)}},
                   scale=scale, color=_rgba(TOOL_COLOR))


def surface_marker(heights, origin, resolution, wall_height, *, mask=None,
                   frame_id='container', stamp=None):
    """visualization_msgs/Marker ``gib/surface`` (TRIANGLE_LIST, or DELETE when nothing in
    the field holds material). ``stamp``: a builtin_interfaces/Time or None.

    The points are those of :func:`surface_mesh`, the colours those of
    :func:`height_colors` of their heights (as float32).
    """
    return _message(_surface(heights, origin, resolution, wall_height, mask, frame_id, stamp))


def rim_marker(polygon, wall_height, *, frame_id='container', stamp=None):
    """visualization_msgs/Marker ``gib/rim``: LINE_STRIP of the polygon (N x 2, m) at
    z = wall_height (m), closed."""
    return _message(_rim(polygon, wall_height, frame_id, stamp))


def tool_marker(tool, pose, wall_height, *, frame_id='container', stamp=None):
    """visualization_msgs/Marker ``gib/tool``: ``tool`` a gib_ros.core.tool.Tool (shape,
    width, thickness, radius in m), ``pose`` its ToolPose (x, y, z in m, yaw_deg) or None
    (lifted out: action DELETE). A blade is a CUBE from its lowest edge z up to the wall
    height (at least a centimetre tall), a disc a CYLINDER DISC_MARKER_THICKNESS thick."""
    return _message(_tool(tool, pose, wall_height, frame_id, stamp))


def display_grid(heights, resolution, mask=None, max_cells=MAX_SURFACE_CELLS):
    """(heights, resolution m, mask) of the grid the surface marker is drawn on: the height
    field itself, or on a larger grid every k-th row and column (the smallest k that leaves
    at most ``max_cells`` cells; cell [0, 0] and so the origin stay), resolution k dx."""
    heights = np.asarray(heights)
    k = 1
    while (-(-heights.shape[0] // k)) * (-(-heights.shape[1] // k)) > max_cells:
        k += 1
    if k == 1:
        return heights, resolution, mask
    coarse_mask = None if mask is None else np.asarray(mask)[::k, ::k]
    return heights[::k, ::k], resolution * k, coarse_mask


def marker_array_cdr(heights, origin, resolution, polygon, wall_height, *, mask=None,
                     frame_id='container', stamp=None, tool=None):
    """The serialized visualization_msgs/MarkerArray [surface, rim] of one height field (see
    the module docstring; a grid of more than MAX_SURFACE_CELLS cells is drawn on a coarser
    one, :func:`display_grid`), and the tool when ``tool`` = (Tool, ToolPose or None) is
    given: CDR bytes with their encapsulation header, what the node publishes on
    gib/markers (``Publisher.publish`` takes them as they are)."""
    from visualization_msgs.msg import MarkerArray
    heights, resolution, mask = display_grid(heights, resolution, mask)
    out = [_surface(heights, origin, resolution, wall_height, mask, frame_id, stamp),
           _rim(polygon, wall_height, frame_id, stamp)]
    if tool is not None:
        out.append(_tool(tool[0], tool[1], wall_height, frame_id, stamp))
    return cdr.serialize(MarkerArray, {'markers': out})


def marker_array(heights, origin, resolution, polygon, wall_height, *, mask=None,
                 frame_id='container', stamp=None, tool=None):
    """The same MarkerArray as message objects: :func:`marker_array_cdr`'s bytes read back
    (``deserialize_message``), so they are what a subscriber of gib/markers gets."""
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray
    return deserialize_message(marker_array_cdr(
        heights, origin, resolution, polygon, wall_height, mask=mask, frame_id=frame_id,
        stamp=stamp, tool=tool), MarkerArray)


def marker_array_from_grid_info(heights, info, *, stamp=None):
    """The same from a gib/grid_info dict (``origin``, ``resolution``, ``polygon``,
    ``wall_height``, ``frame_id``) and a gib/height_field array (NaN outside): what a
    subscriber needs to draw the markers itself, e.g. from a recording."""
    return marker_array(heights, info['origin'], info['resolution'], info['polygon'],
                        info['wall_height'], frame_id=info['frame_id'], stamp=stamp)
