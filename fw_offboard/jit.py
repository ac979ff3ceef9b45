"""The one compiler switch for the numeric kernels (numba), shared by the law and the plant.

Kernels are plain Python functions of floats and numpy arrays, compiled with
``numba.njit(cache=True)``: the single flight calls them for one aircraft and a batch calls
them in a loop over aircraft, so both run the same code. Set ``NUMBA_DISABLE_JIT=1`` (numba's
own switch) to run them as Python, e.g. in a debugger.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """Compile ``fn`` in nopython mode, cached on disk next to its module."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))
