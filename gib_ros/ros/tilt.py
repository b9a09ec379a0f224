"""The Wiimote bridge's input side (pure Python, no ROS): stdin line parsing, the pace, and
the Imu filter. The tilt maths (directions, the clamp, the published orientation) is the
core's, in :mod:`gib_ros.core.gravity`.

Everything is a unit *gravity* vector ``g`` in the container frame. An accelerometer fixed
to the container reads ``a = -|g| g`` at rest (m/s^2, gravity included: flat, +z reads +1 g),
so a reading's direction is the tilt: the bridge publishes an orientation with
``gravity_from_quaternion(q) == -a / |a|``.

* stdin ``roll pitch`` (two numbers, degrees) are REP 103 angles, the core's convention
  (:func:`gib_ros.core.quaternion_from_tilt`): R = Ry(pitch) Rx(roll). Positive roll (about
  +x) raises the +y edge, so material slides towards -y; positive pitch (about +y) lowers
  the +x edge, so it slides towards +x.
* stdin ``ax ay az`` (three numbers, any unit) and sensor_msgs/Imu use the direction.
  :func:`roll_pitch_from_accel` gives wiiuse's angles of such a reading for the logs:
  roll = atan2(ax, sqrt(ay^2 + az^2)) (elevation of the +x axis), pitch = atan2(ay,
  sqrt(ax^2 + az^2)) (elevation of +y). They are not REP 103 angles: wiiuse's roll about the
  Wiimote's long axis raises its x side, which is a negative REP 103 pitch.

* stdin ``tool x y [z [yaw]]`` (m, m, m, deg; z and yaw default to 0) puts the tool (issue
  11, :mod:`gib_ros.core.tool`) at x, y in the container frame, its lowest edge z above the
  bottom, its normal yaw degrees from +x; ``tool off`` takes it out (the bridge stops
  publishing tool/pose and the simulator lifts it after its ``tool.timeout_s``). A script
  can so tilt and push together. The numbers are checked as the core checks a tool pose.

Yaw is not observable; the published orientation is the core's yaw-free
:func:`~gib_ros.core.gravity.quaternion_from_gravity`, the total tilt clamped with
:func:`~gib_ros.core.gravity.clamp_tilt`.
"""
import math
import re
import time
from dataclasses import dataclass

from gib_ros.core.gravity import (STANDARD_GRAVITY, gravity_from_quaternion,
                                  quaternion_from_tilt, unit_direction)
from gib_ros.core.tool import tool_pose

_SEP = re.compile(r'[\s,;]+')

#: Longest stdin line (bytes) read as one; a longer one is reported and skipped whole.
MAX_LINE_BYTES = 4096


@dataclass(frozen=True)
class TiltLine:
    """A parsed stdin line: ``kind`` 'tilt' (values = roll, pitch in degrees) or 'accel'."""

    kind: str
    values: tuple

    def gravity(self):
        """Unit gravity (container frame) this line asks for."""
        if self.kind == 'tilt':
            return gravity_from_quaternion(*quaternion_from_tilt(*self.values))
        return -unit_direction(self.values)


@dataclass(frozen=True)
class ToolLine:
    """A parsed ``tool`` line: ``pose`` a :class:`gib_ros.core.tool.ToolPose` (x, y, z in m,
    yaw_deg in deg), or None for ``tool off``."""

    pose: object
    kind: str = 'tool'


def _parse_tool(fields, text):
    if len(fields) == 1 and fields[0].lower() == 'off':
        return ToolLine(None)
    if not 2 <= len(fields) <= 4:
        raise ValueError("a tool line is 'tool x y [z [yaw]]' (m, m, m, deg) or 'tool off', "
                         "got %r" % _short(text))
    try:
        nums = [float(f) for f in fields]
    except ValueError:
        raise ValueError('not a number in %r' % _short(text)) from None
    return ToolLine(tool_pose(*nums))       # the core's check: finite, within range


def parse_tilt_line(line):
    """Parse one stdin line (str, or bytes decoded as UTF-8 with bad bytes replaced).

    Returns None for a blank line or a comment (``#`` to end of line is ignored), a
    :class:`TiltLine` for two numbers (roll, pitch in degrees) or three numbers (an
    accelerometer reading, any unit, only its direction counts), a :class:`ToolLine` for
    ``tool x y [z [yaw]]`` or ``tool off``. Numbers may be separated by spaces, commas or
    semicolons. Raises ValueError with the reason for anything else.
    """
    if isinstance(line, (bytes, bytearray)):
        if len(line) > MAX_LINE_BYTES:
            raise ValueError('line longer than %d bytes' % MAX_LINE_BYTES)
        line = bytes(line).decode('utf-8', errors='replace')
    text = line.split('#', 1)[0].strip()
    if not text:
        return None
    fields = [f for f in _SEP.split(text) if f]
    if not fields:                        # separators only (';', ', ,')
        raise ValueError('no numbers in %r' % _short(text))
    if fields[0].lower() == 'tool':
        return _parse_tool(fields[1:], text)
    try:
        nums = tuple(float(f) for f in fields)
    except ValueError:
        raise ValueError('not a number in %r' % _short(text)) from None
    if not all(math.isfinite(v) for v in nums):
        raise ValueError('non-finite value in %r' % _short(text))
    if len(nums) == 2:
        if any(abs(v) > 90.0 for v in nums):
            raise ValueError('roll and pitch must lie in [-90, 90] degrees, got %r'
                             % _short(text))
        return TiltLine('tilt', nums)
    if len(nums) == 3:
        if not any(nums):
            raise ValueError('zero accelerometer reading')
        return TiltLine('accel', nums)
    raise ValueError('expected 2 numbers (roll pitch, deg) or 3 (ax ay az), got %d'
                     % len(nums))


def count_tilt_lines(text):
    """How many lines of ``text`` are data lines, each taking one line period (tilts and tool
    lines: :func:`parse_tilt_line` gives a TiltLine or a ToolLine; blank, comment and bad
    lines do not count)."""
    n = 0
    for line in text.splitlines():
        try:
            n += parse_tilt_line(line) is not None
        except ValueError:
            pass
    return n


def _short(text, n=60):
    return text if len(text) <= n else text[:n] + '...'


def iter_lines(read, max_bytes=MAX_LINE_BYTES):
    """Lines (bytes, newline dropped) from ``read()``, which returns the next chunk of bytes
    (b'' at the end), e.g. ``functools.partial(os.read, fd, 65536)``.

    A line longer than ``max_bytes`` comes out as its first ``max_bytes + 1`` bytes (so
    :func:`parse_tilt_line` refuses it) and the rest of it, up to its newline, is dropped:
    memory stays bounded whatever arrives. A last line without a newline is yielded too.
    """
    buf = b''
    dropping = False
    while True:
        chunk = read()
        if not chunk:
            break
        buf += chunk
        while True:
            i = buf.find(b'\n')
            if i < 0:
                break
            line, buf = buf[:i], buf[i + 1:]
            if dropping:
                dropping = False
            else:
                yield line[:max_bytes + 1]
        if len(buf) > max_bytes:
            if not dropping:
                yield buf[:max_bytes + 1]
                dropping = True
            buf = b''
    if buf and not dropping:
        yield buf


def roll_pitch_from_accel(ax, ay, az):
    """wiiuse's tilt from an accelerometer reading: (roll, pitch) in degrees."""
    return (math.degrees(math.atan2(ax, math.hypot(ay, az))),
            math.degrees(math.atan2(ay, math.hypot(ax, az))))


class ImuTiltFilter:
    """Tilt from sensor_msgs/Imu linear_acceleration (m/s^2, gravity included, z ~ +g flat).

    ``axis_signs`` multiplies each axis first (Wiimote libraries disagree on signs). A reading
    whose magnitude is off 1 g (``g``, m/s^2) by more than ``tolerance`` (a fraction of g, not
    m/s^2) comes from shaking and is rejected; accepted readings feed a first-order low-pass
    filter on the direction: ``g <- unit((1 - alpha) * g + alpha * g_new)`` (alpha = 1: no
    filtering). :attr:`gravity` is the filtered unit gravity, None before the first reading.
    """

    def __init__(self, alpha=0.3, tolerance=0.15, axis_signs=(1.0, 1.0, 1.0),
                 g=STANDARD_GRAVITY):
        if not 0.0 < alpha <= 1.0:
            raise ValueError('alpha must lie in (0, 1]')
        if tolerance <= 0.0:
            raise ValueError('tolerance must be > 0')
        if len(axis_signs) != 3:
            raise ValueError('axis_signs needs 3 values')
        self.alpha, self.tolerance, self.g = float(alpha), float(tolerance), float(g)
        self.axis_signs = tuple(float(s) for s in axis_signs)
        self.gravity = None
        self.accepted = 0
        self.rejected = 0

    def update(self, ax, ay, az):
        """Feed one reading. Returns None if accepted, else the reason it was rejected."""
        reason = self._update(tuple(s * float(v) for s, v in zip(self.axis_signs, (ax, ay, az))))
        if reason is None:
            self.accepted += 1
        else:
            self.rejected += 1
        return reason

    def _update(self, a):
        if not all(math.isfinite(v) for v in a):
            return 'non-finite acceleration %r' % (a,)
        mag = math.hypot(*a)
        if abs(mag - self.g) > self.tolerance * self.g:
            return ('|a| = %.3g m/s^2 is more than %.0f%% off 1 g (shaking)'
                    % (mag, 100 * self.tolerance))
        new = -unit_direction(a)
        if self.gravity is None:
            self.gravity = new
            return None
        b = self.alpha
        try:
            self.gravity = unit_direction((1.0 - b) * self.gravity + b * new)
        except ValueError:        # exactly opposite the filtered direction: no mean
            return 'reading opposite to the filtered direction'
        return None


def play_lines(lines, on_tilt, on_bad, period_s, sleep=time.sleep, should_stop=None):
    """Feed ``lines`` (an iterable of str or bytes) to ``on_tilt(TiltLine)`` at a steady pace.

    After each accepted data line it waits ``period_s`` before reading the next one, so a
    piped file plays back at one line per ``period_s`` instead of all at once; blank and
    comment lines cost no time. A bad line, or any exception from parsing it or from
    ``on_tilt``, calls ``on_bad(lineno, reason)`` (1-based) and the line is skipped: one line
    never ends the reading. Errors of the stream itself (``lines`` raising) propagate.
    Returns the number of accepted lines when the input ends (or ``should_stop()``).
    """
    n = 0
    for lineno, line in enumerate(lines, start=1):
        if should_stop is not None and should_stop():
            break
        try:
            parsed = parse_tilt_line(line)
            if parsed is None:
                continue
            on_tilt(parsed)
        except Exception as exc:  # noqa: BLE001 - a line must never end the reading
            on_bad(lineno, str(exc) or type(exc).__name__)
            continue
        n += 1
        if period_s > 0:
            sleep(period_s)
    return n
