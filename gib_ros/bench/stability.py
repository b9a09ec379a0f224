"""Where the methods fail: a sweep per model that labels each run.

Run: ``python -m gib_ros.bench.stability [--quick] [--map docs/stability_map.png]``.

The sweep varies one factor at a time around the shipped default scene (Scene.from_dict({}),
with collapse_model set per model): resolution (vertices), the progress knob (ts:
option steps, §III.B) or passes per frame (local: option passes, §II.C), the tilt size and
its rate (a tilt about y that ramps up, is held, ramps back down and ends level; the rate
and dt rows use a 25 deg tilt), the initial pile's flank angle (steepness), and the time
step dt; the tilt sizes again at 901 and 2100 vertices (two factors together). The shipped
defaults themselves are one more run ("default", level). Each run is labelled by
:func:`gib_ros.eval.stability.classify` (the labels are listed there).
"""
from __future__ import annotations

import copy

from ..core import Scene, Simulator
from ..core.collapse_models import COLLAPSE_MODELS
from ..eval.stability import METHODS, classify, collapse_model_of
from .accuracy import bench_cli, resolution_for_vertices, save_figure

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


def scene_dict(method, run):
    """The scene dict of one run of ``method`` (the shipped defaults where run holds None)."""
    d = copy.deepcopy(METHODS[method])
    if run.get("vertices") is not None:
        d["resolution"] = resolution_for_vertices(run["vertices"])[0]
    if run.get("knob") is not None:
        knob = COLLAPSE_MODELS[collapse_model_of(method)].progress_option
        d["collapse_options"] = {**d.get("collapse_options", {}), knob: int(run["knob"])}
    if run.get("pile_deg") is not None:
        d["initial"] = {"preset": "pile", "volume": 5e-4, "angle_deg": float(run["pile_deg"])}
    return d


def sweep_runs(method, quick=False):
    """The runs of the one-factor-at-a-time sweep for a method: list of (factor, value, run)."""
    runs = [("default", "default", dict(DEFAULT_RUN))]
    for factor, values in FACTORS.items():
        vals = values[collapse_model_of(method)] if isinstance(values, dict) else values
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


def run_stability(quick: bool = False, models=tuple(METHODS), log=None,
                  max_time_s=30.0) -> list[dict]:
    """Label every run of the sweep (sweep_runs) for each model. Rows: {"model", "factor",
    "value", "label", "flags", "frames", "settled", "max_slope_deg", "max_slope16_deg",
    "volume_drift", "pe_rise", "seconds", "vertices", "dt", "tilt_deg", "ramp_s"}."""
    say = log or (lambda *_: None)
    rows = []
    for model in models:
        for factor, value, run in sweep_runs(model, quick):
            sim = Simulator(Scene.from_dict(scene_dict(model, run)))
            r = classify(sim, dt=run["dt"], tilt_deg=run["tilt_deg"], ramp_s=run["ramp_s"],
                         max_time_s=max_time_s if not quick else min(max_time_s, 8.0))
            r.update({"model": model, "factor": factor, "value": value,
                      "vertices": sim.container.n_cells, "dt": run["dt"],
                      "tilt_deg": run["tilt_deg"], "ramp_s": run["ramp_s"]})
            rows.append(r)
            say(f"{model:5s} {factor:8s} {_fmt(value):>8s}  {r['label']:12s} flags {r['flags']} "
                f"frames {r['frames']} slope {r['max_slope16_deg']:.1f} deg "
                f"drift {r['volume_drift']:.1e} pe_rise {r['pe_rise']:.1e} {r['seconds']:.2f} s")
    return rows


def _fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def factor_label(model, factor):
    """Display name of a swept factor (units, and the knob's name for the model)."""
    if factor.startswith("tilt_deg@"):
        return f"tilt (deg), {factor.split('@')[1]} vertices"
    if factor == "knob":
        return COLLAPSE_MODELS[collapse_model_of(model)].progress_option
    return {"tilt_deg": "tilt (deg)", "ramp_s": "ramp (s), tilt 25",
            "pile_deg": "pile flank (deg)", "dt": "dt (s), tilt 25"}.get(factor, factor)


def stability_table(rows) -> str:
    """A markdown table for the README: one line per (model, factor, value) with its label
    and the other failures seen in the same run ("also")."""
    out = ["| model | factor | value | label | also | frames | max slope (deg, 16 neighbours) |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        also = ", ".join(f for f in r["flags"] if f != r["label"]) or "-"
        out.append(f"| {r['model']} | {factor_label(r['model'], r['factor'])} | "
                   f"{_fmt(r['value'])} | {r['label']} | "
                   f"{also} | {r['frames']} | {r['max_slope16_deg']:.1f} |")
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
    fig, axes = plt.subplots(1, len(models),
                             figsize=(4.2 * len(models) + 1, 0.55 * len(factors) + 1.6),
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
