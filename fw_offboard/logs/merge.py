"""``fw-offboard log merge``: law (offboard side) and truth (plant side) of one flight on
one time base (`merge_columns`, `merge_logs`), and a project ULog in the ``flight.csv``
layout (`ulog_columns`)."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from fw_offboard.logs.atomic import part_path
from fw_offboard.logs.flight_log import CSV_COLUMNS, LAW_TOPIC, PLANT_TOPIC, record_topic_fields
from fw_offboard.logs.ulog_read import LogToolError, plain, read_ulog, topic_arrays
from fw_offboard.records import LawRecord, PlantRecord, field_names

_PLANT_FIELDS = field_names(PlantRecord)[1:]
_LAW_FIELDS = field_names(LawRecord)[1:]


def asof_join(
    t_rows: np.ndarray, t_src: np.ndarray, max_gap_us: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Index of the latest source sample at or before each row time, and a validity mask.

    A row is valid when such a sample exists and (if `max_gap_us`) is at most that old.
    """
    idx = np.searchsorted(t_src, t_rows, side="right") - 1
    ok = idx >= 0
    if max_gap_us is not None:
        ok &= (t_rows - t_src[np.clip(idx, 0, None)]) <= max_gap_us
    return np.clip(idx, 0, None), ok


def merge_columns(
    law: dict[str, np.ndarray] | None,
    plant: dict[str, np.ndarray] | None,
    *,
    plant_offset_us: int = 0,
    max_gap_us: int | None = 100_000,
) -> dict[str, np.ndarray]:
    """``flight.csv``-layout columns from fw_unified_law and fw_plant_state samples.

    Time base: both sides stamp their records with the autopilot clock (``fw-sim``'s sim
    time, which the offboard side reads from the telemetry), so the timestamps are already
    common; `plant_offset_us` is added to the plant's if they are not. The rows are the law's
    samples (the control steps); each takes the latest plant sample at or before it (an
    "as-of" join), left empty (NaN) when that sample is older than `max_gap_us`. With only
    one topic, its own samples are the rows.
    """
    if law is None and plant is None:
        raise LogToolError(f"neither {LAW_TOPIC} nor {PLANT_TOPIC} in the log(s)")
    if law is not None:
        t = law["timestamp"].astype(np.int64)
    else:
        assert plant is not None
        t = plant["timestamp"].astype(np.int64) + plant_offset_us
    cols: dict[str, np.ndarray] = {"timestamp": t.astype(float)}
    if plant is not None:
        tp = plant["timestamp"].astype(np.int64) + plant_offset_us
        idx, ok = asof_join(t, tp, max_gap_us)
        for f in _PLANT_FIELDS:
            v = plant[f].astype(float)[idx] if len(tp) else np.full(len(t), np.nan)
            cols[f] = np.where(ok, v, np.nan)
    else:
        for f in _PLANT_FIELDS:
            cols[f] = np.full(len(t), np.nan)
    for f in _LAW_FIELDS:
        cols[f] = law[f].astype(float) if law is not None else np.full(len(t), np.nan)
    return cols


def ulog_columns(path: Path) -> dict[str, np.ndarray]:
    """``flight.csv``-layout columns of one project ULog (law and plant topics joined)."""
    ulog = read_ulog(path, [LAW_TOPIC, PLANT_TOPIC])
    return merge_columns(topic_arrays(ulog, LAW_TOPIC), topic_arrays(ulog, PLANT_TOPIC))


def write_columns_csv(cols: dict[str, np.ndarray], path: Path) -> Path:
    """Write columns in `CSV_COLUMNS` order (NaN as empty cells), atomically."""
    tmp = part_path(path)
    data = [cols[c] for c in CSV_COLUMNS]
    ints = {"timestamp", "on_ground", "phase", "thrust_saturated"}
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for i in range(len(data[0])):
            w.writerow(
                [
                    "" if math.isnan(v := float(a[i])) else (int(v) if name in ints else repr(v))
                    for name, a in zip(CSV_COLUMNS, data, strict=True)
                ]
            )
    os.replace(tmp, path)
    return path


def merge_logs(
    offboard: Path, plant: Path, out_dir: Path, *, plant_offset_us: int = 0
) -> list[Path]:
    """Merge the offboard-side and plant-side ULogs of one flight.

    Writes ``merged.csv`` (the ``flight.csv`` layout: law rows with the plant truth joined,
    see `merge_columns`) and ``merged.ulg`` (fw_unified_law from the offboard log and
    fw_plant_state from the plant log, each at its own samples, plant stamps shifted by
    `plant_offset_us`), so law and truth plot together in PlotJuggler or `plot_log`.
    """
    from fw_offboard.logs.ulog import ULogWriter

    law = topic_arrays(read_ulog(offboard, [LAW_TOPIC]), LAW_TOPIC)
    truth = topic_arrays(read_ulog(plant, [PLANT_TOPIC]), PLANT_TOPIC)
    if law is None:
        raise LogToolError(f"{offboard}: no {LAW_TOPIC} topic (is it the offboard-side log?)")
    if truth is None:
        raise LogToolError(f"{plant}: no {PLANT_TOPIC} topic (is it the plant-side log?)")
    tl, tp = law["timestamp"], truth["timestamp"] + plant_offset_us
    if len(tl) and len(tp) and (tl[-1] < tp[0] or tp[-1] < tl[0]):
        raise LogToolError(
            "the two logs do not overlap in time "
            f"(law {tl[0]}..{tl[-1]} us, plant {tp[0]}..{tp[-1]} us); try --plant-offset-us"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [
        write_columns_csv(
            merge_columns(law, truth, plant_offset_us=plant_offset_us), out_dir / "merged.csv"
        )
    ]
    start = int(min(tl[0] if len(tl) else 0, tp[0] if len(tp) else 0))
    w = ULogWriter(
        out_dir / "merged.ulg",
        start_timestamp_us=max(start, 0),
        info={"fw_side": "merged", "fw_merged_from": f"{Path(offboard).name}+{Path(plant).name}"},
    )
    try:
        pid = w.add_topic(PLANT_TOPIC, record_topic_fields(PlantRecord))
        lid = w.add_topic(LAW_TOPIC, record_topic_fields(LawRecord))
        w.begin_data()
        merged = sorted(
            [(int(t), 0, i) for i, t in enumerate(tp)] + [(int(t), 1, i) for i, t in enumerate(tl)]
        )
        for ts, kind, i in merged:
            if kind == 0:
                w.write(pid, ts, tuple(plain(truth[f][i]) for f in _PLANT_FIELDS))
            else:
                w.write(lid, ts, tuple(plain(law[f][i]) for f in _LAW_FIELDS))
        written.append(w.close())
    except BaseException:
        w.abort()
        raise
    return written
