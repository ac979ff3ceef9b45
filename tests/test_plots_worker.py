"""The figure process that loads matplotlib during the flight (fw_offboard.plots.worker)."""

from __future__ import annotations

import shutil
import signal
from contextlib import closing
from pathlib import Path

import pytest

from fw_offboard.config import as_parameters, load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.logs.flight_log import FlightLogWriter
from fw_offboard.plots.worker import FigureWorker, can_fork
from fw_offboard.runner import run


@pytest.fixture(scope="module")
def landing_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = load_config(sets=["scenario.name=landing", "scenario.landing_alt_m=4"])
    out = tmp_path_factory.mktemp("landing")
    log = FlightLogWriter(out, side="embedded", parameters=as_parameters(cfg), fsync=False)
    result = run(cfg, EmbeddedLink(cfg), log)
    log.finish(result.summary)
    return out


def test_the_worker_draws_the_figures_plot_run_draws(landing_run: Path, tmp_path: Path) -> None:
    from fw_offboard.plots import plot_run

    here = tmp_path / "here"
    shutil.copytree(landing_run, here)
    expected = [p.name for p in plot_run(here)]
    there = tmp_path / "there"
    shutil.copytree(landing_run, there)
    with closing(FigureWorker()) as figures:
        paths = figures.plot_run(there)
    assert [p.name for p in paths] == expected == ["states.png", "landing.png"]
    for name in expected:  # the same figures, drawn by the same code
        assert (there / name).stat().st_size > 10_000
    assert not list(there.glob("*.part"))


def test_a_failure_in_the_worker_is_raised_in_the_caller(tmp_path: Path) -> None:
    with closing(FigureWorker()) as figures, pytest.raises(FileNotFoundError, match="flight.csv"):
        figures.plot_run(tmp_path)  # no flight.csv there


def test_an_unused_worker_ends_with_the_block() -> None:
    worker = FigureWorker()
    proc = worker._proc
    with closing(worker):
        pass
    if can_fork():
        assert proc is not None and not proc.is_alive() and proc.exitcode == 0
    else:
        assert proc is None


#: Run in a fresh process: the test process may have other threads alive, and then the
#: worker (rightly) does not fork.
_INTERRUPT_SCRIPT = """
import signal
import sys
from contextlib import closing
from pathlib import Path
from fw_offboard.plots.worker import FigureWorker
def as_interrupt(signum, frame):
    raise KeyboardInterrupt
signal.signal(signal.SIGTERM, as_interrupt)  # as the CLI does; the worker must not inherit it
worker = FigureWorker()
if worker._conn is None:
    print("no-fork"); sys.exit(0)
proc = worker._proc
def interrupted():
    raise KeyboardInterrupt
worker._conn.recv = interrupted  # Ctrl-C while waiting for the figures
try:
    with closing(worker):
        worker.plot_run(Path(sys.argv[1]))
except KeyboardInterrupt:
    print("interrupted", "alive" if proc.is_alive() else proc.exitcode)
"""


def test_an_interrupt_while_waiting_ends_the_worker(landing_run: Path, tmp_path: Path) -> None:
    import subprocess
    import sys

    out = tmp_path / "run"
    shutil.copytree(landing_run, out)
    done = subprocess.run(
        [sys.executable, "-c", _INTERRUPT_SCRIPT, str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    if done.stdout.strip() == "no-fork":
        pytest.skip("figures are drawn in-process on this machine (no fork)")
    # ended by the caller (SIGKILL), not left to draw figures nobody will wait for
    assert done.stdout.strip() == f"interrupted {-signal.SIGKILL}"


def test_a_worker_never_closed_does_not_hang_the_exit() -> None:
    import subprocess
    import sys

    script = "from fw_offboard.plots.worker import FigureWorker\nw = FigureWorker()\n"
    # before the fix this waited forever: multiprocessing joined the worker at exit
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert done.returncode == 0, done.stderr
