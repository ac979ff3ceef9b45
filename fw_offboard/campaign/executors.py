"""Where the batches fly: a local process pool (the default) or a Dask cluster.

Both call ``on_batch(rows, wall_s)`` in the parent as each batch finishes, in whatever order
they finish (the rows carry their run index; nothing depends on the order). A worker that
dies loses only its batch: the local pool resubmits the batches whose futures raised
``BrokenProcessPool`` on a fresh pool; Dask reschedules a dead worker's tasks itself and
retries a failed task twice (``retries=2``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from fw_offboard.campaign.batches import InterruptedRun, fly_batch, quiet_worker
from fw_offboard.campaign.spec import CampaignSpec

OnBatch = Callable[[list[dict[str, Any]], float], None]
#: Times one batch may be lost to a dead worker before the campaign gives up.
MAX_ATTEMPTS = 3
#: Dask retries of a task that raised (a worker that dies is rescheduled anyway).
DASK_RETRIES = 2


class CampaignError(RuntimeError):
    """A campaign that cannot go on (a run raised, a batch kept killing its worker)."""


def default_workers() -> int:
    """Worker processes by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Shut the pool down now: queued batches cancelled, our worker processes ended."""
    procs = list(getattr(pool, "_processes", {}).values())  # no public handle on them
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def run_local(spec: CampaignSpec, work: list[list[int]], workers: int, on_batch: OnBatch) -> None:
    """Fly the batches on ``workers`` local processes.

    Parameters
    ----------
    spec
        The campaign.
    work
        The batches (run indices) to fly.
    workers
        Worker processes.
    on_batch
        Called in this process with each finished batch's rows and wall time.

    Raises
    ------
    CampaignError
        A run raised, or a batch was lost to a dead worker ``MAX_ATTEMPTS`` times.
    KeyboardInterrupt
        Ctrl-C: the workers are stopped first; finished batches were handed over.
    """
    attempts = {tuple(b): 0 for b in work}
    pending = [list(b) for b in work]
    while pending:
        lost: list[list[int]] = []
        pool = ProcessPoolExecutor(max_workers=workers, initializer=quiet_worker)
        try:
            futures: dict[Future[Any], list[int]] = {
                pool.submit(fly_batch, spec, b): b for b in pending
            }
            waiting = set(futures)
            while waiting:
                finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for fut in finished:
                    batch = futures[fut]
                    try:
                        rows, wall = fut.result()
                    except (BrokenProcessPool, InterruptedRun):
                        lost.append(batch)
                        continue
                    except Exception as exc:
                        raise CampaignError(f"runs {batch[0]}-{batch[-1]}: {exc}") from exc
                    on_batch(rows, wall)
        except BaseException:
            _stop(pool)
            raise
        pool.shutdown(wait=True)
        for b in lost:
            attempts[tuple(b)] += 1
            if attempts[tuple(b)] >= MAX_ATTEMPTS:
                raise CampaignError(
                    f"runs {b[0]}-{b[-1]}: lost to a dead worker {MAX_ATTEMPTS} times"
                )
        pending = lost


def connect(address: str, timeout_s: float) -> Any:
    """A Dask client of the scheduler at ``address`` (``tcp://HOST:8786``).

    Parameters
    ----------
    address
        The scheduler's address.
    timeout_s
        How long to try to connect.

    Raises
    ------
    CampaignError
        The scheduler cannot be reached (the one-line reason).
    """
    from distributed import Client

    try:
        return Client(address, timeout=f"{timeout_s}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CampaignError(
            f"--scheduler {address}: cannot reach the scheduler ({reason})"
        ) from None


def run_dask(client: Any, spec: CampaignSpec, work: list[list[int]], on_batch: OnBatch) -> None:
    """Fly the batches as tasks on the Dask cluster of ``client``.

    Parameters
    ----------
    client
        A connected ``distributed.Client`` (:func:`connect`).
    spec
        The campaign.
    work
        The batches (run indices) to fly, one task each.
    on_batch
        Called in this process with each finished batch's rows and wall time.

    Raises
    ------
    CampaignError
        A batch failed after its retries.
    KeyboardInterrupt
        Ctrl-C: the queued tasks are cancelled first.
    """
    from distributed import as_completed

    spec_future = client.scatter(spec, broadcast=True)
    futures = [
        client.submit(fly_batch, spec_future, b, retries=DASK_RETRIES, pure=False) for b in work
    ]
    batch_of = {f.key: b for f, b in zip(futures, work, strict=True)}
    try:
        for fut in as_completed(futures, loop=client.loop):
            batch = batch_of[fut.key]
            try:
                rows, wall = fut.result()
            except Exception as exc:
                raise CampaignError(f"runs {batch[0]}-{batch[-1]}: {exc}") from exc
            on_batch(rows, wall)
    except BaseException:
        client.cancel(futures)
        raise
