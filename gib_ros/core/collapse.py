"""The one interface of the collapse models (§II.C, §III) and their options.

A collapse model keeps the GIB's surface at the angle of repose. Every model is a class with

* ``name`` (str): the registry key (``scene["collapse_model"]``);
* ``OPTIONS`` (tuple of :class:`Option`): its knobs, with defaults and ranges; they are
  given as ``scene["collapse_options"]`` and validated here, so the scene, the ROS node, the
  benchmarks and the stability sweep all read the same table;
* ``progress_option`` (str): the option the benchmarks sweep (how fast a collapse runs);
* ``__init__(container, material, options)``: binds it to a frozen scene (tables that depend
  only on the container are built once);
* ``new_state()``: its share of the changing state (a :class:`ModelState`), kept in
  :class:`gib_ros.core.state.SimState`, never in the model object;
* ``step(h, frame, state) -> CollapseOutput``: one frame on the cell vector ``h`` (m) in
  place.

A :class:`ModelState` has ``busy`` (a collapse is still being applied), ``reset()`` and
``copy()``. The registry that everything reads is
:data:`gib_ros.core.collapse_models.COLLAPSE_MODELS`: adding a model is one module plus one
line there.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from .errors import SceneError
from .validate import choice, finite_number, mapping


@dataclass(frozen=True)
class Option:
    """One knob of a collapse model.

    ``default`` is a value or a callable ``default(material)`` (a knob the material sets,
    §III.B); ``lo``/``hi`` bound a number (inclusive); ``choices`` list the allowed strings;
    ``integer`` asks for a whole number.
    """

    name: str
    default: object
    description: str
    lo: float | None = None
    hi: float | None = None
    integer: bool = False
    choices: tuple = ()

    def default_for(self, material):
        """The default value for ``material``."""
        return self.default(material) if callable(self.default) else self.default

    def check(self, field_name: str, value):
        """The value, validated (SceneError naming ``field_name`` otherwise)."""
        if self.choices:
            return choice(field_name, value, self.choices)
        return finite_number(field_name, value, lo=self.lo, hi=self.hi, integer=self.integer)


def resolve_options(model_cls, material, given, prefix: str = "collapse_options") -> dict:
    """Every option of ``model_cls``: ``given`` (a mapping) validated, defaults filled in."""
    known = {o.name: o for o in model_cls.OPTIONS}
    given = mapping(prefix, {} if given is None else given)
    unknown = set(given) - set(known)
    if unknown:
        raise SceneError(prefix, f"unknown option(s) {sorted(map(str, unknown))} of the "
                                 f"{model_cls.name!r} model; known: {sorted(known)}")
    return {name: opt.check(f"{prefix}.{name}", given[name]) if name in given
            else opt.default_for(material) for name, opt in known.items()}


class FrameContext(NamedTuple):
    """What a collapse model reads in one frame (all fixed for the frame).

    ``b``: bottom elevation of the cells (m, cell vector) or None on a level container;
    ``b_slope``: |grad b| = tan(tilt); ``tan_repose``: tan(angle of repose);
    ``cell_area``: dx^2 (m^2); ``dt``: the frame's time step (s); ``blocked``: bool cell
    vector of the cells the tool holds (:mod:`gib_ros.core.tool`), or None: a model moves
    nothing into or out of them; ``backed``: an avalanche stage follows in the frame (it
    takes any face left steeper than repose), so a model may leave a pile it could only
    reshape by lifting material.

    Immutable: a named tuple, built once a frame in a third of a dataclass's time.
    """

    b: np.ndarray | None
    b_slope: float
    tan_repose: float
    cell_area: float
    dt: float
    blocked: np.ndarray | None = None
    backed: bool = False


@dataclass
class CollapseOutput:
    """What one frame of a collapse model did: ``moved`` (m^3 of GIB that changed place),
    ``events`` (the collapses it started, :class:`gib_ros.core.events.CollapseEvent`) and
    ``busy_area`` (bool cell vector of the cells a collapse in progress owns, or None)."""

    moved: float = 0.0
    events: list = field(default_factory=list)
    busy_area: np.ndarray | None = None


class ModelState(Protocol):
    """A collapse model's share of the simulation state."""

    @property
    def busy(self) -> bool: ...

    def reset(self) -> None: ...

    def copy(self) -> "ModelState": ...


class CollapseModel(Protocol):
    """The interface every collapse model provides (module docstring)."""

    name: str
    OPTIONS: tuple
    progress_option: str

    def new_state(self) -> ModelState: ...

    def step(self, h: np.ndarray, frame: FrameContext, state: ModelState) -> CollapseOutput: ...


class NoState:
    """The state of a model that keeps nothing between frames."""

    busy = False

    def reset(self):
        """Nothing to forget."""

    def copy(self) -> "NoState":
        return self
