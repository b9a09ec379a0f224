"""Warm-up: have every compiled kernel a frame uses ready before the first real frame.

The core's kernels (:mod:`gib_ros.core.compiled`) are compiled by numba on their first call,
or loaded from numba's on-disk cache (``cache=True``): a few seconds in a fresh install,
tens to hundreds of milliseconds with the cache filled. Paid in the first frame, that stalls
a node's first pose. :func:`warm_up` pays it up front: it steps a tiny scene through the code
paths of a frame, so that whatever kernels those paths call (today's and any added later) are
compiled or loaded for the argument types the frames use. It does not list kernels; it
exercises paths:

* every collapse model of :data:`gib_ros.core.collapse_models.COLLAPSE_MODELS` (the default
  first), each with the avalanche stage on (the shipped default) and off (the paper's
  models on their own, §II.C, §III), and each option value of a choice option (e.g. the TS
  surface 'cone' / 'gaussian', the pace 'seconds' / 'frames');
* per scene: level frames while a steep pile collapses (§II.C / §III; a TS collapse in
  progress owns an area, so the avalanche runs with and without a blocked area), a tilt past
  the friction angle held so that the GIB slides (§II.B, manipulation TS) and pours over the
  low rim (spilled), a long frame (sub-frames), a step by orientation quaternion, new
  heights written (the wake of the active region), the tool pushing and lifted out, back
  to level, and a tip-over.

The scene is a 12 x 12 square pan (5 mm cells) with 1 cm walls; the whole warm-up steps it
a few hundred frames (tens of milliseconds once the kernels are in memory). A process does it
once: later calls return at once (``force=True`` runs it again).

Two cores when the cache is empty. numba compiles one kernel at a time in a process (a
global compiler lock), so a cold warm-up would keep one core busy for ten seconds or more
while the other idles. When some kernel of the core has nothing in numba's cache and the
process may use more than one CPU, :func:`warm_up` first starts a helper process
(``python -m gib_ros.core.warmup --helper``, same interpreter, same ``NUMBA_CACHE_DIR``) that
steps :data:`HELPER_VARIANT` (the avalanche stage, the slide, the pour and the tool, under the
§II.C model, which has no kernels of its own), while this process steps the default model's
level collapse on its own (the §III TS search, the largest kernels). Once the helper is done
(or after :data:`HELPER_TIMEOUT_S`; its failure only costs time), the full warm-up above runs
here and finds the helper's kernels in the cache. Nothing depends on the helper: whatever it
did not leave in the cache, this process compiles. With the cache filled no helper is
started.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from .collapse_models import COLLAPSE_MODELS
from .gravity import LEVEL_GRAVITY, TIPPED_OVER_DEG, gravity_from_quaternion, quaternion_from_tilt
from .simulator import Simulator
from .step import DEFAULT_DT, SUBFRAME_S

#: The warm-up pan: side (m), cells across, wall height (m) and the pile it starts with.
PAN_SIDE = 0.06
PAN_CELLS = 12
PAN_WALL = 0.01
PILE = {"preset": "pile", "volume": 4e-6, "angle_deg": 80.0}
#: Frames of each phase (level collapse, held tilt, level again).
LEVEL_FRAMES = 8
TILT_FRAMES = 40
#: How far past the friction angle the held tilt goes (deg).
TILT_PAST_FRICTION_DEG = 12.0

#: The scene variant the helper process steps (module docstring): model and avalanche.
HELPER_VARIANT = {"collapse_model": "local", "avalanche": True}
#: Longest this process waits for the helper (s); then it is stopped.
HELPER_TIMEOUT_S = 300.0

_done = None            # seconds of the warm-up this process ran, once it has


def scene_variants() -> list:
    """The scene dicts the warm-up steps (module docstring): every registered collapse model
    (the default first), avalanche on and off, each non-default value of a choice option."""
    half = PAN_SIDE / 2.0
    pan = {"container": {"shape": "polygon",
                         "vertices": [[-half, -half], [half, -half], [half, half],
                                      [-half, half]]},
           "resolution": PAN_SIDE / PAN_CELLS, "wall_height": PAN_WALL, "initial": PILE}
    out = []
    for name, model in COLLAPSE_MODELS.items():
        options = [{}] + [{o.name: c} for o in model.OPTIONS for c in o.choices
                          if c != o.default]
        for opts in options:
            for avalanche in (True, False):
                out.append({**pan, "collapse_model": name, "collapse_options": opts,
                            "avalanche": avalanche})
    return out


def _tilt(deg: float) -> np.ndarray:
    """Unit gravity for a tilt of ``deg`` about the y axis (downhill +x)."""
    return gravity_from_quaternion(*quaternion_from_tilt(0.0, deg))


def exercise(sim: Simulator) -> None:
    """Step ``sim`` through the paths of a frame (module docstring); changes its state."""
    level = LEVEL_GRAVITY
    tilt = min(sim.material.friction_angle_deg + TILT_PAST_FRICTION_DEG, TIPPED_OVER_DEG - 1.0)
    for _ in range(LEVEL_FRAMES):
        sim.step(gravity=level)                          # collapse (in progress), avalanche
    for k in range(TILT_FRAMES):                         # ramp and hold: slide, pour
        sim.step(gravity=_tilt(tilt * min(1.0, (k + 1) / 4.0)))
    sim.step(dt=3.0 * SUBFRAME_S)                        # a long frame: sub-frames
    sim.step(orientation=quaternion_from_tilt(0.5 * tilt, 0.5 * tilt))
    sim.set_heights(sim.scene.initial)                   # heights written: wake
    for x in (-0.5 * PAN_SIDE, 0.0, 0.25 * PAN_SIDE):    # the tool pushes (§I, §IV)
        sim.set_tool_pose(x, 0.0)
        sim.step(gravity=level)
    sim.lift_tool()
    for _ in range(LEVEL_FRAMES):
        sim.step(gravity=level, dt=DEFAULT_DT)
    sim.reset()
    sim.step(gravity=_tilt(TIPPED_OVER_DEG + 1.0))       # tipped over: all pours out


def warm_up(force: bool = False, parallel: bool | None = None) -> float:
    """Compile (or load from numba's cache) every kernel a frame uses by stepping the tiny
    scenes of :func:`scene_variants` through :func:`exercise`; returns the wall time it took
    (s). Once per process: a later call returns 0.0 at once unless ``force``. ``parallel``:
    start the helper process of the module docstring (None: when some kernel is not cached
    and more than one CPU is there, :func:`helper_pays`)."""
    global _done
    if _done is not None and not force:
        return 0.0
    t0 = time.perf_counter()
    variants = scene_variants()
    helper = _start_helper() if (helper_pays() if parallel is None else parallel) else None
    if helper is not None:
        try:
            level = Simulator({**variants[0], "avalanche": False})   # the TS search alone
            for _ in range(LEVEL_FRAMES):
                level.step(gravity=LEVEL_GRAVITY)
            _join(helper)
        except BaseException:          # Ctrl-C, an error: no helper outlives this
            helper.kill()
            helper.wait()
            raise
    for spec in variants:
        exercise(Simulator(spec))
    _done = time.perf_counter() - t0
    return _done


def helper_pays() -> bool:
    """True when a helper process would shorten :func:`warm_up`: this process may run on
    more than one CPU and some kernel of the core has no entry in numba's cache for its
    current source (read from numba's cache index; any doubt counts as cached). A kernel
    inlined into its callers (``inline="always"``) has no entry of its own to look for."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    if cpus < 2:
        return False
    try:
        return any(not k._cache._cache_file._load_index()
                   for k in _kernels("gib_ros.core.").values()
                   if k.targetoptions.get("inline") != "always")
    except Exception:  # noqa: BLE001 - numba's cache internals moved: do not guess
        return False


def _start_helper():
    """The helper process (module docstring), or None if it cannot start."""
    package_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    path = os.environ.get("PYTHONPATH")
    env = dict(os.environ, PYTHONPATH=package_root + (os.pathsep + path if path else ""))
    try:
        return subprocess.Popen([sys.executable, "-m", __name__, "--helper"], env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    except OSError:
        return None


def _join(helper) -> None:
    """Wait for the helper at most HELPER_TIMEOUT_S, then stop it."""
    try:
        helper.wait(timeout=HELPER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        helper.kill()
        helper.wait()


def _helper_main() -> int:
    """What the helper process runs: :func:`exercise` on :data:`HELPER_VARIANT`."""
    exercise(Simulator({**scene_variants()[0], **HELPER_VARIANT}))
    return 0


def kernel_signatures(prefix: str = "gib_ros.") -> dict:
    """``{"module.function": number of compiled signatures}`` of every numba kernel found at
    module level in the loaded modules under ``prefix`` (a diagnostic: which kernels a
    process has ready, e.g. to check that a frame after :func:`warm_up` compiles nothing)."""
    return {name: len(k.signatures) for name, k in _kernels(prefix).items()}


def _kernels(prefix: str) -> dict:
    """``{"module.function": dispatcher}`` of the numba kernels defined at module level in
    the loaded modules under ``prefix`` (importing gib_ros.core loads all of the core's)."""
    from numba.core.dispatcher import Dispatcher
    out = {}
    for mod_name, mod in list(sys.modules.items()):
        if not mod_name.startswith(prefix) or mod is None:
            continue
        for attr, obj in list(vars(mod).items()):
            if isinstance(obj, Dispatcher) and obj.py_func.__module__ == mod_name:
                out[f"{mod_name}.{attr}"] = obj
    return out


__all__ = ["HELPER_VARIANT", "exercise", "helper_pays", "kernel_signatures", "scene_variants",
           "warm_up"]


if __name__ == "__main__":
    if sys.argv[1:] != ["--helper"]:
        sys.exit("usage: python -m gib_ros.core.warmup --helper (started by warm_up)")
    sys.exit(_helper_main())
