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

The on-disk cache: numba checks a cached kernel against its own file only, yet a kernel
carries the kernels it calls and the module constants it reads compiled into it (the
compiled mission holds the law, the plant and the Dryden filters). A change to the law would
leave the compiled mission flying the old law. So the cache lives in a directory named for a
digest of every source file of ``fw_offboard`` and ``sim_plant``: any change there compiles
anew (once, about 15 s) into a fresh directory. The directory is under ``NUMBA_CACHE_DIR``
when that is set, else under ``~/.cache/fw-offboard/numba`` (``XDG_CACHE_HOME`` if set);
digest directories unused for a week are removed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import inspect
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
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

#: Digest directories of the kernel cache not used for this long are removed.
_STALE_CACHE_S = 7 * 86400.0


def _package_roots() -> list[Path]:
    """The folders of the two packages whose kernels compile into each other."""
    roots = []
    for name in ("fw_offboard", "sim_plant"):
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            roots.append(Path(next(iter(spec.submodule_search_locations))))
    return roots


def sources_digest(roots: list[Path]) -> str:
    """A digest of every ``.py`` file under ``roots`` (names and bytes).

    Parameters
    ----------
    roots
        Package folders, e.g. those of ``fw_offboard`` and ``sim_plant``.
    """
    h = hashlib.blake2b(digest_size=8)
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def _use_cache_for_these_sources() -> None:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "fw-offboard",
        "numba",
    )
    here = Path(base) / f"src-{sources_digest(_package_roots())}"
    try:
        here.mkdir(parents=True, exist_ok=True)
        os.utime(here)
    except OSError:
        return  # not writable: numba's own default (beside the modules, or none)
    numba.config.CACHE_DIR = str(here)  # type: ignore[attr-defined]
    for old in Path(base).glob("src-*"):
        try:  # another process may be removing it too
            if old != here and time.time() - old.stat().st_mtime > _STALE_CACHE_S:
                shutil.rmtree(old, ignore_errors=True)
        except OSError:
            pass


_use_cache_for_these_sources()

F = TypeVar("F", bound=Callable[..., Any])


def kernels_cached(name: str) -> bool | None:
    """Whether the kernel ``name`` (``module.function``, e.g.
    ``"embedded_batch.mission_kernel"``) is in this source tree's disk cache already, so
    that its first call loads it instead of compiling it (module notes); ``None`` when the
    cache is numba's own (this one's directory could not be written) and it cannot tell.

    Parameters
    ----------
    name
        The kernel's module (its last part) and function name.
    """
    cache = numba.config.CACHE_DIR  # type: ignore[attr-defined]
    if not cache:
        return None
    return any(Path(cache).rglob(f"{name}-*.nbi"))


#: Each dataclass's ``float`` fields, by class (:func:`kernel_values`).
_FLOAT_FIELDS: dict[type, tuple[str, ...]] = {}


def kernel_values(numbers: object) -> tuple[float, ...]:
    """A dataclass of numbers as kernels take it: its ``float`` fields, in their order.

    Parameters
    ----------
    numbers
        A dataclass instance (e.g. :class:`~fw_offboard.guidance.GlidePath`).
    """
    cls = type(numbers)
    names = _FLOAT_FIELDS.get(cls)
    if names is None:
        fields = dataclasses.fields(cls)  # type: ignore[arg-type]
        names = _FLOAT_FIELDS[cls] = tuple(f.name for f in fields if f.type in ("float", float))
    return tuple(getattr(numbers, name) for name in names)


def _compiled(fn: F, *, counted: bool, **options: Any) -> F:
    # _nrt (numba's reference counting) always stated: numba otherwise hands a caller's down
    # to the kernels it compiles for it, and a kernel compiled from an uncounted_kernel would
    # lose its counts (and keep that, cached, for every later caller). numba's type stubs do
    # not list that option, hence njit as Any.
    njit: Any = numba.njit
    return cast(F, njit(cache=True, nogil=True, _nrt=counted, **options)(fn))


def kernel(fn: F) -> F:
    """Compile ``fn`` in nopython mode, cached on disk for these sources (module notes)."""
    return _compiled(fn, counted=True)


def inlined_kernel(fn: F) -> F:
    """A :func:`kernel` that is compiled into each kernel calling it (numba's
    ``inline="always"``), for the parts of the compiled step that are handed its arrays.

    A call to a compiled kernel counts a reference in and out (two atomic operations) for
    each array it is given; the step's glue (the controller's phases and decisions on its
    memory, the plant host's state, the link's queues, the measurement's ring, the summary's
    figures) hands arrays to its parts dozens of times a step. Inlined, those calls and
    their counts are gone: the same arithmetic in the same order, so the same numbers, and
    the compiled mission takes about a quarter less time a step. The price is compile time:
    the mission's kernel compiles in about 35-45 s instead of 20-35 s on this machine, once
    per source tree; the single flight's kernels, called from Python, compile as before.
    Called from Python, an inlined kernel is an ordinary one.
    """
    return _compiled(fn, counted=True, inline="always")


def uncounted_kernel(fn: F) -> F:
    """A :func:`kernel` compiled without numba's reference counting (its runtime, NRT, off),
    for a kernel that allocates nothing and is handed only arrays and generators that its
    Python caller holds for the whole call: the compiled mission.

    Numba counts a reference in and out, an atomic operation each, wherever an array or a
    generator is bound anew and it cannot prove the pair redundant. In the compiled mission,
    whose loop hands its arrays to dozens of inlined parts across branches, that was about 45
    atomic operations a step and a quarter of its time. Every one is redundant there: the
    caller's references keep each array alive until the kernel returns. Off, they are gone;
    the arithmetic is unchanged, and so are the numbers. Such a kernel cannot allocate or
    return an array (numba says "NRT required but not enabled" when it compiles), so a copy
    is written element by element. Inlined kernels compile into it uncounted; the kernels it
    calls keep their own counts (:func:`kernel`). Given generators, it is called from a
    :func:`kernel`, not from Python: numba's unboxing of a generator takes a reference that
    only a counted kernel's wrapper gives back, and each call would keep its generators alive.
    """
    return _compiled(fn, counted=False)


class OneSignature:
    """A kernel called from Python with arguments whose types never change: numba types
    them on the first call only.

    numba's dispatcher types a call's arguments in C while each has a fingerprint (numbers,
    tuples of them, arrays). A generator has none, and then every argument is typed in
    Python: for the compiled mission's 27 arguments (eight generators among them) that took
    about 0.5 ms a call, an eighth of a run. After the first call this calls the compiled
    function that the dispatcher chose (its entry point, ``get_overload``), which unboxes
    the arguments as that signature's types. So it is only for a caller that builds every
    argument the same way each time (numpy arrays of one dtype and number of dimensions,
    tuples of one length, floats where floats were): numba checks neither an array's dtype
    nor its number of dimensions when it unboxes one, and reads its memory as the first
    call's. A tuple of another length, or a string for a number, raises a ``ValueError`` or
    ``TypeError``. With ``NUMBA_DISABLE_JIT=1`` the kernel is a Python function and is
    called as one.

    Parameters
    ----------
    fn
        A kernel (a numba dispatcher) taking ``*args`` or named arguments.
    """

    def __init__(self, fn: Callable[..., Any]) -> None:
        self._fn = fn
        self._entry: Callable[..., Any] | None = None
        py_func = getattr(fn, "py_func", fn)
        self._packed = any(  # a kernel of *args takes them as one tuple
            p.kind is p.VAR_POSITIONAL for p in inspect.signature(py_func).parameters.values()
        )

    def __call__(self, *args: Any) -> Any:
        """Call the kernel (through numba's dispatch the first time)."""
        if self._entry is not None:
            return self._entry(args) if self._packed else self._entry(*args)
        result = self._fn(*args)
        fn: Any = self._fn
        signatures = getattr(fn, "signatures", [])
        if len(signatures) == 1:
            self._entry = fn.get_overload(signatures[0])
        return result


@kernel
def py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)`` of two floats, in a kernel: ``a`` unless ``b`` is greater (so
    ``max(-0.0, 0.0)`` is -0.0, as CPython gives it; a ported formula stays bit for bit)."""
    return b if b > a else a


@kernel
def py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` of two floats, in a kernel: ``a`` unless ``b`` is less."""
    return b if b < a else a
