"""Where the methods fail (issue 4, item 4): a sweep per model that labels each run.

Run: ``python -m gib_ros.bench.stability [--quick] [--map docs/stability_map.png]``.

The sweep varies one factor at a time around the shipped default scene (Scene.from_dict({}),
with collapse_model set per model): resolution (vertices), the progress knob (ts:
collapse_steps, §III.B) or passes per frame (local: local_passes, §II.C), the tilt size and
its rate (a tilt about y that ramps up, is held, ramps back down and ends level; the rate
and dt rows use a 25 deg tilt), the initial pile's flank angle (steepness), and the time
step dt; the tilt sizes again at 901 and 2100 vertices (two factors together). The shipped
defaults themselves are one more run ("default", level). Each run is labelled (first that applies):

* ``non-finite`` : a height became NaN/inf or negative (below -1e-12 m) in some frame;
* ``volume drift``: |volume + spilled - initial| / initial > VOLUME_TOL at some frame;
* ``oscillation`` : on a level container (this and the previous frame level) the potential
  energy (metrics.potential_energy) rose by more than PE_TOL of its value between frames;
* ``no settling`` : res.moved still True within the frame budget (k = 3 quiet frames needed);
* ``too steep``   : settled, but the steepest slope (metrics.max_slope_deg, 8 neighbours,
  against true horizontal) exceeds the angle of repose by more than SLOPE_TOL_DEG;
* ``stable``      : none of these.
"""
from __future__ import annotations

import time

import numpy as np

from ..core import Scene, Simulator
from ..core.metrics import max_slope_deg, potential_energy, volume_drift
from .accuracy import bench_cli, resolution_for_vertices, save_figure, tilt_gravity

LABELS = ("stable", "non-finite", "volume drift", "oscillation", "no settling", "too steep")
VOLUME_TOL = 1e-9          # relative
PE_TOL = 1e-9              # relative rise of the potential energy between two level frames
SLOPE_TOL_DEG = 5.0        # the avalanche angle is "some degrees" above the stop angle (notes)
K_QUIET = 3

#: The factors swept one at a time (values; None = the shipped default).
FACTORS = {
    "vertices": (317, 901, 2100),
    "knob": {"ts": (1, 4, 30, 100), "local": (1, 16, 64)},
    "tilt_deg": (10.0, 25.0, 45.0, 70.0),
    "ramp_s": (0.05, 0.5, 3.0),
    "pile_deg": (45.0, 70.0, 85.0),
    "dt": (1.0 / 240.0, 1.0 / 30.0, 0.2),
}
#: Tilt sizes are also swept at these finer grids (resolution and tilt together).
COMBINED_VERTICES = (901, 2100)
DEFAULT_RUN = {"vertices": None, "knob": None, "tilt_deg": 0.0, "ramp_s": 0.5,
               "pile_deg": None, "dt": 1.0 / 60.0}


def scene_dict(model, run):
    """The scene dict of one run (the shipped defaults where run holds None)."""
    d = {"collapse_model": model}
    if run.get("vertices") is not None:
        d["resolution"] = resolution_for_vertices(run["vertices"])[0]
    if run.get("knob") is not None:
        key = "collapse_steps" if model == "ts" else "local_passes"
        d["material"] = {"preset": "fried_rice", key: int(run["knob"])}
    if run.get("pile_deg") is not None:
        d["initial"] = {"preset": "pile", "volume": 5e-4, "angle_deg": float(run["pile_deg"])}
    return d


def classify(sim, dt=1.0 / 60.0, tilt_deg=0.0, ramp_s=0.5, max_frames=1500, hold_s=0.5):
    """Run sim through a tilt of tilt_deg (deg) about y that ramps up over ramp_s (s), is
    held for hold_s (s) and ramps back to level over ramp_s, then stays level until it
    settles or max_frames frames have run in all. Returns a row dict with "label" (module
    docstring), "flags" (every failure seen), "frames", "settled", "max_slope_deg",
    "volume_drift", "pe_rise" (largest relative rise on level frames), "seconds"."""
    c, m = sim.container, sim.material
    n_ramp = max(1, int(round(ramp_s / dt))) if tilt_deg else 0
    n_hold = int(round(hold_s / dt)) if tilt_deg else 0
    angles = ([tilt_deg * (i + 1) / n_ramp for i in range(n_ramp)] + [tilt_deg] * n_hold +
              [tilt_deg * (n_ramp - 1 - i) / n_ramp for i in range(n_ramp)])
    flags = set()
    worst_drift, pe_rise, quiet, frames = 0.0, 0.0, 0, 0
    prev_pe = potential_energy(sim.heights, c.resolution, m.bulk_density)
    prev_level = True
    t0 = time.perf_counter()
    while frames < max_frames:
        a = angles[frames] if frames < len(angles) else 0.0
        res = sim.step(gravity=tilt_gravity(a), dt=dt)
        frames += 1
        h = sim.heights
        if not np.all(np.isfinite(h)) or float(h.min()) < -1e-12:
            flags.add("non-finite")
            break
        drift = abs(volume_drift(sim.volume, sim.initial_volume, sim.spilled))
        worst_drift = max(worst_drift, drift)
        if drift > VOLUME_TOL:
            flags.add("volume drift")
        level = a == 0.0
        pe = potential_energy(h, c.resolution, m.bulk_density)
        if level and prev_level and pe > prev_pe * (1.0 + PE_TOL) + 1e-300:
            pe_rise = max(pe_rise, (pe - prev_pe) / max(prev_pe, 1e-300))
            flags.add("oscillation")
        prev_pe, prev_level = pe, level
        if frames >= len(angles):
            quiet = 0 if res.moved else quiet + 1
            if quiet >= K_QUIET:
                break
    settled = quiet >= K_QUIET
    slope = max_slope_deg(sim.heights, c.mask, c.resolution) if "non-finite" not in flags \
        else float("nan")
    if not settled and "non-finite" not in flags:
        flags.add("no settling")
    if settled and slope > m.angle_of_repose_deg + SLOPE_TOL_DEG + 1e-9:   # not round-off
        flags.add("too steep")
    label = next((lab for lab in LABELS[1:] if lab in flags), "stable")
    return {"label": label, "flags": sorted(flags), "frames": frames, "settled": settled,
            "max_slope_deg": slope, "volume_drift": worst_drift, "pe_rise": pe_rise,
            "seconds": time.perf_counter() - t0}


def sweep_runs(model, quick=False):
    """The runs of the one-factor-at-a-time sweep for a model: list of (factor, value, run)."""
    runs = [("default", "default", dict(DEFAULT_RUN))]
    for factor, values in FACTORS.items():
        vals = values[model] if isinstance(values, dict) else values
        if quick:
            vals = vals[:1]
        for v in vals:
            run = dict(DEFAULT_RUN)
            run[factor] = v
            if factor in ("ramp_s", "dt"):
                run["tilt_deg"] = 25.0          # rate and time step matter under a tilt
            runs.append((factor, v, run))
    for n in COMBINED_VERTICES[:1] if quick else COMBINED_VERTICES:
        for v in FACTORS["tilt_deg"][:1] if quick else FACTORS["tilt_deg"]:
            runs.append((f"tilt_deg@{n}", v, dict(DEFAULT_RUN, tilt_deg=v, vertices=n)))
    return runs


def run_stability(quick: bool = False, models=("ts", "local"), log=None,
                  max_frames=1500) -> list[dict]:
    """Label every run of the sweep (sweep_runs) for each model. Rows: {"model", "factor",
    "value", "label", "flags", "frames", "settled", "max_slope_deg", "volume_drift",
    "pe_rise", "seconds", "vertices", "dt", "tilt_deg", "ramp_s"}."""
    say = log or (lambda *_: None)
    rows = []
    for model in models:
        for factor, value, run in sweep_runs(model, quick):
            sim = Simulator(Scene.from_dict(scene_dict(model, run)))
            r = classify(sim, dt=run["dt"], tilt_deg=run["tilt_deg"], ramp_s=run["ramp_s"],
                         max_frames=max_frames if not quick else min(max_frames, 400))
            r.update({"model": model, "factor": factor, "value": value,
                      "vertices": sim.container.n_cells, "dt": run["dt"],
                      "tilt_deg": run["tilt_deg"], "ramp_s": run["ramp_s"]})
            rows.append(r)
            say(f"{model:5s} {factor:8s} {_fmt(value):>8s}  {r['label']:12s} flags {r['flags']} "
                f"frames {r['frames']} slope {r['max_slope_deg']:.1f} deg "
                f"drift {r['volume_drift']:.1e} pe_rise {r['pe_rise']:.1e} {r['seconds']:.2f} s")
    return rows


def _fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def factor_label(model, factor):
    """Display name of a swept factor (units, and the knob's name for the model)."""
    if factor.startswith("tilt_deg@"):
        return f"tilt (deg), {factor.split('@')[1]} vertices"
    return {"knob": "collapse_steps" if model == "ts" else "local_passes",
            "tilt_deg": "tilt (deg)", "ramp_s": "ramp (s), tilt 25",
            "pile_deg": "pile flank (deg)", "dt": "dt (s), tilt 25"}.get(factor, factor)


def stability_table(rows) -> str:
    """A markdown table for the README: one line per (model, factor, value) with its label
    and the other failures seen in the same run ("also")."""
    out = ["| model | factor | value | label | also | frames | max slope (deg) |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        also = ", ".join(f for f in r["flags"] if f != r["label"]) or "-"
        out.append(f"| {r['model']} | {factor_label(r['model'], r['factor'])} | "
                   f"{_fmt(r['value'])} | {r['label']} | "
                   f"{also} | {r['frames']} | {r['max_slope_deg']:.1f} |")
    return "\n".join(out)


COLOURS = {"stable": "tab:green", "non-finite": "black", "volume drift": "tab:purple",
           "oscillation": "tab:red", "no settling": "tab:orange", "too steep": "tab:brown"}


def write_stability_map(rows, path="docs/stability_map.png"):
    """One panel per model: a row per swept factor, one coloured cell per value, coloured by
    label (legend), the value written in the cell. Writes a PNG and returns path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    models = list(dict.fromkeys(r["model"] for r in rows))
    factors = list(dict.fromkeys(r["factor"] for r in rows))
    width = max(sum(1 for r in rows if r["model"] == m and r["factor"] == f)
                for m in models for f in factors)
    fig, axes = plt.subplots(1, len(models), figsize=(4.2 * len(models) + 1, 0.55 * len(factors) + 1.6),
                             squeeze=False)
    for ax, model in zip(axes[0], models):
        for yi, factor in enumerate(factors):
            cells = [r for r in rows if r["model"] == model and r["factor"] == factor]
            for xi, r in enumerate(cells):
                ax.add_patch(plt.Rectangle((xi, yi), 0.95, 0.9, color=COLOURS[r["label"]]))
                v = r["value"]
                txt = f"1/{round(1 / v)}" if factor == "dt" and v < 1 else _fmt(v)
                ax.text(xi + 0.47, yi + 0.45, txt, ha="center", va="center", fontsize=7,
                        color="white")
        ax.set_xlim(0, width)
        ax.set_ylim(len(factors), 0)
        ax.set_yticks([i + 0.45 for i in range(len(factors))])
        ax.set_yticklabels([factor_label(model, f) for f in factors], fontsize=8)
        ax.set_xticks([])
        ax.set_title(f"{model} model", fontsize=10)
    handles = [Patch(color=c, label=lab) for lab, c in COLOURS.items()]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7)
    fig.suptitle("Stability map: one factor at a time around the shipped defaults; last rows: "
                 "tilt and resolution together",
                 fontsize=10)
    return save_figure(fig, path, rect=(0, 0.08, 1, 0.95))


def main(argv=None):
    bench_cli(__doc__, run_stability, write_stability_map, "--map", argv, stability_table)


if __name__ == "__main__":
    main()
