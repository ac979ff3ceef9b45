"""CSV flight logs: a header row of column names, then one row per sample."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from fw_offboard.logs.atomic import PartFile, StreamedFile


class _Utf8Sink:
    """Adapts a binary `PartFile` to the text ``write`` that `csv.writer` calls per row."""

    __slots__ = ("write",)

    def __init__(self, out: PartFile) -> None:
        part_write = out.write
        self.write = lambda text: part_write(text.encode())


class CsvLogWriter(StreamedFile):
    """Stream a CSV file (``<path>.part`` until `close`).

    Parameters
    ----------
    path : Path
        Final file name.
    columns : sequence of str
        Column names, written as the header row.
    fsync : bool
        Whether `flush` also fsyncs.

    Raises
    ------
    ValueError
        If `columns` is empty or has duplicates.
    LogWriteError
        If the file cannot be created.

    Notes
    -----
    Floats are written with ``repr`` (shortest round-trip form; ``nan``, ``inf``), None as an
    empty cell. Lines end with ``\\n``.
    """

    def __init__(self, path: Path, columns: Sequence[str], *, fsync: bool = True) -> None:
        self.columns = tuple(columns)
        if not self.columns or len(set(self.columns)) != len(self.columns):
            raise ValueError(f"csv {path}: columns must be non-empty and unique")
        self._out = PartFile(path, fsync=fsync)
        self.path = self._out.path
        self.part_path = self._out.part_path
        self._writer = csv.writer(_Utf8Sink(self._out), lineterminator="\n")
        self._writer.writerow(self.columns)

    def write_row(self, values: Sequence[object]) -> None:
        """Write one row; `values` must have one entry per column.

        Raises
        ------
        ValueError
            If the number of values differs from the number of columns.
        LogWriteError
            On a write error.
        """
        if len(values) != len(self.columns):
            raise ValueError(f"csv row has {len(values)} values for {len(self.columns)} columns")
        self._writer.writerow(values)

    def write_block(self, data: bytes) -> None:
        """Write rows already formatted and encoded (each ending in ``\\n``), for callers
        that format many rows at once (the flight log). The caller keeps to the columns."""
        self._out.write(data)
