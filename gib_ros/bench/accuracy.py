"""Speed against accuracy (issue 4, item 3): each model over resolutions and progress
settings, on three scenes, against the reference (gib_ros.eval.reference) at a fine grid.

Run: ``python -m gib_ros.bench.accuracy [--quick] [--chart docs/speed_vs_accuracy.png]``
(prints one line per row). ``gib_bench --chart`` calls :func:`run_accuracy` and
:func:`write_chart`.

Scenes (fried rice, the default 0.13 m skillet, 5e-4 m^3):

* ``spike``: everything on the centre cell(s) of a level skillet; reference: the analytic
  settled cone (reference.cone_heights, apex at the centre, the angle of repose, the same
  volume), the one shape known exactly. The relaxation's own rows ("reference") are
  measured against it too (on the skillet it settles a spike within about 3.5 % L1 of the
  cone, test_reference.py).
* ``tilt_held``: the default pile (flanks 20 deg above the angle of repose) in a skillet
  tilted by TILT_DEG about y and held; reference: relaxation on h + b with bottom sliding
  past the friction angle.
* ``tilt_back``: the same pile under a tilt that ramps 0 -> TILT_DEG -> 0 over RAMP_S each
  way (dt = 1/60 s), then level until it settles; reference: quasi-static, settled at each
  of TILT_STEPS_DEG in turn (the slow-tilt limit).

Model rows: error = metrics.shape_error against the reference remapped onto the model's
grid; max_slope_deg on the model grid (16 neighbours, against true horizontal at the final
gravity); for the spike also "symmetry" (metrics.symmetry_error: mirrors and 90 deg turn);
settle_frames / settle_s / steps_per_s from metrics.settle_simulator. Reference
rows ("reference" at coarser grids) use relaxation iterations as frames. The reference
pours material above the wall at the rim out, as the core does (reference.settle
wall_height); the shape error compares what stays in the skillet.
"""
from __future__ import annotations

import argparse
import copy
import math
import time

import numpy as np

from ..core import Scene, Simulator
from ..core.collapse_models import COLLAPSE_MODELS
from ..eval.metrics import max_slope_deg, settle_simulator, shape_error, symmetry_error
from ..eval.stability import METHODS, collapse_model_of, tilt_gravity
from ..eval.reference import Grid, bottom_from_gravity, cell_centres, cone_heights, settle

TABLE_I_VERTICES = (317, 529, 901, 1343)   # paper Table I
FINER_VERTICES = (2100,)
TILT_DEG = 25.0                            # > fried rice friction 18 deg, < repose 40 deg
RAMP_S = 1.0
DT = 1.0 / 60.0
TILT_STEPS_DEG = (20.0, 25.0, 10.0, 0.0)
TS_STEPS = (1, 3, 10, 30)                  # ts option steps (§III.B progress knob)
LOCAL_PASSES = (1, 4, 16)                  # local option passes (§II.C passes per frame)
SCENES = ("spike", "tilt_held", "tilt_back")
VOLUME = 5e-4                              # m^3
REF_TOL = 1e-6                             # reference stop: iteration moves < 1e-6 of volume
REF_FACTOR = 1.5                           # reference cell = finest model cell / REF_FACTOR


def scene_initial(name):
    """The scene dict's ``initial`` entry."""
    if name == "spike":
        return {"preset": "spike", "volume": VOLUME}
    return {"preset": "pile", "volume": VOLUME}


def scene_gravity(name):
    """(schedule: list of gravity vectors, final held gravity) for a scene."""
    if name == "spike":
        return [], tilt_gravity(0.0)
    if name == "tilt_held":
        return [], tilt_gravity(TILT_DEG)
    n = int(round(RAMP_S / DT))
    ramp = [TILT_DEG * (i + 1) / n for i in range(n)]
    return [tilt_gravity(a) for a in ramp + ramp[::-1][1:] + [0.0]], tilt_gravity(0.0)


def resolution_for_vertices(n, base=None):
    """Cell size (m) whose Container.n_cells is n, or closest to it (scan around
    sqrt(area / n)), for the scene dict base (default scene otherwise)."""
    base = dict(base or {})
    base.setdefault("initial", {"preset": "none"})
    area = math.pi * 0.13 ** 2
    guess = math.sqrt(area / n)
    best = None
    for dx in guess * np.linspace(0.93, 1.07, 141):
        got = Scene.from_dict({**base, "resolution": float(dx)}).container.n_cells
        key = (abs(got - n), abs(dx - guess))
        if best is None or key < best[0]:
            best = (key, float(dx), got)
    return best[1], best[2]


def _ref_settle(h, grid, material, gravity, tol, wall_height):
    b = None if gravity[0] == 0.0 and gravity[1] == 0.0 else bottom_from_gravity(grid, gravity)
    return settle(h, grid.mask, grid.resolution, material.angle_of_repose_deg, b=b,
                  friction_angle_deg=material.friction_angle_deg, tol=tol,
                  wall_height=wall_height)


def reference_run(name, resolution, tol=REF_TOL):
    """Settle the reference for scene name on a grid of the given resolution (m), from the
    scene's own initial heights at that resolution. Returns (heights, Grid, iterations,
    seconds, converged)."""
    scene = Scene.from_dict({"resolution": resolution, "initial": scene_initial(name)})
    grid, mat = Grid.of(scene.container), scene.material
    wall = scene.container.wall_height
    h = np.array(scene.initial)
    t0 = time.perf_counter()
    if name == "spike":
        h, it, ok = _ref_settle(h, grid, mat, tilt_gravity(0.0), tol, wall)
    elif name == "tilt_held":
        h, it, ok = _ref_settle(h, grid, mat, tilt_gravity(TILT_DEG), tol, wall)
    else:
        it, ok = 0, True
        for a in TILT_STEPS_DEG:
            h, n, done = _ref_settle(h, grid, mat, tilt_gravity(a), tol, wall)
            it, ok = it + n, ok and done
    return h, grid, it, time.perf_counter() - t0, ok


def truth(name, resolution):
    """(heights, Grid) a scene is measured against at cell size resolution (m): the analytic
    cone for the spike, the settled relaxation otherwise (see the module docstring)."""
    if name != "spike":
        h, g, _, _, _ = reference_run(name, resolution)
        return h, g
    scene = Scene.from_dict({"resolution": resolution, "initial": scene_initial(name)})
    g = Grid.of(scene.container)
    x, y = cell_centres(g)
    return cone_heights(g.mask, x, y, scene.container.centre, VOLUME,
                        scene.material.angle_of_repose_deg), g


def model_row(model, setting, name, resolution, ref, max_frames, max_seconds):
    """Run one method (a key of METHODS) on one scene at one resolution against ref =
    (heights, Grid), its progress knob at ``setting``."""
    spec = copy.deepcopy(METHODS[model])
    knob = COLLAPSE_MODELS[collapse_model_of(model)].progress_option
    spec["collapse_options"] = {**spec.get("collapse_options", {}), knob: setting}
    sim = Simulator(Scene.from_dict({**spec, "resolution": resolution,
                                     "initial": scene_initial(name)}))
    schedule, g = scene_gravity(name)
    run = settle_simulator(sim, gravity=g, dt=DT, max_frames=max_frames,
                           max_seconds=max_seconds, schedule=schedule)
    c = sim.container
    extra = {"symmetry": symmetry_error(sim.heights)} if name == "spike" else {}
    return {**extra, "model": model, "vertices": c.n_cells, "setting": setting, "scene": name,
            "error": shape_error(sim.heights, c, *ref),
            "max_slope_deg": max_slope_deg(sim.heights, c.mask, c.resolution, g),
            "settle_frames": run.frames, "settle_s": run.seconds,
            "steps_per_s": run.steps_per_s, "settled": run.settled,
            "spilled": sim.spilled, "resolution": c.resolution}


def run_accuracy(quick: bool = False, log=None) -> list[dict]:
    """All rows of the speed-against-accuracy benchmark (module docstring).

    quick=True: ts (steps 1, 10) and local (passes 4) at 317 and 529
    vertices, the spike and tilt_held scenes (seconds). Full: TS_STEPS and LOCAL_PASSES at
    the Table I sizes and FINER_VERTICES, all three scenes, the relaxation also at the
    three smallest Table I grids (minutes). The truth (function truth) is computed at the
    finest model cell / REF_FACTOR. log: a callable for
    progress lines (e.g. print), or None.
    Each row: {"model", "vertices", "setting", "scene", "error", "max_slope_deg",
    "settle_frames", "settle_s", "steps_per_s"} plus "settled", "spilled" (m^3) and
    "resolution" (m). "setting" is the model's progress option (ts steps, local passes) or the
    reference's cell size in mm (reference rows).
    """
    say = log or (lambda *_: None)
    if quick:
        vertices, scenes = TABLE_I_VERTICES[:2], SCENES[:2]
        settings = {"default": (12,), "ts": (1, 10), "local": (4,)}
        max_frames, max_seconds = 600, 2.0
        ref_vertices = ()
    else:
        vertices, scenes = TABLE_I_VERTICES + FINER_VERTICES, SCENES
        settings = {"default": TS_STEPS, "ts": TS_STEPS, "local": LOCAL_PASSES}
        max_frames, max_seconds = 1500, 10.0
        ref_vertices = TABLE_I_VERTICES[:3]
    res = {n: resolution_for_vertices(n)[0] for n in vertices}
    ref_dx = min(res.values()) / REF_FACTOR
    rows = []
    for name in scenes:
        t0 = time.perf_counter()
        ref = truth(name, ref_dx)
        say(f"truth {name}: {'analytic cone' if name == 'spike' else 'relaxation'} at dx "
            f"{ref_dx * 1e3:.2f} mm, {int(ref[1].mask.sum())} cells, "
            f"{time.perf_counter() - t0:.1f} s")
        _, g = scene_gravity(name)
        for dx in [res[n] for n in ref_vertices] + ([ref_dx] if name == "spike" else []):
            hc, gc, itc, sc, okc = reference_run(name, dx)
            rows.append({"model": "reference", "vertices": int(gc.mask.sum()),
                         "setting": round(dx * 1e3, 2), "scene": name,
                         "error": shape_error(hc, gc, *ref),
                         "max_slope_deg": max_slope_deg(hc, gc.mask, gc.resolution, g),
                         "settle_frames": itc, "settle_s": sc,
                         "steps_per_s": itc / sc if sc > 0 else float("inf"),
                         "settled": okc, "resolution": dx,
                         "spilled": VOLUME - float(hc.sum()) * dx * dx})  # poured at the rim
            say(_line(rows[-1]))
        for model, values in settings.items():
            for setting in values:
                for n in vertices:
                    rows.append(model_row(model, setting, name, res[n], ref,
                                          max_frames, max_seconds))
                    say(_line(rows[-1]))
    return rows


def _line(r):
    return (f"{r['scene']:10s} {r['model']:9s} setting {r['setting']:>5} vertices "
            f"{r['vertices']:5d}  error {r['error']:.3f}  max slope {r['max_slope_deg']:5.1f} deg"
            f"  settle {r['settle_frames']:5d} frames {r['settle_s']:7.3f} s"
            f"  {r['steps_per_s']:9.0f} steps/s  settled {r['settled']}")


def pareto_front(points):
    """Indices of the points (error, cost) not dominated by another (lower or equal in both,
    lower in one), sorted by error."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def accuracy_table(rows) -> str:
    """A markdown summary for the README: per scene and method, the range of errors (with
    the setting/vertices of the best), of wall times to settle, of the steepest settled
    slope, the runs that did not settle, and the volume kept in the skillet (m^3)."""
    out = ["| scene | method | error (best at setting/vertices) | settle (s) | "
           "max slope (deg) | not settled | kept (1e-4 m^3) |", "|---|---|---|---|---|---|---|"]
    for name in SCENES:
        for model in MARKERS:
            sub = [r for r in rows if r["scene"] == name and r["model"] == model]
            if not sub:
                continue
            best = min(sub, key=lambda r: r["error"])
            err = [r["error"] for r in sub]
            sec = [r["settle_s"] for r in sub]
            slope = [r["max_slope_deg"] for r in sub]
            kept = [(VOLUME - r.get("spilled", 0.0)) * 1e4 for r in sub]
            out.append(f"| {name} | {model} | {min(err):.3f} to {max(err):.3f} "
                       f"({best['setting']}/{best['vertices']}) | {min(sec):.3g} to "
                       f"{max(sec):.3g} | {min(slope):.1f} to {max(slope):.1f} | "
                       f"{sum(not r.get('settled', True) for r in sub)} of {len(sub)} | "
                       f"{min(kept):.2f} to {max(kept):.2f} |")
    return "\n".join(out)


MARKERS = {"default": ("D", "tab:red", "default: TS + avalanche"),
           "ts": ("o", "tab:blue", "TS collapse (§III)"),
           "local": ("s", "tab:orange", "conventional local (§II.C)"),
           "reference": ("^", "tab:green", "reference relaxation")}


def write_chart(rows, path="docs/speed_vs_accuracy.png"):
    """Cost (wall time to settle, s, log scale) against settled-shape error (L1 / volume),
    one panel per scene, one marker per method (labels give the setting: ts steps,
    local passes, or the reference's cell size in mm), the Pareto front of each panel
    drawn as a dashed staircase. Rows that did not settle are drawn hollow. Writes a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = [s for s in SCENES if any(r["scene"] == s for r in rows)]
    fig, axes = plt.subplots(1, len(scenes), figsize=(5.2 * len(scenes), 4.6), squeeze=False)
    for ax, name in zip(axes[0], scenes):
        sub = [r for r in rows if r["scene"] == name]
        for model, (mk, col, label) in MARKERS.items():
            pts = [r for r in sub if r["model"] == model]
            if not pts:
                continue
            for filled in (True, False):
                sel = [r for r in pts if bool(r.get("settled", True)) == filled]
                if sel:
                    ax.scatter([r["error"] for r in sel], [max(r["settle_s"], 1e-5) for r in sel],
                               marker=mk, s=18 + 0.02 * np.array([r["vertices"] for r in sel]),
                               facecolors=col if filled else "none", edgecolors=col,
                               label=label if filled else f"{label}, not settled", alpha=0.8)
        pts = [(r["error"], max(r["settle_s"], 1e-5)) for r in sub]
        front = pareto_front(pts)
        fx, fy = [pts[i][0] for i in front], [pts[i][1] for i in front]
        if fx:
            ax.step(fx, fy, where="post", ls="--", color="k", lw=1, label="Pareto front")
            for i in front:
                r = sub[i]
                ax.annotate(f"{r['model']} {r['setting']}/{r['vertices']}", pts[i],
                            fontsize=6, xytext=(3, 3), textcoords="offset points")
        ax.set_yscale("log")
        ax.set_xlabel("settled-shape error vs reference (L1 / volume)")
        ax.set_ylabel("wall time to settle (s, log)")
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    seen = {}
    for ax in axes[0]:
        for hnd, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, hnd)
    fig.legend(list(seen.values()), list(seen), fontsize=7, loc="lower center",
               ncol=len(seen))
    fig.suptitle("Speed against accuracy (marker size: vertices; label: model setting/vertices)",
                 fontsize=10)
    return save_figure(fig, path, rect=(0, 0.07, 1, 1))


def save_figure(fig, path, rect=(0, 0, 1, 1)):
    """Lay out, write (PNG, 110 dpi) and close a matplotlib figure; returns path."""
    import matplotlib.pyplot as plt
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bench_cli(doc, run, write, flag, argv=None, report=None):
    """Command line of a bench module: --quick, flag (e.g. --chart) naming a PNG to write
    with write(rows, path), --json naming a file for the rows; prints the rows as
    run(quick, log=print) makes them, then report(rows) if given."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument(flag, default=None, dest="png", help="write the PNG here")
    p.add_argument("--json", default=None, help="write the rows here as JSON")
    a = p.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(a.quick, log=print)
    print(f"{len(rows)} rows in {time.perf_counter() - t0:.1f} s")
    if report:
        print(report(rows))
    if a.json:
        import json
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1, default=str)
        print("wrote", a.json)
    if a.png:
        print("wrote", write(rows, a.png))


def main(argv=None):
    bench_cli(__doc__, run_accuracy, write_chart, "--chart", argv, accuracy_table)


if __name__ == "__main__":
    main()
