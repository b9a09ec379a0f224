"""Cookware: a spatula (a flat blade) or a ladle's back (a disc) that pushes the GIB (issue 11).

The paper names the "interference with cookwares" as what a height-field GIB must also
answer (§I) and leaves it to future work (§IV). This module is our reading of it.

Model (lengths in m, angles in degrees at the interface, radians inside):

* **The tool** (:class:`Tool`, part of the frozen :class:`gib_ros.core.scene.Scene`, scene
  field ``tool``): a ``blade`` of ``width`` (along its edge) and ``thickness`` (along its
  normal), standing upright on its lowest edge, or a ``disc`` of ``radius`` (the back of a
  ladle, held flat). Its footprint on the grid is the set of cells whose centres lie under
  it. A blade or disc thinner than a cell is drawn at least :data:`MIN_HALF_CELLS` cells
  (half of sqrt 2) in half-size, the covering radius of the square grid: every footprint
  then holds a cell, whatever the pose, and no cell slips between two sub-moves.
* **The pose** (:class:`ToolPose`, in :class:`gib_ros.core.state.SimState`, None = lifted
  out): x, y of the blade's centre (m, container frame), z of its lowest edge above the
  bottom (m; below 0 it scrapes the bottom), yaw (deg, the blade's normal from +x; its edge
  runs along yaw + 90 deg).
* **The push** (:func:`tool_stage`, the ``tool`` stage of :func:`gib_ros.core.step.step`,
  right after orient): the tool moves from where it was at the end of the last frame to its
  new pose in sub-moves of at most half a cell (:data:`MAX_SUBMOVE_CELLS`) of travel of any
  of its points, so a fast sweep cannot tunnel: a move of several cells in one frame visits
  every cell between. At each sub-move, the material above the lowest edge in the cells the
  tool enters is carried along the tool's motion at that cell (translation plus turn) to the
  first cell past the footprint; if that lies outside the container, it was pushed over the
  rim: it is spilled and counted. A tool lowered into the material with no motion (placed,
  or pressed down) pushes it out of its footprint along its normal (a blade) or radially (a
  disc). Volume is exact: every height taken is added to one cell or to the spilled volume.
* **Blocking**: the footprint cells at the new pose are blocked for the later stages of the
  frame (slide, collapse, avalanche): nothing enters or leaves them, so nothing passes
  through the blade, and material behind it flows back only where the avalanche finds a
  face steeper than repose. Pushed against the wall the berm climbs it; what rises above
  the wall pours out in the pour stage, counted.
* **Cost**: the kernel (:func:`_sweep`) visits, per sub-move, only the cells the tool
  enters (one interval of columns per row: the footprint of a convex shape), so a frame
  costs in proportion to the area swept; a still, absent or outside tool costs nothing, a
  tool above the material only the reads of the cells it sweeps.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .compiled import njit
from .errors import SceneError
from .events import PushEvent
from .validate import choice, finite_number, mapping, short_repr

TOOL_SHAPES = ("blade", "disc")
#: Fields of the scene's ``tool`` mapping.
TOOL_FIELDS = ("shape", "width", "thickness", "radius")
#: The default tool: a spatula blade 8 cm wide and 2 mm thick (its disc: a 4 cm ladle).
TOOL_DEFAULTS = {"shape": "blade", "width": 0.08, "thickness": 0.002, "radius": 0.04}
#: Accepted ranges (m, inclusive) of the tool's sizes (the ROS parameters read these).
TOOL_RANGES = {"width": (0.002, 1.0), "thickness": (0.0005, 0.1), "radius": (0.002, 0.5)}
#: Largest |x|, |y|, |z| of a tool pose (m): far beyond any pan, well inside a float.
MAX_TOOL_COORD = 1.0e6
#: Smallest half-size of the drawn tool in cells: the square grid's covering radius.
MIN_HALF_CELLS = math.sqrt(0.5)
#: Longest travel of any point of the tool in one sub-move, in cells.
MAX_SUBMOVE_CELLS = 0.5

_BLADE = 0
_DISC = 1


@dataclass(frozen=True)
class Tool:
    """The tool's geometry (m): ``shape`` ``"blade"`` (``width`` along its edge,
    ``thickness`` along its normal) or ``"disc"`` (``radius``); all sizes are kept so a
    shape can be switched."""

    shape: str = TOOL_DEFAULTS["shape"]
    width: float = TOOL_DEFAULTS["width"]
    thickness: float = TOOL_DEFAULTS["thickness"]
    radius: float = TOOL_DEFAULTS["radius"]

    def half_sizes(self, dx: float) -> tuple:
        """(kind, half width, half thickness, radius) as drawn on cells of ``dx`` m: each
        at least MIN_HALF_CELLS * dx (module docstring)."""
        least = MIN_HALF_CELLS * dx
        kind = _DISC if self.shape == "disc" else _BLADE
        return (kind, max(0.5 * self.width, least), max(0.5 * self.thickness, least),
                max(self.radius, least))

    def reach(self, dx: float) -> float:
        """Farthest point of the drawn tool from its centre (m)."""
        kind, hw, ht, r = self.half_sizes(dx)
        return r if kind == _DISC else math.hypot(hw, ht)


def tool_from(spec) -> Tool:
    """A :class:`Tool` from the scene's ``tool`` mapping (missing fields: TOOL_DEFAULTS);
    SceneError naming ``tool.<field>`` otherwise."""
    if isinstance(spec, Tool):
        return spec
    spec = mapping("tool", spec, TOOL_FIELDS)
    shape = choice("tool.shape", spec.get("shape", TOOL_DEFAULTS["shape"]), TOOL_SHAPES)
    sizes = {}
    for name, (lo, hi) in TOOL_RANGES.items():
        sizes[name] = finite_number(f"tool.{name}", spec.get(name, TOOL_DEFAULTS[name]),
                                    lo=lo, hi=hi)
    return Tool(shape=shape, **sizes)


@dataclass(frozen=True)
class ToolPose:
    """Where the tool is (container frame): x, y (m) of its centre, z (m) of its lowest
    edge above the bottom, yaw_deg (deg) of its normal from +x."""

    x: float
    y: float
    z: float = 0.0
    yaw_deg: float = 0.0

    @property
    def yaw(self) -> float:
        """The yaw in radians."""
        return math.radians(self.yaw_deg)


def tool_pose(x, y, z=0.0, yaw_deg=0.0) -> ToolPose:
    """A validated :class:`ToolPose`: finite numbers, |x|, |y|, |z| <= MAX_TOOL_COORD m;
    ValueError naming ``tool.<field>`` otherwise."""
    out = []
    for name, value in (("x", x), ("y", y), ("z", z), ("yaw_deg", yaw_deg)):
        limit = None if name == "yaw_deg" else MAX_TOOL_COORD
        try:
            v = finite_number(f"tool.{name}", value, lo=None if limit is None else -limit,
                              hi=limit)
        except SceneError as exc:
            raise ValueError(str(exc)) from None
        out.append(v)
    yaw = math.remainder(out[3], 360.0)          # (-180, 180]: the same blade
    return ToolPose(out[0], out[1], out[2], yaw)


def pose_from(value) -> ToolPose | None:
    """None, a ToolPose, a mapping {x, y, z, yaw_deg} or a sequence (x, y[, z[, yaw_deg]])
    as a validated pose (None = lifted out); ValueError naming the field otherwise."""
    if value is None or isinstance(value, ToolPose):
        return value
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - {"x", "y", "z", "yaw_deg"}, key=repr)
        if unknown or "x" not in value or "y" not in value:
            raise ValueError(f"tool: a pose needs x and y (z, yaw_deg optional), got "
                             f"{short_repr(dict(value))}")
        return tool_pose(**value)
    if isinstance(value, (list, tuple, np.ndarray)) and 2 <= len(value) <= 4:
        return tool_pose(*list(value))
    raise ValueError(f"tool: a pose must be None, (x, y[, z[, yaw_deg]]) or a mapping, got "
                     f"{short_repr(value)}")


class ToolState:
    """The tool's share of the simulation state: ``pose`` (where it is asked to be, or None:
    lifted out), ``at`` (where it was left by the last tool stage, None: not in the pan
    yet), the footprint at ``at`` (cell indices) and its cell mask ``blocked`` (n,)."""

    def __init__(self, n: int, pose: ToolPose | None = None):
        self.pose = pose
        self.at = None
        self.footprint = np.zeros(0, dtype=np.int64)
        self.blocked = np.zeros(n, dtype=np.bool_)

    def copy(self) -> "ToolState":
        """An independent copy."""
        new = ToolState.__new__(ToolState)
        new.pose, new.at = self.pose, self.at
        new.footprint = self.footprint.copy()
        new.blocked = self.blocked.copy()
        return new

    def carried(self, n: int) -> "ToolState":
        """A state for new heights on ``n`` cells (a reset, new heights or a new scene): the
        same pose, re-lowered at the next frame (what lies under it is pushed out then)."""
        return ToolState(n, self.pose)

    @property
    def present(self) -> bool:
        """Whether the tool's footprint holds any cell of the container."""
        return self.footprint.size > 0


class ToolOutput(NamedTuple):
    """What one tool stage did: ``moved`` (m^3 the tool carried, spilled included),
    ``spilled`` (m^3 pushed over the rim), ``blocked`` (the footprint's cell mask, or None
    when the tool holds no cell), ``swept_cells`` (cells the kernel visited), ``event``
    (a PushEvent when something moved). Immutable (a named tuple: every frame makes one)."""

    moved: float = 0.0
    spilled: float = 0.0
    blocked: np.ndarray | None = None
    swept_cells: int = 0
    event: PushEvent | None = None


#: What a frame without a tool in the pan gets from the tool stage.
_NO_TOOL = ToolOutput()


# -- the compiled kernel -------------------------------------------------------------------

@njit
def _span(kind, px, py, c, s, hw, ht, r, yrow, x0, dx, nx):
    """Columns [j0, j1] of the cells of a row at y = ``yrow`` whose centres lie under the
    tool at (px, py) with normal (c, s); j0 > j1 if none. A convex shape: one interval."""
    q = yrow - py
    if kind == _DISC:
        d2 = r * r - q * q
        if d2 < 0.0:
            return 1, 0
        w = math.sqrt(d2)
        lo, hi = -w, w
    else:
        lo, hi = -math.inf, math.inf
        # |X c + q s| <= ht  (along the normal), X = x - px
        if abs(c) > 1e-12:
            a, b = (-ht - q * s) / c, (ht - q * s) / c
            if a > b:
                a, b = b, a
            lo, hi = max(lo, a), min(hi, b)
        elif abs(q * s) > ht:
            return 1, 0
        # |-X s + q c| <= hw  (along the edge)
        if abs(s) > 1e-12:
            a, b = (q * c - hw) / s, (q * c + hw) / s
            if a > b:
                a, b = b, a
            lo, hi = max(lo, a), min(hi, b)
        elif abs(q * c) > hw:
            return 1, 0
        if lo > hi:
            return 1, 0
    j0 = int(math.ceil((px + lo - x0) / dx))
    j1 = int(math.floor((px + hi - x0) / dx))
    if j0 < 0:
        j0 = 0
    if j1 > nx - 1:
        j1 = nx - 1
    return j0, j1


@njit
def _rows(kind, py, c, s, hw, ht, r, y0, dx, ny):
    """Rows [i0, i1] the tool at height py can reach."""
    ey = r if kind == _DISC else ht * abs(s) + hw * abs(c)
    i0 = int(math.ceil((py - ey - y0) / dx))
    i1 = int(math.floor((py + ey - y0) / dx))
    return max(i0, 0), min(i1, ny - 1)


@njit
def _carry(h, index, e, xc, yc, ux, uy, kind, px, py, c, s, hw, ht, r, x0, y0, dx, nx, ny,
           steps):
    """Add ``e`` (m) to the first cell past the footprint from (xc, yc) along the unit
    direction (ux, uy); returns what was pushed out of the container instead (m)."""
    half = 0.5 * dx
    for m in range(1, steps + 1):
        x = xc + ux * half * m
        y = yc + uy * half * m
        i = int(math.floor((y - y0) / dx + 0.5))
        j = int(math.floor((x - x0) / dx + 0.5))
        if i < 0 or i >= ny or j < 0 or j >= nx:
            return e
        k = index[i, j]
        if k < 0:
            return e
        j0, j1 = _span(kind, px, py, c, s, hw, ht, r, y0 + i * dx, x0, dx, nx)
        if j0 <= j <= j1:
            continue                                   # still under the tool
        h[k] += e
        return 0.0
    return e                                           # cannot happen: the footprint is finite


@njit
def _push_cell(h, index, k, e, xc, yc, mx, my, kind, px, py, c, s, hw, ht, r, x0, y0, dx,
               nx, ny, steps):
    """Take ``e`` (m) from cell k at (xc, yc) and carry it along the tool's motion (mx, my)
    there, or, with no motion, out along the normal (blade) or radially (disc), half to each
    side where that is undecided. Returns what was spilled (m)."""
    h[k] -= e
    tiny = 1e-9 * dx
    norm = math.hypot(mx, my)
    if norm > tiny:
        return _carry(h, index, e, xc, yc, mx / norm, my / norm, kind, px, py, c, s, hw, ht,
                      r, x0, y0, dx, nx, ny, steps)
    ox, oy = xc - px, yc - py
    if kind == _DISC:
        d = math.hypot(ox, oy)
        if d > tiny:
            return _carry(h, index, e, xc, yc, ox / d, oy / d, kind, px, py, c, s, hw, ht, r,
                          x0, y0, dx, nx, ny, steps)
    else:
        f = ox * c + oy * s
        if abs(f) > tiny:
            g = 1.0 if f > 0.0 else -1.0
            return _carry(h, index, e, xc, yc, g * c, g * s, kind, px, py, c, s, hw, ht, r,
                          x0, y0, dx, nx, ny, steps)
    e2 = 0.5 * e
    return (_carry(h, index, e2, xc, yc, c, s, kind, px, py, c, s, hw, ht, r, x0, y0, dx,
                   nx, ny, steps)
            + _carry(h, index, e - e2, xc, yc, -c, -s, kind, px, py, c, s, hw, ht, r, x0, y0,
                     dx, nx, ny, steps))


@njit
def _sweep(h, index, x0, y0, dx, kind, hw, ht, r, a, b, ta, tb, nsub, fresh, foot):
    """Move the tool from pose ``a`` to pose ``b`` (arrays x, y, z, yaw in rad) over the part
    [ta, tb] of the way, in ``nsub`` sub-moves, pushing what lies above its edge; ``fresh``:
    the tool is lowered in (nothing under it has been cleared). Writes the footprint at ``b``
    into ``foot``. Returns (carried m, spilled m, cells visited, footprint cells)."""
    ny, nx = index.shape
    reach = r if kind == _DISC else math.hypot(hw, ht)
    steps = int(4.0 * reach / dx) + 8                # half cells across the footprint, and some
    moved = 0.0
    spilled = 0.0
    visited = 0
    for k in range(1, nsub + 1):
        t_prev = ta + (tb - ta) * (k - 1) / nsub
        t = ta + (tb - ta) * k / nsub if k < nsub else tb
        qx = a[0] + (b[0] - a[0]) * t_prev
        qy = a[1] + (b[1] - a[1]) * t_prev
        qz = a[2] + (b[2] - a[2]) * t_prev
        qw = a[3] + (b[3] - a[3]) * t_prev
        px = a[0] + (b[0] - a[0]) * t
        py = a[1] + (b[1] - a[1]) * t
        pz = a[2] + (b[2] - a[2]) * t
        pw = a[3] + (b[3] - a[3]) * t
        edge = pz if pz > 0.0 else 0.0
        c, s = math.cos(pw), math.sin(pw)
        qc, qs = math.cos(qw), math.sin(qw)
        whole = (fresh and k == 1) or pz < qz      # lowered: nothing under it is cleared
        vx, vy, w = px - qx, py - qy, pw - qw
        i0, i1 = _rows(kind, py, c, s, hw, ht, r, y0, dx, ny)
        for i in range(i0, i1 + 1):
            yc = y0 + i * dx
            j0, j1 = _span(kind, px, py, c, s, hw, ht, r, yc, x0, dx, nx)
            if j0 > j1:
                continue
            if whole:
                o0, o1 = 1, 0
            else:                                   # the cells it covered already are clear
                o0, o1 = _span(kind, qx, qy, qc, qs, hw, ht, r, yc, x0, dx, nx)
            for j in range(j0, j1 + 1):
                if o0 <= j <= o1:
                    continue
                kk = index[i, j]
                if kk < 0:
                    continue
                visited += 1
                e = h[kk] - edge
                if e <= 0.0:
                    continue
                xc = x0 + j * dx
                mx = vx - w * (yc - py)             # the tool's motion at this cell
                my = vy + w * (xc - px)
                moved += e
                spilled += _push_cell(h, index, kk, e, xc, yc, mx, my, kind, px, py, c, s,
                                      hw, ht, r, x0, y0, dx, nx, ny, steps)
    # the footprint at b
    n = 0
    c, s = math.cos(b[3]), math.sin(b[3])
    i0, i1 = _rows(kind, b[1], c, s, hw, ht, r, y0, dx, ny)
    for i in range(i0, i1 + 1):
        j0, j1 = _span(kind, b[0], b[1], c, s, hw, ht, r, y0 + i * dx, x0, dx, nx)
        for j in range(j0, j1 + 1):
            kk = index[i, j]
            if kk >= 0 and n < foot.size:
                foot[n] = kk
                n += 1
    return moved, spilled, visited, n


# -- the Python face ---------------------------------------------------------------------

def _clip(a, b, lo, hi) -> tuple:
    """The part [t0, t1] of the segment a -> b (x, y) inside the box lo..hi (Liang-Barsky);
    t0 > t1 if none."""
    t0, t1 = 0.0, 1.0
    for axis in (0, 1):
        d = b[axis] - a[axis]
        if abs(d) < 1e-15:                         # m: no motion along this axis
            if a[axis] < lo[axis] or a[axis] > hi[axis]:
                return 1.0, 0.0
            continue
        ta, tb = (lo[axis] - a[axis]) / d, (hi[axis] - a[axis]) / d
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
    return t0, t1


def _pose_array(p: ToolPose) -> np.ndarray:
    return np.array([p.x, p.y, p.z, p.yaw], dtype=np.float64)


def sweep(tool: Tool, container, h: np.ndarray, start: ToolPose | None, end: ToolPose):
    """Move ``tool`` from ``start`` (None: lowered in at ``end``) to ``end`` over the cell
    vector ``h`` (m, changed in place). Returns (carried m, spilled m, cells visited,
    footprint at ``end`` as cell indices); heights summed over cells."""
    cells = container.cells
    dx = container.resolution
    kind, hw, ht, r = tool.half_sizes(dx)
    reach = tool.reach(dx)
    margin = reach + dx
    lo = (container.x[0] - margin, container.y[0] - margin)
    hi = (container.x[-1] + margin, container.y[-1] + margin)
    b = _pose_array(end)
    fresh = start is None
    if fresh:
        a, ta, tb, nsub = b, 1.0, 1.0, 1
    else:
        a = _pose_array(start)
        dyaw = math.remainder(end.yaw - start.yaw, 2.0 * math.pi)   # the short way round
        a[3] = b[3] - dyaw
        ta, tb = _clip(a, b, lo, hi)
        if ta > tb:                                # the whole way outside the grid
            ta = tb = 1.0
            nsub = 0
        else:
            travel = (tb - ta) * (math.hypot(b[0] - a[0], b[1] - a[1]) + abs(dyaw) * reach)
            nsub = max(1, int(math.ceil(travel / (MAX_SUBMOVE_CELLS * dx) - 1e-9)))
    span = int(2.0 * reach / dx) + 3
    foot = np.empty(min(cells.n, span * span), dtype=np.int64)
    moved, spilled, visited, n = _sweep(h, cells.index, float(container.x[0]),
                                        float(container.y[0]), dx, kind, hw, ht, r, a, b,
                                        ta, tb, nsub, fresh, foot)
    return float(moved), float(spilled), int(visited), foot[:n].copy()


def tool_stage(scene, state) -> ToolOutput:
    """The tool stage of a frame (§I, §IV "interference with cookwares"; module docstring):
    move the tool from where it was to ``state.tool.pose``, pushing the GIB, count what it
    pushed over the rim in ``state.spilled``; returns what it did and the cells it blocks."""
    ts = state.tool
    if ts is None:
        return _NO_TOOL
    if ts.pose is None:
        if ts.at is not None:                      # lifted out: its cells are free again
            ts.blocked[ts.footprint] = False
            ts.footprint = ts.footprint[:0]
            ts.at = None
        return _NO_TOOL
    if ts.pose == ts.at:                           # still: nothing to do
        return ToolOutput(blocked=ts.blocked if ts.present else None)
    c = scene.container
    moved, spilled, visited, foot = sweep(scene.tool, c, state.h, ts.at, ts.pose)
    ts.blocked[ts.footprint] = False
    ts.blocked[foot] = True
    ts.footprint = foot
    ts.at = ts.pose
    area = c.cell_area
    moved, spilled = moved * area, spilled * area
    state.spilled += spilled
    p = ts.pose
    event = (PushEvent(volume=moved, spilled=spilled, x=p.x, y=p.y, z=p.z, yaw_deg=p.yaw_deg,
                       swept_cells=visited, model=scene.collapse_model)
             if moved > 0.0 else None)
    return ToolOutput(moved=moved, spilled=spilled, blocked=ts.blocked if foot.size else None,
                      swept_cells=visited, event=event)


__all__ = ["MAX_SUBMOVE_CELLS", "MIN_HALF_CELLS", "TOOL_DEFAULTS", "TOOL_FIELDS", "TOOL_RANGES",
           "TOOL_SHAPES", "Tool", "ToolOutput", "ToolPose", "ToolState", "pose_from", "sweep",
           "tool_from", "tool_pose", "tool_stage"]
