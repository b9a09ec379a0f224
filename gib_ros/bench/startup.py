"""Start-up time (issue 9): a fresh Python process from ``import gib_ros.core`` to its first
frame done, as a node starts, with numba's kernel cache empty and filled.

Run: ``gib_bench --start [--json]`` (the ``start`` object), or
``python -m gib_ros.bench.startup``.

Each run is a child process (``sys.executable``) that times, with ``time.perf_counter``, from
just before ``import gib_ros.core`` to the end of the first :meth:`Simulator.step` of the
default scene (the 317-vertex skillet with its heap, level, 1/60 s), doing first what a node
does before its first pose: :func:`gib_ros.core.warm_up`, which readies every kernel of every
model and path (with an empty cache on two processes when two CPUs are there: see
:mod:`gib_ros.core.warmup`). Both runs point ``NUMBA_CACHE_DIR`` at one new empty temporary
folder, which :mod:`gib_ros.core.compiled` honours (numba then neither reads nor writes the
package's ``__pycache__``): the first run finds it empty and compiles every kernel (and fills
the folder), the second loads them from it.

Figures: ``cold_s`` / ``warm_s``: import to first frame, cache empty / filled;
``warm_up_cold_s`` / ``warm_up_warm_s``: the warm-up's share of them. Wall times on a shared
machine: cold_s >= warm_s is expected, not guaranteed.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile

#: What the child runs; prints one JSON line.
CHILD = """
import json, time
t0 = time.perf_counter()
import gib_ros.core as core
warm = core.warm_up()
sim = core.Simulator()
sim.step()
t1 = time.perf_counter()
print(json.dumps({"first_step_s": t1 - t0, "warm_up_s": warm}))
"""
TIMEOUT_S = 600.0


def _child(cache_dir: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    done = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True,
                          text=True, timeout=TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"the start-up child failed ({done.returncode}): {done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def start_times(log=None) -> dict:
    """{"cold_s", "warm_s", "warm_up_cold_s", "warm_up_warm_s"} (module docstring)."""
    cache = tempfile.mkdtemp(prefix="gib_bench_numba_")
    try:
        cold = _child(cache)
        warm = _child(cache)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    out = {"cold_s": cold["first_step_s"], "warm_s": warm["first_step_s"],
           "warm_up_cold_s": cold["warm_up_s"], "warm_up_warm_s": warm["warm_up_s"]}
    if log:
        log(f"start: import to first frame {out['cold_s']:.2f} s with an empty kernel cache, "
            f"{out['warm_s']:.2f} s with it filled; the warm-up in them "
            f"{out['warm_up_cold_s']:.2f} s / {out['warm_up_warm_s']:.2f} s")
    return out


if __name__ == "__main__":
    print(json.dumps(start_times(log=lambda s: print(s, file=sys.stderr)), indent=1))
