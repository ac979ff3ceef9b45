"""The durable store of a campaign's rows: one parquet part per finished batch, merged at the end.

A part is written to a temporary name, fsynced and renamed (``DIR/parts/runs-*.parquet``),
so a killed or interrupted campaign keeps every finished batch whole, and ``--resume`` reads
which runs are done from the parts. ``results.parquet`` is the merge of the parts, sorted by
run index, written atomically the same way; its column types are inferred over all rows.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

PARTS = "parts"
RESULTS = "results.parquet"


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_table_atomic(table: pa.Table, path: Path) -> None:
    """Write ``table`` to ``path`` as parquet: temporary file, fsync, rename.

    Parameters
    ----------
    table
        The rows.
    path
        The final file.
    """
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        pq.write_table(table, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _column_values(rows: list[dict[str, Any]], name: str) -> list[Any]:
    values = [r.get(name) for r in rows]
    kinds = {type(v) for v in values if v is not None}
    if float in kinds and int in kinds:  # e.g. a figure that is a whole number once
        values = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in values]
    return values


def rows_table(rows: list[dict[str, Any]]) -> pa.Table:
    """Rows as an arrow table; columns in first-seen order, an all-empty column as float64.

    Parameters
    ----------
    rows
        One dict per run.
    """
    names: dict[str, None] = {}
    for r in rows:
        names.update(dict.fromkeys(r))
    arrays = {}
    for name in names:
        values = _column_values(rows, name)
        arr = pa.array(values)
        if pa.types.is_null(arr.type):
            arr = pa.array(values, type=pa.float64())
        arrays[name] = arr
    return pa.table(arrays)


class PartStore:
    """The part files of one campaign folder.

    Parameters
    ----------
    out
        The campaign folder (``DIR``).
    """

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.parts = self.out / PARTS
        # the parts this store wrote, with their rows: the merge need not read them back
        self._written: dict[Path, list[dict[str, Any]]] = {}

    def add(self, rows: list[dict[str, Any]]) -> Path:
        """Store one finished batch durably (named by its first run).

        Parameters
        ----------
        rows
            The batch's rows.
        """
        self.parts.mkdir(parents=True, exist_ok=True)
        first = min(int(r["run"]) for r in rows)
        path = self.parts / f"runs-{first:09d}-{len(rows):06d}.parquet"
        write_table_atomic(rows_table(rows), path)
        self._written[path] = list(rows)
        return path

    def _part_files(self) -> list[Path]:
        return sorted(self.parts.glob("runs-*.parquet")) if self.parts.is_dir() else []

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row, sorted by run index (a run stored twice counts once)."""
        by_run: dict[int, dict[str, Any]] = {}
        for path in self._part_files():
            part = self._written.get(path)
            for r in part if part is not None else pq.read_table(path).to_pylist():
                by_run.setdefault(int(r["run"]), r)
        return [by_run[k] for k in sorted(by_run)]

    def done(self) -> set[int]:
        """The run indices already stored."""
        out: set[int] = set()
        for path in self._part_files():
            out.update(pq.read_table(path, columns=["run"]).column("run").to_pylist())
        return out

    def merge(self, n: int | None = None) -> list[dict[str, Any]]:
        """Write ``results.parquet`` from the parts (runs below ``n`` only); return its rows.

        Parameters
        ----------
        n
            The campaign's run count (parts of runs past it, from a larger earlier
            attempt, are left out).
        """
        rows = [r for r in self.rows() if n is None or int(r["run"]) < n]
        if rows:
            write_table_atomic(rows_table(rows), self.out / RESULTS)
        return rows


def batches(todo: Iterable[int], size: int) -> list[list[int]]:
    """Split the run indices to fly into consecutive batches of ``size``.

    Parameters
    ----------
    todo
        Run indices, in order.
    size
        Runs per batch (>= 1).
    """
    runs = sorted(todo)
    return [runs[i : i + size] for i in range(0, len(runs), size)]
