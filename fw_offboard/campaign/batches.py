"""A batch of runs, flown in passes (every run's inputs, then every run's flight, then every
run's summary).

One run is :func:`~fw_offboard.links.embedded_batch.fly_compiled`: the flight
``fw-offboard sim`` flies, ``runner.run(cfg, with_faults(EmbeddedLink(cfg), cfg))`` (sensor
errors and link faults included), with its loop and kernels compiled into one, whose summary
equals the single flight's bit for bit (``tests/test_embedded_batch.py``). So a campaign row
and its ``replay`` (the single flight, with logs) are the same flight. A batch (never one
run per task) is what the executors hand to a worker process or a Dask worker.
"""

from __future__ import annotations

import json
import signal
from collections.abc import Sequence
from typing import Any

from fw_offboard.campaign.draws import run_config, run_seed
from fw_offboard.campaign.spec import CampaignSpec, base_config

#: Figures of a summary that depend on the wall clock: left out of the rows (not repeatable).
WALL_CLOCK_FIGURES = frozenset({"wall_time_s", "realtime_factor"})
VERDICTS = ("success", "aborted", "unsafe", "incomplete")


class InterruptedRun(RuntimeError):
    """A run ended by a signal inside a worker: its batch is not a result (it is redone)."""


def figures(summary: Any) -> dict[str, Any]:
    """A run summary as a plain dict, whether a dict or a dataclass with ``as_dict()``.

    Parameters
    ----------
    summary
        ``RunResult.summary``.
    """
    as_dict = getattr(summary, "as_dict", None)
    out = dict(as_dict()) if callable(as_dict) else dict(summary)
    if "verdict" not in out and getattr(summary, "verdict", None) is not None:
        out["verdict"] = summary.verdict
    return out


def verdict_of(fig: dict[str, Any]) -> str:
    """The run's verdict: the summary's own, else success if completed without stall or strike.

    Parameters
    ----------
    fig
        The summary figures (:func:`figures`).
    """
    v = fig.get("verdict")
    if v is not None:
        return str(getattr(v, "value", v))
    if fig.get("end_reason") == "interrupted":
        return "incomplete"
    ok = bool(fig.get("completed")) and not fig.get("stall") and not fig.get("tail_strike")
    return "success" if ok else ("incomplete" if not fig.get("completed") else "unsafe")


def _cell(value: Any) -> Any:
    """A parquet-friendly cell: lists and tables as JSON text, the rest unchanged."""
    if isinstance(value, list | tuple | dict):
        return json.dumps(value, sort_keys=True, default=str)
    return getattr(value, "value", value)  # an enum (a verdict) as its value


def summary_row(fig: dict[str, Any]) -> dict[str, Any]:
    """The repeatable summary figures of a run as row cells (wall-clock figures left out).

    Parameters
    ----------
    fig
        The summary figures (:func:`figures`).
    """
    return {k: _cell(v) for k, v in fig.items() if k not in WALL_CLOCK_FIGURES and k != "verdict"}


def _row(
    spec: CampaignSpec, k: int, values: dict[str, Any], result: Any
) -> tuple[dict[str, Any], float]:
    """Run k's row (its seed, its dispersed values, its verdict and figures) and wall time."""
    fig = figures(result.summary)
    if fig.get("end_reason") == "interrupted":
        raise InterruptedRun(f"run {k} interrupted")
    row: dict[str, Any] = {"run": k, "seed": run_seed(spec.seed, k)}
    row.update(values)
    row["verdict"] = verdict_of(fig)
    row.update(summary_row(fig))
    return row, float(fig.get("wall_time_s") or 0.0)


def fly_run(spec: CampaignSpec, k: int, base: Any = None) -> tuple[dict[str, Any], float]:
    """Fly run k; return its row and its wall time in seconds.

    Parameters
    ----------
    spec
        The campaign.
    k
        The run index.
    base
        The campaign's base config, when already built.
    """
    from fw_offboard.links.embedded_batch import fly_compiled

    cfg, values = run_config(spec, k, base)
    return _row(spec, k, values, fly_compiled(cfg))  # the single flight's loop, compiled


def fly_batch(spec: CampaignSpec, runs: Sequence[int]) -> tuple[list[dict[str, Any]], float]:
    """Fly the runs of one batch; return their rows, in order, and their summed wall time.

    The runs are flown by :func:`~fw_offboard.links.embedded_batch.fly_compiled_all`, in
    passes (every run's inputs, then its kernel, then its summary): the same rows as
    :func:`fly_run` one run after another.

    Parameters
    ----------
    spec
        The campaign.
    runs
        The run indices of the batch.

    Raises
    ------
    InterruptedRun
        A run was cut short by a signal (the batch is lost, not recorded).
    """
    from fw_offboard.links.embedded_batch import fly_compiled_all

    base = base_config(spec)
    drawn = [run_config(spec, k, base) for k in runs]
    results = fly_compiled_all([cfg for cfg, _ in drawn])
    rows, wall = [], 0.0
    for k, (_cfg, values), result in zip(runs, drawn, results, strict=True):
        row, w = _row(spec, k, values, result)
        rows.append(row)
        wall += w
    return rows, wall


def quiet_worker() -> None:
    """Worker-process set-up: Ctrl-C is the parent's to handle, SIGTERM just ends the worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
