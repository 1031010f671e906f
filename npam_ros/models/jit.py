"""Numba compilation of the vortex model's loops, cached on disk.

numba is imported only when a loop is first compiled; without it the same
Python function runs interpreted.  The machine code is cached in
:data:`CACHE_DIR` (``NUMBA_CACHE_DIR`` overrides it), so only the first
process on a machine compiles; within a process each function is compiled (or
loaded) once, at its first :func:`compiled` call.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Callable

CACHE_DIR = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'npam_ros' / 'numba'
"""Where compiled functions are cached (``NUMBA_CACHE_DIR`` overrides it)."""

FASTMATH = {'contract', 'reassoc', 'arcp', 'afn', 'nsz'}
"""LLVM's fast-math flags: fused multiply-add, reassociated sums, reciprocals; not
``nnan`` / ``ninf`` (compiled code may test for NaN)."""


@functools.cache
def compiled(fn: Callable) -> Callable:
    """``fn`` compiled by numba (``njit``, cached, :data:`FASTMATH`), or ``fn`` without numba.

    Memoised: later calls with the same ``fn`` return the same compiled function.
    """
    os.environ.setdefault('NUMBA_CACHE_DIR', str(CACHE_DIR))
    try:
        import numba
    except ImportError:
        return fn
    return numba.njit(cache=True, fastmath=FASTMATH)(fn)
