"""Wall time per stage of the frame, for profiling (as MuJoCo's ``mjData.timer``).

Off by default: a state's ``stage_clock`` is None and the frame only tests that. Set
``state.stage_clock = StageClock()`` (on a :class:`gib_ros.core.Simulator`:
``sim.state.stage_clock``) and every frame adds the wall seconds of its stages
(:mod:`gib_ros.core.step`) to :attr:`StageClock.seconds`:

* ``orient``: the new gravity's tilted bottom (§II.B), when it changed;
* ``tool``, ``slide`` (§II.B), ``collapse`` (the model, §II.C or §III), ``avalanche``, ``pour``:
  the stages of each pass, summed over the passes;
* ``settle``: the rest of a pass (whether the state settled, its events) and of the frame
  (the volume sum).

A frame that does no pass (the state settled, a frame shorter than a pass, a pan tipped
over) adds the frame count and, if gravity changed, ``orient``. Timing costs one clock
read a stage.
"""
from __future__ import annotations

import time

#: The stages timed, in the order a frame runs them.
STAGES = ("orient", "tool", "slide", "collapse", "avalanche", "pour", "settle")


class StageClock:
    """Wall seconds per stage (:data:`STAGES`), summed over ``frames`` frames and
    ``passes`` passes of the stages since it was made or :meth:`reset`."""

    def __init__(self):
        self.reset()

    def reset(self):
        """Zero every stage's seconds and the counts."""
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.frames = 0
        self.passes = 0
        self._t = time.perf_counter()

    def start_frame(self):
        """A frame begins: laps count from now."""
        self.frames += 1
        self._t = time.perf_counter()

    def lap(self, stage: str):
        """Add the time since the last lap (or the frame's start) to ``stage``."""
        now = time.perf_counter()
        self.seconds[stage] += now - self._t
        self._t = now

    @property
    def total(self) -> float:
        """The seconds of every stage together."""
        return sum(self.seconds.values())

    def mean_ms(self) -> dict:
        """Each stage's milliseconds per frame ({} before a frame)."""
        if self.frames == 0:
            return {}
        return {k: 1e3 * v / self.frames for k, v in self.seconds.items()}

    def copy(self) -> "StageClock":
        """An independent clock with the same figures."""
        new = StageClock.__new__(StageClock)
        new.seconds = dict(self.seconds)
        new.frames, new.passes, new._t = self.frames, self.passes, self._t
        return new


__all__ = ["STAGES", "StageClock"]
