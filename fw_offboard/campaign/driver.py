"""One campaign from start (or resume) to its three outputs, and what ``replay`` rebuilds.

``DIR/campaign.json`` is written first (spec, seed, n, versions; ``status = "running"``),
then each finished batch goes to ``DIR/parts/``; at the end, or on Ctrl-C, the parts are
merged into ``DIR/results.parquet`` and ``campaign.json`` gets the statistics. A finished
campaign also gets ``report.html``.
"""

from __future__ import annotations

import json
import math
import platform
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from fw_offboard.campaign.draws import run_config
from fw_offboard.campaign.executors import connect, default_workers, run_dask, run_local
from fw_offboard.campaign.spec import CampaignSpec, SpecError, parse_spec
from fw_offboard.campaign.stats import campaign_stats
from fw_offboard.campaign.store import RESULTS, PartStore, batches
from fw_offboard.config import Config

CAMPAIGN_JSON = "campaign.json"
REPORT = "report.html"
#: Default batches per worker: enough to balance the load, few enough to keep overhead low.
BATCHES_PER_WORKER = 4
MAX_DEFAULT_BATCH = 50
_PACKAGES = ("fw-offboard", "numpy", "numba", "pyarrow", "matplotlib", "dask", "distributed")

Progress = Callable[[int, int], None]


@dataclass(frozen=True, slots=True)
class Execution:
    """Where and how the batches fly (none of it changes a result)."""

    workers: int | None = None
    scheduler: str | None = None
    batch_size: int | None = None
    connect_timeout_s: float = 10.0


@dataclass(slots=True)
class Outcome:
    """What a campaign call did: runs finished in all, flown by this call, whether complete."""

    n: int
    finished: int
    flown_now: int
    complete: bool
    wall_time_s: float
    rows: list[dict[str, Any]] = field(default_factory=list)


def versions() -> dict[str, str | None]:
    """The versions of Python and the packages a campaign's figures depend on."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def read_campaign(out: Path) -> dict[str, Any]:
    """``DIR/campaign.json`` as a dict.

    Parameters
    ----------
    out
        The campaign folder.

    Raises
    ------
    SpecError
        No readable campaign there.
    """
    path = Path(out) / CAMPAIGN_JSON
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:
        raise SpecError(f"{path}: not a campaign ({exc})") from None


def stored_spec(info: dict[str, Any]) -> CampaignSpec:
    """The spec a ``campaign.json`` was run with (its seed and n).

    Parameters
    ----------
    info
        ``campaign.json``'s content.
    """
    return parse_spec(info["spec"], n=int(info["n"]), seed=int(info["seed"]))


def replay_config(out: Path, run: int) -> tuple[Config, dict[str, Any]]:
    """Run ``run``'s config and dispersed values, rebuilt from ``DIR/campaign.json``.

    Parameters
    ----------
    out
        The campaign folder.
    run
        The run index.

    Raises
    ------
    SpecError
        No campaign there, or no such run.
    """
    spec = stored_spec(read_campaign(out))
    if not 0 <= run < spec.n:
        raise SpecError(f"RUN {run}: the campaign has runs 0-{spec.n - 1}")
    return run_config(spec, run)


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    tmp.replace(path)


def check_resume(spec: CampaignSpec, out: Path, n_given: bool) -> CampaignSpec:
    """The spec to resume with: the stored one, which ``spec`` must equal (n may grow).

    Parameters
    ----------
    spec
        The spec of the command line.
    out
        The campaign folder.
    n_given
        Whether ``--n`` was given (else the stored n is kept).

    Raises
    ------
    SpecError
        Nothing to resume, or a different spec or seed.
    """
    info = read_campaign(out)
    if info.get("spec") != spec.raw or int(info.get("seed", -1)) != spec.seed:
        raise SpecError(f"--resume: {out} holds a campaign of another spec or seed")
    return spec if n_given else parse_spec(spec.raw, n=int(info["n"]), seed=spec.seed)


@contextmanager
def interrupts_held() -> Iterator[None]:
    """Take a Ctrl-C that comes during the block after it, so that what the block writes is
    written whole (``results.parquet`` and ``campaign.json`` of the finished runs).

    Only the main thread receives signals; elsewhere the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if got:
            if callable(previous):
                previous(signal.SIGINT, None)
            elif previous != signal.SIG_IGN:
                raise KeyboardInterrupt


def _batch_size(todo: int, workers: int, given: int | None) -> int:
    if given is not None:
        return given
    return max(1, min(MAX_DEFAULT_BATCH, math.ceil(todo / (workers * BATCHES_PER_WORKER))))


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    execution: Execution | None = None,
    *,
    progress: Progress | None = None,
) -> Outcome:
    """Fly the campaign's runs not yet in ``DIR/parts`` and write its outputs.

    Parameters
    ----------
    spec
        The campaign (checked).
    out
        The campaign folder (created).
    execution
        Workers, scheduler, batch size.
    progress
        Called with (runs finished, n) as batches finish.

    Raises
    ------
    CampaignError
        The scheduler cannot be reached (before anything is written), or a run failed.
    KeyboardInterrupt
        After ``results.parquet`` of the finished runs is written.
    """
    execution = execution or Execution()
    client = None
    if execution.scheduler is not None:
        client = connect(execution.scheduler, execution.connect_timeout_s)
    wall0 = time.monotonic()
    try:
        out.mkdir(parents=True, exist_ok=True)
        info: dict[str, Any] = {
            "name": spec.name,
            "scenario": spec.scenario,
            "n": spec.n,
            "seed": spec.seed,
            "spec": spec.raw,
            "versions": versions(),
            "status": "running",
        }
        _write_json(out / CAMPAIGN_JSON, info)
        store = PartStore(out)
        done = {k for k in store.done() if k < spec.n}
        todo = [k for k in range(spec.n) if k not in done]
        if client is not None:
            workers = max(1, sum(client.nthreads().values()))
        else:
            workers = execution.workers or default_workers()
        work = batches(todo, _batch_size(len(todo), workers, execution.batch_size))
        finished = len(done)
        if progress is not None:
            progress(finished, spec.n)
        wall_runs = 0.0

        def on_batch(rows: list[dict[str, Any]], wall: float) -> None:
            nonlocal finished, wall_runs
            store.add(rows)
            finished += len(rows)
            wall_runs += wall
            if progress is not None:
                progress(finished, spec.n)

        status = "interrupted"
        try:
            if client is not None:
                run_dask(client, spec, work, on_batch)
            else:
                run_local(spec, work, workers, on_batch)
            status = "complete"
        finally:
            with interrupts_held():  # a Ctrl-C now must not cut the results short
                rows = store.merge(spec.n)
                wall = time.monotonic() - wall0
                info.update(
                    status=status if len(rows) == spec.n else "interrupted",
                    finished=len(rows),
                    wall_time_s=wall,
                    run_wall_time_s=wall_runs,
                    results=RESULTS if rows else None,
                    stats=campaign_stats(rows),
                )
                _write_json(out / CAMPAIGN_JSON, info)
        if status == "complete":
            from fw_offboard.campaign.report import write_report

            write_report(out / REPORT, spec, rows, info)
        return Outcome(spec.n, len(rows), len(rows) - len(done), True, wall, rows)
    finally:
        if client is not None:
            client.close()
