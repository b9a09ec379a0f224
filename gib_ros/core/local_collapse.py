"""§II.C The conventional collapse: local, sequential, in place (the paper's baseline).

For every observed cell o, s1 and s2 are its two axis neighbours on the side of the
container centre (Fig. 3): the x neighbour towards the centre and the y neighbour towards
the centre. With d_s = phi(s) - phi(o) and the threshold t:

a) d_s1 > t and d_s2 > t: o, s1 and s2 are set to their mean;
b) d_s1 > t only: o and s1 to their mean;  c) d_s2 > t only: o and s2 to their mean;
d) otherwise nothing.

Readings (paper notes): the paper's ``h_{s2} > t`` means ``d_{s2} > t``; "set to the
average" sets *every* cell taking part to the mean, which conserves volume (the formula
printed for o alone would create material); t = dx tan(theta) ties the resting slope to
the grid; a frame runs ``passes`` full passes in row-major scan order, updating in place,
so the result depends on the scan order. Material only moves away from the centre, which is
the model's own limitation (kept: this is the baseline).

We apply it to the potential phi = h + b so that it works in a tilted container too
(on a level container b = 0 and this is exactly the paper's rule). A cell can only give
the material it holds: a neighbour s gives min(h_s, phi_s - mean) to o.

The loop is plain Python over Python lists (the rule is sequential by definition); a pass
that changes nothing ends the frame early.
"""
from __future__ import annotations

import numpy as np

from .collapse import CollapseOutput, NoState, Option
from .events import CollapseEvent


class LocalCollapse:
    """The §II.C rule bound to one container (its scan order and neighbour table).

    Works on cell vectors (the container's inside cells, row-major: the scan order)."""

    name = "local"
    OPTIONS = (
        Option("passes", 4, "Sequential passes per frame (§II.C); a pass that changes nothing "
               "ends the frame early.", lo=1, hi=100_000, integer=True),
    )
    progress_option = "passes"

    def __init__(self, container, material=None, options=None):
        self.passes = int(dict(options or {}).get("passes", 4))
        self.container = container
        cells = container.cells
        cx, cy = container.centre
        own = np.arange(cells.n)

        def towards_centre(coord, centre):
            return np.where(np.abs(coord - centre) < 1e-12, 0, np.where(coord > centre, 1, -1))

        sx = towards_centre(cells.x, cx)
        sy = towards_centre(cells.y, cy)
        s1 = np.where(sx > 0, cells.neighbour[(0, -1)],
                      np.where(sx < 0, cells.neighbour[(0, 1)], own))
        s2 = np.where(sy > 0, cells.neighbour[(-1, 0)],
                      np.where(sy < 0, cells.neighbour[(1, 0)], own))
        # a neighbour that is the cell itself is a wall (or the centre line): no neighbour
        s1 = np.where(s1 == own, -1, s1)
        s2 = np.where(s2 == own, -1, s2)
        self._table = list(zip(own.tolist(), s1.tolist(), s2.tolist()))

    @staticmethod
    def new_state() -> NoState:
        """The rule keeps nothing between frames."""
        return NoState()

    def step(self, h: np.ndarray, frame, state=None) -> CollapseOutput:
        """One frame on the cell vector ``h`` (m) in place: ``passes`` sequential passes;
        the cells it changed are reported as one event."""
        moved, changed = self.relax(h, frame.b, frame.tan_repose, self.passes,
                                    getattr(frame, "blocked", None))
        if moved == 0.0:
            return CollapseOutput()
        moved *= frame.cell_area
        return CollapseOutput(moved=moved, events=[self._event(h, changed, moved)])

    def _event(self, h, changed, volume) -> CollapseEvent:
        """The cells one frame changed, as one event (centre, highest cell, extent)."""
        cells = self.container.cells
        xs, ys = cells.x[changed], cells.y[changed]
        x, y = float(xs.mean()), float(ys.mean())
        return CollapseEvent(x=x, y=y, apex_height=float(h[changed].max()),
                             radius=float(np.hypot(xs - x, ys - y).max()), ratio=None,
                             volume=volume, steps=self.passes, model=self.name)

    def relax(self, h: np.ndarray, b: np.ndarray | None, tan_repose: float, passes: int,
              blocked=None):
        """Run ``passes`` sequential passes on the cell vector ``h`` in place; ``blocked``:
        bool cell vector of cells that take no part (the tool's), or None.

        Returns (moved height m summed over cells, bool cell vector of the changed cells or
        None)."""
        t = self.container.resolution * tan_repose
        flat_h = h.tolist()
        flat_b = b.tolist() if b is not None else [0.0] * len(flat_h)
        before = h.copy()
        moved = 0.0
        table = self._table
        if blocked is not None and blocked.any():   # a blocked cell is no neighbour, no cell
            table = [(o, -1 if a >= 0 and blocked[a] else a, -1 if c >= 0 and blocked[c] else c)
                     for o, a, c in table if not blocked[o]]
        for _ in range(passes):
            pass_moved = 0.0
            for o, a, c in table:
                ho = flat_h[o]
                po = ho + flat_b[o]
                d1 = flat_h[a] + flat_b[a] - po if a >= 0 else -1.0
                d2 = flat_h[c] + flat_b[c] - po if c >= 0 else -1.0
                if d1 > t:
                    if d2 > t:
                        # all three to their mean (s1 or s2 may lie below it and receive);
                        # a giver gives at most what it holds, receivers share what is given
                        mean = po + (d1 + d2) / 3.0
                        want = (mean - po, mean - po - d1, mean - po - d2)      # o, s1, s2
                        held = (ho, flat_h[a], flat_h[c])
                        gives = [min(-w, hh) if w < 0.0 else 0.0 for w, hh in zip(want, held)]
                        gains = [w if w > 0.0 else 0.0 for w in want]
                        given, gained = sum(gives), sum(gains)
                        if given <= 0.0 or gained <= 0.0:
                            continue
                        scale = given / gained
                        flat_h[a] += gains[1] * scale - gives[1]
                        flat_h[c] += gains[2] * scale - gives[2]
                        flat_h[o] = ho + gains[0] * scale - gives[0]
                        pass_moved += given
                        continue
                    give = min(flat_h[a], d1 / 2.0)
                    flat_h[a] -= give
                elif d2 > t:
                    give = min(flat_h[c], d2 / 2.0)
                    flat_h[c] -= give
                else:
                    continue
                flat_h[o] = ho + give
                pass_moved += give
            moved += pass_moved
            if pass_moved == 0.0:
                break
        if moved == 0.0:
            return 0.0, None
        h[...] = flat_h
        np.maximum(h, 0.0, out=h)
        return moved, h != before
