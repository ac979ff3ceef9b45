"""CsvLogWriter and the atomic-output primitives it stands on."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from fw_offboard.logs.atomic import LogWriteError, PartFile, atomic_write_text
from fw_offboard.logs.csv_log import CsvLogWriter


def _read(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_header_and_rows_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    with CsvLogWriter(path, ["timestamp", "x_m", "phase", "note"]) as w:
        assert w.part_path.exists() and not path.exists()
        w.write_row((20_000, 0.1, 3, "lift-off, climbing"))
        w.write_row((40_000, math.nan, None, ""))
        w.write_row((60_000, -1e-300, 9, 'say "hi"'))
    assert not w.part_path.exists()
    rows = _read(path)
    assert rows[0] == ["timestamp", "x_m", "phase", "note"]
    assert rows[1] == ["20000", "0.1", "3", "lift-off, climbing"]
    assert float(rows[1][1]) == 0.1  # shortest exact repr
    assert rows[2][1] == "nan" and rows[2][2] == ""
    assert float(rows[3][1]) == -1e-300 and rows[3][3] == 'say "hi"'
    assert path.read_bytes().count(b"\r") == 0 and path.read_bytes().endswith(b"\n")


def test_row_length_and_columns_checked(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unique"):
        CsvLogWriter(tmp_path / "a.csv", ["a", "a"])
    with pytest.raises(ValueError, match="unique"):
        CsvLogWriter(tmp_path / "b.csv", [])
    w = CsvLogWriter(tmp_path / "c.csv", ["a", "b"])
    with pytest.raises(ValueError, match="1 values for 2 columns"):
        w.write_row((1,))
    w.close()
    assert _read(tmp_path / "c.csv") == [["a", "b"]]


def test_flush_makes_rows_visible_and_abort_keeps_part(tmp_path: Path) -> None:
    w = CsvLogWriter(tmp_path / "a.csv", ["t", "v"])
    w.write_row((1, 2.5))
    assert w.part_path.read_bytes() == b""  # still buffered
    w.flush()
    assert _read(w.part_path) == [["t", "v"], ["1", "2.5"]]
    w.write_row((2, 3.5))
    w.abort()
    assert not (tmp_path / "a.csv").exists()
    assert _read(tmp_path / "a.csv.part")[-1] == ["2", "3.5"]


def test_unwritable_folder_raises_log_write_error(tmp_path: Path) -> None:
    target = tmp_path / "missing" / "a.csv"
    with pytest.raises(LogWriteError, match="missing") as err:
        CsvLogWriter(target, ["t"])
    assert err.value.errno is not None and "\n" not in str(err.value)


def test_atomic_write_text_replaces_whole_file(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text("old")
    atomic_write_text(path, '{"ok": true}\n')
    assert path.read_text() == '{"ok": true}\n'
    assert not (tmp_path / "s.json.part").exists()
    with pytest.raises(LogWriteError, match="nodir"):
        atomic_write_text(tmp_path / "nodir" / "s.json", "x")


def test_part_file_commit_abort_remove(tmp_path: Path) -> None:
    p = PartFile(tmp_path / "a.bin")
    p.write(b"abc")
    assert p.commit() == tmp_path / "a.bin"
    assert (tmp_path / "a.bin").read_bytes() == b"abc"
    assert p.commit() == tmp_path / "a.bin"  # idempotent
    q = PartFile(tmp_path / "b.bin")
    q.write(b"x")
    q.abort(remove=True)
    with pytest.raises(LogWriteError, match="already aborted"):
        q.commit()
    assert list(tmp_path.iterdir()) == [tmp_path / "a.bin"]
