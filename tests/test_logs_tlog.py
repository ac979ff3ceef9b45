"""TlogWriter: byte layout, read back by pymavlink, and mavlogdump.py."""

from __future__ import annotations

import csv
import io
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from fw_offboard.logs.tlog import TlogWriter

T0_US = 1_700_000_000_000_000  # 2023-11-14 22:13:20 UTC


def _frames() -> list[tuple[int, bytes]]:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav1 = mavlink1.MAVLink(None, srcSystem=42, srcComponent=1)
    msgs = [
        mavlink2.MAVLink_heartbeat_message(1, 12, 157, 0x60000, 4, 3).pack(mav),
        mavlink2.MAVLink_attitude_message(1000, 0.0, 0.125, 0.0, 0.0, -0.5, 0.0).pack(mav),
        mavlink2.MAVLink_set_attitude_target_message(
            1020, 1, 1, 0b0000_0111, [1.0, 0.0, 0.0, 0.0], 0.0, 0.25, 0.0, 0.75
        ).pack(mav),
        mavlink1.MAVLink_attitude_message(2000, 0.0, -0.25, 0.0, 0.0, 0.0, 0.0).pack(mav1),
    ]
    return [(T0_US + 20_000 * k + 7, m) for k, m in enumerate(msgs)]


def _write(path: Path) -> list[tuple[int, bytes]]:
    frames = _frames()
    with TlogWriter(path) as w:
        for t, raw in frames:
            w.write(raw, t)
    return frames


def test_byte_layout(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    frames = _write(path)
    assert not (tmp_path / "flight.tlog.part").exists()
    assert frames[0][1][0] == 0xFD and frames[3][1][0] == 0xFE  # MAVLink 2 and 1
    expected = b"".join(struct.pack(">Q", t) + raw for t, raw in frames)
    assert path.read_bytes() == expected


def test_pymavlink_reads_messages_and_timestamps(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    frames = _write(path)
    conn = mavutil.mavlink_connection(str(path))
    got = []
    while (msg := conn.recv_match()) is not None:
        got.append(msg)
    conn.close()
    assert [m.get_type() for m in got] == [
        "HEARTBEAT",
        "ATTITUDE",
        "SET_ATTITUDE_TARGET",
        "ATTITUDE",
    ]
    for m, (t, _) in zip(got, frames, strict=True):
        assert m._timestamp == pytest.approx(t * 1e-6, abs=1e-6)
    assert got[0].custom_mode == 0x60000 and got[0].autopilot == 12
    assert got[1].pitch == 0.125 and got[1].pitchspeed == -0.5
    assert got[2].body_pitch_rate == 0.25 and got[2].thrust == 0.75
    assert got[3].pitch == -0.25 and got[3].get_srcSystem() == 42


def _mavlogdump() -> list[str] | None:
    for candidate in (
        shutil.which("mavlogdump.py"),
        Path(sys.executable).with_name("mavlogdump.py"),
    ):
        if candidate and Path(candidate).is_file():
            script = Path(candidate)
            # pyenv shims are shell scripts: run those directly, real scripts with our Python
            with open(script, "rb") as f:
                head = f.readline()
            return (
                [str(script)]
                if b"bash" in head or b"/sh" in head
                else [sys.executable, str(script)]
            )
    return None


def _run_mavlogdump(*args: str) -> str:
    cmd = _mavlogdump()
    if cmd is None:
        pytest.skip("mavlogdump.py not installed")
    res = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_mavlogdump_text(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    _write(path)
    lines = _run_mavlogdump(str(path)).splitlines()
    assert [ln.split(": ", 1)[1].split(" ")[0] for ln in lines] == [
        "HEARTBEAT",
        "ATTITUDE",
        "SET_ATTITUDE_TARGET",
        "ATTITUDE",
    ]
    assert "body_pitch_rate : 0.25" in lines[2]


def test_mavlogdump_csv(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    frames = _write(path)
    out = _run_mavlogdump("--format", "csv", "--types", "ATTITUDE", str(path))
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [float(r["ATTITUDE.pitch"]) for r in rows] == [0.125, -0.25]
    assert [float(r["timestamp"]) for r in rows] == pytest.approx(
        [frames[1][0] * 1e-6, frames[3][0] * 1e-6], abs=1e-5
    )


def test_rejects_non_mavlink_and_bad_time(tmp_path: Path) -> None:
    with TlogWriter(tmp_path / "a.tlog") as w:
        with pytest.raises(ValueError, match="magic"):
            w.write(b"\x00\x01\x02", T0_US)
        with pytest.raises(ValueError, match="magic"):
            w.write(b"", T0_US)
        with pytest.raises(ValueError, match="time_us"):
            w.write(_frames()[0][1], -1)
    assert (tmp_path / "a.tlog").read_bytes() == b""


def test_exception_leaves_only_part_with_flushed_data(tmp_path: Path) -> None:
    frames = _frames()
    with pytest.raises(RuntimeError), TlogWriter(tmp_path / "a.tlog") as w:
        w.write(frames[0][1], frames[0][0])
        w.flush()
        raise RuntimeError("link lost")
    assert not (tmp_path / "a.tlog").exists()
    data = (tmp_path / "a.tlog.part").read_bytes()
    assert data == struct.pack(">Q", frames[0][0]) + frames[0][1]
