"""The bridge's pure parts: stdin line forms, tilt arithmetic, the Imu filter, the pace."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gib_ros.core import gravity_from_quaternion, quaternion_from_tilt, tilt_from_gravity
from gib_ros.ros import tilt


def test_two_numbers_are_roll_pitch_degrees():
    line = tilt.parse_tilt_line('  10  -5.5 ')
    assert line == tilt.TiltLine('tilt', (10.0, -5.5))


@pytest.mark.parametrize('text', ['1,2', '1;2', '1, 2  # a comment', '\t1 2\n'])
def test_separators_and_trailing_comments(text):
    assert tilt.parse_tilt_line(text).values == (1.0, 2.0)


def test_three_numbers_are_an_accelerometer_reading():
    line = tilt.parse_tilt_line('0.1 -0.2 9.8')
    assert line.kind == 'accel' and line.values == (0.1, -0.2, 9.8)


@pytest.mark.parametrize('text', ['', '   ', '# only a comment', '  # indented comment'])
def test_blank_and_comment_lines_are_skipped(text):
    assert tilt.parse_tilt_line(text) is None


@pytest.mark.parametrize('text, why', [
    ('tilt left', 'not a number'), ('1', 'expected 2 numbers'), ('1 2 3 4', 'got 4'),
    ('nan 0', 'non-finite'), ('0 inf', 'non-finite'), ('0 0 0', 'zero'),
    ('95 0', '[-90, 90]'), ('1 2x', 'not a number')])
def test_bad_lines_raise_with_a_reason(text, why):
    with pytest.raises(ValueError, match=r'.*' + __import__('re').escape(why)):
        tilt.parse_tilt_line(text)


def test_wiiuse_formula():
    ax, ay, az = 1.0, 2.0, 3.0
    roll, pitch = tilt.roll_pitch_from_accel(ax, ay, az)
    assert roll == pytest.approx(math.degrees(math.atan2(ax, math.sqrt(ay ** 2 + az ** 2))))
    assert pitch == pytest.approx(math.degrees(math.atan2(ay, math.sqrt(ax ** 2 + az ** 2))))
    assert tilt.roll_pitch_from_accel(0, 0, 9.81) == (0.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(-80, 80), st.floats(-80, 80))
def test_roll_pitch_agree_with_the_core(roll, pitch):
    """The stdin angles mean what the core's tilt_from_gravity reports."""
    q = tilt.quaternion_from_up(tilt.up_from_roll_pitch(roll, pitch))
    g = gravity_from_quaternion(*q)
    assert tilt_from_gravity(g) == pytest.approx((roll, pitch), abs=1e-6)
    assert g == pytest.approx(gravity_from_quaternion(*quaternion_from_tilt(roll, pitch)),
                              abs=1e-9)
    assert tilt.roll_pitch_from_up(-g) == pytest.approx((roll, pitch), abs=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.05, 1))
def test_published_orientation_has_the_reading_as_up(ax, ay, az):
    """An accelerometer reading's direction is the tilt: gravity comes out as -a/|a|."""
    up = tilt.normalize((ax, ay, az))
    q = tilt.quaternion_from_up(up)
    assert sum(c * c for c in q) == pytest.approx(1.0)
    assert q[2] == pytest.approx(0.0)          # yaw-free
    assert gravity_from_quaternion(*q) == pytest.approx([-c for c in up], abs=1e-9)


def test_accel_and_angle_forms_agree():
    a = tilt.parse_tilt_line('%r 0 %r' % (-math.sin(math.radians(30)), math.cos(math.radians(30))))
    b = tilt.parse_tilt_line('0 30')
    assert a.up() == pytest.approx(b.up())


def test_clamp_keeps_the_direction_and_limits_the_tilt():
    up = tilt.up_from_roll_pitch(0.0, 70.0)
    clamped = tilt.clamp_up(up, 30.0)
    assert tilt.tilt_deg(clamped) == pytest.approx(30.0)
    assert tilt.roll_pitch_from_up(clamped) == pytest.approx((0.0, 30.0))
    small = tilt.up_from_roll_pitch(5.0, 5.0)
    assert tilt.clamp_up(small, 30.0) == pytest.approx(small)
    # upside down (no horizontal direction) still gives a valid clamped tilt
    assert tilt.tilt_deg(tilt.clamp_up((0.0, 0.0, -1.0), 45.0)) == pytest.approx(45.0)


def test_imu_filter_rejects_shaking():
    f = tilt.ImuTiltFilter(alpha=1.0, tolerance=0.15)
    assert f.update(0.0, 0.0, 9.81) is None
    assert 'shaking' in f.update(0.0, 0.0, 14.0)      # 1.43 g
    assert 'shaking' in f.update(3.0, 0.0, 5.0)       # 0.59 g
    assert 'non-finite' in f.update(float('nan'), 0.0, 9.81)
    assert f.up == pytest.approx((0.0, 0.0, 1.0))
    assert (f.accepted, f.rejected) == (1, 3)


def test_imu_filter_low_pass():
    f = tilt.ImuTiltFilter(alpha=0.5, tolerance=0.2)
    f.update(0.0, 0.0, 9.81)
    s = 9.81 * math.sin(math.radians(20))
    c = 9.81 * math.cos(math.radians(20))
    f.update(s, 0.0, c)
    first = tilt.tilt_deg(f.up)
    assert 5.0 < first < 15.0             # part way, not the full 20 degrees
    for _ in range(40):
        f.update(s, 0.0, c)
    assert tilt.tilt_deg(f.up) == pytest.approx(20.0, abs=1e-3)


def test_imu_axis_signs():
    plain = tilt.ImuTiltFilter(alpha=1.0)
    flipped = tilt.ImuTiltFilter(alpha=1.0, axis_signs=(-1, 1, -1))
    plain.update(2.0, 1.0, 9.5)
    flipped.update(2.0, 1.0, -9.5)
    assert flipped.up == pytest.approx((-plain.up[0], plain.up[1], plain.up[2]))


def test_play_lines_paces_data_lines_and_reports_bad_ones():
    lines = ['# script', '0 0', '', 'garbage', '10 0', '0 0 9.81', '1 2 3 4']
    got, bad, sleeps = [], [], []
    n = tilt.play_lines(lines, got.append, lambda no, why: bad.append(no), 0.25,
                        sleep=sleeps.append)
    assert n == 3 and [g.kind for g in got] == ['tilt', 'tilt', 'accel']
    assert bad == [4, 7]                      # 1-based line numbers
    assert sleeps == [0.25, 0.25, 0.25]       # one wait per data line, none for the rest


def test_play_lines_stops_when_asked():
    got = []
    n = tilt.play_lines(['0 0'] * 10, got.append, lambda *a: None, 0.0,
                        should_stop=lambda: len(got) >= 3)
    assert n == 3
