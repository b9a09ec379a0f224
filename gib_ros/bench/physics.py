"""The physics check: the rules the simulator keeps, over shapes, tilts, grids and dt.

Run: ``python -m gib_ros.bench.physics [--quick] [--json]`` (or ``gib_bench --physics``).

Every run drives one method (:data:`gib_ros.eval.stability.METHODS`) on one initial scene
of the default skillet (or of a triangular, square or hexagonal pan, :data:`POLYGONS`)
through a tilt that ramps up over 0.5 s, is held until the GIB settles, and ramps back
(:func:`gib_ros.eval.stability.classify`), and checks:

* no settled face steeper than the angle of repose + SLOPE_TOL_DEG against the gravity it
  settled under (over 16 neighbours; under the held tilt and back on the level);
* every run settles (under the held tilt and after the release);
* volume + spilled stays the initial volume (relative 1e-9); heights finite and >= 0;
* on the level, the potential energy never rises.

The grid: initial piles with flanks of 45, 70 and 89 deg, cylinders of aspect 0.3, 1 and
3, a cliff, a notch, a random layer and a spike; tilts of 0 to 70 deg about y on the
skillet, and of 25 and 50 deg towards :data:`AZIMUTHS_DEG` on the polygons;
317 to 16,000 vertices; dt 1/240 to 1/5 s (:func:`runs` lists the combinations).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from ..core import Scene, Simulator
from ..eval import scenes
from ..eval.stability import METHODS, SLOPE_TOL_DEG, classify
from .accuracy import resolution_for_vertices

#: The initial scenes: name -> (kind, parameter); see :func:`initial`.
SCENES = {
    "pile45": ("pile", 45.0), "pile70": ("pile", 70.0), "pile89": ("pile", 89.0),
    "cylinder0.3": ("cylinder", 0.3), "cylinder1": ("cylinder", 1.0),
    "cylinder3": ("cylinder", 3.0), "cliff": ("cliff", 0.03), "notch": ("notch", 0.03),
    "noise": ("noise", 0.01), "spike": ("spike", None),
}
TILTS_DEG = (0.0, 25.0, 45.0, 70.0)
#: Containers beside the default skillet: regular polygons of POLYGON_RADIUS (m) from the
#: centre to a corner, turned so that no wall runs along a grid axis; name -> (corners,
#: turn in deg).
POLYGONS = {"triangle": (3, 10.0), "square": (4, 20.0), "hexagon": (6, 5.0)}
POLYGON_RADIUS = 0.14
#: Downhill directions (deg from +x towards +y) of the polygon runs: two well off the grid's
#: axes, and one 3 deg off the y axis, where a pile held by a wall across the fall line has
#: almost nothing of gravity left along the wall (with held columns sliding on along it at
#: that axis' share, 2 of these 24 runs never settled).
AZIMUTHS_DEG = (37.0, 115.0, 93.0)
VERTICES = (317, 1343, 4000, 16000)
DTS = (1.0 / 240.0, 1.0 / 60.0, 1.0 / 5.0)
VOLUME = 3e-4          # m^3 of the pile and spike presets
CYLINDER_RADIUS = 0.03  # m


def initial(name, container):
    """The ``initial`` field of a scene dict for scene ``name`` on ``container``."""
    kind, p = SCENES[name]
    if kind == "pile":
        return {"preset": "pile", "volume": VOLUME, "angle_deg": p}
    if kind == "spike":
        return {"preset": "spike", "volume": VOLUME}
    if kind == "cylinder":
        return {"heights": scenes.cylinder(container, CYLINDER_RADIUS, p)}
    if kind == "cliff":
        return {"heights": scenes.cliff(container, p)}
    if kind == "notch":
        return {"heights": scenes.notch(container, p, 4 * container.resolution)}
    return {"heights": scenes.noise(container, p)}


def container_spec(shape: str) -> dict:
    """The ``container`` entry of a scene dict: {} for the default skillet, else the regular
    polygon ``shape`` of :data:`POLYGONS`."""
    if shape == "skillet":
        return {}
    corners, turn = POLYGONS[shape]
    angles = [math.radians(turn) + 2.0 * math.pi * k / corners for k in range(corners)]
    return {"container": {"shape": "polygon", "vertices": [
        [POLYGON_RADIUS * math.cos(a), POLYGON_RADIUS * math.sin(a)] for a in angles]}}


def run_simulator(method: str, vertices: int, name: str, shape: str = "skillet"):
    """A Simulator of ``method`` (a key of METHODS) with initial scene ``name`` on the pan
    ``shape`` (:func:`container_spec`) at the cell size of ``vertices`` skillet vertices."""
    pan = {**container_spec(shape), "resolution": resolution_for_vertices(vertices)[0]}
    probe = Scene.from_dict({**pan, "initial": {"preset": "none"}}).container
    return Simulator({**METHODS[method], **pan, "initial": initial(name, probe)})


def runs(quick: bool = False):
    """(vertices, scene, tilt_deg, dt, shape, azimuth_deg) of every run: on the skillet, all
    scenes and tilts (about y) at 317 and 1,343 vertices and dt 1/60 s; every dt at 1,343
    vertices (tilts 0 and 45); the finer grids at tilts 0 and 45 for a few scenes; on each
    polygon, a few scenes tilted 25 and 50 deg towards each of AZIMUTHS_DEG at the cell size
    of 1,343 vertices. ``quick``: a handful."""
    dt60 = 1.0 / 60.0
    if quick:
        return [(317, s, t, dt60, "skillet", 0.0) for s in ("cylinder0.3", "cliff")
                for t in (0.0, 45.0)] + [(317, "pile89", 50.0, dt60, "triangle", 115.0)]
    out = [(n, s, t, dt60) for n in VERTICES[:2] for s in SCENES for t in TILTS_DEG]
    out += [(1343, s, t, dt) for dt in DTS if dt != dt60 for s in SCENES for t in (0.0, 45.0)]
    out += [(n, s, t, dt60) for n in VERTICES[2:]
            for s in ("pile89", "cylinder0.3", "cylinder3", "cliff", "noise") for t in (0.0, 45.0)]
    out = [r + ("skillet", 0.0) for r in out]
    out += [(1343, s, t, dt60, shape, az) for shape in POLYGONS for az in AZIMUTHS_DEG
            for s in ("pile89", "cylinder3", "cliff", "noise") for t in (25.0, 50.0)]
    return out


def run_physics(method: str = "default", quick: bool = False, log=None) -> list:
    """One row per run (:func:`runs`) of ``method``: the classify row plus "method",
    "vertices", "scene", "tilt_deg", "dt"."""
    say = log or (lambda *_: None)
    rows = []
    for n, name, tilt, dt, shape, azimuth in runs(quick):
        sim = run_simulator(method, n, name, shape)
        r = classify(sim, dt=dt, tilt_deg=tilt, azimuth_deg=azimuth)
        r.update({"method": method, "vertices": sim.container.n_cells, "scene": name,
                  "tilt_deg": tilt, "dt": dt, "shape": shape, "azimuth_deg": azimuth})
        rows.append(r)
        say(f"{method:8s} {shape:8s} {n:6d} {name:12s} tilt {tilt:4.0f} to {azimuth:3.0f} "
            f"dt {dt:.4f}: {r['label']:11s} "
            f"held {r['held_slope_deg'] or 0:5.1f} level {r['max_slope16_deg']:5.1f} deg, "
            f"settled in {r['settle_s']:.2f} s, {r['seconds']:.1f} s wall")
    return rows


#: The pan of the equilibrium runs: side (m) and wall height (m); scenes well clear of the walls.
EQ_PAN_SIDE = 0.3
EQ_WALL_HEIGHT = 0.2
EQ_COLUMN_RADIUS = 0.04     # m, the cylinders' radius (height = aspect * radius)
EQ_CLIFF_HEIGHT = 0.03      # m
#: The equilibrium scenes (:func:`equilibrium_case`).
EQ_SCENES = ("cylinder0.3", "cylinder1", "cylinder3", "cliff", "spike")


def equilibrium_pan(cells: int) -> dict:
    """Scene fields of the equilibrium runs' square pan (EQ_PAN_SIDE, EQ_WALL_HEIGHT) gridded
    ``cells`` x ``cells``."""
    return scenes.square_pan(EQ_PAN_SIDE, cells, wall_height=EQ_WALL_HEIGHT)


def equilibrium_case(name, container, angle_deg):
    """(``initial`` entry of a scene dict, analytic least-motion equilibrium (ny, nx), m) of
    equilibrium scene ``name`` on ``container`` at the angle of repose ``angle_deg`` (deg)
    (:mod:`gib_ros.eval.equilibria`): "cylinder<aspect>" a column of radius
    EQ_COLUMN_RADIUS and height aspect * radius -> the frustum or cone; "cliff" a layer
    EQ_CLIFF_HEIGHT thick on the -x half -> the ramp through mid-height; "spike" VOLUME on
    the centre cell(s) -> the cone."""
    from ..eval import equilibria as eq
    if name.startswith("cylinder"):
        height = float(name[len("cylinder"):]) * EQ_COLUMN_RADIUS
        return ({"heights": eq.column(container, EQ_COLUMN_RADIUS, height)},
                eq.cylinder(container, EQ_COLUMN_RADIUS, height, angle_deg))
    if name == "cliff":
        return ({"heights": eq.layer(container, EQ_CLIFF_HEIGHT, (1.0, 0.0))},
                eq.cliff(container, EQ_CLIFF_HEIGHT, angle_deg, (1.0, 0.0)))
    if name == "spike":
        return {"preset": "spike", "volume": VOLUME}, eq.cone(container, VOLUME, angle_deg)
    raise ValueError(f"equilibrium scene: unknown {name!r}; known: {EQ_SCENES}")


def equilibrium_measures(h, ref, container) -> dict:
    """How close settled heights ``h`` (ny, nx, m) are to the equilibrium ``ref``:
    {"l1": sum |h - ref| / sum ref (L1 / volume), "steepest_deg" (metrics.max_slope_deg, 16
    neighbours, level: a face's true slope whatever its direction), "symmetry"
    (metrics.symmetry_error)}."""
    from ..eval.metrics import max_slope_deg, symmetry_error
    h = np.asarray(h)
    return {"l1": float(np.abs(h - ref).sum() / ref.sum()),
            "steepest_deg": max_slope_deg(h, container.mask, container.resolution),
            "symmetry": symmetry_error(h)}


def settle_level(sim, dt: float, max_s: float = 20.0) -> float:
    """Step ``sim`` level with frames of ``dt`` (s) until it is settled (Simulator.settled)
    or ``max_s`` simulated seconds passed; returns the simulated seconds."""
    t = 0.0
    while t < max_s and not sim.settled:
        sim.step(dt=dt)
        t += dt
    return t


def equilibria_rows(grids=(64, 128), dts=(1.0 / 240.0, 1.0 / 30.0), log=None) -> list:
    """The default model against the analytic least-motion equilibria
    (:mod:`gib_ros.eval.equilibria`) on a 0.3 m square pan with 0.2 m walls: cylinders of
    radius 0.04 m and aspect 0.3, 1 and 3, a cliff 0.03 m high, and a 3e-4 m^3 spike, each
    settled at each dt (the spike at 1/60 s). Rows: {"scene", "cells", "dt", "l1" (L1 /
    volume), "settle_s" (simulated), "steepest_deg", "symmetry"}."""
    angle = Scene.from_dict({}).material.angle_of_repose_deg
    rows = []
    for n in grids:
        pan = equilibrium_pan(n)
        c = Scene.from_dict({**pan, "initial": {"preset": "none"}}).container
        runs = [(name, *equilibrium_case(name, c, angle), dt) for name in EQ_SCENES
                if name != "spike" for dt in dts]
        runs.append(("spike", *equilibrium_case("spike", c, angle), 1.0 / 60.0))
        for name, init, ref, dt in runs:
            sim = Simulator({**pan, "initial": init})
            t = settle_level(sim, dt)
            rows.append({"scene": name, "cells": n * n, "dt": dt, "settle_s": t,
                         "settled": sim.settled, **equilibrium_measures(sim.heights, ref, c)})
            if log:
                r = rows[-1]
                log(f"{name:12s} {n}^2 dt {dt:.4f}: L1 {r['l1']:.4f}, settled in "
                    f"{r['settle_s']:.2f} s, steepest {r['steepest_deg']:.2f} deg, "
                    f"symmetry {r['symmetry']:.4f}")
    return rows


def summary(rows) -> dict:
    """Counts of labels and the worst figures over ``rows``."""
    labels = {}
    for r in rows:
        labels[r["label"]] = labels.get(r["label"], 0) + 1
    held = [r["held_slope_deg"] for r in rows if r["held_slope_deg"] is not None]
    return {"runs": len(rows), "labels": labels,
            "steepest_level_deg": max(r["max_slope_deg"] for r in rows),
            "steepest_level16_deg": max(r["max_slope16_deg"] for r in rows),
            "steepest_held_deg": max(held) if held else None,
            "worst_volume_drift": max(r["volume_drift"] for r in rows),
            "slowest_settle_s": max(r["settle_s"] for r in rows),
            "slope_tolerance_deg": SLOPE_TOL_DEG}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_ros.bench.physics",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a handful of runs")
    parser.add_argument("--json", action="store_true", help="rows and summary as JSON on stdout")
    parser.add_argument("--method", default="default", choices=sorted(METHODS))
    parser.add_argument("--equilibria", action="store_true",
                        help="also the default model against the analytic equilibria")
    args = parser.parse_args(argv)
    log = (lambda s: print(s, file=sys.stderr, flush=True))
    rows = run_physics(args.method, args.quick, log=log)
    extra = {"equilibria": equilibria_rows(log=log)} if args.equilibria else {}
    return report(rows, args.json, **extra)


def report(rows, as_json: bool, **extra) -> int:
    """Print a check's rows: {"summary", "rows", **extra} as JSON on stdout with ``as_json``,
    else the summary alone; returns the exit code, 0 when every run is stable, else 1."""
    out = {"summary": summary(rows), "rows": rows, **extra}
    if as_json:
        json.dump(out, sys.stdout, indent=1, default=float)
        sys.stdout.write("\n")
    else:
        print(json.dumps(out["summary"], indent=1))
    return 0 if set(out["summary"]["labels"]) <= {"stable"} else 1


if __name__ == "__main__":
    sys.exit(main())
