"""Frame rate on a large grid while a whole pile collapses and slides (issue 9).

Run: ``gib_bench --large [--quick] [--json]`` (the ``large`` object), or
``python -m gib_ros.bench.large_pan [--quick]``.

The scene: a 0.3 m square pan gridded 256 x 256 (65,536 cells, all inside) with 5 cm walls,
fried rice, the default model (TS collapse, §III, with the avalanche stage), a 2e-3 m^3 heap
(the ``pile`` preset: a cone with flanks 20 deg above the angle of repose, its foot about
0.1 m from the centre, so it covers about a third of the pan). From the first frame the pan
tilts about y, ramping over RAMP_S to the friction angle + TILT_PAST_FRICTION_DEG (30 deg for
fried rice), and holds it: the heap collapses while it slides downhill (§II.B) and pours over
the rim. Frames of 1/60 s for RAMP_S + HOLD_S (3 s; ``--quick``: 0.5 s) after the kernels
are compiled or loaded (:func:`gib_ros.core.warm_up`).

Figures: ``frames_per_s`` (frames / their wall time); ``active_fraction``: the mean, over the
frames, of the fraction of the pan's cells the avalanche stage's active region holds awake at
the end of a frame (``state.avalanche.n_awake / cells``: what the next frame starts to visit;
a change of gravity wakes every cell for that frame's first substep, which this does not
count); ``moving_fraction``: the share of frames in which something moved
(``StepResult.moved``); ``spilled_fraction``: the share of the heap poured out by the end.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ..core import Simulator, gravity_from_quaternion, quaternion_from_tilt, warm_up
from ..eval import scenes

CELLS = 256
SIDE = 0.3                     # m
WALL_HEIGHT = 0.05             # m
HEAP = {"preset": "pile", "volume": 2e-3}
TILT_PAST_FRICTION_DEG = 12.0  # deg
RAMP_S = 0.5
HOLD_S = 2.5
QUICK_S = 0.5                  # s simulated in all with --quick
DT = 1.0 / 60.0


def large_pan(quick: bool = False, cells: int | None = None, log=None) -> dict:
    """{"cells", "model", "frames", "seconds", "frames_per_s", "active_fraction",
    "moving_fraction", "spilled_fraction", "tilt_deg"} of the run in the module docstring
    (``cells`` across, default CELLS)."""
    cells = CELLS if cells is None else cells
    warm_up()
    sim = Simulator({**scenes.square_pan(SIDE, cells, wall_height=WALL_HEIGHT), "initial": HEAP})
    n_cells = sim.container.n_cells
    tilt = sim.material.friction_angle_deg + TILT_PAST_FRICTION_DEG
    n_ramp = int(round(RAMP_S / DT))
    frames = int(round((QUICK_S if quick else RAMP_S + HOLD_S) / DT))
    gravities = [gravity_from_quaternion(*quaternion_from_tilt(
        0.0, tilt * min(1.0, (k + 1) / n_ramp))) for k in range(frames)]
    awake, moving = [], 0
    seconds = 0.0
    for g in gravities:
        t0 = time.perf_counter()
        res = sim.step(gravity=g, dt=DT)
        seconds += time.perf_counter() - t0
        moving += bool(res.moved)
        av = sim.state.avalanche
        awake.append(0 if av is None else av.n_awake)
    out = {"cells": n_cells, "model": "default", "frames": frames, "seconds": seconds,
           "frames_per_s": frames / seconds,
           "active_fraction": float(np.mean(awake)) / n_cells,
           "moving_fraction": moving / frames,
           "spilled_fraction": sim.spilled / sim.initial_volume, "tilt_deg": tilt}
    if log:
        log(f"large pan {n_cells} cells, heap sliding at {tilt:.0f} deg: "
            f"{out['frames_per_s']:.1f} frames/s over {frames} frames, "
            f"{100 * out['active_fraction']:.0f}% of cells awake on average, "
            f"something moved in {100 * out['moving_fraction']:.0f}% of frames, "
            f"{100 * out['spilled_fraction']:.0f}% spilled")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_ros.bench.large_pan",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_S} s instead of "
                                                             f"{RAMP_S + HOLD_S} s")
    args = parser.parse_args(argv)
    large_pan(args.quick, log=print)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
