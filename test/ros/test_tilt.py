"""The bridge's pure parts: stdin line forms, the Imu filter, the pace, and reading stdin
bytes whatever they are (the core's tilt maths they use: test/core/test_gravity.py)."""
import math
import re

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gib_ros.core import gravity_from_quaternion, quaternion_from_tilt, tilt_from_gravity
from gib_ros.core.gravity import (STANDARD_GRAVITY, clamp_tilt, quaternion_from_gravity,
                                  tilt_angle_deg)
from gib_ros.ros import tilt


def test_two_numbers_are_roll_pitch_degrees():
    line = tilt.parse_tilt_line('  10  -5.5 ')
    assert line == tilt.TiltLine('tilt', (10.0, -5.5))


@pytest.mark.parametrize('text', ['1,2', '1;2', '1, 2  # a comment', '\t1 2\n', b'1 2\r\n'])
def test_separators_and_trailing_comments(text):
    assert tilt.parse_tilt_line(text).values == (1.0, 2.0)


def test_three_numbers_are_an_accelerometer_reading():
    line = tilt.parse_tilt_line('0.1 -0.2 9.8')
    assert line.kind == 'accel' and line.values == (0.1, -0.2, 9.8)


@pytest.mark.parametrize('text', ['', '   ', '# only a comment', '  # indented comment', b''])
def test_blank_and_comment_lines_are_skipped(text):
    assert tilt.parse_tilt_line(text) is None


@pytest.mark.parametrize('text, why', [
    ('tilt left', 'not a number'), ('1', 'expected 2 numbers'), ('1 2 3 4', 'got 4'),
    ('nan 0', 'non-finite'), ('0 inf', 'non-finite'), ('0 0 0', 'zero'),
    ('95 0', '[-90, 90]'), ('1 2x', 'not a number'), (b'0 \xff', 'not a number'),
    (b'0 ' * 3000, 'longer than'), (';', 'no numbers'), (' , ; ', 'no numbers')])
def test_bad_lines_raise_with_a_reason(text, why):
    with pytest.raises(ValueError, match=re.escape(why)):
        tilt.parse_tilt_line(text)


@pytest.mark.parametrize('text', ['1e200 1e200 1e200', '0 0 1e308', '-1e308 1e308 1e-300',
                                  '1e-320 0 1e-320'])
def test_huge_and_tiny_readings_are_directions(text):
    """Squaring 1e200 overflows: the direction is found without squaring the raw numbers."""
    g = tilt.parse_tilt_line(text).gravity()
    a = np.array([float(f) for f in text.split()])
    assert np.linalg.norm(g) == pytest.approx(1.0)
    assert g == pytest.approx(-a / np.abs(a).max() / np.linalg.norm(a / np.abs(a).max()))


def test_wiiuse_formula():
    ax, ay, az = 1.0, 2.0, 3.0
    roll, pitch = tilt.roll_pitch_from_accel(ax, ay, az)
    assert roll == pytest.approx(math.degrees(math.atan2(ax, math.sqrt(ay ** 2 + az ** 2))))
    assert pitch == pytest.approx(math.degrees(math.atan2(ay, math.sqrt(ax ** 2 + az ** 2))))
    assert tilt.roll_pitch_from_accel(0, 0, 9.81) == (0.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(-80, 80), st.floats(-80, 80))
def test_roll_pitch_lines_mean_the_cores_angles(roll, pitch):
    """The stdin angles mean what the core's tilt_from_gravity reports, after the bridge's
    yaw-free orientation."""
    g = tilt.TiltLine('tilt', (roll, pitch)).gravity()
    q = quaternion_from_gravity(g)
    assert tilt_from_gravity(gravity_from_quaternion(*q)) == pytest.approx((roll, pitch),
                                                                           abs=1e-6)
    assert g == pytest.approx(gravity_from_quaternion(*quaternion_from_tilt(roll, pitch)),
                              abs=1e-12)


def test_accel_and_angle_forms_agree():
    a = tilt.parse_tilt_line('%r 0 %r' % (-math.sin(math.radians(30)),
                                          math.cos(math.radians(30))))
    b = tilt.parse_tilt_line('0 30')
    assert a.gravity() == pytest.approx(b.gravity())


# --- the Imu filter ------------------------------------------------------------------------
def test_imu_filter_rejects_shaking():
    f = tilt.ImuTiltFilter(alpha=1.0, tolerance=0.15)
    assert f.update(0.0, 0.0, 9.81) is None
    assert 'shaking' in f.update(0.0, 0.0, 14.0)      # 1.43 g
    assert 'shaking' in f.update(3.0, 0.0, 5.0)       # 0.59 g
    assert 'non-finite' in f.update(float('nan'), 0.0, 9.81)
    assert 'shaking' in f.update(1e200, 1e200, 1e200)
    assert f.gravity == pytest.approx((0.0, 0.0, -1.0))
    assert (f.accepted, f.rejected) == (1, 4)


def test_imu_tolerance_is_a_fraction_of_g_not_m_per_s2():
    """0.15 means 15 % of 1 g (1.47 m/s^2), not 0.15 m/s^2: a reading 1 m/s^2 off passes."""
    g = STANDARD_GRAVITY
    f = tilt.ImuTiltFilter(alpha=1.0, tolerance=0.15)
    assert f.update(0.0, 0.0, g + 1.0) is None and f.update(0.0, 0.0, g - 1.0) is None
    assert f.update(0.0, 0.0, 1.16 * g) is not None and f.update(0.0, 0.0, 0.84 * g) is not None
    small = tilt.ImuTiltFilter(alpha=1.0, tolerance=0.15, g=1.0)   # readings in g
    assert small.update(0.0, 0.0, 1.1) is None and small.update(0.0, 0.0, 1.2) is not None


def test_imu_filter_low_pass():
    f = tilt.ImuTiltFilter(alpha=0.5, tolerance=0.2)
    f.update(0.0, 0.0, 9.81)
    s = 9.81 * math.sin(math.radians(20))
    c = 9.81 * math.cos(math.radians(20))
    f.update(s, 0.0, c)
    first = tilt_angle_deg(f.gravity)
    assert 5.0 < first < 15.0             # part way, not the full 20 degrees
    for _ in range(40):
        f.update(s, 0.0, c)
    assert tilt_angle_deg(f.gravity) == pytest.approx(20.0, abs=1e-3)


def test_imu_filter_refuses_a_reading_opposite_to_its_direction():
    f = tilt.ImuTiltFilter(alpha=0.5, tolerance=0.2)
    f.update(0.0, 0.0, 9.81)
    assert 'opposite' in f.update(0.0, 0.0, -9.81)
    assert f.gravity == pytest.approx((0.0, 0.0, -1.0))


def test_imu_axis_signs():
    plain = tilt.ImuTiltFilter(alpha=1.0)
    flipped = tilt.ImuTiltFilter(alpha=1.0, axis_signs=(-1, 1, -1))
    plain.update(2.0, 1.0, 9.5)
    flipped.update(2.0, 1.0, -9.5)
    assert flipped.gravity == pytest.approx((-plain.gravity[0], plain.gravity[1],
                                             plain.gravity[2]))


# --- the pace and the reader ---------------------------------------------------------------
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


def test_an_exception_from_one_line_never_ends_the_reading():
    got, bad = [], []

    def on_tilt(line):
        if line.values == (1.0, 1.0):
            raise RuntimeError('boom')
        got.append(line.values)
    n = tilt.play_lines(['0 0', '1 1', '2 2'], on_tilt, lambda no, why: bad.append((no, why)),
                        0.0)
    assert n == 2 and got == [(0.0, 0.0), (2.0, 2.0)] and bad == [(2, 'boom')]


def _chunks(data, size):
    parts = [data[i:i + size] for i in range(0, len(data), size)]
    return iter(parts + [b''] * 3).__next__


@pytest.mark.parametrize('size', [1, 3, 7, 64, 10000])
def test_iter_lines_splits_at_newlines_whatever_the_chunks(size):
    data = b'0 0\n\n# c\n10 -5\nlast'
    assert list(tilt.iter_lines(_chunks(data, size))) == [b'0 0', b'', b'# c', b'10 -5',
                                                          b'last']


@pytest.mark.parametrize('size', [1, 5, 100, 65536])
def test_iter_lines_bounds_an_overlong_line(size):
    data = b'1 2\n' + b'3 ' * 50 + b'4\n5 6\n' + b'x' * 40
    lines = list(tilt.iter_lines(_chunks(data, size), max_bytes=16))
    assert lines[0] == b'1 2' and lines[2] == b'5 6' and len(lines) == 4
    for long in (lines[1], lines[3]):            # reported as too long, never as a tilt
        with pytest.raises(ValueError, match='longer than'):
            tilt.parse_tilt_line(long + b' ' * tilt.MAX_LINE_BYTES)
        assert len(long) <= 17


# Lines a user (or a broken sender) might write: numbers of every size, NaN and infinity,
# any separator, comments, random bytes, invalid UTF-8.
_NUMBER = st.one_of(
    st.floats().map(repr), st.floats(-100, 100).map('%g'.__mod__),
    st.integers(-10 ** 30, 10 ** 30).map(str),
    st.sampled_from(['1e200', '-1e200', '1e308', '1e400', '1e-320', 'nan', 'inf', '-inf',
                     'NaN', '+0', '-0.0', '0x10', '1_0', '', '.', '-', 'e5']))
_SEPARATOR = st.sampled_from([' ', ',', ';', '\t', ' , ', ';;', '  '])
_NUMBER_LINE = st.builds(
    lambda nums, sep, comment: sep.join(nums) + comment,
    st.lists(_NUMBER, max_size=5), _SEPARATOR,
    st.sampled_from(['', ' # note', '#', '# 1 2'])).map(str.encode)
_ANY_LINE = st.one_of(_NUMBER_LINE, st.binary(max_size=30),
                      st.text(max_size=20).map(lambda t: t.encode('utf-8', 'surrogatepass')))
SENTINEL = b'12.5 -7.25'


def stdin_bytes():
    """Any junk, then a valid line: the valid line must be the one that ends up applied."""
    return st.lists(_ANY_LINE, max_size=12).map(
        lambda ls: b'\n'.join(ls + [SENTINEL]) + b'\n')


def _is_blank(line):
    try:
        return tilt.parse_tilt_line(line) is None
    except ValueError:
        return False


def reader_chain(limit):
    """What the bridge does with each parsed line (clamp, orientation), recording it."""
    applied = []

    def on_tilt(line):
        g = clamp_tilt(line.gravity(), limit)
        q = quaternion_from_gravity(g)
        assert all(math.isfinite(c) for c in q) and tilt_angle_deg(g) <= limit + 1e-6
        applied.append(line)
    return applied, on_tilt


@settings(max_examples=300, deadline=None)
@given(stdin_bytes(), st.integers(1, 64))
@example(data=b';\n12.5 -7.25\n', chunk=1)      # separators only: raised IndexError once
def test_reader_never_dies_and_the_valid_line_after_bad_ones_is_applied(data, chunk):
    applied, on_tilt = reader_chain(60.0)
    bad = []
    lines = list(tilt.iter_lines(_chunks(data, chunk)))
    n = tilt.play_lines(iter(lines), on_tilt, lambda no, why: bad.append(no), 0.0)
    assert n == len(applied) and applied[-1] == tilt.parse_tilt_line(SENTINEL)
    assert len(set(bad)) == len(bad) and all(1 <= b <= len(lines) for b in bad)
    blank = sum(1 for ln in lines if _is_blank(ln))
    assert n + len(bad) + blank == len(lines)
