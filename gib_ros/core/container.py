"""§II.A Container and GIB: a convex polygon bottom, vertical walls, a square grid.

The GIB is a height field h (m) on a square grid of cell size ``resolution`` (m) laid over
the container's bottom. Cells whose centres lie outside the polygon hold nothing, ever.
Eq. 1 of the paper, V = sum f(x, y), is :meth:`Container.volume` with f = h * dx^2.

Grid layout (shared with the ROS image, see README): ``heights[row, col]``, row 0 at the
smallest y, column 0 at the smallest x; ``origin`` is the (x, y) of the centre of cell
[0, 0]. The grid is centred on the polygon's bounding box, so a symmetric polygon gets a
symmetric mask.
"""
from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from .cell_blocks import SKIP_BLOCK, block_all_zero
from .compiled import njit
from .errors import SceneError
from .validate import finite_number, number_list, short_repr, vector2

#: A grid larger than this many cells (bounding box) is refused: the simulator keeps a few
#: float64 arrays of the grid and is meant to run at interactive rates.
MAX_GRID_CELLS = 4_000_000
#: Most sides of a round container's polygon and most vertices of a polygon container (the
#: ROS parameter ``container.sides`` has the same cap).
MAX_POLYGON_SIDES = 4096

#: Neighbour offsets (drow, dcol): the 4 axis neighbours, then the 4 diagonals.
AXIS_OFFSETS = ((0, 1), (0, -1), (1, 0), (-1, 0))
DIAGONAL_OFFSETS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
#: The knight moves (drow, dcol): with the axes and diagonals they judge a face in 16
#: directions, 26.6 deg or less apart, so that a plane's steepest pair reads its true slope
#: to within cos(13.3 deg) (8 directions: cos(22.5 deg)).
KNIGHT_OFFSETS = ((1, 2), (2, 1), (1, -2), (2, -1), (-1, 2), (-2, 1), (-1, -2), (-2, -1))
#: The offsets the avalanche relaxes across (:mod:`gib_ros.core.avalanche`): axes and
#: diagonals first (the 8 of ``CellVectors.stencil``), then the knight moves.
FLOW_OFFSETS = AXIS_OFFSETS + DIAGONAL_OFFSETS + KNIGHT_OFFSETS
_NEAREST = len(AXIS_OFFSETS + DIAGONAL_OFFSETS)


def regular_polygon(radius: float, sides: int = 64, centre=(0.0, 0.0)) -> np.ndarray:
    """Vertices (sides x 2, m) of a regular polygon inscribed in a circle: a round skillet.

    ``radius`` > 0 (m), ``sides`` a whole number in [3, MAX_POLYGON_SIDES], ``centre`` (x, y)
    (m); SceneError naming ``container.<field>`` otherwise.
    """
    radius = finite_number("container.radius", radius, lo=0.0, lo_open=True)
    sides = finite_number("container.sides", sides, lo=3, hi=MAX_POLYGON_SIDES, integer=True)
    cx, cy = vector2("container.centre", centre)
    # Beyond this coordinate the polygon's area (shoelace terms x * y) would overflow.
    limit = math.sqrt(sys.float_info.max / (4.0 * sides))
    if radius > limit:
        raise SceneError("container.radius", f"is too large: at most {limit:.3g} m for "
                                             f"{sides} sides, got {radius!r}")
    if max(abs(cx), abs(cy)) + radius > limit:
        raise SceneError("container.centre", f"is too far out: |x|, |y| + radius at most "
                                             f"{limit:.3g} m, got {(cx, cy)!r}")
    a = np.linspace(0.0, 2.0 * math.pi, sides, endpoint=False)
    return np.column_stack([cx + radius * np.cos(a), cy + radius * np.sin(a)])


def polygon_vertices(vertices) -> np.ndarray:
    """An (N, 2) float array from a list of [x, y] pairs, a flat [x0, y0, x1, y1, ...] list
    or a numeric array (m); SceneError naming ``container.vertices`` for anything else
    (strings, booleans, ragged or nested junk, more than MAX_POLYGON_SIDES vertices)."""
    field = "container.vertices"
    if isinstance(vertices, np.ndarray):
        if vertices.dtype.kind not in "fiu":
            raise SceneError(field, f"must be numbers (m), got an array of {vertices.dtype}")
        v = vertices.astype(float)
        if v.ndim == 1 and v.size % 2 == 0:
            v = v.reshape(-1, 2)                                  # [x0, y0, x1, y1, ...]
    elif isinstance(vertices, (list, tuple)):
        if len(vertices) > 2 * MAX_POLYGON_SIDES:
            raise SceneError(field, f"has more than {MAX_POLYGON_SIDES} vertices")
        if not any(isinstance(c, (list, tuple, np.ndarray)) for c in vertices):
            what = "a flat list of an even count of numbers [x0, y0, x1, y1, ...] (m)"
            if len(vertices) % 2:
                raise SceneError(field, f"must be {what}, got {len(vertices)} numbers")
            v = np.array(number_list(field, vertices, None, what), dtype=float).reshape(-1, 2)
        else:                                                     # [[x0, y0], [x1, y1], ...]
            what = ("a list of [x, y] pairs of numbers in metres (or a flat list of an even "
                    "count of numbers)")
            rows = []
            for i, p in enumerate(vertices):
                try:
                    rows.append(number_list(field, p, 2, what))
                except SceneError:
                    raise SceneError(field, f"must be {what}; item {i} is {short_repr(p)}") \
                        from None
            v = np.array(rows, dtype=float).reshape(-1, 2)
    else:
        raise SceneError(field, f"must be a list of [x, y] pairs in metres, got "
                                f"{type(vertices).__name__}")
    if v.ndim != 2 or v.shape[1] != 2:
        raise SceneError(field, f"must be a list of [x, y] pairs, got an array of shape {v.shape}")
    if len(v) > MAX_POLYGON_SIDES:
        raise SceneError(field, f"has {len(v)} vertices, more than {MAX_POLYGON_SIDES}")
    return v


def _validate_polygon(vertices) -> np.ndarray:
    v = polygon_vertices(vertices)
    if len(v) < 3:
        raise SceneError("container.vertices", f"needs at least 3 vertices, got {len(v)}")
    if not np.all(np.isfinite(v)):
        raise SceneError("container.vertices", "contains a NaN or infinite coordinate")
    with np.errstate(over="ignore", invalid="ignore"):
        extent = np.ptp(v, axis=0)
        edges = np.roll(v, -1, axis=0) - v
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if not (np.all(np.isfinite(extent)) and np.all(np.isfinite(lengths))
            and math.isfinite(area2)):
        raise SceneError("container.vertices", "is too large: its size or area overflows a float")
    scale = float(np.max(lengths))
    if scale == 0.0 or np.any(lengths <= 1e-12 * scale):
        raise SceneError("container.vertices", "has repeated (coincident) consecutive vertices")
    if abs(area2) <= 1e-9 * scale * scale:
        raise SceneError("container.vertices", "is degenerate: the polygon has no area")
    if area2 < 0:                       # make it counter-clockwise
        v = v[::-1].copy()
        edges = np.roll(v, -1, axis=0) - v
    cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    if np.any(cross < -1e-12 * scale * scale):
        raise SceneError("container.vertices",
                         "is not convex (the paper's container bottom is a convex polygon, §II.A)")
    # A convex polygon winds once: the turning angles must add up to 2 pi.
    turn = np.arctan2(cross, np.sum(edges * np.roll(edges, -1, axis=0), axis=1))
    if abs(float(np.sum(turn)) - 2.0 * math.pi) > 1e-6:
        raise SceneError("container.vertices",
                         "is not a simple convex polygon (it winds more than once)")
    return v


def grid_size(vertices: np.ndarray, resolution: float) -> tuple:
    """(nx, ny) cells of the grid over a polygon's bounding box at ``resolution`` (m),
    worked out arithmetically: SceneError naming ``resolution`` if it has more than
    MAX_GRID_CELLS cells or its cell area dx^2 underflows, before anything is allocated."""
    dx = resolution
    extent = np.ptp(np.asarray(vertices, dtype=float), axis=0)
    with np.errstate(over="ignore", divide="ignore"):
        fx, fy = float(extent[0]) / dx, float(extent[1]) / dx
    if not (math.isfinite(fx) and math.isfinite(fy)) or fx > MAX_GRID_CELLS \
            or fy > MAX_GRID_CELLS:
        raise SceneError("resolution", f"{dx!r} m gives a grid of about {fx:.3g} x {fy:.3g} "
                                       f"cells, more than the limit of {MAX_GRID_CELLS}")
    nx = max(1, int(math.ceil(fx - 1e-9)))
    ny = max(1, int(math.ceil(fy - 1e-9)))
    if nx * ny > MAX_GRID_CELLS:
        raise SceneError("resolution", f"{dx} m gives a grid of {nx} x {ny} = {nx * ny} cells, "
                                       f"more than the limit of {MAX_GRID_CELLS}")
    if not dx * dx >= sys.float_info.min:
        raise SceneError("resolution", f"{dx!r} m is too small: the cell area dx^2 underflows")
    return nx, ny


def cell_volume(h: np.ndarray, cell_area: float) -> float:
    """Eq. 1 on a cell vector: V = sum h * dx^2 (m^3) of the heights ``h`` (m, a contiguous
    float64 vector) and the cell area ``cell_area`` (m^2): the sum behind the state's and
    the container's volume (every frame reports it, and the volume checks compare it
    with the start)."""
    return _height_sum(h) * cell_area


@functools.lru_cache(maxsize=8)
def no_brim(n: int) -> np.ndarray:
    """A read-only cell vector of n inf: a :attr:`Container.brim` over which nothing pours
    (for the slide and the avalanche used without a rim; read-only like the container's,
    so their kernels keep one compiled signature)."""
    brim = np.full(n, math.inf)
    brim.setflags(write=False)
    return brim


@njit(inline="always")
def _neumaier(h, start, stop, s, c):
    """(s, c) after Neumaier's compensated additions of h[start:stop] to the sum s with
    compensation c."""
    for i in range(start, stop):
        x = h[i]
        t = s + x
        if abs(s) >= abs(x):
            c += (s - t) + x
        else:
            c += (x - t) + s
        s = t
    return s, c


@njit
def _height_sum(h):
    """sum h (m), compensated (Neumaier's variant of Kahan summation): the error stays at
    about one rounding of the result whatever the number of cells (a plain running sum
    can lose up to n of them, numpy's pairwise sum about log2 n), so the volume checks
    see the rounding of the moves themselves, not of the sum; and one compiled call costs
    a third of numpy's sum on a small pan. Blocks of cells that are all zero add nothing
    and are skipped (:mod:`gib_ros.core.cell_blocks`): the sum is the same to the bit, and
    a pile in a large pan costs what its cells cost (the scaling benchmark's 8,492-cell
    pan around its pile: 1.8 us a call, was 9.2)."""
    s = 0.0
    c = 0.0
    n = h.size
    full = n - n % SKIP_BLOCK
    for start in range(0, full, SKIP_BLOCK):
        if not block_all_zero(h, start):
            s, c = _neumaier(h, start, start + SKIP_BLOCK, s, c)
    s, c = _neumaier(h, full, n, s, c)
    return s + c


@dataclass(frozen=True, eq=False)
class Container:
    """The fixed model: polygon, walls and grid. Build with :meth:`Container.build`.

    Attributes: ``vertices`` (N x 2, m, counter-clockwise), ``wall_height`` (m),
    ``resolution`` (cell size dx, m), ``nx`` columns, ``ny`` rows, ``origin`` (x, y of the
    centre of cell [0, 0], m), ``mask`` (bool ny x nx, cell centre inside the polygon),
    ``rim`` (inside cells next to a wall, where material can pour out), ``centre`` (the
    polygon's centroid, m), ``x`` and ``y`` (cell-centre coordinates, m, 1-D).
    """

    vertices: np.ndarray
    wall_height: float
    resolution: float
    nx: int
    ny: int
    origin: tuple
    mask: np.ndarray
    rim: np.ndarray
    centre: tuple
    x: np.ndarray
    y: np.ndarray
    cells: "CellVectors" = field(repr=False)

    @classmethod
    def build(cls, vertices, wall_height: float, resolution: float) -> "Container":
        """Validate and grid a container; SceneError naming the bad field otherwise."""
        v = _validate_polygon(vertices)
        wall_height = finite_number("container.wall_height", wall_height, lo=0.0, lo_open=True)
        dx = finite_number("resolution", resolution, lo=0.0, lo_open=True)
        nx, ny = grid_size(v, dx)
        lo, hi = v.min(axis=0), v.max(axis=0)
        mid = (lo + hi) / 2.0
        x = mid[0] + (np.arange(nx) - (nx - 1) / 2.0) * dx
        y = mid[1] + (np.arange(ny) - (ny - 1) / 2.0) * dx
        mask = points_in_convex_polygon(v, x[None, :], y[:, None])
        if not mask.any():
            raise SceneError("resolution", f"{dx} m is too coarse: no cell centre lies inside "
                                           f"the container")
        padded = np.pad(mask, 1, constant_values=False)
        rim = mask & ~np.logical_and.reduce([padded[1 + dr:1 + dr + ny, 1 + dc:1 + dc + nx]
                                             for dr, dc in AXIS_OFFSETS])
        area2 = v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]
        cx = float(np.sum((v[:, 0] + np.roll(v[:, 0], -1)) * area2) / (3.0 * np.sum(area2)))
        cy = float(np.sum((v[:, 1] + np.roll(v[:, 1], -1)) * area2) / (3.0 * np.sum(area2)))
        for arr in (v, mask, rim, x, y):
            arr.setflags(write=False)
        return cls(vertices=v, wall_height=wall_height, resolution=dx, nx=nx, ny=ny,
                   origin=(float(x[0]), float(y[0])), mask=mask, rim=rim, centre=(cx, cy),
                   x=x, y=y, cells=CellVectors(mask, rim, x, y, centre=(cx, cy)))

    @property
    def shape(self) -> tuple:
        """(rows, columns) = (ny, nx) of every height array."""
        return (self.ny, self.nx)

    @functools.cached_property
    def cell_area(self) -> float:
        """Area of one cell, dx^2 (m^2); cached, a container is frozen."""
        return self.resolution * self.resolution

    @functools.cached_property
    def brim(self) -> np.ndarray:
        """The height (m) above which each inside cell pours over the wall: ``wall_height``
        at the rim, inf elsewhere (a read-only cell vector; cached, a container is frozen).
        The slide and the avalanche pour at it in every substep."""
        brim = np.full(self.cells.n, math.inf)
        brim[self.cells.rim] = self.wall_height
        brim.setflags(write=False)
        return brim

    @property
    def n_cells(self) -> int:
        """Grid vertices inside the container (the paper's Table I "vertices")."""
        return int(self.mask.sum())

    def volume(self, heights: np.ndarray) -> float:
        """Eq. 1: V = sum over the container of f(x, y) = h(x, y) * dx^2 (m^3)."""
        return cell_volume(np.ascontiguousarray(heights[self.mask], dtype=np.float64),
                           self.cell_area)

    def grid_xy(self) -> tuple:
        """Cell-centre coordinate arrays X, Y (ny x nx, m)."""
        return np.meshgrid(self.x, self.y)


def points_in_convex_polygon(vertices: np.ndarray, px, py) -> np.ndarray:
    """Boolean array: which points (broadcast px, py) lie inside a CCW convex polygon.

    Points on an edge count as inside (a tolerance of 1e-9 of the polygon's size).
    """
    v = np.asarray(vertices, dtype=float)
    scale = float(np.max(np.ptp(v, axis=0)))
    inside = np.ones(np.broadcast(px, py).shape, dtype=bool)
    for (x0, y0), (x1, y1) in zip(v, np.roll(v, -1, axis=0)):
        ex, ey = x1 - x0, y1 - y0
        inside &= ex * (py - y0) - ey * (px - x0) >= -1e-9 * scale * math.hypot(ex, ey)
    return inside


class CellVectors:
    """The inside cells as one vector, the layout the physics works in.

    ``rows``, ``cols`` (n): grid position of inside cell k (row-major order); ``x``, ``y``
    (n, m): its centre; ``neighbour[o]`` (n): index of the neighbour at offset o = (drow,
    dcol), **or k itself where that neighbour is outside** (a wall), so one gather gives a
    neighbour's value and a wall reads as the cell itself; ``stencil`` (8 x n): the eight
    of them stacked, axis offsets first (AXIS_OFFSETS + DIAGONAL_OFFSETS); ``distance``
    (8): their distances in cells; ``flow_stencil`` (16 x n) and ``flow_distance`` (16):
    the same for FLOW_OFFSETS, the knight moves added (the avalanche's); ``rim``
    (indices): cells next to a wall; ``xc``, ``yc`` (n, m): the centres relative to
    ``centre`` (the container's centre, m), what the tilted bottom is computed from
    (:func:`gib_ros.core.gravity.cell_bottom`); ``level_bottom`` (n, m): zeros, the bottom
    of the level container, which a stage reads where the frame has none (one read-only
    array, like a tilted bottom, so that each kernel has one compiled signature).
    """

    def __init__(self, mask, rim, x, y, centre):
        self.rows, self.cols = np.nonzero(mask)
        self.n = int(self.rows.size)
        index = np.full(mask.shape, -1, dtype=np.intp)
        index[self.rows, self.cols] = np.arange(self.n)
        ny, nx = mask.shape
        own = np.arange(self.n)
        self.neighbour = {}
        for dr, dc in FLOW_OFFSETS:
            r, c = self.rows + dr, self.cols + dc
            ok = (r >= 0) & (r < ny) & (c >= 0) & (c < nx)
            nb = np.where(ok, index[np.clip(r, 0, ny - 1), np.clip(c, 0, nx - 1)], -1)
            self.neighbour[(dr, dc)] = np.where(nb >= 0, nb, own)
        self.flow_stencil = np.stack([self.neighbour[o] for o in FLOW_OFFSETS])
        self.flow_distance = np.array([math.hypot(*o) for o in FLOW_OFFSETS])
        # FLOW_OFFSETS starts with the axes and diagonals: the 8-neighbour tables are its rows
        self.stencil = self.flow_stencil[:_NEAREST]
        self.distance = self.flow_distance[:_NEAREST]
        #: offset -> bool (n): is that neighbour inside (not a wall)?
        self.inside = {o: nb != own for o, nb in self.neighbour.items()}
        self.x = x[self.cols].astype(float)
        self.y = y[self.rows].astype(float)
        self.centre = (float(centre[0]), float(centre[1]))
        self.xc = self.x - self.centre[0]
        self.yc = self.y - self.centre[1]
        self.level_bottom = np.zeros(self.n)
        self.rim = np.nonzero(rim[self.rows, self.cols])[0]
        self.index = index
        for arr in (self.rows, self.cols, self.stencil, self.flow_stencil, self.x, self.y,
                    self.xc, self.yc, self.level_bottom, self.rim, self.index,
                    *self.neighbour.values(), *self.inside.values()):
            arr.setflags(write=False)

    def downhill_first(self, sx: int, sy: int) -> np.ndarray:
        """The cell indices (int64, read-only) ordered so that a cell comes after its
        neighbours at (0, sx) and (sy, 0): rows from the ``sy`` end, within a row columns
        from the ``sx`` end (sx, sy in {-1, +1}). Built once per direction."""
        orders = self.__dict__.setdefault("_downhill_first", {})
        key = (1 if sx >= 0 else -1, 1 if sy >= 0 else -1)
        if key not in orders:
            order = np.lexsort((-key[0] * self.cols, -key[1] * self.rows)).astype(np.int64)
            order.setflags(write=False)
            orders[key] = order
        return orders[key]

    def gather(self, grid: np.ndarray) -> np.ndarray:
        """Values of a (ny, nx) array at the inside cells (a copy)."""
        return grid[self.rows, self.cols]

    def scatter(self, values: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write a cell vector into a (ny, nx) array (outside cells untouched)."""
        out[self.rows, self.cols] = values
        return out
