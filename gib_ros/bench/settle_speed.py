"""Time to settle (issue 9): the default model against the reference solver on large grids.

Run: ``gib_bench --settle [--quick] [--json]`` (rows under ``settle``), or
``python -m gib_ros.bench.settle_speed [--quick]`` (one line per row).

Scenes (the equilibrium runs of :mod:`gib_ros.bench.physics`: a 0.3 m square pan with 0.2 m
walls, fried rice, level): ``spike`` (3e-4 m^3 on the centre cell(s), settles into the cone),
``column`` (a cylinder of radius and height 0.04 m, aspect 1: the frustum) and ``cliff`` (a
0.03 m layer on the -x half: the ramp through mid-height), on 64 x 64, 128 x 128 and
256 x 256 cells (``--quick``: 64 x 64 only). Each is settled by

* ``default``: a :class:`gib_ros.core.Simulator` with the default scene settings (the TS
  collapse, §III, with the avalanche stage), frames of 1/60 s stepped until
  ``Simulator.settled`` (a frame that changed nothing, nothing in progress; at most 20
  simulated seconds). ``frames``: frames stepped; ``seconds``: their wall time (the kernels
  are compiled or loaded before, :func:`gib_ros.core.warm_up`).
* ``reference``: :func:`gib_ros.eval.reference.settle` (the slope-flow relaxation, 16
  neighbours, tol 1e-7 of the volume per iteration; compiled, its kernels loaded before)
  from the same initial heights. ``frames``: its iterations; ``seconds``: the wall time of
  the call.

A settle that takes under REPEAT_BELOW_S of wall time is run REPEATS times, by either model,
and ``seconds`` is the fastest run's (``runs``: how many ran; each run starts from the same
heights and ends in the same field): a 7 ms settle is as short as a burst of the host's
other work.

Both are measured against the analytic least-motion equilibrium
(:mod:`gib_ros.eval.equilibria`) by :func:`gib_ros.bench.physics.equilibrium_measures`:
``l1`` (L1 / volume), ``steepest_deg`` (16 neighbours, level; the angle of repose is 40 deg),
``symmetry``. The issue's target: the default settles every scene with its steepest face
within 1 deg of repose in a tenth of the reference's seconds or less.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ..core import Scene, Simulator, warm_up
from ..eval.reference import settle
from .physics import equilibrium_case, equilibrium_measures, equilibrium_pan, settle_level

#: Row scene -> the equilibrium scene of :func:`gib_ros.bench.physics.equilibrium_case`.
SCENES = {"spike": "spike", "column": "cylinder1", "cliff": "cliff"}
GRIDS = (64, 128, 256)
QUICK_GRIDS = (64,)
DT = 1.0 / 60.0             # s, the default model's frames
MAX_SETTLE_S = 20.0         # simulated seconds the default model gets
MODELS = ("default", "reference")
#: A run shorter than REPEAT_BELOW_S (s) is repeated, REPEATS runs in all, and its seconds
#: are the fastest run's (both models alike): on this shared host one 7 ms settle of the
#: default on 64^2 took from 7 to 13 ms from run to run, as long as a burst of other work.
REPEAT_BELOW_S = 1.0
REPEATS = 5


def _settle_once(model: str, pan: dict, init, c, angle: float) -> tuple:
    """(wall seconds, settled heights, frames or iterations, settled) of one settle of
    ``init`` in ``pan`` (container ``c``) by ``model``, "default" or "reference"."""
    sim = Simulator({**pan, "initial": init})
    if model == "default":
        t0 = time.perf_counter()
        t = settle_level(sim, DT, MAX_SETTLE_S)
        seconds = time.perf_counter() - t0
        return seconds, sim.heights, int(round(t / DT)), bool(sim.settled)
    h0 = np.array(sim.heights)
    t0 = time.perf_counter()
    h, iterations, settled = settle(h0, c.mask, c.resolution, angle, wall_height=c.wall_height)
    return time.perf_counter() - t0, h, iterations, settled


def settle_rows(grids=GRIDS, models=MODELS, log=None) -> list:
    """One row per grid, scene and model (module docstring): {"scene", "cells", "model",
    "frames", "seconds", "runs", "steepest_deg", "l1", "symmetry", "settled"}."""
    warm_up()
    angle = Scene.from_dict({}).material.angle_of_repose_deg
    tiny = np.ones((4, 4))                  # compile (or load) the reference's kernels too
    settle(tiny, tiny > 0.0, 0.01, angle, wall_height=1.0)
    rows = []
    for n in grids:
        pan = equilibrium_pan(n)
        c = Scene.from_dict({**pan, "initial": {"preset": "none"}}).container
        for scene, eq_name in SCENES.items():
            init, ref = equilibrium_case(eq_name, c, angle)
            for model in models:
                runs = []                   # (seconds, heights, frames, settled) of each run
                while not runs or (len(runs) < REPEATS and runs[0][0] < REPEAT_BELOW_S):
                    runs.append(_settle_once(model, pan, init, c, angle))
                seconds = min(r[0] for r in runs)
                _, h, frames, settled = runs[-1]
                rows.append({"scene": scene, "cells": c.n_cells, "model": model,
                             "frames": int(frames), "seconds": seconds, "settled": bool(settled),
                             "runs": len(runs), **equilibrium_measures(h, ref, c)})
                if log:
                    r = rows[-1]
                    log(f"settle {scene:6s} {n:3d}^2 {model:9s}: {r['frames']:6d} "
                        f"{'frames' if model == 'default' else 'iterations'} "
                        f"{r['seconds']:8.3f} s, steepest {r['steepest_deg']:.2f} deg, "
                        f"L1 {r['l1']:.4f}{'' if r['settled'] else ', NOT settled'}")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_ros.bench.settle_speed",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="64 x 64 cells only")
    args = parser.parse_args(argv)
    settle_rows(QUICK_GRIDS if args.quick else GRIDS, log=print)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
