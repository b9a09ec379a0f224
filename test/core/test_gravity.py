"""The core's tilt maths (gib_ros.core.gravity, §II.B): robust directions, the tilt clamp and
the yaw-free orientation the bridge publishes; the stdin/Imu side is in test/ros/test_tilt.py."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gib_ros.core import gravity_from_quaternion
from gib_ros.core.gravity import (clamp_tilt, quaternion_from_gravity, tilt_angle_deg,
                                  unit_direction)

_finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(st.tuples(_finite, _finite, _finite).filter(any))
def test_unit_direction_of_any_finite_vector(v):
    u = unit_direction(v)
    assert math.fsum(c * c for c in u) == pytest.approx(1.0)
    k = int(np.argmax(np.abs(v)))
    for i in range(3):            # ratios to the largest component, computed without overflow
        assert u[i] / u[k] == pytest.approx(v[i] / v[k], abs=1e-12)
    scale = 2.0 ** 40 if max(abs(c) for c in v) < 1e250 else 2.0 ** -40
    assert unit_direction([c * scale for c in v]) == pytest.approx(u, abs=1e-12)


@pytest.mark.parametrize('v, u', [((2.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
                                  ((0.0, 0.0, -1.0), (0.0, 0.0, -1.0)),
                                  ((0.0, -1e-300, 0.0), (0.0, -1.0, 0.0)),
                                  ((1e308, 0.0, -1e308), (math.sqrt(0.5), 0.0, -math.sqrt(0.5)))])
def test_unit_direction_along_an_axis_or_a_diagonal(v, u):
    """Whichever component is the largest, of any size, and a unit vector itself."""
    assert unit_direction(v) == pytest.approx(u, abs=1e-15)


@pytest.mark.parametrize('v, why', [((0.0, 0.0, 0.0), 'non-zero'),
                                    ((float('nan'), 0.0, 1.0), 'finite'),
                                    ((0.0, 0.0, float('inf')), 'finite'),
                                    ((1.0, 2.0), 'finite'), (('a', 0, 1), 'finite'),
                                    (None, 'finite')])
def test_unit_direction_refuses(v, why):
    """A ValueError that says what is wrong and shows the input."""
    with pytest.raises(ValueError, match=why) as err:
        unit_direction(v)
    assert repr(v) in str(err.value)


@settings(max_examples=200, deadline=None)
@given(st.tuples(_finite, _finite, _finite).filter(any), st.floats(0.0, 90.0))
def test_clamp_limits_the_tilt_and_keeps_its_direction(g, limit):
    c = clamp_tilt(g, limit)
    u = unit_direction(g)
    assert np.linalg.norm(c) == pytest.approx(1.0)
    assert tilt_angle_deg(c) <= limit + 1e-6
    if tilt_angle_deg(u) <= limit:
        assert c == pytest.approx(u)
    elif math.hypot(u[0], u[1]) > 1e-9 and limit > 1e-3:
        assert tilt_angle_deg(c) == pytest.approx(limit, abs=1e-6)
        h = math.hypot(c[0], c[1])            # same horizontal direction
        assert (c[0] / h, c[1] / h) == pytest.approx(
            (u[0] / math.hypot(u[0], u[1]), u[1] / math.hypot(u[0], u[1])), abs=1e-6)


def test_clamp_of_an_upside_down_container():
    """No horizontal direction to keep: up is turned towards +x (gravity towards -x)."""
    s = math.sqrt(0.5)
    assert clamp_tilt((0.0, 0.0, 1.0), 45.0) == pytest.approx((-s, 0.0, -s), abs=1e-12)
    assert tilt_angle_deg(clamp_tilt((0.0, 0.0, 1.0), 45.0)) == pytest.approx(45.0)
    assert clamp_tilt((0.0, 0.0, -3.0), 0.0) == pytest.approx((0.0, 0.0, -1.0))


@pytest.mark.parametrize('g', [(0.0, 0.0, 1.0), (0.0, 0.0, 2.5)])
def test_orientation_of_an_upside_down_container_is_the_half_turn_about_x(g):
    q = quaternion_from_gravity(g)
    assert q == (1.0, 0.0, 0.0, 0.0)
    assert gravity_from_quaternion(*q) == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)
    assert quaternion_from_gravity((0.0, 0.0, -4.0)) == (0.0, 0.0, 0.0, 1.0)   # level


@settings(max_examples=200, deadline=None)
@given(st.tuples(_finite, _finite, _finite).filter(any))
def test_orientation_has_the_gravity_and_no_yaw(g):
    q = quaternion_from_gravity(g)
    assert all(type(c) is float for c in q)           # message fields need Python floats
    assert math.fsum(c * c for c in q) == pytest.approx(1.0)
    assert q[2] == 0.0                                # yaw-free
    assert gravity_from_quaternion(*q) == pytest.approx(unit_direction(g), abs=1e-9)
