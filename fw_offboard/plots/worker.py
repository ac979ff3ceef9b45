"""A process that loads matplotlib while the run flies, then draws the run's figures.

``demo`` and ``sim`` know before the flight that they will draw its figures. Importing
matplotlib and its fonts takes most of a second; in a process forked before the flight it
happens on another core while this one flies, and the figures are drawn there afterwards
(:func:`~fw_offboard.plots.plot_run`, which forks again for its second and third figure).
Forking is done only where :func:`~fw_offboard.plots.plot_run` would fork
(:func:`~fw_offboard.plots.draw.can_fork`: Linux, more than one CPU, a single-threaded
caller); elsewhere the figures are drawn here, as before.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import signal
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from fw_offboard.plots.draw import can_fork


def _serve(conn: Connection) -> None:
    """The worker: load matplotlib, then draw the figures of the one folder it is sent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the flying process's to handle
    # and SIGTERM ends it (the CLI's handler, inherited, would turn it into an exception)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from fw_offboard.plots import plot_run
    from fw_offboard.plots.draw import load_matplotlib

    load_matplotlib()
    try:
        job = conn.recv()
    except EOFError:  # the flight ended without figures
        return
    if job is None:
        return
    out_dir, options = job
    try:
        conn.send(("ok", plot_run(Path(out_dir), **options)))
    except BaseException as exc:  # the caller raises it
        conn.send(("error", exc))


class FigureWorker:
    """Figures drawn by a process started now (matplotlib loads during the flight).

    Start it before the flight and :meth:`close` it after (``contextlib.closing``);
    :meth:`plot_run` draws the figures once the run's folder is complete. Without forking
    (see :func:`can_fork`) it draws in this process.
    """

    def __init__(self) -> None:
        self._conn: Connection | None = None
        self._proc: BaseProcess | None = None
        if can_fork():
            ctx = multiprocessing.get_context("fork")
            parent, child = ctx.Pipe()
            # not a daemon: it forks the second and third figure; it ends when the pipe closes
            self._proc = ctx.Process(target=_serve, args=(child,))
            self._proc.start()
            child.close()
            self._conn = parent
            # a worker never closed would hang the interpreter's exit: multiprocessing joins
            # it while it still waits on the pipe this process holds open
            atexit.register(self.close)

    def plot_run(self, out_dir: Path, **options: Any) -> list[Path]:
        """Draw the figures of the run in ``out_dir`` (as :func:`~fw_offboard.plots.plot_run`).

        Parameters
        ----------
        out_dir
            The run's folder, with its logs closed.
        **options
            ``degrees`` and ``fmt``.
        """
        conn = self._conn
        if conn is None:
            from fw_offboard.plots import plot_run

            return plot_run(out_dir, **options)
        self._conn = None
        proc = self._proc
        assert proc is not None
        try:
            conn.send((str(out_dir), options))
            status, value = conn.recv()
        except BaseException as exc:
            # e.g. Ctrl-C here: do not wait for the figures (SIGKILL: a SIGTERM that arrives
            # before the child has reset the handler it inherited would be lost)
            proc.kill()
            if isinstance(exc, (EOFError, OSError)):
                raise RuntimeError(f"the figure process ended before drawing ({exc})") from exc
            raise
        finally:
            conn.close()
            proc.join()
            self._proc = None
        if status == "error":
            raise value
        return list(value)

    def close(self) -> None:
        """End the worker if it was not used (idempotent)."""
        atexit.unregister(self.close)
        if self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.send(None)
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            # it ends once matplotlib is loaded (under a second; far more on a busy machine)
            self._proc.join(timeout=30.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
            self._proc = None
