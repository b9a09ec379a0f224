"""Edges of the core that the mutation runs found unpinned: tipping over (full or empty), the
config search order and its message, the paper's Gaussian TS, the event dicts, short_repr."""
import sys

import numpy as np
import pytest

from gib_ros.core import CollapseEvent, SpillEvent, Simulator, config_files
from gib_ros.core.gravity import TIPPED_OVER_DEG, tilt_angle_deg


@pytest.mark.parametrize("g", [(1.0, 0.0, 0.0), (0.0, -1.0, 0.001), (0.0, 0.0, 1.0)])
def test_tipped_over_everything_pours_out_at_once_and_is_counted(g):
    sim = Simulator({})
    v0 = sim.volume
    assert tilt_angle_deg(g) > TIPPED_OVER_DEG
    res = sim.step(gravity=g)
    assert res.spilled_volume == pytest.approx(v0) and res.volume == 0.0 and res.moved
    assert sim.volume == 0.0 and sim.spilled == pytest.approx(v0) and sim.settled
    assert [type(e) for e in res.events] == [SpillEvent]
    ev = res.events[0].to_dict()
    assert ev["kind"] == "spill" and ev["volume"] == pytest.approx(v0)
    assert ev["total_spilled"] == pytest.approx(v0) and ev["x"] is None
    assert np.all(np.asarray(sim.heights) == 0.0)
    again = sim.step(gravity=g)
    assert again.idle and again.spilled_volume == 0.0 and sim.spilled == pytest.approx(v0)


def test_config_dirs_are_searched_in_their_documented_order(tmp_path, monkeypatch):
    env, ament1, ament2, prefix = (tmp_path / n for n in ("env", "a1", "a2", "prefix"))
    for d in (env, ament1 / "share/gib_ros/config", ament2 / "share/gib_ros/config",
              prefix / "share/gib_ros/config"):
        d.mkdir(parents=True)
    (tmp_path / "missing").mkdir()
    monkeypatch.setenv("GIB_ROS_CONFIG_DIR", str(env))
    monkeypatch.setenv("AMENT_PREFIX_PATH",
                       f"{ament1}:{tmp_path / 'nowhere'}::{ament2}")
    monkeypatch.setattr(sys, "prefix", str(prefix))
    dirs = config_files.config_dirs()
    source = config_files.__file__.rsplit("/gib_ros/", 1)[0] + "/config"
    assert [str(d) for d in dirs] == [str(env), str(ament1 / "share/gib_ros/config"),
                                      str(ament2 / "share/gib_ros/config"),
                                      str(prefix / "share/gib_ros/config"), source]
    (ament2 / "share/gib_ros/config/materials.yaml").write_text("x: {}\n")
    assert config_files.config_path("materials.yaml") == \
        ament2 / "share/gib_ros/config/materials.yaml"
    monkeypatch.delenv("GIB_ROS_CONFIG_DIR")
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert [str(d) for d in config_files.config_dirs()] == [
        str(prefix / "share/gib_ros/config"), source]


def test_the_papers_gaussian_ts_collapses_a_spike_and_keeps_the_volume():
    """surface: gaussian (§III.B as printed): the spike comes down, volume exact; on a level
    pan its TS would lift material around the apex, is refused, and the collapse stops with
    the apex still above the cone's (the ts_collapse docstring measures 5x at 6.5 mm)."""
    spec = {"resolution": 0.0065, "avalanche": False,
            "initial": {"preset": "spike", "volume": 3e-4}}
    cone = Simulator({**spec, "collapse_options": {"surface": "cone"}})
    gauss = Simulator({**spec, "collapse_options": {"surface": "gaussian"}})
    top = gauss.heights.max()
    for sim in (cone, gauss):
        for _ in range(200):
            sim.step()
        assert sim.volume == pytest.approx(sim.initial_volume, rel=1e-12)
    assert gauss.heights.max() < 0.2 * top
    assert gauss.heights.max() > 2.0 * cone.heights.max()
    assert np.count_nonzero(gauss.heights) > np.count_nonzero(cone.heights)


def test_tipping_an_empty_container_reports_no_spill():
    sim = Simulator({"initial": {"preset": "none"}})
    res = sim.step(gravity=(0.0, 0.0, 1.0))
    assert res.events == [] and res.spilled_volume == 0.0 and not res.moved
    assert sim.spilled == 0.0 and sim.settled


def test_event_dicts_share_their_keys_and_are_json_ready():
    """A spill event's dict has a collapse event's keys plus total_spilled; a missing or
    non-finite ratio is None (the conventional model has no R)."""
    import json
    base = dict(x=0.1, y=-0.2, apex_height=0.05, radius=0.02, volume=1e-6, steps=3,
                model="local")
    local = CollapseEvent(ratio=None, **base).to_dict()
    assert local["ratio"] is None and local["kind"] == "collapse"
    assert {**base, "ratio": None, "kind": "collapse"} == local
    for bad in (float("nan"), float("inf")):
        assert CollapseEvent(ratio=bad, **base).to_dict()["ratio"] is None
    assert CollapseEvent(ratio=0.5, **base).to_dict()["ratio"] == 0.5
    spill = SpillEvent(volume=2e-6, total_spilled=3e-6, model="ts").to_dict()
    assert set(spill) == set(local) | {"total_spilled"}
    assert spill["kind"] == "spill" and spill["steps"] == 1
    assert all(spill[k] is None for k in ("x", "y", "apex_height", "radius", "ratio"))
    json.dumps(local, allow_nan=False)
    json.dumps(spill, allow_nan=False)


def test_a_config_file_with_no_config_directory_at_all_says_so(monkeypatch):
    monkeypatch.setattr(config_files, "config_dirs", lambda: [])
    with pytest.raises(FileNotFoundError, match=r"'x\.yaml'.*\(no config directory found\)$"):
        config_files.config_path("x.yaml")


def test_short_repr_cuts_long_values_to_the_limit_and_survives_a_bad_repr():
    from gib_ros.core.validate import short_repr

    class Hostile:
        def __repr__(self):
            raise RuntimeError("no")

    assert short_repr([1, 2]) == "[1, 2]"
    assert short_repr("a" * 8, limit=10) == repr("a" * 8)           # exactly 10: kept
    cut = short_repr("a" * 9, limit=10)
    assert cut == "'aaaaaa..." and len(cut) == 10
    assert len(short_repr(list(range(1000)))) == 80
    assert short_repr(Hostile()) == "<Hostile>"


def test_heights_read_every_frame_follow_a_film_whose_volume_rounds_to_zero():
    """A film of 5e-324 m over the whole skillet, tilted at once to 60 deg: a frame that
    moves only such heights reports moved=False (its volume times the cell area is 0), yet
    the (rows, cols) mirror read every frame stays the state's (it was rebuilt only after
    frames that moved, and showed a 56 deg face the state no longer had)."""
    c = Simulator({"initial": {"preset": "none"}}).container
    sim = Simulator({"initial": {"heights": np.where(c.mask, 5e-324, 0.0)}})
    a, az = np.radians(60.0), np.radians(17.0)
    g = (np.sin(a) * np.cos(az), np.sin(a) * np.sin(az), -np.cos(a))
    while sim.frame < 300 and not sim.settled:
        sim.step(gravity=g)
        np.asarray(sim.heights)                        # read every frame
    assert np.array_equal(np.asarray(sim.heights), sim.state.heights_grid(c))
