"""Health of the simulator node for /diagnostics (diagnostic_msgs/DiagnosticArray).

:class:`StepStats` is plain Python (no ROS): the node feeds it every step and every rejected
pose, and asks it for a :class:`Report` about once a second; :func:`diagnostic_array`
turns a report into the message (diagnostic_msgs is imported there, lazily).

The report says: the steps per second achieved over the last ``rate_window_s`` (1 s) against
the target ``rate_hz``; the step time p50 / p99 (wall time of one ``Simulator.step``) over
the last ``time_window`` steps; the volume in the container and spilled (m^3); the collapse
events and rejected poses so far. Level WARN when the achieved rate is below
``RATE_WARN_FRACTION`` (90 %) of ``rate_hz`` (not while paused) or when poses were rejected
since the previous report; OK otherwise.
"""
from collections import deque
from dataclasses import dataclass

import numpy as np

#: Below this fraction of rate_hz the achieved step rate is a warning.
RATE_WARN_FRACTION = 0.9
#: Steps per second are counted over this many seconds (s).
RATE_WINDOW_S = 1.0
#: Step-time percentiles come from the last this many steps.
TIME_WINDOW = 1000

OK, WARN = 'OK', 'WARN'


@dataclass(frozen=True)
class Report:
    """One look at the stats: ``level`` 'OK' | 'WARN', ``message`` (why), and the figures."""

    level: str
    message: str
    rate_hz: float            # target steps/s
    achieved_hz: float        # steps/s over the rate window; None before any time passed
    step_p50_s: float         # None before the first step
    step_p99_s: float
    steps: int                # steps so far
    volume: float             # m^3 in the container (None: never given)
    spilled: float            # m^3 spilled since the last reset (None: never given)
    collapses: int            # collapse events so far
    poses_rejected: int       # rejected poses so far
    poses_rejected_recent: int  # since the previous report
    paused: bool

    def values(self):
        """(key, value) pairs, values as strings with units (diagnostic_msgs/KeyValue)."""
        def opt(v, fmt):
            return 'n/a' if v is None else fmt % v
        return [
            ('achieved rate', opt(self.achieved_hz, '%.1f steps/s')),
            ('target rate', '%g steps/s' % self.rate_hz),
            ('step time p50', opt(None if self.step_p50_s is None
                                  else self.step_p50_s * 1e3, '%.3f ms')),
            ('step time p99', opt(None if self.step_p99_s is None
                                  else self.step_p99_s * 1e3, '%.3f ms')),
            ('steps', '%d' % self.steps),
            ('volume', opt(self.volume, '%.4e m^3')),
            ('spilled', opt(self.spilled, '%.4e m^3')),
            ('collapses', '%d' % self.collapses),
            ('poses rejected', '%d' % self.poses_rejected),
            ('poses rejected since last report', '%d' % self.poses_rejected_recent),
            ('paused', 'true' if self.paused else 'false'),
        ]


class StepStats:
    """Accumulates what the node does; every time is in seconds on one monotonic clock
    chosen by the caller (``now`` arguments), so tests drive it with synthetic timings.

    ``rate_hz``: the target step rate (steps/s); ``start_s``: when stepping started (the
    achieved rate is averaged over at most the time since then).
    """

    def __init__(self, rate_hz, start_s, *, rate_window_s=RATE_WINDOW_S,
                 time_window=TIME_WINDOW):
        if not rate_window_s > 0:
            raise ValueError('rate_window_s must be > 0, got %r' % (rate_window_s,))
        self.rate_window_s = float(rate_window_s)
        self._step_times = deque()                      # when each recent step ran (s)
        self._durations = deque(maxlen=int(time_window))
        self.steps = 0
        self.collapses = 0
        self.poses_rejected = 0
        self._rejected_at_report = 0
        self.volume = None
        self.spilled = None
        self.paused = False
        self.set_rate(rate_hz, start_s)

    def set_rate(self, rate_hz, now_s):
        """A new target rate (steps/s) from ``now_s`` on: the rate window starts afresh."""
        if not rate_hz > 0:
            raise ValueError('rate_hz must be > 0, got %r' % (rate_hz,))
        self.rate_hz = float(rate_hz)
        self._since = float(now_s)
        self._step_times.clear()

    def set_paused(self, paused, now_s):
        """Paused: no rate warning; on resuming the rate window starts afresh at ``now_s``."""
        if self.paused and not paused:
            self._since = float(now_s)
            self._step_times.clear()
        self.paused = bool(paused)

    def record_step(self, now_s, duration_s, *, volume=None, spilled=None, collapses=0):
        """One step ran at ``now_s`` and took ``duration_s`` s; ``volume``, ``spilled``
        (m^3) after it, ``collapses`` collapse events it reported."""
        self._step_times.append(float(now_s))
        self._durations.append(float(duration_s))
        self.steps += 1
        self.collapses += int(collapses)
        if volume is not None:
            self.volume = float(volume)
        if spilled is not None:
            self.spilled = float(spilled)
        self._trim(now_s)

    def record_rejected_pose(self):
        self.poses_rejected += 1

    def _trim(self, now_s):
        while self._step_times and self._step_times[0] <= now_s - self.rate_window_s:
            self._step_times.popleft()

    def achieved_hz(self, now_s):
        """Steps/s over the last rate window (or since the start, if that is shorter);
        None when no time has passed."""
        self._trim(now_s)
        span = min(self.rate_window_s, float(now_s) - self._since)
        if span <= 0:
            return None
        return len(self._step_times) / span

    def report(self, now_s):
        """The :class:`Report` at ``now_s``; starts a new 'since last report' period."""
        achieved = self.achieved_hz(now_s)
        recent = self.poses_rejected - self._rejected_at_report
        self._rejected_at_report = self.poses_rejected
        problems = []
        if (not self.paused and achieved is not None
                and achieved < RATE_WARN_FRACTION * self.rate_hz):
            problems.append('%.1f steps/s, below %.0f %% of rate_hz %g'
                            % (achieved, 100 * RATE_WARN_FRACTION, self.rate_hz))
        if recent:
            problems.append('%d pose(s) rejected since the last report' % recent)
        if problems:
            level, message = WARN, '; '.join(problems)
        else:
            level, message = OK, 'paused' if self.paused else 'ok'
        if self._durations:
            window = np.fromiter(self._durations, dtype=float)
            p50, p99 = (float(v) for v in np.percentile(window, [50, 99]))
        else:
            p50 = p99 = None
        return Report(level=level, message=message, rate_hz=self.rate_hz,
                      achieved_hz=achieved, step_p50_s=p50, step_p99_s=p99,
                      steps=self.steps, volume=self.volume, spilled=self.spilled,
                      collapses=self.collapses, poses_rejected=self.poses_rejected,
                      poses_rejected_recent=recent, paused=self.paused)


def diagnostic_array(report, name, *, stamp=None, hardware_id=''):
    """diagnostic_msgs/DiagnosticArray with one DiagnosticStatus ``name`` (the node's name)
    for a :class:`Report`; ``stamp`` a builtin_interfaces/Time or None."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    levels = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN}
    status = DiagnosticStatus(level=levels[report.level], name=str(name),
                              message=report.message, hardware_id=str(hardware_id),
                              values=[KeyValue(key=k, value=v) for k, v in report.values()])
    msg = DiagnosticArray(status=[status])
    if stamp is not None:
        msg.header.stamp = stamp
    return msg
