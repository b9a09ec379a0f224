"""The registry of collapse models: the one table the scene validation, the ROS parameter
choices, ``gib_bench`` and the stability sweep read. Adding a model is one module with a
class that follows :mod:`gib_ros.core.collapse` plus one line here."""
from __future__ import annotations

from .local_collapse import LocalCollapse
from .ts_collapse import TSCollapse

#: name -> model class; the first entry is the shipped default.
COLLAPSE_MODELS = {
    TSCollapse.name: TSCollapse,        # §III, the proposed model
    LocalCollapse.name: LocalCollapse,  # §II.C, the conventional model
}

DEFAULT_COLLAPSE_MODEL = next(iter(COLLAPSE_MODELS))
