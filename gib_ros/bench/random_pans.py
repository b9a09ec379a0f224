"""The physics check on random scenes: pans, tilts, grids and dt nobody chose.

Run: ``python -m gib_ros.bench.random_pans [--runs N] [--seed S] [--json]``.

Each run draws a convex pan (a regular polygon of 3 to 8 corners, 8 to 14 cm to a corner,
squashed to 0.5 to 1 of its width along one axis and turned to any angle), a wall of 1 to
5 cm, an initial pile (flank 45 to 89 deg), column, spike or flat layer of 1e-4 to 6e-4
m^3, a tilt of 0 deg or 5 to 85 deg towards any azimuth, a cell size of 3 to 12 mm and a
frame of 1/240 to 1/5 s, and labels it with :func:`gib_ros.eval.stability.classify` (the
same rules and tolerances as :mod:`gib_ros.bench.physics`, at most ``--max-time`` simulated
seconds). The same seed gives the same runs. Exit code 1 when any run is not stable.

What it found: before c73f59f a pile held by a wall across the fall line crept along the
wall and never settled (2 of 150 runs); with walls under about 1.5 cm and tilts near or
past the angle of repose the last of a drain over the rim can take more than 20 s (the
avalanche's last creep, README "Known limits").
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from ..core import Simulator
from ..eval.stability import classify
from .physics import report

SIDES = (3, 8)                      # corners of the pan, inclusive
RADIUS_M = (0.08, 0.14)
WALL_M = (0.01, 0.05)
VOLUME_M3 = (1e-4, 6e-4)
TILT_DEG = (5.0, 85.0)
CELL_M = (0.003, 0.004, 0.006, 0.008, 0.012)
DT_S = (1 / 240, 1 / 60, 1 / 30, 0.1, 0.2)
MAX_TIME_S = 30.0


def random_run(rng) -> dict:
    """One run's scene dict and tilt: {"scene", "tilt_deg", "azimuth_deg", "dt"}."""
    corners = int(rng.integers(SIDES[0], SIDES[1] + 1))
    radius = float(rng.uniform(*RADIUS_M))
    squash = float(rng.uniform(0.5, 1.0))
    turn, spin = float(rng.uniform(0.0, math.pi)), float(rng.uniform(0.0, math.pi))
    c, s = math.cos(spin), math.sin(spin)
    vertices = []
    for k in range(corners):
        a = turn + 2.0 * math.pi * k / corners
        x, y = radius * math.cos(a), squash * radius * math.sin(a)
        vertices.append([c * x - s * y, s * x + c * y])
    volume = float(rng.uniform(*VOLUME_M3))
    initial = [{"preset": "pile", "volume": volume, "angle_deg": float(rng.uniform(45.0, 89.0))},
               {"preset": "column", "volume": volume},
               {"preset": "spike", "volume": volume},
               {"preset": "flat", "volume": volume}][int(rng.integers(4))]
    tilt = 0.0 if rng.random() < 0.2 else float(rng.uniform(*TILT_DEG))
    return {"scene": {"container": {"shape": "polygon", "vertices": vertices},
                      "wall_height": float(rng.uniform(*WALL_M)),
                      "resolution": float(rng.choice(CELL_M)), "initial": initial},
            "tilt_deg": tilt, "azimuth_deg": float(rng.uniform(0.0, 360.0)),
            "dt": float(rng.choice(DT_S))}


def run_random(runs: int = 100, seed: int = 0, max_time_s: float = MAX_TIME_S,
               log=None) -> list:
    """``runs`` random runs from ``seed``: the classify row of each, plus "run" (its
    number), "corners", "spilled_fraction" and the drawn "scene", "tilt_deg",
    "azimuth_deg" and "dt"."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(runs):
        spec = random_run(rng)
        sim = Simulator(spec["scene"])
        row = classify(sim, dt=spec["dt"], tilt_deg=spec["tilt_deg"],
                       azimuth_deg=spec["azimuth_deg"], max_time_s=max_time_s)
        row.update(spec, run=k, corners=len(spec["scene"]["container"]["vertices"]),
                   spilled_fraction=sim.spilled / sim.initial_volume)
        rows.append(row)
        if log:
            log(f"{k:4d} {row['corners']} corners, tilt {row['tilt_deg']:4.1f} to "
                f"{row['azimuth_deg']:5.1f}, dt {row['dt']:.4f}: {row['label']:11s} held "
                f"{row['held_slope_deg'] or 0:5.1f} level {row['max_slope16_deg']:5.1f} deg, "
                f"spilled {row['spilled_fraction']:.2f}")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_ros.bench.random_pans",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-time", type=float, default=MAX_TIME_S,
                        help="simulated seconds a run may take (default 30)")
    parser.add_argument("--json", action="store_true", help="rows and summary as JSON on stdout")
    args = parser.parse_args(argv)
    log = (lambda s: print(s, file=sys.stderr, flush=True))
    return report(run_random(args.runs, args.seed, args.max_time, log=log), args.json)


if __name__ == "__main__":
    sys.exit(main())
