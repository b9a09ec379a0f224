"""Test scenes for the physics checks: initial height fields that stress the collapse.

Each builder takes a core :class:`gib_ros.core.container.Container` and returns heights
(rows, cols, m; 0 outside the container), or a scene dict for
:meth:`gib_ros.core.scene.Scene.from_dict`. Lengths in m, volumes in m^3.

* :func:`cylinder`: a squat or tall column of radius R and aspect H / R (a poured cup);
* :func:`cliff`: a level layer of height H on one side of a line, bare on the other (a cut);
* :func:`notch`: a level layer with a trench of vertical walls cut through it;
* :func:`noise`: a random layer (a rough surface with many small steep faces);
* the core's presets give the spike, the pile of a given flank angle and the flat layer.
"""
from __future__ import annotations

import numpy as np


def cylinder(container, radius: float, aspect: float, centre=None) -> np.ndarray:
    """A column of ``radius`` (m) and height ``aspect * radius`` (m) on the container's
    centre (or ``centre``), cell centres inside the circle."""
    cx, cy = container.centre if centre is None else centre
    X, Y = container.grid_xy()
    inside = (np.hypot(X - cx, Y - cy) <= radius) & container.mask
    return np.where(inside, aspect * radius, 0.0)


def cliff(container, height: float, x0: float = None) -> np.ndarray:
    """A level layer ``height`` (m) thick where x < ``x0`` (m; default the centre's x)."""
    x0 = container.centre[0] if x0 is None else x0
    X, _ = container.grid_xy()
    return np.where((X < x0) & container.mask, height, 0.0)


def notch(container, height: float, width: float) -> np.ndarray:
    """A level layer ``height`` (m) thick with a trench ``width`` (m) wide along y through
    the centre, its walls vertical."""
    X, _ = container.grid_xy()
    trench = np.abs(X - container.centre[0]) < width / 2.0
    return np.where(container.mask & ~trench, height, 0.0)


def noise(container, mean_height: float, seed: int = 0) -> np.ndarray:
    """Independent uniform heights in [0, 2 * mean_height] (m) per cell (seeded)."""
    rng = np.random.default_rng(seed)
    return np.where(container.mask, rng.uniform(0.0, 2.0 * mean_height, container.shape), 0.0)


def square_pan(side: float, cells: int, wall_height: float = 0.05) -> dict:
    """Scene fields of a square pan of ``side`` (m) gridded ``cells`` x ``cells``."""
    half = side / 2.0
    return {"container": {"shape": "polygon",
                          "vertices": [[-half, -half], [half, -half], [half, half],
                                       [-half, half]]},
            "resolution": side / cells, "wall_height": wall_height}
