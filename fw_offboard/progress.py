"""A small progress bar on stderr for runs that take long (shown only on a terminal)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Draws ``[####    ]  12.3 / 400 s sim  PHASE`` at most every ``interval_s`` of wall time.

    Nothing is drawn for runs shorter than ``delay_s``, nor when the stream is not a terminal
    (unless ``force``), so logs and pipes stay clean.
    """

    def __init__(
        self,
        stream: TextIO = sys.stderr,
        *,
        delay_s: float = 1.0,
        interval_s: float = 0.2,
        force: bool = False,
    ) -> None:
        self.stream = stream
        self.enabled = force or stream.isatty()
        self.start = time.monotonic()
        self.last = 0.0
        self.delay_s, self.interval_s = delay_s, interval_s
        self.drawn = False

    def __call__(self, sim_s: float, total_s: float, label: str) -> None:
        now = time.monotonic()
        if not self.enabled or now - self.start < self.delay_s or now - self.last < self.interval_s:
            return
        self.last = now
        frac = min(max(sim_s / total_s, 0.0), 1.0) if total_s > 0 else 0.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r[{bar:<30}] {sim_s:7.1f} / {total_s:.0f} s sim  {label:<14}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line, if one was drawn."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
