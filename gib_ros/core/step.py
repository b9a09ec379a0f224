"""One frame of the simulation: a short list of named stages over (scene, state).

:func:`step` advances a :class:`gib_ros.core.state.SimState` by one frame of ``dt`` seconds
on a frozen :class:`gib_ros.core.scene.Scene`:

1. **orient** (§II.B, :func:`gib_ros.core.gravity.orient`): gravity in the container frame
   gives the tilted bottom b;
   **tool** (§I, §IV "interference with cookwares", :func:`gib_ros.core.tool.tool_stage`):
   the spatula or ladle moves to its new pose, pushing the GIB ahead of it (what it pushes
   over the rim is spilled); its cells are blocked for the stages below while it is there;
2. **slide** (§II.B, :func:`gib_ros.core.manipulation_ts.slide_stage`): the manipulation TS
   moves the GIB over the bottom once the tilt passes the friction angle (a full rim pours
   in each of its substeps);
3. **collapse** (§II.C or §III, the scene's collapse model from
   :data:`gib_ros.core.collapse_models.COLLAPSE_MODELS`): keeps the surface at the angle
   of repose where the model sees it (the §III TS reshapes whole cone-shaped areas);
4. **avalanche** (:func:`gib_ros.core.avalanche.avalanche_stage`, unless the scene turns it
   off): wherever a neighbour pair is still steeper than repose against the current
   gravity, material passes downhill until it is not, paced in physical time, outside the
   areas a collapse in progress owns;
5. **pour** (:func:`gib_ros.core.manipulation_ts.pour_stage`): what the collapse left above
   the wall at the rim pours out; with what the slide and the avalanche poured in their
   substeps, it is counted as spilled;
6. **settle**: a frame that changed nothing, with nothing in progress, marks the state
   settled; until gravity changes or heights are written, later frames return at once
   (``StepResult.idle``), so a settled pile in a still container costs almost nothing.

On its side or upside down (past ``TIPPED_OVER_DEG``) everything pours out at once.
Bad input (dt, gravity, orientation) raises ValueError before anything changes.
"""
from __future__ import annotations

from .avalanche import avalanche_stage
from .collapse import FrameContext
from .events import SpillEvent, StepResult
from .gravity import gravity_from_quaternion, orient, unit_gravity
from .manipulation_ts import pour_stage, slide_stage
from .tool import tool_stage
from .validate import time_step

#: The default frame length (s): 60 frames a second.
DEFAULT_DT = 1.0 / 60.0

#: One pass of the stages (s) with the avalanche on: frames run whole passes of this length
#: on a clock of their own (a longer frame runs several, a shorter one may run none).
SUBFRAME_S = 1.0 / 60.0


def frame_inputs(gravity=None, dt=DEFAULT_DT, orientation=None):
    """(unit gravity or None, dt in s) from a step's inputs; ValueError for a bad one."""
    dt = time_step(dt)
    if orientation is not None:
        if gravity is not None:
            raise ValueError("give gravity or orientation, not both")
        gravity = gravity_from_quaternion(orientation)
    return (None if gravity is None else unit_gravity(gravity)), dt


def step(scene, state, gravity=None, dt: float = DEFAULT_DT, orientation=None) -> StepResult:
    """Advance ``state`` by one frame of ``dt`` seconds on ``scene``, under ``gravity``
    (container frame, any length > 0; None keeps the last) or the container's
    ``orientation``, a quaternion (x, y, z, w) from the container to a z-up world.

    With the avalanche on, the stages (tool and 2 to 6) run in passes of exactly SUBFRAME_S
    seconds: a frame adds dt to the time carried from the last one (``state.pending_s``)
    and runs the whole passes in it, as a physics engine keeps a fixed time step whatever
    the display's rate ("fix your timestep"). What happens once a pass (a collapse model's
    search, a pour at the rim) then happens as often per second at any dt, and the state
    after a given time is the same whether it came in frames of 1/240 s or 1/5 s (with a
    pass a frame, the collapse search ran four times as often per simulated second at
    1/240 s as at 1/60 s). In a frame too short for a pass only the tool moves (to its
    new pose, pushing what is in its way); ``moved`` is then True unless the state is
    settled (the GIB may be in motion). The slide's and the
    avalanche's substeps keep their own time inside the passes too. The paper's models on
    their own (avalanche off) take one pass a frame of dt, as the paper does."""
    g, dt = frame_inputs(gravity, dt, orientation)
    container = scene.container
    clock = state.stage_clock
    if clock is not None:
        clock.start_frame()
    if g is not None and state.orientation.differs_from(g):
        state.orientation = orient(g, container.cells)      # 1. orient
        state.settled = False
        state.slide_jammed = False
        if clock is not None:
            clock.lap("orient")
    state.time += dt
    state.frame += 1
    if state.settled:
        return StepResult(volume=state.rest_volume, idle=True)
    if state.orientation.tipped:
        return _tip_out(scene, state)
    if scene.avalanche is None:                      # the paper's models: a pass a frame
        n, length = 1, dt
    else:
        state.pending_s += dt
        n = int(state.pending_s / SUBFRAME_S + 1e-9)
        state.pending_s = max(0.0, state.pending_s - n * SUBFRAME_S)
        length = SUBFRAME_S
        if n == 0:                                   # no whole pass yet: only the tool moves
            return _tool_only(scene, state)
    if n == 1:                                       # the usual frame: one pass, one result
        total = _subframe(scene, state, length)
    else:
        total = StepResult()
        for _ in range(n):
            res = _subframe(scene, state, length)
            total.events += res.events
            total.spilled_volume += res.spilled_volume
            total.slid_volume += res.slid_volume
            total.collapsed_volume += res.collapsed_volume
            total.avalanche_volume += res.avalanche_volume
            total.pushed_volume += res.pushed_volume
            total.swept_cells += res.swept_cells
            total.moved = total.moved or res.moved
            if state.settled:
                break
        if total.spilled_volume > 0.0:               # one spill event a frame
            total.events = [e for e in total.events if not isinstance(e, SpillEvent)]
            total.events.append(_spill_event(scene, state, total.spilled_volume))
    total.volume = state.rest_volume = state.volume(container)
    if state.settled:
        state.pending_s = 0.0
    if clock is not None:
        clock.lap("settle")
    return total


def _subframe(scene, state, dt: float) -> StepResult:
    """The tool stage and stages 2 to 6 over ``dt`` seconds."""
    container = scene.container
    clock = state.stage_clock
    if clock is not None:
        clock.passes += 1
        clock.lap("settle")          # what came before the pass: the frame's own work
    tool = _move_tool(scene, state)                                              # tool
    blocked = tool.blocked
    if clock is not None:
        clock.lap("tool")
    slid, slide_poured = slide_stage(scene, state, dt, blocked)                  # 2. slide
    if clock is not None:
        clock.lap("slide")
    o = state.orientation
    collapse = scene.collapse.step(state.h, FrameContext(                        # 3. collapse
        b=o.b, b_slope=o.b_slope, tan_repose=scene.material.tan_repose,
        cell_area=container.cell_area, dt=dt, blocked=blocked,
        backed=scene.avalanche is not None), state.collapse)
    busy = collapse.busy_area
    if blocked is not None:
        busy = blocked if busy is None else (busy | blocked)
    if clock is not None:
        clock.lap("collapse")
    avalanche, poured = avalanche_stage(scene, state, dt, busy)                  # 4. avalanche
    if clock is not None:
        clock.lap("avalanche")
    spilled = pour_stage(scene, state) + tool.spilled + poured + slide_poured    # 5. pour
    if clock is not None:
        clock.lap("pour")
    moved = slid + collapse.moved + avalanche + tool.moved
    if collapse.moved + avalanche + tool.moved > 0.0 or spilled > 0.0:   # heights changed:
        state.slide_jammed = False                                       # it may slide
    # 6. settle; with the tool in, its cells keep the avalanche's list awake (it waits for
    # the block to lift): a frame in which the avalanche moved nothing, and has no substep
    # waiting for the next frame, then counts as quiet
    av = state.avalanche
    quiet = (av is None or av.settled
             or (blocked is not None and avalanche == 0.0 and not av.waiting
                 and not state.collapse.busy))
    state.settled = (moved == 0.0 and spilled == 0.0 and not state.collapse.busy
                     and state.slide_speed == 0.0 and quiet)
    events = list(collapse.events)
    if tool.event is not None:
        events.append(tool.event)
    if spilled > 0.0:
        events.append(_spill_event(scene, state, spilled))
    # in motion, its next slide or avalanche substep in a later frame
    waiting = state.slide_speed > 0.0 or (av is not None and av.waiting)
    return StepResult(events=events, spilled_volume=spilled,
                      moved=moved > 0.0 or spilled > 0.0 or waiting,
                      slid_volume=slid, collapsed_volume=collapse.moved,
                      avalanche_volume=avalanche, pushed_volume=tool.moved,
                      swept_cells=tool.swept_cells)


def _move_tool(scene, state):
    """The tool stage; a tool that moves frees what the slide had found jammed."""
    ts = state.tool
    if ts is not None and ts.pose != ts.at:
        state.slide_jammed = False
    return tool_stage(scene, state)


def _tool_only(scene, state) -> StepResult:
    """A frame too short for a pass of the stages: the tool, an input like gravity, still
    goes to its new pose and pushes what is in its way (its cells are then the pose's);
    nothing else moves until the pass. ``moved`` is True: the state is not settled."""
    ts = state.tool
    if ts is None or ts.pose == ts.at:
        return StepResult(moved=True, volume=state.volume(scene.container))
    tool = _move_tool(scene, state)
    events = [] if tool.event is None else [tool.event]
    if tool.spilled > 0.0:
        events.append(_spill_event(scene, state, tool.spilled))
    return StepResult(events=events, spilled_volume=tool.spilled, moved=True,
                      pushed_volume=tool.moved, swept_cells=tool.swept_cells,
                      volume=state.volume(scene.container))


def _tip_out(scene, state) -> StepResult:
    """On its side or upside down: all of the GIB pours out in this frame."""
    spilled = state.volume(scene.container)
    state.h[...] = 0.0
    state.spilled += spilled
    state.settled = True
    state.rest_volume = 0.0
    events = [_spill_event(scene, state, spilled)] if spilled > 0.0 else []
    return StepResult(events=events, spilled_volume=spilled, moved=spilled > 0.0, volume=0.0)


def _spill_event(scene, state, volume: float) -> SpillEvent:
    """The event of ``volume`` m^3 poured over the rim (the running total is the state's)."""
    return SpillEvent(volume=volume, total_spilled=state.spilled, model=scene.collapse_model)
