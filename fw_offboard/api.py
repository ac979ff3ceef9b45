"""The Python API: fly a scenario in-process and get its time series, or read a run back.

>>> import fw_offboard
>>> flight = fw_offboard.simulate(["scenario.name=landing"])
>>> flight.verdict, flight.summary.touchdown_sink_mps  # doctest: +SKIP
>>> flight["alt_m"], flight.time_s                      # numpy arrays  # doctest: +SKIP
>>> flight.plot("figures")                              # doctest: +SKIP

`simulate` runs the embedded plant (the same run as ``fw-offboard sim``) with an in-memory
log (`MemoryLog`, the runner's `~fw_offboard.runner.LogSink`): no file is written.
`load_flight` reads a project ULog (``flight.ulg``) back into the same `Flight`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.config import (
    Config,
    ConfigError,
    apply_overrides,
    load_config,
    parse_set,
    validate,
)
from fw_offboard.records import EventRecord, LawRecord, Phase, PlantRecord, field_names
from fw_offboard.state import Command, VehicleState
from fw_offboard.summary import LinkFigures, PlantSideFigures, RunSummary
from fw_offboard.verdict import Criterion

__all__ = ["Flight", "MemoryLog", "load_flight", "simulate"]

_PLANT_FIELDS = field_names(PlantRecord)[1:]
_LAW_FIELDS = field_names(LawRecord)[1:]


class MemoryLog:
    """A `~fw_offboard.runner.LogSink` that keeps every step's records in memory.

    Attributes
    ----------
    plant, law : list of tuple
        One ``(timestamp, *fields)`` tuple per step that had the record.
    events : list of EventRecord
        The logged events.
    """

    def __init__(self) -> None:
        self.plant: list[tuple[Any, ...]] = []
        self.law: list[tuple[Any, ...]] = []
        self.events: list[EventRecord] = []

    def write_step(
        self,
        st: VehicleState,
        cmd: Command,
        plant: PlantRecord | None,
        law: LawRecord | None,
        /,
    ) -> None:
        """Keep one control step's records."""
        if plant is not None:
            self.plant.append(tuple(getattr(plant, f) for f in ("timestamp", *_PLANT_FIELDS)))
        if law is not None:
            self.law.append(tuple(getattr(law, f) for f in ("timestamp", *_LAW_FIELDS)))

    def event(self, e: EventRecord) -> None:
        """Keep one event."""
        self.events.append(e)

    def flush(self) -> None:
        """Nothing to make durable."""

    def columns(self) -> dict[str, np.ndarray]:
        """The ``flight.csv`` layout: ``timestamp`` (us), then the plant and law fields."""
        from fw_offboard.logs.merge import merge_columns

        def arrays(rows: list[tuple[Any, ...]], names: Sequence[str]) -> dict[str, np.ndarray]:
            data = np.array(rows, dtype=float).reshape(-1, len(names) + 1)
            return {n: data[:, i] for i, n in enumerate(("timestamp", *names))}

        law = arrays(self.law, _LAW_FIELDS) if self.law else None
        plant = arrays(self.plant, _PLANT_FIELDS) if self.plant else None
        return merge_columns(law, plant, max_gap_us=None)


@dataclass(frozen=True)
class Flight:
    """One flight: its summary, verdict and time series.

    Attributes
    ----------
    summary : RunSummary or None
        The figures and the verdict (None for a log with no ``summary.json`` beside it).
    series : Mapping[str, numpy.ndarray]
        One float array per logged field of ``fw_plant_state`` and ``fw_unified_law``
        (the ``flight.csv`` columns), plus ``timestamp`` in microseconds. NaN where a
        side did not log (a plant-only log has no law fields).
    config : Config
        The run's configuration (from a ULog: its parameters on the defaults).
    name : str
        The run's name (figure titles).
    events : tuple of EventRecord
        The logged events (phase changes, lift-off, touchdown, ...).
    """

    summary: RunSummary | None
    series: Mapping[str, np.ndarray]
    config: Config
    name: str = "flight"
    events: tuple[EventRecord, ...] = field(default=())

    @property
    def verdict(self) -> str:
        """``success``, ``aborted``, ``unsafe``, ``incomplete`` (``unknown`` without a
        summary)."""
        return self.summary.verdict if self.summary is not None else "unknown"

    @property
    def time_s(self) -> np.ndarray:
        """Seconds since the first sample."""
        ts = self.series["timestamp"]
        return (ts - ts[0]) * 1e-6 if len(ts) else ts

    @property
    def phase_names(self) -> list[str]:
        """The phase name of every sample ("" where no law was logged)."""
        out = []
        for p in self.series["phase"]:
            try:
                out.append(Phase(int(p)).name.lower() if p == p else "")
            except ValueError:
                out.append(str(int(p)))
        return out

    def __getitem__(self, key: str) -> np.ndarray:
        """The series of one field, e.g. ``flight["alt_m"]``."""
        return self.series[key]

    def __iter__(self) -> Iterator[str]:
        """The field names."""
        return iter(self.series)

    def plot(self, out_dir: Path | str, *, degrees: bool = False, fmt: str = "png") -> list[Path]:
        """Draw the run's figures (as ``fw-offboard sim`` does) into `out_dir`.

        Parameters
        ----------
        out_dir
            Folder (created).
        degrees
            Angles in degrees.
        fmt
            ``"png"`` or ``"svg"``.

        Returns
        -------
        list of Path
            The files written.
        """
        from fw_offboard.plots import context_for, plot_columns

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        ctx = context_for(self.config, self.summary, self.name, degrees=degrees, fmt=fmt)
        return plot_columns(dict(self.series), out, ctx=ctx)


def _config(config_or_overrides: Config | Sequence[str] | Mapping[str, Any] | None) -> Config:
    if config_or_overrides is None:
        return load_config()
    if isinstance(config_or_overrides, Config):
        return validate(config_or_overrides)
    if isinstance(config_or_overrides, Mapping):
        cfg = Config()
        for key, value in config_or_overrides.items():
            if isinstance(value, Mapping):  # {"law": {"k_T": 2.0}}
                cfg = apply_overrides(cfg, {key: dict(value)})
            else:  # {"law.k_T": 2.0}
                nested: Any = value
                for part in reversed(str(key).split(".")):
                    nested = {part: nested}
                cfg = apply_overrides(cfg, nested)
        return validate(cfg)
    if isinstance(config_or_overrides, str):
        raise ConfigError("simulate() takes a list of 'key=value' overrides, not one string")
    cfg = Config()
    for item in config_or_overrides:
        cfg = apply_overrides(cfg, parse_set(item))
    return validate(cfg)


def simulate(
    config_or_overrides: Config | Sequence[str] | Mapping[str, Any] | None = None,
    *,
    name: str = "simulate",
) -> Flight:
    """Fly ``cfg.scenario`` in-process (the embedded plant) and return the `Flight`.

    Parameters
    ----------
    config_or_overrides
        A `Config`; or ``--set``-style overrides on the defaults, as a list of
        ``"key=value"`` strings (``["scenario.name=landing", "law.k_T=2"]``) or a dict
        (``{"scenario.name": "landing"}`` or ``{"scenario": {"name": "landing"}}``);
        None: the defaults (the mission).
    name
        The run's name, used in the figure titles.

    Returns
    -------
    Flight
        The judged summary and the time series of every step. Nothing is written to disk.

    Raises
    ------
    ConfigError
        On an unknown key or a bad value (the same one-line message as ``--set``).
    """
    from fw_offboard.links.embedded import EmbeddedLink
    from fw_offboard.links.faults import with_faults
    from fw_offboard.runner import run

    cfg = _config(config_or_overrides)
    log = MemoryLog()
    result = run(cfg, with_faults(EmbeddedLink(cfg), cfg), log)
    return Flight(result.summary, log.columns(), cfg, name, tuple(log.events))


def summary_from_dict(data: Mapping[str, Any]) -> RunSummary:
    """A `RunSummary` from its ``summary.json`` form (`RunSummary.as_dict`).

    Parameters
    ----------
    data
        The parsed JSON.
    """
    names = {f.name for f in fields(RunSummary)}
    kw: dict[str, Any] = {k: v for k, v in data.items() if k in names}
    kw["verdict_criteria"] = tuple(
        Criterion(
            c["name"],
            c.get("value"),
            tuple(c["limit"]) if isinstance(c.get("limit"), list) else c.get("limit"),
            c["status"],
            c.get("note", ""),
        )
        for c in data.get("verdict_criteria", ())
    )
    for key, kind in (("plant", PlantSideFigures), ("link", LinkFigures)):
        sub = [f.name for f in fields(kind)]
        if all(n in data for n in sub if n != "side"):
            kw[key] = kind(**{n: data[n] for n in sub if n in data})
        else:
            kw[key] = None
    return RunSummary(**kw)


def load_flight(path: Path | str) -> Flight:
    """Read a project ULog (``flight.ulg``) back into a `Flight`.

    The time series are the ULog's ``fw_unified_law`` and ``fw_plant_state`` topics joined
    on the law's samples (as ``log merge`` does; float32 as logged). The summary is the
    ``summary.json`` beside the log (None if there is none); the config is the log's
    parameters on the defaults, with the summary's (or ``fw_scenario`` info's) scenario.

    Parameters
    ----------
    path
        A ``.ulg`` file, or a run folder holding ``flight.ulg``.

    Raises
    ------
    fw_offboard.logs.ulog_read.LogToolError
        If the file is missing or not a readable ULog.
    """
    from fw_offboard.logs.merge import ulog_columns
    from fw_offboard.logs.ulog_read import LogToolError
    from fw_offboard.plots.context import ulog_config

    p = Path(path)
    if p.is_dir():
        p = p / "flight.ulg"
    if not p.is_file():
        raise LogToolError(f"{p}: no such file")
    cols = ulog_columns(p)
    summary = None
    side = p.parent / "summary.json"
    if side.is_file():
        summary = summary_from_dict(json.loads(side.read_text(encoding="utf-8")))
    cfg = ulog_config(p, summary.scenario if summary else None) or Config()
    return Flight(summary, cols, cfg, p.resolve().parent.name)
