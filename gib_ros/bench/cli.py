"""gib_bench: speed of the simulator beside the paper's Table I, and the figures issue 4 asks for.

    gib_bench                 Table I: steps/s of both models at 317, 529, 901, 1343 vertices
    gib_bench --json          the same (plus idle cost and scaling) as one JSON object on stdout
    gib_bench --node          adds pose-in -> height-field-out latency of the ROS node
                              (``node``: 1343 vertices; ``node_by_size``: 1343 and 16,384)
    gib_bench --no-table      skips Table I, the idle cost and the scaling (the tool row
                              still runs)
    gib_bench --chart         adds the speed-against-accuracy chart and the stability map
                              (PNGs in docs/), and with the large pan its frames
                              (large_pan_frames.png)
    gib_bench --quick         fewer frames (a smoke run; the figures are noisier; charts to a
                              temp dir)
    A full run (no --quick) also gives settle, large and start; in a --quick run each
    only with its flag:
    gib_bench --settle        adds time to settle: the default model against the reference
                              solver, spike / column / cliff on 64^2, 128^2, 256^2 cells
                              (--quick: 64^2), with L1 to the analytic equilibrium and the
                              steepest face (gib_ros.bench.settle_speed)
    gib_bench --large         adds frames/s and the awake fraction on a 256 x 256 pan while
                              a heap collapses and slides (gib_ros.bench.large_pan; --quick:
                              0.5 s instead of 3 s)
    gib_bench --start         adds start-up: a fresh process from import through the
                              warm-up to the first frame, with numba's cache empty and
                              filled (gib_ros.bench.startup)

``gib_bench --json --no-table --settle --large --start --node`` gives the issue 9 figures
alone. ``settle`` and ``large`` compile (or load) the kernels first (gib_ros.core.warm_up, as
the node does before its first pose) and time what follows; ``start`` measures exactly that
cost, in child processes.

Method (Table I): a round skillet (r = 0.13 m) of fried rice gridded so that it has the
paper's vertex count, a 5e-4 m^3 heap, and a scripted tilt that swings the skillet past
the friction angle (roll 26 sin(2 pi t / 2 s) degrees, pitch 12 cos(...)) so that the GIB
slides and collapses in most frames; the scene restarts every 600 frames. Both models run
in turns of 100 frames, side by side in one process on one core, so machine noise hits
both alike. ``active_fraction`` is the share of timed frames in which a collapse moved
material. The paper's FPS (Core i5-2400, with rendering) is a rough anchor, not a like-for-
like comparison.

Tool (issue 11, the ``tool`` row): the default skillet gridded to 16,384 vertices, a level
3e-4 m^3 layer (5.6 mm), the default blade (8 cm x 2 mm, edge on the bottom) dragged to and
fro along x through the centre at TOOL_SPEED between x = +-TOOL_REACH; every frame pushes.
``frames_per_s`` counts whole frames (every stage), ``swept_cells_per_frame`` the cells the
push visited.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

from gib_ros.core import Simulator, gravity_from_quaternion, quaternion_from_tilt
from gib_ros.eval.stability import METHODS

TABLE1 = [(317, 1015), (529, 620), (901, 393), (1343, 203)]
MODELS = tuple(METHODS)
RESTART_FRAMES = 600
TURN_FRAMES = 100
DT = 1.0 / 60.0
#: The tool row: vertices of the pan, the blade's speed (m/s) and its turning points (m).
TOOL_VERTICES = 16384
TOOL_SPEED = 0.1
TOOL_REACH = 0.09


def resolution_for(vertices: int) -> tuple:
    """(cell size m, vertices) of the default skillet closest to ``vertices`` cells inside."""
    from gib_ros.bench.accuracy import resolution_for_vertices
    return resolution_for_vertices(vertices)


def swing_gravity(frame: int) -> np.ndarray:
    """The scripted tilt of the Table I run (see the module docstring)."""
    t = frame * DT
    w = 2.0 * math.pi * t / 2.0
    return gravity_from_quaternion(*quaternion_from_tilt(26.0 * math.sin(w), 12.0 * math.cos(w)))


class _Run:
    """One method (a key of METHODS) at one size, stepped in turns."""

    def __init__(self, model: str, resolution: float):
        self.sim = Simulator({**METHODS[model], "resolution": resolution})
        self.frame = 0
        self.frames = 0
        self.seconds = 0.0
        self.active = 0
        self.gravities = [swing_gravity(k) for k in range(RESTART_FRAMES)]

    def turn(self, n: int, timed: bool = True):
        sim, grav = self.sim, self.gravities
        active = 0
        t0 = time.perf_counter()
        for _ in range(n):
            if self.frame == RESTART_FRAMES:
                sim.reset()
                self.frame = 0
            res = sim.step(gravity=grav[self.frame], dt=DT)
            active += res.collapsed_volume > 0.0 or res.avalanche_volume > 0.0
            self.frame += 1
        elapsed = time.perf_counter() - t0
        if timed:
            self.frames += n
            self.seconds += elapsed
            self.active += active


def table1(frames_per_model: int = 1500, log=None) -> list:
    """Rows {vertices, model, resolution, steps_per_s, paper_fps, ratio, active_fraction}."""
    rows = []
    for vertices, paper_fps in TABLE1:
        dx, n = resolution_for(vertices)
        runs = {m: _Run(m, dx) for m in MODELS}
        for run in runs.values():
            run.turn(60, timed=False)                      # warm-up
        while min(r.frames for r in runs.values()) < frames_per_model:
            for run in runs.values():
                run.turn(TURN_FRAMES)
        for model, run in runs.items():
            sps = run.frames / run.seconds
            rows.append({"vertices": n, "model": model, "default": model == "default",
                         "resolution": dx, "steps_per_s": sps,
                         "paper_fps": paper_fps, "ratio": sps / paper_fps,
                         "active_fraction": run.active / run.frames, "frames": run.frames})
            if log:
                log(f"{n:5d} vertices  {model:5s}  {sps:9.0f} steps/s  paper {paper_fps:5d} FPS  "
                    f"ratio {sps / paper_fps:6.2f}  "
                    f"collapse active in {100 * run.active / run.frames:3.0f}% of frames")
    return rows


def idle_cost(frames: int = 3000) -> dict:
    """Cost of a step on a settled pile in a still container, as a fraction of an active step.

    Active: the Table I swing at 317 vertices (proposed model). Idle: the same skillet after
    the default heap has settled on a level container. Timed in alternating turns.
    """
    dx, n = resolution_for(317)
    active = _Run("ts", dx)
    idle = Simulator({"resolution": dx})
    for _ in range(2000):
        if not idle.step().moved:
            break
    level = np.array([0.0, 0.0, -1.0])
    idle_s = 0.0
    idle_frames = 0
    active.turn(60, timed=False)
    while idle_frames < frames:
        active.turn(TURN_FRAMES)
        t0 = time.perf_counter()
        for _ in range(TURN_FRAMES):
            idle.step(gravity=level, dt=DT)
        idle_s += time.perf_counter() - t0
        idle_frames += TURN_FRAMES
    idle_step = idle_s / idle_frames
    active_step = active.seconds / active.frames
    return {"vertices": n, "idle_step_us": idle_step * 1e6, "active_step_us": active_step * 1e6,
            "idle_fraction": idle_step / active_step}


def scaling(radii=(0.065, 0.13, 0.26, 0.52), resolution=0.01, rounds: int = 6) -> list:
    """Steps/s of one fixed collapsing pile (a 1e-4 m^3 spike, proposed model) in ever
    larger round containers at a fixed cell size: does the work follow the moving area?"""
    rows = []
    for radius in radii:
        sim = Simulator({"container": {"shape": "circle", "radius": radius, "sides": 64},
                         "resolution": resolution, "initial": {"preset": "spike", "volume": 1e-4}})
        frames = 0
        seconds = 0.0
        for _ in range(rounds):
            sim.reset()
            t0 = time.perf_counter()
            for _ in range(60):
                sim.step(dt=DT)
            seconds += time.perf_counter() - t0
            frames += 60
        rows.append({"container_radius_m": radius, "vertices": sim.container.n_cells,
                     "steps_per_s": frames / seconds})
    return rows


def tool_push(frames: int = 600, vertices: int = TOOL_VERTICES) -> dict:
    """Frames/s while the blade pushes a level layer (module docstring, the tool row)."""
    dx, n = resolution_for(vertices)
    sim = Simulator({"resolution": dx, "initial": {"preset": "flat", "volume": 3e-4}})
    x, direction = -TOOL_REACH, 1.0

    def frame():
        nonlocal x, direction
        x += direction * TOOL_SPEED * DT
        if abs(x) > TOOL_REACH:
            direction = -direction
        sim.set_tool_pose(x, 0.0)
        return sim.step(dt=DT)

    for _ in range(60):                                   # warm-up (and the first berm)
        frame()
    swept = 0
    pushed = 0.0
    t0 = time.perf_counter()
    for _ in range(frames):
        res = frame()
        swept += res.swept_cells
        pushed += res.pushed_volume
    seconds = time.perf_counter() - t0
    return {"vertices": n, "resolution": dx, "frames": frames,
            "frames_per_s": frames / seconds, "swept_cells_per_frame": swept / frames,
            "pushed_m3_per_frame": pushed / frames,
            "volume_drift": (sim.volume + sim.spilled - sim.initial_volume)
            / sim.initial_volume}


#: Sizes (vertices) of node_by_size; the first is the one the ``node`` figure reports.
NODE_SIZES = (1343, 16384)


def node_latency(samples: int = 400, vertices: int = 1343, marker_rate_hz=None) -> dict:
    """Pose in -> height field out, in one process (the ROS node on the default skillet
    gridded to about ``vertices`` cells, every other parameter at its default; in particular
    gib/markers at the node's default ``marker_rate_hz`` (gib_ros.ros.params), from its own
    timer, so a marker build now and then lands inside a sample: it shows in the p99, as in
    a real node). Both nodes spin on the executor every gib_ros node spins on
    (:func:`gib_ros.ros.rosutil.make_executor`). The row reports the ``marker_rate_hz``
    used."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import Image

    from gib_ros.ros.rosutil import make_executor
    from gib_ros.ros.simulator_node import QOS_FIELD, QOS_POSE, make_simulator_node

    dx, n = resolution_for(vertices)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        params = {"resolution": dx, "step_on_pose": True, "rate_hz": 60.0, "keepalive_s": 1000.0}
        if marker_rate_hz is not None:
            params["marker_rate_hz"] = marker_rate_hz
        node = make_simulator_node(params, context=context)
        node.pause_timer()        # steps come from the poses only (dt = 1 / 60 s each)
        marker_rate_hz = node.values["marker_rate_hz"]
        client = rclpy.create_node("gib_bench_client", context=context)
        received = []
        client.create_subscription(Image, "gib/height_field",
                                   lambda m: received.append(time.perf_counter()), QOS_FIELD)
        pub = client.create_publisher(PoseStamped, "container/pose", QOS_POSE)
        executor = make_executor(context)
        executor.add_node(node)
        executor.add_node(client)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 or node.count_publishers("container/pose") == 0:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("the bench client did not match the node in 10 s")
        latencies = []
        lost = 0
        for k in range(samples + 20):
            roll = 22.0 * math.sin(2.0 * math.pi * k / 60.0)
            q = quaternion_from_tilt(roll, 8.0)
            msg = PoseStamped()
            msg.header.frame_id = "world"
            (msg.pose.orientation.x, msg.pose.orientation.y,
             msg.pose.orientation.z, msg.pose.orientation.w) = q
            before = len(received)
            t0 = time.perf_counter()
            pub.publish(msg)
            limit = t0 + 1.0
            while len(received) == before and time.perf_counter() < limit:
                executor.spin_once(timeout_sec=0.001)
            if len(received) == before:
                lost += 1
                continue
            if k >= 20:                                     # the first ones warm the caches
                latencies.append((received[before] - t0) * 1e3)
        executor.shutdown()
        node.destroy_node()
        client.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    lat = np.array(latencies)
    return {"vertices": n, "samples": int(lat.size), "lost": lost,
            "latency_ms_p50": float(np.percentile(lat, 50)),
            "latency_ms_p99": float(np.percentile(lat, 99)),
            "latency_ms_max": float(lat.max()), "marker_rate_hz": marker_rate_hz}


def node_by_size(samples: int = 400, sizes=None, log=None) -> list:
    """node_latency rows at each of ``sizes`` (vertices; default NODE_SIZES)."""
    rows = []
    for vertices in NODE_SIZES if sizes is None else sizes:
        rows.append(node_latency(samples=samples, vertices=vertices))
        if log:
            n = rows[-1]
            log(f"node at {n['vertices']} vertices: pose -> height field "
                f"p50 {n['latency_ms_p50']:.2f} ms, p99 {n['latency_ms_p99']:.2f} ms "
                f"({n['samples']} samples, {n['lost']} lost, markers at "
                f"{n['marker_rate_hz']:g} Hz)")
    return rows


def chart_folder(quick: bool) -> str:
    """Where ``--chart`` writes its PNGs: docs/ (the README's pictures), or for a quick run
    a new temporary folder, so that a smoke run never replaces them."""
    import tempfile
    return tempfile.mkdtemp(prefix="gib_bench_") if quick else "docs"


def charts(quick: bool, log=None) -> dict:
    """The speed-against-accuracy chart and the stability map (issue 4), rows for the JSON,
    written to :func:`chart_folder`."""
    from gib_ros.bench.accuracy import run_accuracy, write_chart
    from gib_ros.bench.stability import run_stability, write_stability_map
    out = chart_folder(quick)
    accuracy = run_accuracy(quick=quick, log=log)
    write_chart(accuracy, f"{out}/speed_vs_accuracy.png")
    stability = run_stability(quick=quick, log=log)
    write_stability_map(stability, f"{out}/stability_map.png")
    if log:
        log(f"wrote {out}/speed_vs_accuracy.png and {out}/stability_map.png")
    return {"accuracy": accuracy, "stability": stability}


def large_grid_figures(args, out: dict, log) -> None:
    """The figures of issue 9 into ``out``: ``settle`` (rows), ``large`` and ``start`` (see
    the modules named in the module docstring); all of them in a full run, in a --quick run
    the ones the flags ask for."""
    full = not args.quick
    if args.settle or full:
        from gib_ros.bench.settle_speed import GRIDS, QUICK_GRIDS, settle_rows
        out["settle"] = settle_rows(QUICK_GRIDS if args.quick else GRIDS, log=log)
    if args.large or full:
        from gib_ros.bench.large_pan import chart_title, large_pan, write_frame_chart
        trace = [] if args.chart else None
        out["large"] = large_pan(quick=args.quick, log=log, trace=trace)
        if args.chart:                     # the run's frames: large_pan_frames.png
            path = write_frame_chart(trace, f"{chart_folder(args.quick)}/large_pan_frames.png",
                                     chart_title(out["large"]))
            if log:
                log(f"wrote {path}")
    if args.start or full:
        from gib_ros.bench.startup import start_times
        out["start"] = start_times(log=log)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gib_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--node", action="store_true", help="also measure the ROS node's latency")
    parser.add_argument("--chart", action="store_true",
                        help="also write docs/speed_vs_accuracy.png and docs/stability_map.png")
    parser.add_argument("--quick", action="store_true", help="fewer frames, for a smoke run")
    parser.add_argument("--no-table", action="store_true", help="skip the Table I timing")
    parser.add_argument("--settle", action="store_true",
                        help="also time to settle against the reference (issue 9)")
    parser.add_argument("--large", action="store_true",
                        help="also frames/s on a 256 x 256 pan (issue 9)")
    parser.add_argument("--start", action="store_true",
                        help="also start-up with an empty and a filled kernel cache (issue 9)")
    args = parser.parse_args(argv)
    log = ((lambda s: print(s, file=sys.stderr, flush=True)) if args.json
           else (lambda s: print(s, flush=True)))
    out = {"machine": {"python": platform.python_version(), "numpy": np.__version__,
                       "processor": platform.processor() or platform.machine(), "cores_used": 1}}
    if not args.no_table:
        log("Table I: steps per second, both models side by side "
            "(paper: Core i5-2400, with rendering)")
        out["table1"] = table1(frames_per_model=300 if args.quick else 1500, log=log)
        idle = idle_cost(frames=500 if args.quick else 3000)
        out["idle"] = idle
        out["idle_fraction"] = idle["idle_fraction"]
        log(f"idle step {idle['idle_step_us']:.1f} us vs active {idle['active_step_us']:.1f} us: "
            f"idle fraction {idle['idle_fraction']:.3f}")
        out["scaling"] = scaling(rounds=2 if args.quick else 6)
        for row in out["scaling"]:
            log(f"fixed pile, container r = {row['container_radius_m']:.3f} m "
                f"({row['vertices']} vertices): {row['steps_per_s']:.0f} steps/s")
    out["tool"] = tool_push(frames=120 if args.quick else 600)
    t = out["tool"]
    log(f"tool: blade pushing in a {t['vertices']}-vertex pan: {t['frames_per_s']:.0f} frames/s, "
        f"{t['swept_cells_per_frame']:.1f} cells swept a frame")
    if args.node:
        out["node_by_size"] = node_by_size(samples=100 if args.quick else 400, log=log)
        out["node"] = out["node_by_size"][0]
    large_grid_figures(args, out, log)
    if args.chart:
        out.update(charts(args.quick, log=log))
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
