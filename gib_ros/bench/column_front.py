"""How long a granular column takes to spread: the avalanche's calibration run.

Run: ``python -m gib_ros.bench.column_front [GRID ...]`` (default 64 128 256).

A column of height H = radius R = 3 cm (aspect 1) stands on a level round pan (a 64-gon of
radius 0.13 m, theta 40 deg) and collapses under the avalanche stage alone, in frames of
1/240 s, until every cell sleeps. Times are in sqrt(H / g), the column's free-fall scale:

* ``front``: when the front (the farthest cell with h > H / 100 from the centre) first comes
  within a cell of its final foot; a granular column's front stops at about 3 sqrt(H / g)
  (Lube, Huppert, Sparks & Hallworth 2004; Lajeunesse, Mangeney-Castelnau & Vilotte 2004),
  what :data:`gib_ros.core.avalanche.FLOW_SPEED_COEFFICIENT` is calibrated on;
* ``within_1pct``: when the whole field first comes within 1 % (L1 / volume) of its settled
  shape;
* ``sleep``: when the last cell falls asleep (the last per mille creeps).
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from ..core.avalanche import Avalanche
from ..core.container import Container, regular_polygon
from ..core.gravity import STANDARD_GRAVITY
from ..eval import equilibria as eq

HEIGHT = 0.03            # m, the column's height and radius
PAN_RADIUS = 0.13        # m
ANGLE_DEG = 40.0
DT = 1.0 / 240.0         # s
GRIDS = (64, 128, 256)


def column_front(cells_across: int, speed_coefficient: float | None = None) -> dict:
    """The calibration run on a grid of ``cells_across`` cells over the pan's diameter;
    {"cells_across", "front", "within_1pct", "sleep"} (times in sqrt(H / g))."""
    cont = Container.build(regular_polygon(PAN_RADIUS, 64), 0.05, 2.0 * PAN_RADIUS / cells_across)
    cells = cont.cells
    h = cells.gather(eq.column(cont, HEIGHT, HEIGHT))
    extra = {} if speed_coefficient is None else {"speed_coefficient": speed_coefficient}
    av = Avalanche(cont, math.tan(math.radians(ANGLE_DEG)), **extra)
    r = np.hypot(cells.xc, cells.yc)
    history, t = [], 0.0
    while not av.settled and t < 10.0:
        av.step(h, DT)
        t += av.elapsed
        history.append((t, h.copy()))
    foot = r[h > HEIGHT / 100].max()
    front = next(tt for tt, x in history if r[x > HEIGHT / 100].max() >= foot - cont.resolution)
    close = next(tt for tt, x in history if np.abs(x - h).sum() <= 0.01 * h.sum())
    unit = math.sqrt(HEIGHT / STANDARD_GRAVITY)
    return {"cells_across": cells_across, "front": front / unit, "within_1pct": close / unit,
            "sleep": t / unit}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_ros.bench.column_front",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("grids", nargs="*", type=int, default=list(GRIDS),
                        help="cells across the pan (default 64 128 256)")
    args = parser.parse_args(argv)
    for n in args.grids:
        row = column_front(n)
        print(f"{n}^2: front {row['front']:.2f}, within 1 % {row['within_1pct']:.2f}, "
              f"asleep {row['sleep']:.2f} sqrt(H / g)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
