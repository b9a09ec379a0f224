"""The simulator facade: one object a user drives from Python (and the ROS node wraps).

A :class:`Simulator` holds a frozen :class:`Scene` (container, material, grid, collapse
model and its options) and one :class:`gib_ros.core.state.SimState` (everything that
changes), as MuJoCo keeps mjModel apart from mjData. :meth:`Simulator.step` is one frame of
:func:`gib_ros.core.step.step` (orient -> tool -> slide -> collapse -> avalanche -> pour ->
settle; see there); :meth:`Simulator.set_tool_pose` and :meth:`Simulator.lift_tool` move the
cookware (:mod:`gib_ros.core.tool`).
The state can be copied and restored (:meth:`snapshot`, :meth:`restore`), and carried to a
new scene (:meth:`rebuilt`).
"""
from __future__ import annotations

import numpy as np

from .events import StepResult
from .gravity import tilt_angle_deg
from .scene import Scene, validate_heights
from .state import SimState, carry_state
from .step import DEFAULT_DT, step
from .tool import ToolState, pose_from


class Simulator:
    """A GIB in a container. ``Simulator(scene)`` with a :class:`Scene` or a scene dict;
    ``heights`` (rows, cols, m) replaces the scene's initial heights."""

    def __init__(self, scene=None, heights=None, state: SimState | None = None):
        self.scene = scene if isinstance(scene, Scene) else Scene.from_dict(scene)
        self.container = self.scene.container
        self.material = self.scene.material
        self.collapse_model = self.scene.collapse_model
        self._grid = np.array(self.scene.initial, dtype=float)     # (ny, nx) mirror for readers
        self._view = self._grid.view()
        self._view.setflags(write=False)
        self._state = None
        if state is not None:
            self.restore(state)
        else:
            self.reset()
            if heights is not None:
                self.set_heights(heights)

    # -- state -----------------------------------------------------------------------
    @property
    def state(self) -> SimState:
        """The live state (stepping changes it); :meth:`snapshot` gives a copy."""
        return self._state

    def snapshot(self) -> SimState:
        """A copy of the state, to :meth:`restore` later or to step elsewhere."""
        return self._state.copy()

    def restore(self, state: SimState):
        """Continue from a copy of ``state`` (one of this scene's, e.g. a :meth:`snapshot`)."""
        if state.h.shape != (self.container.cells.n,):
            raise ValueError(f"state: holds {state.h.shape[0]} cells, this scene has "
                             f"{self.container.cells.n}")
        self._set_state(state.copy())

    def reset(self):
        """Back to the scene's initial heights; spilled volume, speed and time to zero
        (gravity is kept)."""
        new = SimState.initial(self.scene)
        if self._state is not None:
            new.orientation = self._state.orientation
            new.tool = self._state.tool.carried(self.container.cells.n)
        self._set_state(new)

    def set_heights(self, heights):
        """Replace the heights (m); validated (shape, finite, >= 0, zero outside), else SceneError
        and nothing changes. The initial volume becomes the new volume, spilled goes to zero;
        gravity, time and frame are kept."""
        arr = validate_heights(self.container, heights)
        old = self._state
        new = SimState.initial(self.scene, arr)
        new.orientation, new.time, new.frame = old.orientation, old.time, old.frame
        new.tool = old.tool.carried(self.container.cells.n)
        self._set_state(new)

    def rebuilt(self, scene) -> "Simulator":
        """A simulator on ``scene`` (a Scene or a dict) that carries this one's state over
        where it can (:func:`gib_ros.core.state.carry_state`)."""
        scene = scene if isinstance(scene, Scene) else Scene.from_dict(scene)
        return Simulator(scene, state=carry_state(self._state, self.scene, scene))

    def _set_state(self, state: SimState):
        self._state = state
        self._mirror_stale = True

    @property
    def heights(self) -> np.ndarray:
        """Read-only view of the heights (m), rows along y, columns along x, 0 outside."""
        if self._mirror_stale:
            self._state.heights_grid(self.container, out=self._grid)
            self._mirror_stale = False
        return self._view

    @property
    def volume(self) -> float:
        """GIB volume in the container (m^3), eq. 1."""
        return self._state.volume(self.container)

    @property
    def gravity(self) -> np.ndarray:
        """Unit gravity in the container frame."""
        return self._state.orientation.gravity.copy()

    @property
    def tilt_deg(self) -> float:
        """Tilt of the container from level (deg)."""
        return tilt_angle_deg(self._state.orientation.gravity)

    @property
    def slide_speed(self) -> float:
        """Current sliding speed of the GIB over the bottom (m/s)."""
        return self._state.slide_speed

    @property
    def settled(self) -> bool:
        """True when the last frame changed nothing and nothing is in progress."""
        return self._state.settled

    @property
    def spilled(self) -> float:
        """m^3 poured over the rim since the start (or the last reset)."""
        return self._state.spilled

    @property
    def initial_volume(self) -> float:
        """m^3 in the container at the start (or the last reset or set_heights)."""
        return self._state.initial_volume

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self._state.time

    @property
    def frame(self) -> int:
        """Frames stepped."""
        return self._state.frame

    # -- the tool (issue 11, :mod:`gib_ros.core.tool`) ------------------------------------
    def set_tool_pose(self, x, y, z=0.0, yaw_deg=0.0):
        """Put the tool (the scene's ``tool``) at x, y (m, container frame, its centre), with
        its lowest edge z m above the bottom and its normal at yaw_deg from +x; the next
        step moves it there from where it was, pushing the GIB. ValueError naming the field
        (``tool.x``, ...) for anything but finite numbers within MAX_TOOL_COORD (nothing
        changes then)."""
        self._set_tool(pose_from((x, y, z, yaw_deg)))

    def lift_tool(self):
        """Take the tool out of the container (its cells are free again at the next step)."""
        self._set_tool(None)

    def _set_tool(self, pose):
        ts = self._state.tool
        if ts is None:                             # a state built without one
            ts = self._state.tool = ToolState(self.container.cells.n)
        if pose != ts.pose:
            ts.pose = pose
            self._state.settled = False

    @property
    def tool_pose(self):
        """The tool's pose (:class:`gib_ros.core.tool.ToolPose`) or None when lifted out."""
        return self._state.tool.pose

    @property
    def tool(self):
        """The tool's geometry (:class:`gib_ros.core.tool.Tool`, from the scene)."""
        return self.scene.tool

    @property
    def tool_cells(self) -> np.ndarray:
        """Bool (rows, cols) grid of the cells the tool held after the last step."""
        out = np.zeros(self.container.shape, dtype=bool)
        return self.container.cells.scatter(self._state.tool.blocked, out)

    # -- one frame ---------------------------------------------------------------------
    def step(self, gravity=None, dt: float = DEFAULT_DT, orientation=None) -> StepResult:
        """Advance one frame of ``dt`` seconds under ``gravity`` (container frame, any
        length > 0; None keeps the last), or under the container's ``orientation``, a
        quaternion (x, y, z, w) from the container to a z-up world. ValueError for a bad
        gravity, orientation or dt (state unchanged)."""
        res = step(self.scene, self._state, gravity=gravity, dt=dt, orientation=orientation)
        if not res.idle:    # (not res.moved: a film of 5e-324 m moves, its volume rounds to 0)
            self._mirror_stale = True              # the (ny, nx) mirror is rebuilt when read
        return res


__all__ = ["Simulator"]
