"""Export, merge and plot of the project's logs, and PX4/pymavlink tools on its files."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fw_offboard.cli import main
from fw_offboard.logs.export import tlog_frames
from fw_offboard.logs.flight_log import CSV_COLUMNS
from fw_offboard.logs.tlog import TlogWriter
from fw_offboard.mavlink.adapter import MavCodec
from fw_offboard.records import LawRecord, PlantRecord, field_names


@pytest.fixture(scope="module")
def landing_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "landing"
    rc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fw_offboard.cli",
            "sim",
            "landing",
            "--no-plots",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (out / "flight.ulg").exists(), rc.stderr
    return out


@pytest.fixture(scope="module")
def tlog(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tlog") / "flight.tlog"
    codec = MavCodec(1, 1)
    with TlogWriter(path) as w:
        for i in range(50):
            t_us = 1_700_000_000_000_000 + i * 20_000
            w.write(
                codec.encode(
                    "HEARTBEAT",
                    type=1,
                    autopilot=12,
                    base_mode=1,
                    custom_mode=0,
                    system_status=4,
                    mavlink_version=3,
                ),
                t_us,
            )
            w.write(
                codec.encode(
                    "ATTITUDE",
                    time_boot_ms=i * 20,
                    roll=0.0,
                    pitch=0.01 * i,
                    yaw=0.0,
                    rollspeed=0.0,
                    pitchspeed=0.5,
                    yawspeed=0.0,
                ),
                t_us + 1,
            )
    return path


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_ulog_export_csv_per_topic(landing_run: Path, tmp_path: Path) -> None:
    from pyulog import ULog

    out = tmp_path / "csv"
    assert main(["log", "export", str(landing_run / "flight.ulg"), "--out", str(out)]) == 0
    ulog = ULog(str(landing_run / "flight.ulg"))
    expected = {f"{d.name}_{d.multi_id}.csv": len(d.data["timestamp"]) for d in ulog.data_list}
    assert {p.name for p in out.iterdir()} == set(expected)
    for name, n in expected.items():
        header, rows = _read_csv(out / name)
        assert header[0] == "timestamp" and len(rows) == n
        assert all(int(r[0]) >= 0 for r in rows)
    header, rows = _read_csv(out / "fw_plant_state_0.csv")
    assert tuple(header) == field_names(PlantRecord)
    header, _ = _read_csv(out / "fw_unified_law_0.csv")
    assert tuple(header) == field_names(LawRecord)
    header, _ = _read_csv(out / "vehicle_attitude_0.csv")
    assert header[:3] == ["timestamp", "timestamp_sample", "q[0]"]


def test_ulog_export_json_topics(landing_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "json"
    args = ["log", "export", str(landing_run / "flight.ulg"), "--format", "json"]
    assert main([*args, "--out", str(out), "--topics", "airspeed_validated,vehicle_status"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["airspeed_validated_0.json", "vehicle_status_0.json"]
    doc = json.loads((out / "airspeed_validated_0.json").read_text())
    assert doc["columns"][0] == "timestamp" and len(doc["data"]) > 100


def test_tlog_export_csv_per_message(tlog: Path, tmp_path: Path) -> None:
    out = tmp_path / "tlog_csv"
    assert main(["log", "export", str(tlog), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["ATTITUDE.csv", "HEARTBEAT.csv"]
    header, rows = _read_csv(out / "ATTITUDE.csv")
    assert header[:3] == ["timestamp", "time_boot_ms", "roll"] and len(rows) == 50
    assert int(rows[1][0]) - int(rows[0][0]) == 20_000
    assert abs(float(rows[10][3]) - 0.1) < 1e-6
    header, rows = _read_csv(out / "HEARTBEAT.csv")
    assert header[0] == "timestamp" and "custom_mode" in header and len(rows) == 50
    assert len(list(tlog_frames(tlog.read_bytes()))) == 100


def test_pyulog_tools_pass_on_project_ulogs(landing_run: Path, tmp_path: Path) -> None:
    merged = tmp_path / "merged"
    ulg = str(landing_run / "flight.ulg")
    assert main(["log", "merge", ulg, ulg, "--out", str(merged)]) == 0
    for path in (landing_run / "flight.ulg", merged / "merged.ulg"):
        info = subprocess.run(["ulog_info", str(path)], capture_output=True, text=True, timeout=60)
        assert info.returncode == 0 and "fw_plant_state" in info.stdout, info.stderr
        out = tmp_path / f"ulog2csv_{path.stem}"
        out.mkdir()
        conv = subprocess.run(
            ["ulog2csv", "-o", str(out), str(path)], capture_output=True, text=True, timeout=60
        )
        assert conv.returncode == 0, conv.stderr
        assert any(p.name.endswith("fw_plant_state_0.csv") for p in out.iterdir())


def test_mavlogdump_passes_on_tlog(tlog: Path) -> None:
    tool = shutil.which("mavlogdump.py")
    assert tool is not None
    run = subprocess.run(
        [sys.executable, tool, "--types", "ATTITUDE", str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.count("ATTITUDE") == 50


def test_merge_csv_layout(landing_run: Path, tmp_path: Path) -> None:
    ulg = str(landing_run / "flight.ulg")
    assert main(["log", "merge", ulg, ulg, "--out", str(tmp_path)]) == 0
    header, rows = _read_csv(tmp_path / "merged.csv")
    assert tuple(header) == CSV_COLUMNS and len(rows) > 100
    flight_header, flight_rows = _read_csv(landing_run / "flight.csv")
    assert len(rows) == len(flight_rows)
    i = header.index("alt_m")
    assert abs(float(rows[-1][i]) - float(flight_rows[-1][flight_header.index("alt_m")])) < 1e-5


def test_plot_writes_figures_and_summary(landing_run: Path, tmp_path: Path) -> None:
    assert main(["log", "plot", str(landing_run / "flight.ulg"), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {"states.png", "landing.png", "summary.png"} <= names
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "export", str(tmp_path / "nope.ulg"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fw-offboard: error:") and "\n" not in err
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(b"garbage" * 10)
    assert main(["log", "plot", str(bad)]) == 2
    assert "not a readable ULog" in capsys.readouterr().err
