"""Find the files under ``config/`` wherever the package was installed.

Looked for, in order: ``$GIB_ROS_CONFIG_DIR``; ``share/gib_ros/config`` under every prefix
of ``$AMENT_PREFIX_PATH`` (colcon / ``ros2 run``); ``share/gib_ros/config`` under
``sys.prefix`` (``pip install`` puts the data files there); the source tree's ``config/``
beside the package (editable installs and checkouts). pip does not set
``AMENT_PREFIX_PATH``, so the ament index alone is not enough.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path


def config_dirs() -> list[Path]:
    """Candidate ``config`` directories, most specific first (existing ones only)."""
    candidates: list[Path] = []
    env = os.environ.get("GIB_ROS_CONFIG_DIR")
    if env:
        candidates.append(Path(env))
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidates.append(Path(prefix) / "share" / "gib_ros" / "config")
    candidates.append(Path(sys.prefix) / "share" / "gib_ros" / "config")
    candidates.append(Path(__file__).resolve().parents[2] / "config")
    return [c for c in candidates if c.is_dir()]


def config_path(name: str) -> Path:
    """Path of ``config/<name>``; FileNotFoundError listing where it was looked for."""
    for directory in config_dirs():
        path = directory / name
        if path.is_file():
            return path
    searched = ", ".join(str(d) for d in config_dirs()) or "(no config directory found)"
    raise FileNotFoundError(f"config file {name!r} not found in any of: {searched}")
