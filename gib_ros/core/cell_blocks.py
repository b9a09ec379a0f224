"""Runs of cells a compiled pass has nothing to do in, found a block at a time.

A pass over every cell of a large pan (the frame's volume sum, the avalanche's look for
heights written by other stages or for faces a new gravity tips past repose) costs what
the pan costs, though the GIB often covers a small part of it and a stage changes less.
These helpers test a whole block of SKIP_BLOCK cells in a loop without branches, which the
compiler turns into vector instructions (about a tenth of a nanosecond a cell here, where
the passes' own loops take one or more), so a pass can jump over blocks that are all zero
or unchanged and do exactly what it did before on the others: its result is the same to
the bit (a sum skips only zero terms, and adding +0.0 or -0.0 changes no bit of a
sum; a comparison skips only equal cells).

Each is inlined into its caller (``inline="always"``): a call that takes arrays would
otherwise update their reference counts, about 25 ns, more than a block's test. Its
callers are ``container._height_sum`` and ``avalanche._wake_cells``. numba's cache looks
only at the file of the kernel it caches, so after an edit of this file those kernels
load their old machine code until their own files change or the cache is cleared
(``find gib_ros -name '*.nb[ic]' -delete``); a fresh clone or install compiles them anew.
"""
from __future__ import annotations

from .compiled import njit

#: Cells a block holds (the tests below loop over a whole block).
SKIP_BLOCK = 64


@njit(inline="always")
def block_all_zero(a, start):
    """True when the SKIP_BLOCK cells from ``start`` of ``a`` all compare equal to 0.0
    (+0.0 or -0.0: a term that changes no sum; a NaN is not zero). A float comparison,
    not a test of the bits: a ``view`` of the array made each kernel that used it take
    0.2 s longer to compile."""
    nonzero = 0
    for j in range(SKIP_BLOCK):
        nonzero += a[start + j] != 0.0
    return nonzero == 0


@njit(inline="always")
def block_all_equal(a, b, start):
    """True when the SKIP_BLOCK cells from ``start`` of ``a`` and ``b`` compare equal
    (``a[i] != b[i]`` for none of them: a NaN differs from everything)."""
    diff = 0
    for j in range(SKIP_BLOCK):
        diff += a[start + j] != b[start + j]
    return diff == 0


__all__ = ["SKIP_BLOCK", "block_all_equal", "block_all_zero"]
