"""Every input check of the core in one place (issue 7).

Scene input (``Scene.from_dict``, ``Container.build``, ``Material``) is checked by
:func:`finite_number` and :func:`vector2`, which raise :class:`SceneError` naming the field
and saying the accepted range. Step input (``Simulator.step``, :mod:`gib_ros.core.gravity`)
is checked by :func:`gravity_vector`, :func:`orientation_quaternion` and :func:`time_step`,
which raise a plain ``ValueError`` (the documented error of a bad step).

A number is an ``int``, a ``float`` or a numpy integer/float scalar; booleans and strings
(``True``, ``"0.01"``) are refused, so is NaN, infinity and an integer too large for a
float.
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np

from .errors import SceneError

#: Shortest gravity vector accepted (any unit): below it the direction is noise.
MIN_GRAVITY_NORM = 1e-9
#: Smallest norm of an orientation quaternion accepted (it is normalised before use).
MIN_QUATERNION_NORM = 1e-6


def is_number(value) -> bool:
    """True for a real int/float (numpy scalars too), False for bool, str and the rest."""
    if type(value) is float or type(value) is int:          # the common case, quickly
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _as_float(value):
    """float(value) for a number, None if it is not one (or does not fit in a float)."""
    if not is_number(value):
        return None
    try:
        return float(value)
    except (OverflowError, TypeError, ValueError):
        return None


def _range_text(lo, hi, lo_open, hi_open) -> str:
    if lo is None and hi is None:
        return "a finite number"
    if hi is None:
        return f"a finite number {'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f"a finite number {'<' if hi_open else '<='} {hi:g}"
    return f"a finite number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def finite_number(field: str, value, lo=None, hi=None, lo_open: bool = False,
                  hi_open: bool = False, integer: bool = False):
    """``value`` as a float (an int with ``integer``) after checking it; SceneError otherwise.

    ``lo`` / ``hi``: bounds (None: unbounded), open or closed. ``integer``: a whole number
    (``64`` or ``64.0``), returned as int. The message names ``field`` and the range.
    """
    kind = "a whole number" if integer else "a finite number"
    expected = _range_text(lo, hi, lo_open, hi_open).replace("a finite number", kind)
    v = _as_float(value)
    if v is None:
        if isinstance(value, (bool, np.bool_)):
            got = f"the boolean {value!r}"
        elif isinstance(value, str):
            got = f"the string {value!r}"
        elif is_number(value):
            got = "a number too large for a float"
        else:
            got = f"{type(value).__name__} {short_repr(value)}"
        raise SceneError(field, f"must be {expected}, got {got}")
    bad = not math.isfinite(v) or (integer and v != math.floor(v))
    if not bad and lo is not None:
        bad = v <= lo if lo_open else v < lo
    if not bad and hi is not None:
        bad = v >= hi if hi_open else v > hi
    if bad:
        raise SceneError(field, f"must be {expected}, got {short_repr(value)}")
    return int(v) if integer else v


def vector2(field: str, value) -> tuple:
    """(x, y) floats from a sequence of exactly two finite numbers (m); SceneError otherwise."""
    pair = number_list(field, value, 2, "a pair [x, y] of finite numbers (m)")
    if not all(math.isfinite(c) for c in pair):
        raise SceneError(field, f"must be a pair [x, y] of finite numbers (m), got "
                                f"{short_repr(value)}")
    return pair


def number_list(field: str, value, n=None, what: str = "a list of numbers") -> tuple:
    """Floats (maybe NaN or infinite) from a list, tuple or 1-D numeric array of numbers
    (``n`` of them unless None); SceneError(field, "must be <what>, ...") otherwise."""
    if isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype.kind in "fiu":
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n):
        raise SceneError(field, f"must be {what}, got {short_repr(value)}")
    out = tuple(_as_float(c) for c in value)
    if any(c is None for c in out):
        raise SceneError(field, f"must be {what}, got {short_repr(value)}")
    return out


def mapping(field: str, value, known=None) -> Mapping:
    """``value`` if it is a mapping whose keys are all in ``known`` (None: any)."""
    if not isinstance(value, Mapping):
        raise SceneError(field, f"must be a mapping, got {type(value).__name__} "
                                f"{short_repr(value)}")
    if known is not None:
        unknown = [k for k in value if k not in known]
        if unknown:
            raise SceneError(field, f"unknown field(s) {sorted(unknown, key=repr)}; "
                                    f"known: {sorted(known)}")
    return value


def choice(field: str, value, choices) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise SceneError(field, f"must be one of {', '.join(choices)}, got {short_repr(value)}")
    return value


def short_repr(value, limit: int = 80) -> str:
    """repr(value), cut to ``limit`` characters (an error message never floods a log)."""
    try:
        text = repr(value)
    except Exception:  # a hostile __repr__ must not replace the SceneError
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


# -- step input: plain ValueError ---------------------------------------------------------
def _components(name: str, value, n: int, what: str) -> tuple:
    """``n`` finite floats from a flat sequence or a numeric array of n elements."""
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype == np.float64:
        out = tuple(value.tolist())                    # the common case, once a frame
    else:
        if isinstance(value, np.ndarray):
            if value.size != n or value.dtype.kind not in "fiu":
                raise ValueError(f"{name} must be {what}, got an array {value.dtype} "
                                 f"{value.shape}")
            value = value.reshape(-1).tolist()
        elif not isinstance(value, (list, tuple)) or len(value) != n:
            raise ValueError(f"{name} must be {what}, got {short_repr(value)}")
        out = tuple(_as_float(c) for c in value)
    for c in out:                                      # a loop: no generator a frame
        if c is None or not math.isfinite(c):
            raise ValueError(f"{name} must be {what}, got {short_repr(value)}")
    return out


def gravity_vector(g) -> tuple:
    """(x, y, z) floats of a gravity vector (container frame, any unit, any length > 0).

    ValueError unless ``g`` is 3 finite numbers (a list, tuple or array) of non-zero length.
    """
    x, y, z = _components("gravity", g, 3, "3 finite numbers (x, y, z)")
    if _norm((x, y, z)) < MIN_GRAVITY_NORM:
        raise ValueError(f"gravity must have a non-zero length, got {short_repr(g)}")
    return (x, y, z)


def _norm(v) -> float:
    """Euclidean norm of finite components, without overflow or underflow (math.hypot
    scales them)."""
    return math.hypot(*v)


def orientation_quaternion(q) -> tuple:
    """(x, y, z, w) floats of an orientation quaternion, not normalised.

    ValueError unless ``q`` is 4 finite numbers whose norm is at least MIN_QUATERNION_NORM.
    """
    x, y, z, w = _components("orientation", q, 4, "a quaternion of 4 finite numbers (x, y, z, w)")
    if _norm((x, y, z, w)) < MIN_QUATERNION_NORM:
        raise ValueError(f"orientation quaternion must be finite and non-zero, got "
                         f"{short_repr(q)}")
    return (x, y, z, w)


def time_step(dt) -> float:
    """``dt`` (s) as a float; ValueError unless it is a finite number > 0."""
    v = _as_float(dt)
    if v is None:
        raise ValueError(f"dt must be a number of seconds, got {short_repr(dt)}")
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"dt must be a finite number of seconds > 0, got {short_repr(dt)}")
    return v
