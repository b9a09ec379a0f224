"""Issue 7: malformed scene dicts (hypothesis). Scene.from_dict either refuses them with a
SceneError naming a real field, at once and changing nothing, or returns a scene whose
initial heights are finite, >= 0 and zero outside the container. Never another exception."""
import math
import time

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from gib_ros.core import Scene, SceneError
from gib_ros.core.material import Material
from gib_ros.core.collapse_models import COLLAPSE_MODELS
from gib_ros.core.scene import (CIRCLE_FIELDS, DEFAULTS, INITIAL_PRESETS, POLYGON_FIELDS,
                                PRESET_FIELDS)

#: Sub-fields a SceneError may name, per top-level field.
SUB_FIELDS = {"container": set(CIRCLE_FIELDS) | set(POLYGON_FIELDS),
              "initial": set(PRESET_FIELDS) | {"heights"},
              "material": set(Material.__dataclass_fields__) | {"preset"},
              "collapse_options": {o.name for m in COLLAPSE_MODELS.values() for o in m.OPTIONS}}

SPECIAL = [0, 0.0, -0.0, -1, -1e-3, 1e-12, 5e-324, 2.2250738585072014e-308, 1e-6, 1e308,
           1.7976931348623157e308, 10 ** 400, 2 ** 63, float("nan"), float("inf"),
           -float("inf"), True, False, "0.01", "", "nan", None, [], {}, [0.1], [0.1, 0.2],
           "ab", b"x", 1j, np.float32(0.02), np.int64(3), np.bool_(True), np.array([0.1])]

# Floats far from any plausible size (a plausible one comes from the per-field strategies), so
# that a scene that happens to be valid stays small and the test stays fast.
far_floats = st.floats().filter(lambda x: not 1e-5 < abs(x) < 1e5)
junk_leaf = st.one_of(st.sampled_from(SPECIAL), far_floats, st.integers(-10 ** 30, 10 ** 30),
                      st.text(max_size=4), st.booleans(), st.none())
junk = st.recursive(junk_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.tuples(inner, inner),
    st.dictionaries(st.one_of(st.text(max_size=6), st.integers()), inner, max_size=3)),
    max_leaves=6)


def field(plausible, junk_share=4):
    """A field's value: junk one time in ``junk_share``, plausible otherwise (so that the
    later checks are reached too)."""
    return st.integers(1, junk_share).flatmap(lambda k: junk if k == 1 else plausible)


pair = field(st.lists(field(st.floats(-0.2, 0.2)), min_size=0, max_size=3))
convex = st.builds(
    lambda n, rx, ry: [[rx * math.cos(2 * math.pi * k / n), ry * math.sin(2 * math.pi * k / n)]
                       for k in range(n)],
    st.integers(3, 10), st.floats(0.02, 0.2), st.floats(0.02, 0.2))
vertices = field(st.one_of(convex, convex.map(lambda v: [c for xy in v for c in xy]),
                           st.lists(pair, max_size=5)))
container = field(st.one_of(
    st.fixed_dictionaries({}, optional={"shape": field(st.just("circle")),
                                        "radius": field(st.floats(0.01, 0.3)),
                                        "sides": field(st.integers(-2, 100)),
                                        "centre": pair}),
    st.fixed_dictionaries({"shape": field(st.just("polygon"))},
                          optional={"vertices": vertices, "radius": junk})))
heights = st.sampled_from([np.zeros((20, 20)), np.full((20, 20), np.nan), -np.ones((20, 20)),
                           np.ones((20, 20)), np.zeros((3, 3)), np.full((20, 20), 1e308)])
initial = field(st.one_of(
    st.fixed_dictionaries({}, optional={"preset": field(st.sampled_from(INITIAL_PRESETS)),
                                        "volume": field(st.floats(1e-6, 1e-2)),
                                        "centre": pair,
                                        "radius": field(st.floats(0.001, 0.3)),
                                        "angle_deg": field(st.floats(-10.0, 100.0))}),
    st.fixed_dictionaries({"heights": field(heights)}),
    heights))
material = field(st.one_of(
    st.sampled_from(["fried_rice", "sand", "lava"]),
    st.fixed_dictionaries({}, optional={"preset": field(st.sampled_from(["sugar", "mud"])),
                                        "angle_of_repose_deg": field(st.floats(-10.0, 100.0)),
                                        "friction_angle_deg": field(st.floats(-10.0, 100.0)),
                                        "viscosity": field(st.floats(0.0, 1e6)),
                                        "name": field(st.just("x"), 2),
                                        "sources": field(st.just({}), 2)})))
fields = st.fixed_dictionaries({}, optional={
    "container": container, "wall_height": field(st.floats(0.001, 0.2), 8),
    "resolution": field(st.floats(0.004, 0.2)), "material": material,
    "collapse_model": field(st.sampled_from(sorted(COLLAPSE_MODELS)), 8),
    "collapse_options": field(st.fixed_dictionaries({}, optional={
        "steps": field(st.integers(-1, 200_000)), "passes": field(st.integers(-1, 10)),
        "surface": field(st.sampled_from(["cone", "gaussian"])),
        "ratio_tolerance": field(st.floats(-0.1, 0.6))})),
    "initial": initial})
with_unknown = fields.map(lambda d: {**d, "resolutoin": 0.01})
scene = field(st.integers(1, 8).flatmap(lambda k: with_unknown if k == 1 else fields), 10)


def names_a_real_field(name, data):
    """Does a SceneError's ``field`` name a field of the scene that ``data`` describes?"""
    if name == "scene":
        return True
    if name == "initial_heights":
        return isinstance(data.get("initial"), str)
    top, _, sub = name.partition(".")
    if top not in DEFAULTS:
        return False
    if not sub:
        return True
    return top in data and sub in SUB_FIELDS[top]


@settings(max_examples=500, suppress_health_check=[HealthCheck.too_slow])
@given(scene)
def test_malformed_scenes_are_refused_by_name_or_give_sound_heights(data):
    before = repr(data)
    start = time.perf_counter()
    try:
        result = Scene.from_dict(data)
    except SceneError as err:
        assert time.perf_counter() - start < 2.0          # a hang guard, not a speed target
        assert names_a_real_field(err.field, data if isinstance(data, dict) else {}), str(err)
        assert str(err).startswith(f"{err.field}: ")
    else:
        h, mask = result.initial, result.container.mask
        assert np.all(np.isfinite(h)) and np.all(h >= 0.0)
        assert np.all(h[~mask] == 0.0)
        assert math.isfinite(result.container.volume(h))
    assert repr(data) == before                          # the input is left alone


numbers = st.one_of(st.sampled_from(SPECIAL), st.floats(), st.integers(-10 ** 400, 10 ** 400))


@settings(max_examples=200)
@given(st.sampled_from(["resolution", "wall_height"]), numbers)
def test_any_value_of_a_number_field_is_used_or_refused_by_name(name, value):
    try:
        result = Scene.from_dict({name: value})
    except SceneError as err:
        assert err.field == name, str(err)
    else:
        assert np.all(np.isfinite(result.initial))
