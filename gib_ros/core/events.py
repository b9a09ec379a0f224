"""What a step reports: collapse events (§III.E), spill events, push events (the tool, issue
11) and the step result."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class CollapseEvent:
    """One collapse (proposed model: one final vertex candidate P with R < 1, §III.E;
    conventional model: the cells one frame's passes moved, §II.C).

    x, y: position of P, or the centre of the moved cells (m, container frame);
    apex_height: h at P before the collapse (m); radius: of the collapse area (m);
    ratio: R = V_GIB / V_p (eqs. 4, 5), None for the conventional model (it has no R);
    volume: GIB volume the collapse moves (m^3); steps: frames it takes (the progress
    knob, §III.B) or passes per frame for the conventional model; model: "ts" | "local".
    """

    x: float
    y: float
    apex_height: float
    radius: float
    ratio: float | None
    volume: float
    steps: int
    model: str
    kind: str = "collapse"

    def to_dict(self) -> dict:
        """JSON-ready dict; a missing ratio is None (JSON null)."""
        d = asdict(self)
        if d["ratio"] is not None and not math.isfinite(d["ratio"]):
            d["ratio"] = None
        return d


@dataclass(frozen=True)
class SpillEvent:
    """A frame that poured GIB over the rim.

    volume: m^3 spilled in this frame; total_spilled: m^3 spilled since the start (or the
    last reset); model: the collapse model of the scene. It has no position: x, y,
    apex_height, radius and ratio are None in its dict, and steps is 1 (the one frame).
    """

    volume: float
    total_spilled: float
    model: str
    kind: str = "spill"

    def to_dict(self) -> dict:
        """JSON-ready dict with the same keys as a CollapseEvent's, plus total_spilled."""
        return {"x": None, "y": None, "apex_height": None, "radius": None, "ratio": None,
                "volume": float(self.volume), "steps": 1, "model": self.model,
                "kind": self.kind, "total_spilled": float(self.total_spilled)}


@dataclass(frozen=True)
class PushEvent:
    """A frame in which the tool (:mod:`gib_ros.core.tool`) pushed GIB.

    volume: m^3 the tool carried in this frame (what it pushed over the rim included);
    spilled: m^3 of it pushed over the rim; x, y: the tool's centre (m, container frame) and
    z: its lowest edge above the bottom (m) at the end of the frame; yaw_deg: its normal
    (deg from +x); swept_cells: cells the push visited; model: the scene's collapse model.
    In its dict apex_height, radius and ratio are None and steps is 1 (the one frame).
    """

    volume: float
    spilled: float
    x: float
    y: float
    z: float
    yaw_deg: float
    swept_cells: int
    model: str
    kind: str = "push"

    def to_dict(self) -> dict:
        """JSON-ready dict with the same keys as a CollapseEvent's, plus spilled, z, yaw_deg
        and swept_cells."""
        return {"x": float(self.x), "y": float(self.y), "apex_height": None, "radius": None,
                "ratio": None, "volume": float(self.volume), "steps": 1, "model": self.model,
                "kind": self.kind, "spilled": float(self.spilled), "z": float(self.z),
                "yaw_deg": float(self.yaw_deg), "swept_cells": int(self.swept_cells)}


@dataclass
class StepResult:
    """What one :meth:`Simulator.step` did.

    events: collapses started in this step (CollapseEvent) and, when the step poured
    material over the rim, one SpillEvent; spilled_volume: m^3 poured over the rim in
    this step; moved: whether any height changed, or the GIB is in motion and its next
    slide or avalanche substep falls in a later frame (a frame shorter than the substep
    its speed sets; False means at rest); volume: m^3 left in the container;
    idle: the step found nothing to do and skipped the work; slid_volume,
    collapsed_volume and avalanche_volume: m^3 the manipulation TS (§II.B), the collapse
    model and the avalanche stage moved; pushed_volume: m^3 the tool carried (issue 11,
    spilled_volume includes what it pushed over the rim) and swept_cells the cells its push
    visited.
    """

    events: list = field(default_factory=list)
    spilled_volume: float = 0.0
    moved: bool = False
    volume: float = 0.0
    idle: bool = False
    slid_volume: float = 0.0
    collapsed_volume: float = 0.0
    avalanche_volume: float = 0.0
    pushed_volume: float = 0.0
    swept_cells: int = 0
