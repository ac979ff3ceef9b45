"""The output folder of one run: ``flight.ulg``, ``flight.csv`` and ``summary.json``.

`FlightLogWriter` is the one log object the runner talks to. Per control step it writes the
PX4 topics of the vehicle state and command (so PX4 Flight Review and PlotJuggler show the
flight as they show a PX4 log) and the project topics ``fw_plant_state`` and
``fw_unified_law`` to the ULog, and one row to the CSV (kept, and written as a block of
:data:`CSV_BLOCK_ROWS` rows and at every flush).

Completeness: files are ``<name>.part`` until `FlightLogWriter.finish` renames them; after
`FlightLogWriter.abort` only ``.part`` files remain and there is no ``summary.json``.

Degraded logging: an `OSError` while writing (typically ``ENOSPC``, disk full) never reaches
the flight loop. The writer sets ``degraded`` and ``degraded_reason``, closes its files
(keeping them as ``.part``, readable up to the last flush) and ignores later writes.
"""

from __future__ import annotations

import functools
import json
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from operator import attrgetter
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

from fw_offboard.logs import px4_topics as px4
from fw_offboard.logs.atomic import LogWriteError, atomic_write_text, part_path
from fw_offboard.logs.csv_log import CsvLogWriter
from fw_offboard.logs.log_identity import identity_info, phase_info, phase_name
from fw_offboard.logs.ulog import ULogWriter
from fw_offboard.records import EventRecord, LawRecord, PlantRecord, field_names
from fw_offboard.state import Command, VehicleState

_log = logging.getLogger(__name__)

SIDES = ("embedded", "offboard", "plant")
ULOG_NAME = "flight.ulg"
CSV_NAME = "flight.csv"
SUMMARY_NAME = "summary.json"
PLANT_TOPIC = "fw_plant_state"
LAW_TOPIC = "fw_unified_law"

_UINT8_FIELDS = frozenset({"on_ground", "phase", "thrust_saturated"})


def record_topic_fields(record_type: type) -> tuple[tuple[str, str], ...]:
    """ULog fields of a record type, without its ``timestamp``.

    Floats are ``float``; ``on_ground``, ``phase`` and ``thrust_saturated`` are ``uint8_t``;
    other ints ``int32_t``.
    """
    out = []
    for f in fields(record_type):
        if f.name == "timestamp":
            continue
        if f.name in _UINT8_FIELDS:
            out.append(("uint8_t", f.name))
        elif f.type in ("float", float):
            out.append(("float", f.name))
        else:
            out.append(("int32_t", f.name))
    return tuple(out)


_PLANT_FIELDS = field_names(PlantRecord)[1:]
_LAW_FIELDS = field_names(LawRecord)[1:]


#: CSV rows are kept and written this many at a time (and at every flush): formatting a
#: block of rows in Arrow's C++ costs about half of Python's per-row ``%.17g``.
CSV_BLOCK_ROWS = 250


@functools.cache
def _arrow() -> tuple[Any, Any, Any]:
    """pyarrow, pyarrow.csv and the CSV block options, imported when the first flight log
    is opened (before its flight: a real-time loop must not wait for the import), not when
    the CLI starts. Integers are written as integers, floats in their shortest form that
    reads back exactly (``nan``, ``inf``), a missing value as an empty cell, nothing
    quoted (phase names need no quotes)."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    return pa, pa_csv, pa_csv.WriteOptions(include_header=False, quoting_style="none")


#: The numeric columns of ``flight.csv`` (and of ``log merge``'s ``merged.csv``).
CSV_COLUMNS: tuple[str, ...] = ("timestamp", *_PLANT_FIELDS, *_LAW_FIELDS)
#: Columns of ``flight.csv``: the numeric ones, then ``phase_name`` (the law's phase by
#: name; empty where no law was logged).
FLIGHT_CSV_COLUMNS: tuple[str, ...] = (*CSV_COLUMNS, "phase_name")


@dataclass(frozen=True, slots=True)
class FlightLogResult:
    """What a finished (or failed) run left in its folder.

    Attributes
    ----------
    out_dir : Path
        The run's folder.
    complete : bool
        True if every log file was renamed to its final name and ``summary.json`` written.
    files : tuple of Path
        The files present, final or ``.part``.
    degraded_reason : str or None
        Why logging stopped early, if it did.
    """

    out_dir: Path
    complete: bool
    files: tuple[Path, ...]
    degraded_reason: str | None


class SummaryLike(Protocol):
    """A typed summary (:class:`~fw_offboard.summary.RunSummary`): its JSON form."""

    def as_dict(self) -> Mapping[str, object]:
        """The ``summary.json`` content."""
        ...


def _jsonable(value: object) -> object:
    """`value` with non-finite floats as None and numpy scalars/arrays as Python values."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, str | int):
        return value
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist"):  # numpy scalar or array
        return _jsonable(value.tolist())
    raise TypeError(f"summary value of type {type(value).__name__} is not JSON serialisable")


class FlightLogWriter:
    """Write one run's logs into `out_dir`.

    Parameters
    ----------
    out_dir : Path
        The run's folder; created (with parents) if missing.
    side : {"embedded", "offboard", "plant"}
        Which process writes this log (ULog info ``fw_side``).
    parameters : Mapping[str, int | float], optional
        Run parameters, written as ULog parameters.
    info : Mapping[str, str | int], optional
        Extra ULog info messages.
    start_timestamp_us : int
        ULog start time; samples stamped earlier are dropped.
    overwrite : bool
        Remove the final files of a previous run in `out_dir` instead of refusing.
    fsync : bool
        Whether `flush` fsyncs.
    px4_intervals_us : mapping of str to int, optional
        Minimum interval between two samples of a PX4 topic, by topic name (default
        :data:`~fw_offboard.logs.px4_topics.PX4_LOGGER_INTERVALS_US`, PX4's logger profile;
        ``{}`` writes every step). The project topics are written at every step.

    Raises
    ------
    ValueError
        On an unknown `side`.
    LogWriteError
        If the folder cannot be created, or already holds a finished run (unless
        `overwrite`), or the files cannot be created.

    Notes
    -----
    Each topic's timestamps are kept non-decreasing: a sample older than the last one written
    to its topic is dropped from the ULog (counted in ``nonmonotonic_dropped``; the first
    drop is also logged as a warning string). The CSV gets every step.
    """

    def __init__(
        self,
        out_dir: Path,
        *,
        side: str,
        parameters: Mapping[str, int | float] | None = None,
        info: Mapping[str, str | int | None] | None = None,
        start_timestamp_us: int = 0,
        overwrite: bool = False,
        fsync: bool = True,
        px4_intervals_us: Mapping[str, int] | None = None,
    ) -> None:
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {side!r}")
        self.out_dir = Path(out_dir)
        self.side = side
        self.ulog_path = self.out_dir / ULOG_NAME
        self.csv_path = self.out_dir / CSV_NAME
        self.summary_path = self.out_dir / SUMMARY_NAME
        self.degraded = False
        self.degraded_reason: str | None = None
        self.nonmonotonic_dropped = 0
        self._closed = False
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LogWriteError(
                exc.errno, f"cannot create log folder {self.out_dir}: {exc.strerror or exc}"
            ) from exc
        finals = [p for p in (self.ulog_path, self.csv_path, self.summary_path) if p.exists()]
        if finals and not overwrite:
            raise LogWriteError(f"log folder {self.out_dir} already holds a run ({finals[0].name})")
        for p in finals:
            p.unlink()

        params = {"MAV_TYPE": px4.MAV_TYPE_FIXED_WING, **(parameters or {})}
        self._ulog = ULogWriter(
            self.ulog_path,
            start_timestamp_us=start_timestamp_us,
            info={**identity_info(side), **phase_info(), "fw_side": side, **(info or {})},
            parameters=params,
            fsync=fsync,
        )
        rho = float(params.get("environment_rho_kgpm3", math.nan))
        add = self._ulog.add_topic
        self._vehicle_topics: tuple[tuple[int, Callable[[VehicleState], tuple]], ...] = tuple(
            (add(t.name, t.fields), row)
            for t, row in (
                (px4.VEHICLE_LOCAL_POSITION, px4.local_position_row),
                (px4.VEHICLE_ATTITUDE, px4.attitude_row),
                (px4.VEHICLE_ANGULAR_VELOCITY, px4.angular_velocity_row),
                (px4.VEHICLE_STATUS, px4.vehicle_status_row),
                (px4.AIRSPEED_VALIDATED, px4.airspeed_validated_row),
                (px4.VEHICLE_GPS_POSITION, px4.gps_position_row),
                (px4.VEHICLE_GLOBAL_POSITION, px4.global_position_row),
                (px4.VEHICLE_AIR_DATA, lambda v: px4.air_data_row(v, rho)),
                (px4.AIRSPEED, px4.airspeed_row),
                (px4.SENSOR_COMBINED, px4.sensor_combined_row),
            )
        )
        self._command_topics: tuple[tuple[int, Callable[[Command], tuple]], ...] = tuple(
            (add(t.name, t.fields), row)
            for t, row in (
                (px4.VEHICLE_ATTITUDE_SETPOINT, px4.attitude_setpoint_row),
                (px4.VEHICLE_RATES_SETPOINT, px4.rates_setpoint_row),
                (px4.ACTUATOR_MOTORS, px4.actuator_motors_row),
                (px4.VEHICLE_THRUST_SETPOINT, px4.thrust_setpoint_row),
            )
        )
        self._tecs_id = add(px4.TECS_STATUS.name, px4.TECS_STATUS.fields)
        intervals = px4.PX4_LOGGER_INTERVALS_US if px4_intervals_us is None else px4_intervals_us
        self._interval_us = [intervals.get(t.name, 0) for t in self._ulog.topics]
        self._next_us = [start_timestamp_us] * len(self._interval_us)
        self._status_id = self._vehicle_topics[3][0]
        self._last_status: tuple = ()
        self._plant_id = add(PLANT_TOPIC, record_topic_fields(PlantRecord))
        self._law_id = add(LAW_TOPIC, record_topic_fields(LawRecord))
        self._ulog.begin_data()
        self._last_ts = [start_timestamp_us] * len(self._ulog.topics)
        self._pack = [self._ulog.packer(i) for i in range(len(self._ulog.topics))]
        #: the step's ULog messages, written together at its end
        self._step_messages: list[bytes] = []
        self._plant_values = attrgetter(*_PLANT_FIELDS)
        self._law_values = attrgetter(*_LAW_FIELDS)
        self._phase_names = functools.cache(phase_name)
        #: CSV rows not yet written: (timestamp, plant values or None, law values or None,
        #: phase name or None), written as a block (:data:`CSV_BLOCK_ROWS`, and at flush)
        self._csv_rows: list[tuple[int, tuple | None, tuple | None, str | None]] = []
        _arrow()
        try:
            self._csv = CsvLogWriter(self.csv_path, FLIGHT_CSV_COLUMNS, fsync=fsync)
        except OSError:
            self._ulog.abort()
            raise

    def write_step(
        self,
        vehicle: VehicleState,
        command: Command | None,
        plant: PlantRecord | None,
        law: LawRecord | None,
    ) -> None:
        """Log one control step. Never raises OSError (see degraded logging).

        Parameters
        ----------
        vehicle : VehicleState
            Written to vehicle_local_position, vehicle_attitude, vehicle_angular_velocity,
            vehicle_status and airspeed_validated, each at its PX4 logger interval
            (``px4_intervals_us``).
        command : Command or None
            Written to vehicle_attitude_setpoint and vehicle_rates_setpoint if given, at
            their PX4 logger intervals.
        plant : PlantRecord or None
            Written to fw_plant_state if given (plant truth, on sides that have it).
        law : LawRecord or None
            Written to fw_unified_law if given.
        """
        if self._closed or self.degraded:
            return
        try:
            ts = vehicle.timestamp_us
            put, due = self._put, self._next_us
            status = (vehicle.armed, vehicle.offboard, vehicle.px4_mode, vehicle.failsafe)
            if status != self._last_status:  # vehicle_status on every change, as PX4 logs it
                self._last_status = status
                due[self._status_id] = ts
            last, every = self._last_ts, self._interval_us
            for topic_id, row in self._vehicle_topics:
                if ts >= due[topic_id]:
                    due[topic_id] = ts + every[topic_id]
                    put(topic_id, ts, row(vehicle))
                elif ts < last[topic_id]:
                    self._nonmonotonic(topic_id, ts)
            if command is not None:
                tc = command.timestamp_us
                for topic_id, command_row in self._command_topics:
                    if tc >= due[topic_id]:
                        due[topic_id] = tc + every[topic_id]
                        put(topic_id, tc, command_row(command))
                    elif tc < last[topic_id]:
                        self._nonmonotonic(topic_id, tc)
            tecs = self._tecs_id
            if ts >= due[tecs]:
                due[tecs] = ts + every[tecs]
                put(tecs, ts, px4.tecs_status_row(vehicle, law.u_d_mps if law else math.nan))
            plant_values = law_values = name = None
            if plant is not None:
                plant_values = self._plant_values(plant)
                put(self._plant_id, plant.timestamp, plant_values)
            if law is not None:
                law_values = self._law_values(law)
                put(self._law_id, law.timestamp, law_values)
                name = self._phase_names(law.phase)
            messages = self._step_messages
            if messages:
                self._step_messages = []
                self._ulog.write_packed(b"".join(messages))
            rows = self._csv_rows
            rows.append((ts, plant_values, law_values, name))
            if len(rows) >= CSV_BLOCK_ROWS:
                self._write_csv_rows()
        except OSError as exc:
            self._degrade(exc)

    def _write_csv_rows(self) -> None:
        """Write the kept CSV rows as one block (formatted by Arrow, column by column)."""
        rows = self._csv_rows
        if not rows:
            return
        pa, pa_csv, options = _arrow()
        no_plant, no_law = (None,) * len(_PLANT_FIELDS), (None,) * len(_LAW_FIELDS)
        # every record field as a double (its ints are flags and phase codes: "1", "3")
        plant_cols = zip(*(no_plant if r[1] is None else r[1] for r in rows), strict=True)
        law_cols = zip(*(no_law if r[2] is None else r[2] for r in rows), strict=True)
        arrays = [pa.array([r[0] for r in rows], pa.int64())]
        arrays += [pa.array(c, pa.float64()) for c in (*plant_cols, *law_cols)]
        arrays.append(pa.array([r[3] for r in rows], pa.string()))
        out = pa.BufferOutputStream()
        pa_csv.write_csv(pa.Table.from_arrays(arrays, names=FLIGHT_CSV_COLUMNS), out, options)
        # the rows go once formatted: an interrupt (Ctrl-C) while formatting keeps them for
        # the finish
        self._csv_rows = []
        self._csv.write_block(out.getvalue().to_pybytes())

    def _put(self, topic_id: int, timestamp_us: int, values: tuple) -> None:
        if timestamp_us < self._last_ts[topic_id]:
            self._nonmonotonic(topic_id, timestamp_us)
            return
        self._last_ts[topic_id] = timestamp_us
        self._step_messages.append(self._pack[topic_id](timestamp_us, values))

    def _nonmonotonic(self, topic_id: int, timestamp_us: int) -> None:
        self.nonmonotonic_dropped += 1
        if self.nonmonotonic_dropped == 1:
            name = self._ulog.topics[topic_id].name
            self._ulog.log_string(
                self._last_ts[topic_id],
                f"non-monotonic timestamp {timestamp_us} on {name}: samples dropped",
                "WARNING",
            )

    def event(self, e: EventRecord) -> None:
        """Log an event as a ULog logged string. Never raises OSError."""
        if self._closed or self.degraded:
            return
        try:
            self._ulog.log_string(e.timestamp, e.text, e.level)
        except OSError as exc:
            self._degrade(exc)

    def flush(self) -> None:
        """Make everything logged so far durable (readable after a crash). Never raises
        OSError."""
        if self._closed or self.degraded:
            return
        try:
            self._ulog.flush()
            self._write_csv_rows()
            self._csv.flush()
        except OSError as exc:
            self._degrade(exc)

    def finish(self, summary: SummaryLike | Mapping[str, object]) -> FlightLogResult:
        """Close the logs under their final names and write ``summary.json``.

        ``summary`` is a :class:`~fw_offboard.summary.RunSummary` (written from its
        ``as_dict()``) or, for tools without one (``fw-hil``), a mapping.

        Non-finite floats in `summary` become null. If logging degraded, the logs stay
        ``.part`` and the summary gets a ``log_degraded_reason`` entry. Never raises OSError.

        Raises
        ------
        TypeError
            If `summary` holds a value JSON cannot represent (checked before any file is
            renamed).
        RuntimeError
            If the writer was already finished or aborted.
        """
        if self._closed:
            raise RuntimeError(f"flight log {self.out_dir} already closed")
        data = _jsonable(dict(summary if isinstance(summary, Mapping) else summary.as_dict()))
        if not self.degraded:
            try:
                self._ulog.close()
                self._write_csv_rows()
                self._csv.close()
            except OSError as exc:
                self._degrade(exc)
        self._closed = True
        if self.degraded:
            data["log_degraded_reason"] = self.degraded_reason  # type: ignore[index]
        try:
            atomic_write_text(self.summary_path, json.dumps(data, allow_nan=False, indent=2))
        except OSError as exc:
            self._degrade(exc)
        return self._result()

    def abort(self, reason: str) -> FlightLogResult:
        """End a failed run: log `reason`, close the files and keep them as ``.part``.

        No ``summary.json`` is written, so nothing in the folder looks complete. Never raises.
        """
        if not self._closed and not self.degraded:
            try:
                self._ulog.log_string(max(self._last_ts), f"run aborted: {reason}", "ERR")
                self._ulog.flush()
                self._write_csv_rows()
                self._csv.flush()
            except OSError as exc:
                self._degrade(exc)
        self._closed = True
        self._ulog.abort()
        self._csv.abort()
        return self._result()

    def _degrade(self, exc: OSError) -> None:
        if not self.degraded:
            self.degraded = True
            self.degraded_reason = str(exc)
            _log.warning("flight log %s degraded, logging stopped: %s", self.out_dir, exc)
        self._ulog.abort()
        self._csv.abort()

    def _result(self) -> FlightLogResult:
        names = (self.ulog_path, self.csv_path, self.summary_path)
        present = [p for n in names for p in (n, part_path(n)) if p.exists()]
        complete = not self.degraded and all(n.exists() for n in names)
        return FlightLogResult(self.out_dir, complete, tuple(present), self.degraded_reason)

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if not self._closed:
            self.abort(repr(exc) if exc is not None else "closed without finish()")
