"""The one compiler switch for the numeric kernels (numba), shared by the law and the plant.

Kernels are plain Python functions of floats and numpy arrays, compiled with
``numba.njit(cache=True)``: the single flight calls them for one aircraft and a batch calls
them in a loop over aircraft, so both run the same code. Set ``NUMBA_DISABLE_JIT=1`` (numba's
own switch) to run them as Python, e.g. in a debugger.

Start-up: numba's first kernel call loads its registries, and one of them
(``numba.np.arraymath``) imports scipy.linalg only to learn whether ``np.dot`` and
``np.linalg`` may be used inside kernels. Where scipy is installed that import takes about
0.8 s of every process's start. No kernel here uses either, so importing this module loads
that registry with the probe failing fast (numba then leaves those two out of nopython mode
for the process). Set ``FW_OFFBOARD_NUMBA_BLAS=1`` to keep numba's probe, e.g. when your own
kernels in the same process need ``np.dot``; nothing changes where scipy.linalg is already imported.
"""

from __future__ import annotations

import ctypes
import operator
import os
import sys
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba


def _load_registries_without_blas_probe() -> None:
    if os.environ.get("FW_OFFBOARD_NUMBA_BLAS") == "1" or "scipy.linalg" in sys.modules:
        return
    # "import scipy.linalg..." fails at once while this entry is None
    sys.modules["scipy.linalg"] = None  # type: ignore[assignment]
    try:
        import numba.np.arraymath  # noqa: F401  # its module-level BLAS probe runs here
    finally:
        del sys.modules["scipy.linalg"]


_load_registries_without_blas_probe()

F = TypeVar("F", bound=Callable[..., Any])


def kernel(fn: F) -> F:
    """Compile ``fn`` in nopython mode, cached on disk next to its module."""
    return cast(F, numba.njit(cache=True, nogil=True)(fn))


@kernel
def py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` of two floats, in a kernel: ``a`` unless ``b`` is greater (so
    ``max(-0.0, 0.0)`` is -0.0, as CPython gives it; a ported formula stays bit for bit)."""
    return b if b > a else a


@kernel
def py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` of two floats, in a kernel: ``a`` unless ``b`` is less."""
    return b if b < a else a


def _pow_symbol() -> str:
    try:
        ctypes.CDLL(None).powf64  # noqa: B018  # glibc 2.27 and later
    except (AttributeError, OSError):
        return "pow"
    return "powf64"


#: CPython's ``x ** y`` of floats in a kernel: libm's pow, called by a name LLVM does not
#: know (glibc's alias ``powf64``), so ``pow(x, 2.0)`` is not folded into ``x * x``, which
#: differs from libm's pow in the last bit for about 1 argument in 1,300. Where the alias
#: is missing (not glibc) it is ``pow``, and such a square may differ in that last bit.
py_pow: Callable[[float, float], float] = (
    operator.pow  # NUMBA_DISABLE_JIT=1: the kernels run as Python, and so does this
    if numba.config.DISABLE_JIT  # type: ignore[attr-defined]
    else cast(
        Callable[[float, float], float],
        numba.types.ExternalFunction(
            _pow_symbol(), numba.types.float64(numba.types.float64, numba.types.float64)
        ),
    )
)
