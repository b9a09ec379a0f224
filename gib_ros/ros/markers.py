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
an identity pose (the tool: its own). Every float field is given a Python float: in these
rosidl wheels an int in a float64 field serializes as a denormal.
"""
import numpy as np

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
#: field is drawn on every k-th row and column. One vertex costs about a microsecond of
#: Python to build, and on the node's executor a 145 x 145 field's marker stalled the poses
#: by about 100 ms; a display needs no more.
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
    h, inside, full = _cells(heights, mask)
    vertex = full | (inside & _dilate8(full))
    rows, cols = h.shape
    found = []
    if rows >= 2 and cols >= 2:
        r0, c0 = np.mgrid[0:rows - 1, 0:cols - 1]

        def corner(a, off):
            return a[off[0]:off[0] + rows - 1, off[1]:off[1] + cols - 1]

        for tri, missing in _TRIANGLES:
            ok = corner(vertex, tri[0]) & corner(vertex, tri[1]) & corner(vertex, tri[2])
            if missing is not None:
                ok &= ~corner(vertex, missing)
            ok &= corner(full, tri[0]) | corner(full, tri[1]) | corner(full, tri[2])
            rr, cc = r0[ok], c0[ok]
            found.append(np.stack([np.stack([rr + dr, cc + dc], axis=-1) for dr, dc in tri],
                                  axis=1))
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
    h, _, _ = _cells(heights, mask)
    tri = surface_triangles(heights, mask).reshape(-1, 2)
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


def _header(marker, frame_id, stamp):
    marker.header.frame_id = frame_id
    if stamp is not None:
        marker.header.stamp = stamp
    o = marker.pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, 0.0, 1.0


def surface_marker(heights, origin, resolution, wall_height, *, mask=None,
                   frame_id='container', stamp=None):
    """visualization_msgs/Marker ``gib/surface`` (TRIANGLE_LIST, or DELETE when nothing in
    the field holds material). ``stamp``: a builtin_interfaces/Time or None.

    The points are those of :func:`surface_mesh`, the colours those of
    :func:`height_colors`. Python message objects are what costs (about 1.5 us each), so a
    grid vertex shared by several triangles is one Point object listed in each of them, and
    a colour one ColorRGBA object per level used: about 6 times fewer objects than points.
    """
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker
    m = Marker()
    _header(m, frame_id, stamp)
    m.ns, m.id = NS_SURFACE, MARKER_ID
    m.type = Marker.TRIANGLE_LIST
    h, _, _ = _cells(heights, mask)
    corners = surface_triangles(heights, mask).reshape(-1, 2)
    if len(corners) == 0:
        m.action = Marker.DELETE
        return m
    m.action = Marker.ADD
    m.scale.x, m.scale.y, m.scale.z = 1.0, 1.0, 1.0
    m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 1.0, 1.0, 1.0
    cells, where = np.unique(corners[:, 0] * h.shape[1] + corners[:, 1], return_inverse=True)
    rows, cols = np.divmod(cells, h.shape[1])
    z = h[rows, cols]
    points = [Point(x=x, y=y, z=zz) for x, y, zz in zip(
        (float(origin[0]) + cols * float(resolution)).tolist(),
        (float(origin[1]) + rows * float(resolution)).tolist(), z.tolist())]
    levels, level_of = np.unique(color_levels(z, wall_height), return_inverse=True)
    palette = [ColorRGBA(r=r, g=g, b=b, a=a) for r, g, b, a in height_colors(
        levels / float(COLOR_LEVELS - 1) * float(wall_height), wall_height).tolist()]
    colors = [palette[k] for k in level_of.reshape(-1).tolist()]
    where = where.reshape(-1).tolist()
    m.points = [points[i] for i in where]
    m.colors = [colors[i] for i in where]
    return m


def rim_marker(polygon, wall_height, *, frame_id='container', stamp=None):
    """visualization_msgs/Marker ``gib/rim``: LINE_STRIP of the polygon (N x 2, m) at
    z = wall_height (m), closed."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker
    v = np.asarray(polygon, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError('polygon must be a list of at least 3 [x, y] pairs, got shape %s'
                         % (v.shape,))
    m = Marker()
    _header(m, frame_id, stamp)
    m.ns, m.id = NS_RIM, MARKER_ID
    m.type, m.action = Marker.LINE_STRIP, Marker.ADD
    m.scale.x = float(RIM_LINE_WIDTH)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in RIM_COLOR)
    z = float(wall_height)
    m.points = [Point(x=x, y=y, z=z) for x, y in np.vstack([v, v[:1]]).tolist()]
    return m


def tool_marker(tool, pose, wall_height, *, frame_id='container', stamp=None):
    """visualization_msgs/Marker ``gib/tool``: ``tool`` a gib_ros.core.tool.Tool (shape,
    width, thickness, radius in m), ``pose`` its ToolPose (x, y, z in m, yaw_deg) or None
    (lifted out: action DELETE). A blade is a CUBE from its lowest edge z up to the wall
    height (at least a centimetre tall), a disc a CYLINDER DISC_MARKER_THICKNESS thick."""
    import math
    from visualization_msgs.msg import Marker
    m = Marker()
    _header(m, frame_id, stamp)
    m.ns, m.id = NS_TOOL, MARKER_ID
    if pose is None:
        m.action = Marker.DELETE
        return m
    m.action = Marker.ADD
    z0 = max(float(pose.z), 0.0)
    if tool.shape == 'disc':
        m.type = Marker.CYLINDER
        m.scale.x = m.scale.y = 2.0 * float(tool.radius)
        m.scale.z = float(DISC_MARKER_THICKNESS)
    else:
        m.type = Marker.CUBE
        m.scale.x, m.scale.y = float(tool.thickness), float(tool.width)
        m.scale.z = max(float(wall_height) - z0, 0.01)
    p = m.pose.position
    p.x, p.y, p.z = float(pose.x), float(pose.y), z0 + 0.5 * float(m.scale.z)
    half = math.radians(float(pose.yaw_deg)) / 2.0
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, math.sin(half), math.cos(half)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in TOOL_COLOR)
    return m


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


def marker_array(heights, origin, resolution, polygon, wall_height, *, mask=None,
                 frame_id='container', stamp=None, tool=None):
    """visualization_msgs/MarkerArray [surface, rim] of one height field (see the module
    docstring; a grid of more than MAX_SURFACE_CELLS cells is drawn on a coarser one,
    :func:`display_grid`), and the tool when ``tool`` = (Tool, ToolPose or None) is given;
    published on gib/markers."""
    from visualization_msgs.msg import MarkerArray
    heights, resolution, mask = display_grid(heights, resolution, mask)
    out = [surface_marker(heights, origin, resolution, wall_height, mask=mask,
                          frame_id=frame_id, stamp=stamp),
           rim_marker(polygon, wall_height, frame_id=frame_id, stamp=stamp)]
    if tool is not None:
        out.append(tool_marker(tool[0], tool[1], wall_height, frame_id=frame_id, stamp=stamp))
    return MarkerArray(markers=out)


def marker_array_from_grid_info(heights, info, *, stamp=None):
    """The same from a gib/grid_info dict (``origin``, ``resolution``, ``polygon``,
    ``wall_height``, ``frame_id``) and a gib/height_field array (NaN outside): what a
    subscriber needs to draw the markers itself, e.g. from a recording."""
    return marker_array(heights, info['origin'], info['resolution'], info['polygon'],
                        info['wall_height'], frame_id=info['frame_id'], stamp=stamp)
