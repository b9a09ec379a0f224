"""gib_bench runs and prints the JSON the issues name (a smoke run; speed is not asserted)."""
import json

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
