"""The simulator facade: one object a user drives from Python (and the ROS node wraps).

The fixed model (container, material, grid; :class:`Scene`) is kept apart from the
changing state (heights, spilled volume, sliding speed, collapses in progress), as MuJoCo
keeps mjModel apart from mjData.

One :meth:`Simulator.step` is one frame:

1. the container's orientation (gravity in its frame) gives the tilted bottom b (§II.B);
2. the manipulation TS slides the GIB once the tilt passes the friction angle (§II.B,
   :mod:`gib_ros.core.manipulation_ts`);
3. the collapse model keeps the surface at the angle of repose: the proposed Gaussian-TS
   model (§III, :mod:`gib_ros.core.ts_collapse`) or the conventional local rule (§II.C,
   :mod:`gib_ros.core.local_collapse`);
4. what rises above the wall at the rim pours out and is counted as spilled.

A frame that changed nothing marks the state settled; while the orientation stays the
same, later frames then return at once (``StepResult.idle``), so a settled pile in a still
container costs almost nothing.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import SceneError
from .events import CollapseEvent, StepResult
from .gravity import (LEVEL_GRAVITY, bottom_elevation, gravity_from_quaternion, tilt_angle_deg,
                      unit_gravity)
from .local_collapse import LocalCollapse
from .manipulation_ts import pour_over_rim, slide, slide_speed
from .scene import Scene, validate_heights
from .ts_collapse import TSCollapse


class Simulator:
    """A GIB in a container. ``Simulator(scene)`` with a :class:`Scene` or a scene dict."""

    def __init__(self, scene=None, heights=None):
        self.scene = scene if isinstance(scene, Scene) else Scene.from_dict(scene)
        self.container = self.scene.container
        self.material = self.scene.material
        self.collapse_model = self.scene.collapse_model
        self._model = (TSCollapse(self.container, surface_shape=self.scene.spec["ts_surface"])
                       if self.collapse_model == "ts"
                       else LocalCollapse(self.container))
        self._cells = self.container.cells
        self._h = np.array(self.scene.initial, dtype=float)       # (ny, nx) mirror for readers
        self._hv = self._cells.gather(self._h)                     # the state: inside cells
        self._view = self._h.view()
        self._view.setflags(write=False)
        self._set_gravity(np.array(LEVEL_GRAVITY))
        self.reset()
        if heights is not None:
            self.set_heights(heights)

    # -- state -----------------------------------------------------------------------
    def reset(self):
        """Back to the scene's initial heights; spilled volume, speed and time to zero."""
        self._h[...] = self.scene.initial
        self._hv[...] = self._cells.gather(self._h)
        self._restart()
        self.spilled = 0.0
        self.initial_volume = self.container.volume(self._h)
        self.time = 0.0
        self.frame = 0

    def set_heights(self, heights):
        """Replace the heights (m); validated (shape, finite, >= 0, zero outside), else SceneError
        and nothing changes. The initial volume becomes the new volume, spilled goes to zero."""
        arr = validate_heights(self.container, heights)
        self._h[...] = arr
        self._hv[...] = self._cells.gather(self._h)
        self._restart()
        self.spilled = 0.0
        self.initial_volume = self.container.volume(self._h)

    def _restart(self):
        self._speed = 0.0
        self._settled = False
        self._mirror_stale = False                  # callers just wrote both layouts
        self._model.reset()

    @property
    def heights(self) -> np.ndarray:
        """Read-only view of the heights (m), rows along y, columns along x, 0 outside."""
        if self._mirror_stale:
            self._cells.scatter(self._hv, self._h)
            self._mirror_stale = False
        return self._view

    @property
    def volume(self) -> float:
        """GIB volume in the container (m^3), eq. 1."""
        return float(self._hv.sum()) * self.container.cell_area

    @property
    def gravity(self) -> np.ndarray:
        """Unit gravity in the container frame."""
        return self._g.copy()

    @property
    def tilt_deg(self) -> float:
        """Tilt of the container from level (deg)."""
        return tilt_angle_deg(self._g)

    @property
    def slide_speed(self) -> float:
        """Current sliding speed of the GIB over the bottom (m/s)."""
        return self._speed

    @property
    def settled(self) -> bool:
        """True when the last frame changed nothing and nothing is in progress."""
        return self._settled

    def _set_gravity(self, g):
        self._g = g
        self._up = -g
        cells = self._cells
        self._b = bottom_elevation(g, cells.x, cells.y, self.container.centre, vectors=True, unit=True)
        self._tipped = self._b is None
        self._b_slope = 0.0
        if self._b is not None:
            sin_a = math.hypot(self._up[0], self._up[1])
            if sin_a < 1e-12:
                self._b = None                      # level: phi = h, skip the additions
            else:
                self._b_slope = sin_a / self._up[2]

    # -- one frame ---------------------------------------------------------------------
    def step(self, gravity=None, dt: float = 1.0 / 60.0, orientation=None) -> StepResult:
        """Advance one frame of ``dt`` seconds under ``gravity`` (container frame, any
        length > 0; None keeps the last), or under the container's ``orientation``, a
        quaternion (x, y, z, w) from the container to a z-up world. ValueError for a bad
        gravity, orientation or dt (state unchanged)."""
        if orientation is not None:
            if gravity is not None:
                raise ValueError("give gravity or orientation, not both")
            gravity = gravity_from_quaternion(*orientation)
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"dt must be a number of seconds, got {dt!r}") from None
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"dt must be a finite number of seconds > 0, got {dt!r}")
        if gravity is not None:
            g = unit_gravity(gravity)
            if abs(g[0] - self._g[0]) > 1e-12 or abs(g[1] - self._g[1]) > 1e-12 \
                    or abs(g[2] - self._g[2]) > 1e-12:
                self._set_gravity(g)
                self._settled = False
        self.time += dt
        self.frame += 1
        if self._settled:
            return StepResult(volume=self.volume, idle=True)

        h = self._hv
        cell_area = self.container.cell_area
        if self._tipped:                              # on its side or upside down: all pours out
            spilled = float(h.sum()) * cell_area
            h[...] = 0.0
            self._mirror_stale = True
            self.spilled += spilled
            self._settled = True
            return StepResult(spilled_volume=spilled, moved=spilled > 0.0, volume=0.0)

        slid = 0.0
        if self._b is not None:
            self._speed = slide_speed(self._speed, self._up, self.material.tan_friction, dt)
            if self._speed > 0.0:
                slid = slide(h, self._b, self._cells, self.container.resolution, self._speed,
                             self._up, self.material.tan_friction, dt,
                             self.material.tan_repose) * cell_area
                if slid == 0.0:
                    self._speed = 0.0                  # jammed against the wall: at rest
        else:
            self._speed = 0.0

        events = []
        if self.collapse_model == "ts":
            collapsed, events = self._model.step(h, self._b, self._b_slope, self.material)
        else:
            collapsed, changed = self._model.step(h, self._b, self.material.tan_repose,
                                                  self.material.local_passes)
            if collapsed > 0.0:
                events.append(self._local_event(changed, collapsed * cell_area))
        collapsed *= cell_area
        moved = slid + collapsed
        spilled = pour_over_rim(h, self._cells, self.container.wall_height) * cell_area
        self.spilled += spilled
        if moved > 0.0 or spilled > 0.0:
            self._mirror_stale = True              # the (ny, nx) mirror is rebuilt when read
        self._settled = (moved == 0.0 and spilled == 0.0 and not self._model.busy
                         and self._speed == 0.0)
        return StepResult(events=events, spilled_volume=spilled, moved=moved > 0.0 or spilled > 0.0,
                          volume=float(h.sum()) * cell_area, slid_volume=slid, collapsed_volume=collapsed)

    def _local_event(self, changed, volume) -> CollapseEvent:
        """The cells one frame of the §II.C model changed, reported as one event."""
        cells = self._cells
        xs, ys = cells.x[changed], cells.y[changed]
        x, y = float(xs.mean()), float(ys.mean())
        return CollapseEvent(x=x, y=y, apex_height=float(self._hv[changed].max()),
                             radius=float(np.hypot(xs - x, ys - y).max()), ratio=None,
                             volume=volume, steps=self.material.local_passes, model="local")


__all__ = ["Simulator", "SceneError"]
