"""A small progress bar on stderr for runs that take long (shown only on a terminal)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO


def sim_seconds(done: float, total: float) -> str:
    """``12.3 / 400 s sim``: the progress of a simulated run."""
    return f"{done:7.1f} / {total:.0f} s sim"


def megabytes(done: float, total: float) -> str:
    """``1.234 / 3.400 MB``: the progress of a download."""
    return f"{done / 1e6:7.3f} / {total / 1e6:.3f} MB"


class ProgressBar:
    """Draws ``[####    ]  12.3 / 400 s sim  LABEL`` at most every ``interval_s`` of wall time.

    Nothing is drawn for work shorter than ``delay_s``, nor when the stream is not a terminal
    (unless ``force``), so logs and pipes stay clean. ``amount`` formats the numbers
    (:func:`sim_seconds`, :func:`megabytes`). The last update (done >= total) is always drawn.
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        amount: Callable[[float, float], str] = sim_seconds,
        delay_s: float = 1.0,
        interval_s: float = 0.2,
        force: bool = False,
    ) -> None:
        # stderr as it is now, not when this module was imported (a test may swap it)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or self.stream.isatty()
        self.amount = amount
        self.start = time.monotonic()
        self.last = 0.0
        self.delay_s, self.interval_s = delay_s, interval_s
        self.drawn = False

    def __call__(self, done: float, total: float, label: str) -> None:
        now = time.monotonic()
        final = total > 0 and done >= total
        if not self.enabled or now - self.start < self.delay_s:
            return
        if now - self.last < self.interval_s and not final:
            return
        self.last = now
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 0.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r[{bar:<30}] {self.amount(done, total)}  {label:<14}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line, if one was drawn."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False


#: What the first flight after an install or an edit waits for (``docs/model.md``).
COMPILE_NOTE = "compiling the numeric kernels for these sources (once, 20-45 s) ..."


def note_compile(kernel_name: str, stream: TextIO | None = None) -> bool:
    """Say on a terminal that the next flight first compiles its kernels, when the disk
    cache does not hold ``kernel_name`` yet (:func:`fw_offboard.jit.kernels_cached`);
    ``True`` if it said so. Pipes and logs stay clean, like the progress bar's."""
    from fw_offboard.jit import kernels_cached

    stream = stream if stream is not None else sys.stderr
    if not stream.isatty() or kernels_cached(kernel_name) is not False:
        return False
    stream.write(f"fw-offboard: {COMPILE_NOTE}\n")
    stream.flush()
    return True
