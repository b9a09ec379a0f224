"""Seconds per frame of the avalanche stage (issue 8) while a column collapses, and settled.

A measurement, not a test: ``python -m gib_ros.bench.avalanche_speed [--grids 64 128 256]``.
The scene: a round pan of radius 0.13 m, a column of radius and height 3 cm (aspect 1) at its
centre, angle of repose 40 deg, level, frames of 1/60 s. It prints, per grid, the mean and
the largest wall-clock time of a frame over the first 0.5 s of the collapse (with the number
of substeps and awake cells), and the mean time of a frame once every cell sleeps. The
compile (or the cache load) is paid in a warm-up run first.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ..core.avalanche import Avalanche
from ..core.container import Container, regular_polygon
from ..eval.equilibria import column

RADIUS = 0.13            # m, the pan
HEIGHT = 0.03            # m, the column (its radius too)
ANGLE = 40.0             # deg
DT = 1.0 / 60.0          # s


def measure(n: int, collapse_s: float = 0.5, settled_frames: int = 200) -> dict:
    cont = Container.build(regular_polygon(RADIUS, 64), 0.05, 2.0 * RADIUS / n)
    cells = cont.cells
    h = cells.gather(column(cont, HEIGHT, HEIGHT))
    av = Avalanche(cont, math.tan(math.radians(ANGLE)))
    times, subs, awake = [], [], []
    t = 0.0
    while t < collapse_s:
        awake.append(av.n_awake)
        t0 = time.perf_counter()
        av.step(h, DT)
        times.append(time.perf_counter() - t0)
        subs.append(av.substeps)
        t += DT
    frames_to_sleep = 0
    while not av.settled and frames_to_sleep < 100_000:
        av.step(h, DT)
        frames_to_sleep += 1
    t0 = time.perf_counter()
    for _ in range(settled_frames):
        av.step(h, DT)
    settled = (time.perf_counter() - t0) / settled_frames
    return {"n": n, "cells": cells.n, "mean_s": float(np.mean(times)),
            "max_s": float(np.max(times)), "substeps": float(np.mean(subs)),
            "awake": float(np.mean(awake)), "settled_s": settled,
            "asleep_after_s": collapse_s + frames_to_sleep * DT}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[64, 128, 256])
    args = parser.parse_args(argv)
    measure(16)                                       # compile / load the cache
    print("grid   cells   collapse mean  max (s/frame)  substeps  awake   settled (s/frame)"
          "  asleep after (s)")
    for n in args.grids:
        r = measure(n)
        print(f"{r['n']:4d}^2 {r['cells']:6d}   {r['mean_s']:.2e}  {r['max_s']:.2e}      "
              f"{r['substeps']:5.1f}  {r['awake']:7.0f}   {r['settled_s']:.2e}"
              f"           {r['asleep_after_s']:.2f}")


if __name__ == "__main__":
    main()
