"""The one place numba is configured for the core's compiled kernels.

Every kernel of the core is decorated with :func:`njit` from here, never with ``numba.njit``
directly, so the options are written once:

* ``cache=True``: the machine code is kept on disk, so a process pays the compile once per
  kernel version (a few seconds) and later processes start at once;
* ``nogil=True``: a kernel releases the GIL, so a ROS executor thread can run beside it;
* ``error_model="numpy"``: a division by zero gives inf/nan instead of raising (the kernels
  guard their divisions; this removes the checks from the inner loops);
* no ``fastmath``: the kernels rely on IEEE arithmetic (exact volume bookkeeping, mirror
  symmetry to round-off, a stable field left bit-identical).

The cache lives next to the sources (numba's ``__pycache__``) when the package directory is
writable. An installed package (a ROS install space, a system site-packages) often is not;
then, unless the user already chose ``NUMBA_CACHE_DIR``, it goes to a per-user cache
directory: ``$XDG_CACHE_HOME/gib_ros/numba``, else ``~/.cache/gib_ros/numba``, else a
folder in the system's temporary directory. This must happen before numba is imported,
because numba reads ``NUMBA_CACHE_DIR`` when it loads its configuration.
"""
from __future__ import annotations

import os
import sys
import tempfile

#: Options every compiled kernel of the core uses (see the module docstring).
NJIT_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}

_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _writable_dir(path: str) -> bool:
    """True if ``path`` exists as a directory we can write into, or can be created."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def user_cache_dir() -> str:
    """The per-user folder for numba's cache: ``$XDG_CACHE_HOME/gib_ros/numba``, else
    ``~/.cache/gib_ros/numba``, else ``<tmp>/gib_ros-numba-<uid>``; the first writable one."""
    candidates = []
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        candidates.append(os.path.join(xdg, "gib_ros", "numba"))
    home = os.path.expanduser("~")
    if home and home != "~":
        candidates.append(os.path.join(home, ".cache", "gib_ros", "numba"))
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    candidates.append(os.path.join(tempfile.gettempdir(), f"gib_ros-numba-{uid}"))
    for path in candidates:
        if _writable_dir(path):
            return path
    return candidates[-1]


def _configure_cache_dir() -> None:
    """Point NUMBA_CACHE_DIR at a user cache when the package directory is read-only and the
    user set nothing; numba's own choice (next to the sources) otherwise."""
    if os.environ.get("NUMBA_CACHE_DIR") or os.access(_PACKAGE_DIR, os.W_OK | os.X_OK):
        return
    os.environ["NUMBA_CACHE_DIR"] = user_cache_dir()
    if "numba" in sys.modules:            # imported before us: make it read the setting
        from numba.core import config
        config.reload_config()


_configure_cache_dir()

import numba  # noqa: E402  (NUMBA_CACHE_DIR must be settled first)


def njit(*args, **options):
    """``numba.njit`` with the core's options (:data:`NJIT_OPTIONS`); use as ``@njit`` or
    ``@njit(some_option=...)`` (an option given here overrides the default)."""
    merged = dict(NJIT_OPTIONS)
    merged.update(options)
    if args and callable(args[0]) and len(args) == 1:
        return numba.njit(**merged)(args[0])
    return numba.njit(*args, **merged)


__all__ = ["NJIT_OPTIONS", "njit", "user_cache_dir"]
