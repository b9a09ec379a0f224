"""gib_bench runs and prints the JSON the issues name (a smoke run; speed is not asserted)."""
import json
import math

import numpy as np
import pytest

from gib_ros.bench import cli


def test_gib_bench_json_has_the_table1_rows_and_idle_fraction(capsys):
    assert cli.main(["--json", "--quick"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["table1"]
    assert {(r["model"], r["paper_fps"]) for r in rows} == {
        (m, f) for m in ("default", "ts", "local") for f in (1015, 620, 393, 203)}
    assert all(r["default"] == (r["model"] == "default") for r in rows)
    for r in rows:
        assert r["steps_per_s"] > 0 and r["ratio"] == r["steps_per_s"] / r["paper_fps"]
        assert 0.0 <= r["active_fraction"] <= 1.0
    assert abs(rows[0]["vertices"] - 317) <= 3
    assert 0.0 < out["idle_fraction"] < 1.0
    assert [s["vertices"] for s in out["scaling"]] == sorted(s["vertices"] for s in out["scaling"])


def test_gib_bench_json_has_the_tool_row(capsys):
    assert cli.main(["--json", "--quick", "--no-table"]) == 0
    tool = json.loads(capsys.readouterr().out)["tool"]
    assert abs(tool["vertices"] - cli.TOOL_VERTICES) <= 0.01 * cli.TOOL_VERTICES
    assert tool["frames_per_s"] > 0.0
    assert tool["swept_cells_per_frame"] > 0.0 and tool["pushed_m3_per_frame"] > 0.0
    assert abs(tool["volume_drift"]) < 1e-9


def test_settle_rows_cover_the_scenes_models_and_quick_grid(capsys):
    from gib_ros.bench.settle_speed import QUICK_GRIDS, REPEAT_BELOW_S, REPEATS, SCENES
    assert cli.main(["--json", "--quick", "--no-table", "--settle"]) == 0
    rows = json.loads(capsys.readouterr().out)["settle"]
    assert {(r["scene"], r["cells"], r["model"]) for r in rows} == {
        (s, n * n, m) for s in SCENES for n in QUICK_GRIDS for m in ("default", "reference")}
    for r in rows:
        assert isinstance(r["frames"], int) and r["frames"] > 0
        assert r["settled"] is True
        for key in ("seconds", "steepest_deg", "l1"):
            assert isinstance(r[key], float) and math.isfinite(r[key]) and r[key] >= 0.0
        assert 0.0 < r["steepest_deg"] < 90.0 and r["l1"] < 1.0
        # a short settle is timed as the fastest of REPEATS runs, a long one once
        assert (r["runs"] == REPEATS
                or (r["runs"] == 1 and r["seconds"] >= REPEAT_BELOW_S)), r


def test_large_pan_figures(monkeypatch, capsys):
    from gib_ros.bench import large_pan
    assert large_pan.CELLS ** 2 == 65536
    monkeypatch.setattr(large_pan, "CELLS", 48)          # the keys, not the size, are tested
    assert cli.main(["--json", "--quick", "--no-table", "--large"]) == 0
    r = json.loads(capsys.readouterr().out)["large"]
    assert r["cells"] == 48 * 48 and r["model"] == "default"
    assert r["frames"] > 0 and r["frames_per_s"] > 0.0
    assert 0.0 < r["active_fraction"] <= 1.0 and 0.0 < r["moving_fraction"] <= 1.0
    assert 0.0 <= r["spilled_fraction"] <= 1.0
    assert 0.0 < r["p99_frame_ms"] <= r["max_frame_ms"] <= 1e3 * r["seconds"]
    assert r["rest_s"] is None                           # 0.5 s: the heap still slides
    assert r["shape_s"] is None                          # not asked for
    from gib_ros.core import STAGES                      # where the time went
    assert tuple(r["stage_ms"]) == STAGES and r["stage_ms"]["avalanche"] > 0.0
    assert sum(r["stage_ms"].values()) <= 1e3 * r["seconds"] / r["frames"]
    assert r["cell_substeps"] > 0 and r["ns_per_cell_substep"] > 0.0
    assert r["sweep_ns_per_cell"] > 0.0
    assert r["floor_frames_per_s"] == pytest.approx(
        r["frames"] / (1e-9 * r["sweep_ns_per_cell"] * r["cell_substeps"]))


def test_the_floor_sweep_finds_the_cells_with_a_pair_over_threshold():
    """The large pan's floor (one look at each listed cell's pairs) does the look: it counts
    the listed cells with an excess phi_i - phi_k - T_o over the tolerance, as numpy does."""
    from gib_ros.bench.large_pan import _pair_sweep
    rng = np.random.default_rng(3)
    n, k = 500, 16
    nb = rng.integers(0, n, size=(n, k)).astype(np.int32)
    phi, thr = rng.random(n), rng.random(k) * 0.5
    cells = rng.choice(n, 200, replace=False).astype(np.int64)
    excess = (phi[cells, None] - phi[nb[cells]] - thr[None, :]).max(axis=1)
    for tol in (0.0, 0.1, 0.4):
        assert _pair_sweep(cells, nb, phi, thr, tol) == int(np.count_nonzero(excess > tol))


def test_large_pan_held_until_the_gib_rests():
    """The held heap comes to rest within the run; it reaches its final shape (within 1 %)
    before it rests, and in about the same time on 24^2 and 48^2 cells (0.77 and 0.88 s
    measured; 2.85 and 5.3 s when a held column levelled on with the one behind it, the
    time doubling at every halving of the cell)."""
    from gib_ros.bench import large_pan
    out = large_pan.large_pan(cells=24, hold_s=20.0, shape=True)
    duration = large_pan.RAMP_S + 20.0
    assert out["rest_s"] is not None and large_pan.RAMP_S < out["rest_s"] <= duration + 1e-9
    assert out["frames"] == round(duration / large_pan.DT)
    assert 0.0 < out["shape_s"] <= out["rest_s"]
    finer = large_pan.large_pan(cells=48, hold_s=20.0, shape=True)
    assert finer["shape_s"] < 1.3 * out["shape_s"], (out["shape_s"], finer["shape_s"])
    with pytest.raises(SystemExit):
        large_pan.main(["--cells", "1"])


def test_large_pan_draws_every_frame(monkeypatch, tmp_path, capsys):
    from gib_ros.bench import large_pan
    monkeypatch.setattr(large_pan, "CELLS", 48)
    trace = []
    out = large_pan.large_pan(quick=True, trace=trace)
    assert len(trace) == out["frames"]
    assert [r["t_s"] for r in trace] == sorted(r["t_s"] for r in trace)
    assert sum(r["ms"] for r in trace) == pytest.approx(1e3 * out["seconds"])
    assert any(r["collapse"] for r in trace) and any(r["substeps"] > 0 for r in trace)
    png = tmp_path / "frames.png"
    assert large_pan.main(["--quick", "--chart", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # gib_bench --chart draws the frames of its own large-pan run (quick: not into docs/)
    monkeypatch.setattr(cli, "charts", lambda quick, log=None: {})
    capsys.readouterr()
    assert cli.main(["--json", "--quick", "--no-table", "--large", "--chart"]) == 0
    wrote = [line.split()[-1] for line in capsys.readouterr().err.splitlines()
             if line.startswith("wrote ") and line.endswith("large_pan_frames.png")]
    assert len(wrote) == 1 and not wrote[0].startswith("docs")
    with open(wrote[0], "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_start_times_in_fresh_processes(capsys):
    assert cli.main(["--json", "--quick", "--no-table", "--start"]) == 0
    r = json.loads(capsys.readouterr().out)["start"]
    assert set(r) == {"cold_s", "warm_s", "warm_up_cold_s", "warm_up_warm_s"}
    assert all(isinstance(v, float) and 0.0 < v < 600.0 for v in r.values())


def test_node_by_size_rows_and_the_node_row(monkeypatch, capsys):
    pytest.importorskip("rclpy")
    monkeypatch.setattr(cli, "NODE_SIZES", (317, 529))   # small grids: the keys are tested
    assert cli.main(["--json", "--quick", "--no-table", "--node"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["node_by_size"]
    assert [abs(r["vertices"] - v) <= 3 for r, v in zip(rows, (317, 529))] == [True, True]
    assert out["node"] == rows[0]
    for r in rows:
        assert r["samples"] > 0 and r["marker_rate_hz"] > 0.0
        assert 0.0 < r["latency_ms_p50"] <= r["latency_ms_p99"] <= r["latency_ms_max"]


def test_the_column_front_run_stops_in_the_granular_time_scale():
    """The calibration run of the avalanche's flow speed (gib_ros.bench.column_front) on a
    coarse grid: the front stops before the field is within 1 % of its shape, which comes
    before the last cell sleeps, all within a few sqrt(H / g) (the figures on finer grids
    are in FLOW_SPEED_COEFFICIENT's note)."""
    from gib_ros.bench.column_front import column_front
    row = column_front(64)
    assert 0.0 < row["front"] < row["within_1pct"] < row["sleep"]
    assert 1.0 < row["within_1pct"] < 5.0


def test_random_pans_draw_the_same_runs_from_a_seed_and_label_them():
    """gib_ros.bench.random_pans: a seed gives the same scenes; every row is a classify row
    with what was drawn (a convex pan of 3 to 8 corners, a tilt towards any azimuth)."""
    import numpy as np

    from gib_ros.bench.random_pans import random_run, run_random
    assert random_run(np.random.default_rng(7)) == random_run(np.random.default_rng(7))
    rows = run_random(runs=3, seed=7, max_time_s=5.0)
    assert [r["run"] for r in rows] == [0, 1, 2]
    for r in rows:
        assert 3 <= r["corners"] <= 8 and 0.0 <= r["azimuth_deg"] < 360.0
        assert r["label"] in ("stable", "no settling")      # 5 s may be short for a drain
        assert abs(r["volume_drift"]) < 1e-9
