"""The simulation state: everything that changes from frame to frame, in one object.

MuJoCo keeps the fixed ``mjModel`` apart from the changing ``mjData``; here the fixed part is
the :class:`gib_ros.core.scene.Scene` (container, material, grid, model options) and the
changing part is a :class:`SimState`. :func:`gib_ros.core.step.step` advances a state on a
scene. A state can be copied (snapshot, branch, restore) and several states can run on one
scene.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .container import cell_volume
from .gravity import LEVEL_GRAVITY, Orientation, orient, unit_gravity
from .tool import ToolState


@dataclass(eq=False)
class SimState:
    """The changing state of one simulation.

    ``h``: heights of the container's inside cells (m, a cell vector, row-major order of
    :class:`gib_ros.core.container.CellVectors`); ``orientation``: the current gravity and
    the tilted bottom it gives (:class:`gib_ros.core.gravity.Orientation`); ``collapse``:
    the collapse model's own state (collapses in progress, :mod:`gib_ros.core.collapse`);
    ``slide_speed``: speed of the GIB over the bottom (m/s, §II.B); ``slide_progress``: the
    part of a one-cell slide substep travelled and not yet moved (0 to 1); ``slide_jammed``:
    the last slide substep moved nothing, so the GIB rests until heights or gravity change
    (:func:`gib_ros.core.manipulation_ts.slide_stage`); ``pending_s``: the seconds of frames
    not yet run as a pass of the stages (under :data:`gib_ros.core.step.SUBFRAME_S`);
    ``spilled``: m^3 poured over the rim since the start; ``initial_volume``: m^3 at the
    start; ``time`` (s) and ``frame``: simulated so far; ``settled``: the last frame changed
    nothing and nothing is in progress, so frames are skipped until gravity changes or
    heights are written; ``avalanche``: the avalanche stage's awake cells and thresholds
    (:class:`gib_ros.core.avalanche.AvalancheState`), None when the scene has no avalanche;
    ``tool``: the tool's pose (None: lifted out), where it was left and the cells it blocks
    (:class:`gib_ros.core.tool.ToolState`); ``stage_clock``: None, or a
    :class:`gib_ros.core.stage_clock.StageClock` that frames add their stages' wall time to.
    """

    h: np.ndarray
    orientation: Orientation
    collapse: object
    initial_volume: float
    avalanche: object = None
    slide_speed: float = 0.0
    slide_progress: float = 0.0
    slide_jammed: bool = False
    pending_s: float = 0.0
    spilled: float = 0.0
    time: float = 0.0
    frame: int = 0
    settled: bool = False
    tool: object = None
    #: m^3 in the container when the state settled (what an idle frame reports without
    #: summing the cells again)
    rest_volume: float = 0.0
    stage_clock: object = None

    @classmethod
    def initial(cls, scene, heights=None) -> "SimState":
        """The state at the start of ``scene``: its initial heights (or ``heights``, a
        (rows, cols) array in m, already validated), level, nothing spilled."""
        cells = scene.container.cells
        grid = scene.initial if heights is None else heights
        h = cells.gather(np.asarray(grid, dtype=float))
        return cls(h=h,
                   orientation=orient(unit_gravity(LEVEL_GRAVITY), cells),
                   collapse=scene.collapse.new_state(),
                   initial_volume=cell_volume(h, scene.container.cell_area),
                   avalanche=None if scene.avalanche is None else scene.avalanche.new_state(),
                   tool=ToolState(cells.n))

    def copy(self) -> "SimState":
        """An independent copy: stepping either one leaves the other as it was."""
        return replace(self, h=self.h.copy(), collapse=self.collapse.copy(),
                       avalanche=None if self.avalanche is None else self.avalanche.copy(),
                       tool=None if self.tool is None else self.tool.copy(),
                       stage_clock=None if self.stage_clock is None else self.stage_clock.copy())

    def volume(self, container) -> float:
        """GIB volume in the container (m^3), eq. 1."""
        return cell_volume(self.h, container.cell_area)

    def heights_grid(self, container, out=None) -> np.ndarray:
        """The heights as a (rows, cols) array (m), row 0 at the smallest y, 0 outside."""
        if out is None:
            out = np.zeros(container.shape)
        return container.cells.scatter(self.h, out)


def carry_state(state: SimState, old_scene, new_scene) -> SimState:
    """A state for ``new_scene`` after a change of scene (a parameter change of the node).

    The heights are kept when the grid is the same (size, origin, mask) and the scene's
    initial heights come from the same source (the same preset mapping, file or array);
    then the kept volume becomes the initial volume and nothing counts as spilled. Otherwise
    the new scene starts from its own initial heights. Gravity and the tool's pose are kept
    either way (the tool is lowered in again at the next frame).
    """
    a, b = old_scene.container, new_scene.container
    same_grid = (a.nx == b.nx and a.ny == b.ny and np.allclose(a.origin, b.origin)
                 and np.array_equal(a.mask, b.mask))
    keep = same_grid and same_source(old_scene.spec.get("initial"), new_scene.spec.get("initial"))
    fresh = SimState.initial(new_scene, state.heights_grid(a) if keep else None)
    fresh.orientation = orient(state.orientation.gravity, b.cells)
    if state.tool is not None:
        fresh.tool = state.tool.carried(b.cells.n)
    return fresh


def same_source(a, b) -> bool:
    """Whether two ``initial`` specs of a scene name the same heights (arrays by value)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.shape == b.shape and np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_source(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_source(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b
