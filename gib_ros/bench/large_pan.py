"""Frame rate on a large grid while a whole pile collapses and slides (issue 9).

Run: ``gib_bench --large [--quick] [--json]`` (the ``large`` object), or
``python -m gib_ros.bench.large_pan [--quick] [--cells N] [--hold S] [--shape] [--chart PNG]``;
``--chart`` also draws every frame of the run (its wall time, whether a TS collapse owned
cells, the avalanche's awake cells and substeps): ``docs/large_pan_frames.png``, the
README's picture. ``--cells`` and ``--hold`` change the grid and how long the tilt is held
(long enough, until the GIB comes to rest: ``rest_s``); ``--shape`` runs the scene a second
time (the core is deterministic) to find ``shape_s``, when the field came within
SHAPE_TOLERANCE of its final one and stayed there (the README's Known limits compare grids
by both).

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
what a frame's change of gravity or the slide wakes before its first substep is not
counted); ``moving_fraction``: the share of frames in which something moved
(``StepResult.moved``); ``spilled_fraction``: the share of the heap poured out by the end;
``p99_frame_ms`` and ``max_frame_ms``: the 99th percentile and the largest of the frames'
wall times; ``rest_s``: when the GIB came to rest under the held tilt (s simulated; None:
not within the run); ``shape_s`` (with ``shape``, else None): the simulated time from which
every frame's field is within SHAPE_TOLERANCE (L1 / its volume) of the run's final field.

Where the time goes (a :class:`gib_ros.core.StageClock` on the run's state): ``stage_ms``,
each stage's mean wall time a frame (ms); ``cell_substeps``, the avalanche's visits (each
substep adds the cells on its list, :attr:`gib_ros.core.avalanche.AvalancheState.visits`);
``ns_per_cell_substep``, the avalanche stage's wall time over them. And the floor of the
machine: ``sweep_ns_per_cell``, what one compiled look at a cell's 16 pairs costs (their
excess over the threshold, and whether one is over the tolerance; timed on the run's
largest awake list, in cell order: the least any avalanche substep must do for each cell
it visits), and ``floor_frames_per_s``, the frames over ``cell_substeps`` such looks: the
frame rate an avalanche could reach with the same substeps and active region if a
substep cost that one look a cell and the frame nothing else.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ..core import Simulator, StageClock, gravity_from_quaternion, quaternion_from_tilt, warm_up
from ..core.compiled import njit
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
#: ``shape_s``: within this L1 / volume of the final field (the column bench's 1 %)
SHAPE_TOLERANCE = 0.01


def _simulator(cells: int) -> Simulator:
    """The scene of the module docstring on a pan of ``cells`` across."""
    return Simulator({**scenes.square_pan(SIDE, cells, wall_height=WALL_HEIGHT), "initial": HEAP})


@njit
def _pair_sweep(cells, nb, phi, thr, tol):
    """One look at the pairs of each of ``cells``: the largest excess phi_i - phi_k - T_o
    over its neighbours k = nb[i, o]; returns how many have one over ``tol`` (the floor of
    an avalanche substep, module docstring)."""
    over = 0
    for p in range(cells.shape[0]):
        i = cells[p]
        phi_i = phi[i]
        most = 0.0
        for o in range(nb.shape[1]):
            most = max(most, phi_i - phi[nb[i, o]] - thr[o])
        over += most > tol
    return over


def _sweep_ns_per_cell(cells, nb, phi, thr, tol, min_s: float = 0.05) -> float:
    """The best of three timings (ns a cell) of :func:`_pair_sweep` over ``cells``, each
    repeating it for at least ``min_s`` seconds."""
    _pair_sweep(cells, nb, phi, thr, tol)            # compiled (or loaded) before timing
    best = np.inf
    for _ in range(3):
        reps, t0 = 0, time.perf_counter()
        while True:
            _pair_sweep(cells, nb, phi, thr, tol)
            reps += 1
            took = time.perf_counter() - t0
            if took >= min_s:
                break
        best = min(best, took / reps)
    return 1e9 * best / max(1, cells.shape[0])


def _shape_s(cells: int, gravities, final: np.ndarray) -> float:
    """The simulated time (s) from which a second run of the same frames stays within
    SHAPE_TOLERANCE (L1 / volume) of ``final``, the first run's last field."""
    sim, volume, last_off = _simulator(cells), float(final.sum()), -1
    for k, g in enumerate(gravities):
        sim.step(gravity=g, dt=DT)
        if np.abs(sim.heights - final).sum() >= SHAPE_TOLERANCE * volume:
            last_off = k
    return (last_off + 1) * DT


def large_pan(quick: bool = False, cells: int | None = None, log=None, trace=None,
              hold_s: float | None = None, shape: bool = False) -> dict:
    """{"cells", "model", "frames", "seconds", "frames_per_s", "p99_frame_ms", "max_frame_ms",
    "active_fraction", "moving_fraction", "spilled_fraction", "tilt_deg", "rest_s",
    "shape_s"} of the
    run in the module docstring (``cells`` across, default CELLS; the tilt held ``hold_s``
    s, default HOLD_S). ``rest_s``: the simulated time (s) at the end of the frame after
    which the GIB is at rest under the held tilt (the state settled), None if it is still
    moving when the run ends. ``trace``: a list that gets one
    dict a frame, {"t_s" (simulated time at its end), "ms" (its wall time), "awake" (cells
    the avalanche holds awake at its end), "substeps" (the avalanche's), "collapse" (a TS
    collapse owned cells during it)}, for :func:`write_frame_chart`."""
    cells = CELLS if cells is None else cells
    warm_up()
    sim = _simulator(cells)
    clock = sim.state.stage_clock = StageClock()
    kernel, widest = sim.scene.avalanche, None       # the largest awake list and its phi
    n_cells = sim.container.n_cells
    tilt = sim.material.friction_angle_deg + TILT_PAST_FRICTION_DEG
    n_ramp = int(round(RAMP_S / DT))
    frames = int(round((QUICK_S if quick else RAMP_S + (HOLD_S if hold_s is None else hold_s))
                       / DT))
    gravities = [gravity_from_quaternion(*quaternion_from_tilt(
        0.0, tilt * min(1.0, (k + 1) / n_ramp))) for k in range(frames)]
    awake, moving, frame_s, rest_s = [], 0, [], None
    for k, g in enumerate(gravities):
        t0 = time.perf_counter()
        res = sim.step(gravity=g, dt=DT)
        frame_s.append(time.perf_counter() - t0)
        moving += bool(res.moved)
        if rest_s is None and sim.state.settled:
            rest_s = (k + 1) * DT
        av = sim.state.avalanche
        awake.append(0 if av is None else av.n_awake)
        if awake[-1] > (0 if widest is None else widest[0].shape[0]):
            widest = (np.sort(kernel.awake(av)), sim.state.h + av.b, av.thr.copy())
        if trace is not None:
            trace.append({"t_s": (k + 1) * DT, "ms": 1e3 * frame_s[-1], "awake": awake[-1],
                          "substeps": sim.scene.avalanche.substeps,
                          "collapse": bool(res.collapsed_volume > 0.0
                                           or sim.state.collapse.busy)})
    seconds = float(np.sum(frame_s))
    visits = 0 if sim.state.avalanche is None else sim.state.avalanche.visits
    sweep_ns = (None if widest is None else
                _sweep_ns_per_cell(widest[0].astype(np.int64), kernel.neighbours, widest[1],
                                   widest[2], kernel.tolerance))
    out = {"cells": n_cells, "model": "default", "frames": frames, "seconds": seconds,
           "frames_per_s": frames / seconds,
           "p99_frame_ms": 1e3 * float(np.percentile(frame_s, 99)),
           "max_frame_ms": 1e3 * float(np.max(frame_s)),
           "active_fraction": float(np.mean(awake)) / n_cells,
           "moving_fraction": moving / frames,
           "spilled_fraction": sim.spilled / sim.initial_volume, "tilt_deg": tilt,
           "rest_s": rest_s,
           "shape_s": _shape_s(cells, gravities, np.array(sim.heights)) if shape else None,
           "stage_ms": clock.mean_ms(), "cell_substeps": visits,
           "ns_per_cell_substep": (1e9 * clock.seconds["avalanche"] / visits if visits
                                   else None),
           "sweep_ns_per_cell": sweep_ns,
           "floor_frames_per_s": (frames / (1e-9 * sweep_ns * visits) if visits and sweep_ns
                                  else None)}
    if log:
        log(f"large pan {n_cells} cells, heap sliding at {tilt:.0f} deg: "
            f"{out['frames_per_s']:.1f} frames/s over {frames} frames (p99 "
            f"{out['p99_frame_ms']:.1f} ms, slowest {out['max_frame_ms']:.1f} ms), "
            f"{100 * out['active_fraction']:.0f}% of cells awake on average, "
            f"something moved in {100 * out['moving_fraction']:.0f}% of frames, "
            f"{100 * out['spilled_fraction']:.0f}% spilled, "
            + (f"at rest after {rest_s:.2f} s" if rest_s is not None
               else f"still moving after {frames * DT:.1f} s")
            + (f", within {100 * SHAPE_TOLERANCE:g} % of its final shape after "
               f"{out['shape_s']:.2f} s" if shape else ""))
        log("  ms a frame by stage: " + ", ".join(f"{k} {v:.2f}"
                                                  for k, v in out["stage_ms"].items()))
        if out["floor_frames_per_s"] is not None:
            log(f"  avalanche: {visits} cell-substeps, {out['ns_per_cell_substep']:.0f} ns "
                f"each; one look at a cell's 16 pairs {sweep_ns:.1f} ns: at that alone "
                f"{out['floor_frames_per_s']:.0f} frames/s")
    return out


def chart_title(out: dict) -> str:
    """The title of :func:`write_frame_chart` for a :func:`large_pan` result."""
    return (f"{out['cells']} cells, a {HEAP['volume']:g} m^3 heap tilted to "
            f"{out['tilt_deg']:.0f} deg: {out['frames_per_s']:.0f} frames/s, p99 "
            f"{out['p99_frame_ms']:.0f} ms, {100 * out['spilled_fraction']:.1f} % spilled")


def write_frame_chart(trace, path: str, title: str = "") -> str:
    """Every frame of a :func:`large_pan` ``trace``: its wall time (ms, log scale; the frames
    in which a TS collapse owned cells shaded; lines at 1/60 s and at 2 ms, 500 frames/s),
    and below the avalanche's awake cells and substeps. Writes a PNG; returns ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .accuracy import save_figure

    t = np.array([r["t_s"] for r in trace])
    fig, (top, low) = plt.subplots(2, 1, figsize=(9.0, 5.6), sharex=True,
                                   gridspec_kw={"height_ratios": [3, 2]})
    collapse = np.array([r["collapse"] for r in trace])
    for ax in (top, low):
        ax.fill_between(t, 0, 1, where=collapse, step="mid", color="tab:orange", alpha=0.18,
                        lw=0, transform=ax.get_xaxis_transform(),
                        label="a TS collapse (§III) owns cells" if ax is top else None)
    top.step(t, [r["ms"] for r in trace], where="mid", color="k", lw=0.9, label="frame")
    top.axhline(1e3 * DT, color="tab:red", ls="--", lw=0.8, label="1/60 s")
    top.axhline(2.0, color="tab:blue", ls=":", lw=0.8, label="2 ms (500 frames/s)")
    top.set_yscale("log")
    top.set_ylabel("wall time (ms, log)")
    top.legend(fontsize=7, loc="upper right")
    top.grid(True, which="both", alpha=0.3)
    top.set_title(title, fontsize=9)
    low.step(t, [r["awake"] / 1e3 for r in trace], where="mid", color="tab:green", lw=0.9)
    low.set_ylabel("awake cells (thousands)", color="tab:green")
    low.set_xlabel("simulated time (s)")
    low.grid(True, alpha=0.3)
    sub = low.twinx()
    sub.step(t, [r["substeps"] for r in trace], where="mid", color="tab:purple", lw=0.7)
    sub.set_ylabel("avalanche substeps", color="tab:purple")
    return save_figure(fig, path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_ros.bench.large_pan",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_S} s instead of "
                                                             f"{RAMP_S + HOLD_S} s")
    parser.add_argument("--cells", type=int, default=CELLS,
                        help=f"cells across the pan (default {CELLS})")
    parser.add_argument("--hold", type=float, default=HOLD_S, metavar="S",
                        help=f"seconds the tilt is held after the ramp (default {HOLD_S})")
    parser.add_argument("--shape", action="store_true",
                        help="run the scene twice to report shape_s, when the field came "
                             f"within {100 * SHAPE_TOLERANCE:g} % of its final one")
    parser.add_argument("--chart", default=None, metavar="PNG",
                        help="draw every frame of the run into this PNG "
                             "(docs/large_pan_frames.png is the README's)")
    args = parser.parse_args(argv)
    trace = [] if args.chart else None
    if args.cells < 2 or not args.hold >= 0.0:
        parser.error("--cells must be at least 2 and --hold a number of seconds >= 0")
    out = large_pan(args.quick, cells=args.cells, log=print, trace=trace, hold_s=args.hold,
                    shape=args.shape)
    if args.chart:
        print(f"wrote {write_frame_chart(trace, args.chart, chart_title(out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
