"""Tilt arithmetic and parsing for the Wiimote bridge (pure Python, no ROS).

Everything goes through the *up vector* ``u``: the unit vector pointing up (against gravity)
in the container frame. An accelerometer fixed to the container reads ``a = g * u`` at rest
(m/s^2, gravity included), so a reading's direction *is* the tilt: the bridge publishes an
orientation with ``gravity_from_quaternion(q) == -a / |a|``.

* stdin ``roll pitch`` (two numbers, degrees) are REP 103 angles, the core's convention
  (``gib_ros.core.tilt_from_gravity``): R = Ry(pitch) Rx(roll). Positive roll (about +x)
  raises the +y edge, so material slides towards -y; positive pitch (about +y) lowers the
  +x edge, so it slides towards +x.
* stdin ``ax ay az`` (three numbers, any unit) and sensor_msgs/Imu use the direction.
  :func:`roll_pitch_from_accel` gives wiiuse's angles of such a reading for the logs:
  roll = atan2(ax, sqrt(ay^2 + az^2)) (elevation of the +x axis), pitch = atan2(ay,
  sqrt(ax^2 + az^2)) (elevation of +y). They are not REP 103 angles: wiiuse's roll about the
  Wiimote's long axis raises its x side, which is a negative REP 103 pitch.

Yaw is not observable; the published orientation is the smallest rotation taking ``u`` to
world up (+z). The total tilt (angle between the container normal and the vertical) is
clamped to ``max_tilt_deg`` keeping its direction.
"""
import math
import re
import time
from dataclasses import dataclass

G0 = 9.80665  # m/s^2, standard gravity
LEVEL = (0.0, 0.0, 1.0)
_SEP = re.compile(r'[\s,;]+')


@dataclass(frozen=True)
class TiltLine:
    """A parsed stdin line: ``kind`` 'tilt' (values = roll, pitch in degrees) or 'accel'."""

    kind: str
    values: tuple

    def up(self):
        if self.kind == 'tilt':
            return up_from_roll_pitch(*self.values)
        return normalize(self.values)


def parse_tilt_line(line):
    """Parse one stdin line.

    Returns None for a blank line or a comment (``#`` to end of line is ignored), a
    :class:`TiltLine` for two numbers (roll, pitch in degrees) or three numbers (an
    accelerometer reading, any unit, only its direction counts). Numbers may be separated by
    spaces, commas or semicolons. Raises ValueError with the reason for anything else.
    """
    text = line.split('#', 1)[0].strip()
    if not text:
        return None
    fields = [f for f in _SEP.split(text) if f]
    try:
        nums = tuple(float(f) for f in fields)
    except ValueError:
        raise ValueError('not a number in %r' % text) from None
    if not all(math.isfinite(v) for v in nums):
        raise ValueError('non-finite value in %r' % text)
    if len(nums) == 2:
        if any(abs(v) > 90.0 for v in nums):
            raise ValueError('roll and pitch must lie in [-90, 90] degrees, got %r' % text)
        return TiltLine('tilt', nums)
    if len(nums) == 3:
        if math.sqrt(sum(v * v for v in nums)) < 1e-9:
            raise ValueError('zero accelerometer reading')
        return TiltLine('accel', nums)
    raise ValueError('expected 2 numbers (roll pitch, deg) or 3 (ax ay az), got %d'
                     % len(nums))


def normalize(v):
    n = math.sqrt(sum(c * c for c in v))
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError('cannot normalize %r' % (tuple(v),))
    return tuple(c / n for c in v)


def roll_pitch_from_accel(ax, ay, az):
    """wiiuse's tilt from an accelerometer reading: (roll, pitch) in degrees."""
    return (math.degrees(math.atan2(ax, math.hypot(ay, az))),
            math.degrees(math.atan2(ay, math.hypot(ax, az))))


def up_from_roll_pitch(roll_deg, pitch_deg):
    """Up vector for REP 103 roll, pitch (deg): R^T e_z with R = Ry(pitch) Rx(roll).

    Positive roll raises the +y edge (material slides towards -y); positive pitch lowers
    the +x edge (towards +x). Same as ``gib_ros.core.gravity.quaternion_from_tilt``.
    """
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    return (-math.sin(p), math.sin(r) * math.cos(p), math.cos(r) * math.cos(p))


def roll_pitch_from_up(up):
    """REP 103 (roll, pitch) in degrees of an up vector (the core's tilt_from_gravity)."""
    ux, uy, uz = normalize(up)
    return (math.degrees(math.atan2(uy, uz)), math.degrees(math.atan2(-ux, math.hypot(uy, uz))))


def tilt_deg(up):
    """Total tilt: angle between the container normal and the vertical, degrees."""
    return math.degrees(math.acos(max(-1.0, min(1.0, normalize(up)[2]))))


def clamp_up(up, max_tilt_deg):
    """Limit the total tilt of ``up`` to ``max_tilt_deg``, keeping the tilt direction."""
    ux, uy, uz = normalize(up)
    if tilt_deg((ux, uy, uz)) <= max_tilt_deg:
        return (ux, uy, uz)
    h = math.hypot(ux, uy)
    dx, dy = (ux / h, uy / h) if h > 1e-12 else (1.0, 0.0)
    t = math.radians(max_tilt_deg)
    return (dx * math.sin(t), dy * math.sin(t), math.cos(t))


def quaternion_from_up(up):
    """Orientation (x, y, z, w) of the container in a z-up world, yaw-free.

    The smallest rotation R with R @ up == (0, 0, 1): axis up x z, angle acos(up_z).
    """
    ux, uy, uz = normalize(up)
    ax, ay = uy, -ux                      # up x e_z = (uy, -ux, 0)
    s = math.hypot(ax, ay)
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if uz > 0 else (1.0, 0.0, 0.0, 0.0)
    angle = math.atan2(s, uz)
    k = math.sin(angle / 2.0) / s
    return (ax * k, ay * k, 0.0, math.cos(angle / 2.0))


def pose_quaternion(up, max_tilt_deg):
    """Clamp and convert: the orientation the bridge publishes for ``up``."""
    return quaternion_from_up(clamp_up(up, max_tilt_deg))


class ImuTiltFilter:
    """Tilt from sensor_msgs/Imu linear_acceleration (m/s^2, gravity included, z ~ +g flat).

    ``axis_signs`` multiplies each axis first (Wiimote libraries disagree on signs). A reading
    whose magnitude is off 1 g by more than ``tolerance`` (a fraction of g) comes from shaking
    and is rejected; accepted readings feed a first-order low-pass filter on the direction:
    ``u <- normalize((1 - alpha) * u + alpha * u_new)`` (alpha = 1: no filtering).
    """

    def __init__(self, alpha=0.3, tolerance=0.15, axis_signs=(1.0, 1.0, 1.0), g=G0):
        if not 0.0 < alpha <= 1.0:
            raise ValueError('alpha must lie in (0, 1]')
        if tolerance <= 0.0:
            raise ValueError('tolerance must be > 0')
        if len(axis_signs) != 3:
            raise ValueError('axis_signs needs 3 values')
        self.alpha, self.tolerance, self.g = float(alpha), float(tolerance), float(g)
        self.axis_signs = tuple(float(s) for s in axis_signs)
        self.up = None
        self.accepted = 0
        self.rejected = 0

    def update(self, ax, ay, az):
        """Feed one reading. Returns None if accepted, else the reason it was rejected."""
        a = tuple(s * v for s, v in zip(self.axis_signs, (ax, ay, az)))
        if not all(math.isfinite(v) for v in a):
            self.rejected += 1
            return 'non-finite acceleration %r' % (a,)
        mag = math.sqrt(sum(v * v for v in a))
        if abs(mag - self.g) > self.tolerance * self.g:
            self.rejected += 1
            return ('|a| = %.2f m/s^2 is more than %.0f%% off 1 g (shaking)'
                    % (mag, 100 * self.tolerance))
        u = normalize(a)
        if self.up is None:
            self.up = u
        else:
            b = self.alpha
            self.up = normalize(tuple((1.0 - b) * p + b * c for p, c in zip(self.up, u)))
        self.accepted += 1
        return None


def play_lines(lines, on_tilt, on_bad, period_s, sleep=time.sleep, should_stop=None):
    """Feed ``lines`` (an iterable of str) to ``on_tilt(TiltLine)`` at a steady pace.

    After each accepted data line it waits ``period_s`` before reading the next one, so a
    piped file plays back at one line per ``period_s`` instead of all at once; blank and
    comment lines cost no time. A bad line calls ``on_bad(lineno, reason)`` (1-based) and is
    skipped. Returns the number of accepted lines when the input ends (or ``should_stop()``).
    """
    n = 0
    for lineno, line in enumerate(lines, start=1):
        if should_stop is not None and should_stop():
            break
        try:
            parsed = parse_tilt_line(line)
        except ValueError as exc:
            on_bad(lineno, str(exc))
            continue
        if parsed is None:
            continue
        on_tilt(parsed)
        n += 1
        if period_s > 0:
            sleep(period_s)
    return n
