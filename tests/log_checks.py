"""Checks every log the project writes must pass: pyulog's ``ulog_info`` and ``ulog2csv`` for
ULog, pymavlink's ``mavlogdump.py`` for .tlog, the csv module for CSV."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from pathlib import Path


def _script(name: str) -> list[str]:
    exe = shutil.which(name) or str(Path(sys.executable).with_name(name))
    assert Path(exe).is_file(), f"{name} not installed"
    with open(exe, "rb") as fh:  # pyenv shims are shell scripts; real scripts run with us
        head = fh.readline()
    return [exe] if (b"bash" in head or b"/sh" in head) else [sys.executable, exe]


def check_ulog(path: Path, tmp: Path) -> None:
    """``ulog_info`` and ``ulog2csv`` accept the file, and ulog2csv writes a CSV per topic."""
    info = subprocess.run([*_script("ulog_info"), str(path)], capture_output=True, text=True)
    assert info.returncode == 0, info.stderr
    out = tmp / f"ulog2csv-{path.parent.name}-{path.stem}"
    conv = subprocess.run(
        [*_script("ulog2csv"), "-o", str(out), str(path)], capture_output=True, text=True
    )
    assert conv.returncode == 0, conv.stderr
    csvs = list(out.glob("*.csv"))
    assert csvs, "ulog2csv wrote nothing"
    for c in csvs:
        with open(c, newline="") as fh:
            assert next(csv.reader(fh))[0] == "timestamp"


def check_tlog(path: Path) -> int:
    """``mavlogdump.py`` reads the whole .tlog; returns how many messages it printed."""
    r = subprocess.run(
        [*_script("mavlogdump.py"), "--no-timestamps", str(path)], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert lines, "mavlogdump printed no message"
    return len(lines)


def check_csv(path: Path, first_columns: tuple[str, ...] = ("timestamp",)) -> int:
    """The csv module loads the file with the stated leading columns; returns the row count."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and tuple(rows[0])[: len(first_columns)] == first_columns
    return len(rows)
