"""Snapshots of the simulator for the README: ``python -m gib_ros.bench.snapshots``.

Writes ``docs/collapse.png`` (a steep heap on a level skillet collapsing, the proposed
model beside the conventional one, with a section through the centre) and ``docs/tilt.png``
(the default heap while the skillet tilts to 25 degrees, is held, and comes back level).
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from gib_ros.core import Simulator, gravity_from_quaternion, quaternion_from_tilt
from gib_ros.eval.stability import METHODS


def _masked(sim):
    h = np.array(sim.heights) * 1000.0          # mm
    h[~sim.container.mask] = np.nan
    return h


def _image(ax, sim, title, vmax):
    c = sim.container
    half = c.resolution / 2.0
    extent = (c.x[0] - half, c.x[-1] + half, c.y[0] - half, c.y[-1] + half)
    im = ax.imshow(_masked(sim), origin="lower", extent=extent, vmin=0.0, vmax=vmax, cmap="YlOrBr")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    return im


#: Row labels of the methods (gib_ros.eval.stability.METHODS).
LABELS = {"default": "default: TS + avalanche", "ts": "TS alone (§III)",
          "local": "conventional (§II.C)"}


def collapse_figure(path="docs/collapse.png", frames=(0, 3, 6, 12, 40)):
    """A 65-degree heap collapsing on a level skillet, both models, same frames."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    scene = {"resolution": 0.0065,
             "initial": {"preset": "pile", "angle_deg": 65.0, "volume": 3e-4}}
    fig, axes = plt.subplots(3, len(frames), figsize=(2.3 * len(frames), 7.4))
    vmax = Simulator(scene).heights.max() * 1000.0
    for row, model in enumerate(("default", "local")):
        sim = Simulator({**METHODS[model], **scene})
        done = 0
        sections = []
        for col, frame in enumerate(frames):
            while done < frame:
                sim.step()
                done += 1
            im = _image(axes[row, col], sim, f"{model}: frame {frame}", vmax)
            sections.append(_masked(sim)[sim.container.ny // 2])
        axes[row, 0].set_ylabel(LABELS[model])
        ax = axes[2, row * 2] if row == 0 else axes[2, 2]
        for frame, s in zip(frames, sections):
            ax.plot(sim.container.x * 100, s, label=f"frame {frame}")
        ax.set_title(f"{model}: section y = 0", fontsize=9)
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("h (mm)")
    cone = Simulator(scene)
    tan = cone.material.tan_repose
    apex = (3 * cone.initial_volume * tan ** 2 / math.pi) ** (1 / 3)
    x = cone.container.x
    for ax in (axes[2, 0], axes[2, 2]):
        ax.plot(x * 100, np.maximum(apex - np.abs(x) * tan, 0) * 1000, "k--", lw=1,
                label="cone at repose")
        ax.legend(fontsize=6)
    for ax in (axes[2, 1], *axes[2, 3:]):
        ax.axis("off")
    fig.colorbar(im, ax=axes[:2, :], shrink=0.6, label="height (mm)")
    fig.suptitle("A 65° heap of fried rice (repose 40°) on a level skillet, 6.5 mm cells",
                 fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def tilt_figure(path="docs/tilt.png"):
    """The default heap while the skillet tilts to 25 degrees (pitch), holds, comes back."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    times = (0.0, 0.5, 1.0, 2.0, 3.0)   # s; tilt ramps over 0.5 s, held, level at 2.5 s
    fig, axes = plt.subplots(3, len(times), figsize=(2.3 * len(times), 7.4))
    for row, model in enumerate(("default", "ts", "local")):
        sim = Simulator(METHODS[model])
        vmax = 50.0
        frame = 0
        for col, t in enumerate(times):
            while frame < round(t * 60):
                tt = frame / 60.0
                tilt = 25.0 * min(1.0, tt / 0.5) if tt < 2.5 else 0.0
                sim.step(gravity=gravity_from_quaternion(*quaternion_from_tilt(0.0, tilt)))
                frame += 1
            tilt_now = 25.0 * min(1.0, t / 0.5) if t < 2.5 else 0.0
            im = _image(axes[row, col], sim, f"t = {t:.1f} s, tilt {tilt_now:.0f}°", vmax)
        axes[row, 0].set_ylabel(LABELS[model])
    fig.colorbar(im, ax=axes, shrink=0.6, label="height (mm)")
    fig.suptitle("Default skillet: tilted 25° towards +x (friction 18°), "
                 "held, back level at 2.5 s", fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs", help="directory for the PNGs (default docs)")
    args = parser.parse_args(argv)
    for p in (collapse_figure(f"{args.out}/collapse.png"), tilt_figure(f"{args.out}/tilt.png")):
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
