"""The warm-up (gib_ros.core.warmup): it runs, covers the registry, and after it the frames of a
fresh simulator compile nothing (checked in a fresh process, so nothing else warmed it); on an
empty cache a helper process compiles part of the kernels beside it."""
import json
import subprocess
import sys

import pytest

from gib_ros.core import COLLAPSE_MODELS, warm_up
from gib_ros.core.warmup import kernel_signatures, scene_variants

# A fresh process: which kernels are ready before and after warm_up, and what a fresh
# simulator's frames add afterwards: new signatures (compiled or loaded from the cache) of
# the module-level kernels, and numba compile events anywhere.
CHILD = """
import json
from numba.core import event
import gib_ros.core as core
from gib_ros.core.collapse_models import COLLAPSE_MODELS
from gib_ros.core.warmup import kernel_signatures
before = kernel_signatures()
took = core.warm_up()
after = kernel_signatures()
level, tilt = (0.0, 0.0, -1.0), core.gravity_from_quaternion(*core.quaternion_from_tilt(0, 35))
with event.install_recorder("numba:compile") as rec:
    for model in COLLAPSE_MODELS:
        for avalanche in (True, False):
            sim = core.Simulator({"collapse_model": model, "avalanche": avalanche,
                                  "wall_height": 0.01})
            sim.step()                                   # the first step of a fresh simulator
            for _ in range(5):
                sim.step(gravity=level)
            for _ in range(60):
                sim.step(gravity=tilt)                   # slide, pour over the rim
            assert sim.spilled > 0.0
            sim.set_tool_pose(-0.05, 0.0)                # the spatula: its first push
            sim.step(gravity=level)
            sim.set_tool_pose(0.05, 0.0)
            assert sim.step(gravity=level).pushed_volume > 0.0
print(json.dumps({"before": before, "after": after, "later": kernel_signatures(),
                  "compiles": len(rec.buffer), "took": took}))
"""


def test_after_warm_up_the_frames_of_a_fresh_simulator_compile_nothing():
    done = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    r = json.loads(done.stdout.strip().splitlines()[-1])
    assert r["took"] > 0.0
    assert r["before"] and not any(r["before"].values())     # kernels found, none ready yet
    assert sum(r["after"].values()) > 0                       # the warm-up readied them
    assert r["later"] == r["after"]                           # no signature added since
    assert r["compiles"] == 0
    # each kernel is compiled for one signature: a second one (a read-only array where a
    # writable one came before, an int for a float) doubles the cold start
    assert max(r["after"].values()) == 1, {k: v for k, v in r["after"].items() if v > 1}


# A fresh process on an empty kernel cache: the warm-up with its helper process, and which
# kernels this process itself compiled (numba's compile event fires only for a real compile,
# not for a load from the cache).
CHILD_PARALLEL = """
import json
from numba.core import event
from gib_ros.core import warmup
pays = warmup.helper_pays()
with event.install_recorder("numba:compile") as rec:
    warmup.warm_up(parallel=True)
compiled = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in rec.buffer
                   if e.is_start})
print(json.dumps({"pays": pays, "compiled": compiled, "pays_after": warmup.helper_pays()}))
"""


def _run(child, cache_dir):
    import os
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    done = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True,
                          timeout=600, env=env)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_an_empty_cache_is_filled_on_two_processes_and_then_loads_with_no_helper(tmp_path):
    first = _run(CHILD_PARALLEL, tmp_path)
    assert first["pays"] and not first["pays_after"]      # empty, then every kernel cached
    # the helper compiled the avalanche and the slide; this process loaded them, and
    # compiled the TS search itself
    assert "_frame" not in first["compiled"] and "slide_substeps" not in first["compiled"]
    assert "find_and_judge" in first["compiled"]
    again = _run(CHILD_PARALLEL.replace("parallel=True", "parallel=None"), tmp_path)
    assert not again["pays"] and again["compiled"] == []   # all from the cache, no helper


def test_an_error_during_the_warm_up_stops_the_helper(monkeypatch):
    from gib_ros.core import warmup
    started = []
    start = warmup._start_helper
    monkeypatch.setattr(warmup, "_start_helper", lambda: started.append(start()) or started[-1])

    def broken(spec):
        raise RuntimeError("a broken scene")
    monkeypatch.setattr(warmup, "Simulator", broken)
    with pytest.raises(RuntimeError, match="a broken scene"):
        warm_up(force=True, parallel=True)
    assert started and started[0] is not None
    # killed and reaped at once (it takes a second just to import numba), not waited for
    assert started[0].poll() is not None and started[0].returncode < 0


def test_warm_up_runs_once_per_process_unless_forced():
    warm_up()
    assert warm_up() == 0.0
    assert warm_up(force=True) > 0.0


def test_the_variants_cover_every_registered_model_with_and_without_the_avalanche():
    variants = scene_variants()
    assert {(v["collapse_model"], v["avalanche"]) for v in variants} == {
        (m, a) for m in COLLAPSE_MODELS for a in (True, False)}
    assert variants[0]["collapse_model"] == next(iter(COLLAPSE_MODELS))   # the default first
    for model, cls in COLLAPSE_MODELS.items():                            # every choice value
        for opt in cls.OPTIONS:
            for value in opt.choices:
                assert any(v["collapse_model"] == model
                           and v["collapse_options"].get(opt.name, opt.default) == value
                           for v in variants)


def test_kernel_signatures_lists_the_core_kernels():
    warm_up()
    sigs = kernel_signatures()
    assert sigs and all(name.startswith("gib_ros.") for name in sigs)
    assert all(isinstance(n, int) and n >= 0 for n in sigs.values())
