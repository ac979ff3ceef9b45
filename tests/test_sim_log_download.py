"""fw-sim serves the ULogs it wrote over PX4's log protocol: `fw-offboard log download` and
MAVSDK's LogFiles plugin both get a file byte-identical to the one fw-sim wrote."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_log_mavsdk import _SCRIPT
from tests.test_sim_support import ROOT, fw_sim_process


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    """A first fw-sim run writes its plant-side log (60 s of sim time, about 0.6 MB)."""
    base = tmp_path_factory.mktemp("simlogs")
    with fw_sim_process("--out", str(base / "run1"), "--duration", "60", speed=40.0) as (p, _, _):
        p.wait(timeout=60)
    log = base / "run1" / "flight.ulg"
    assert log.is_file() and log.stat().st_size > 400_000
    return base


def test_log_download_from_fw_sim_is_byte_identical(written, tmp_path):
    # a second fw-sim writing next to the first serves the first run's finished log
    with fw_sim_process("--out", str(written / "run2"), speed=5.0) as (_, _, client_port):
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "fw_offboard.cli",
                "log",
                "download",
                "--latest",
                "--connect",
                f"udpin:127.0.0.1:{client_port}",
                "--out",
                str(tmp_path / "dl"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=ROOT,
        )
    assert r.returncode == 0, r.stdout + r.stderr
    got = [p for p in (tmp_path / "dl").iterdir() if p.suffix == ".ulg"]
    assert len(got) == 1
    assert got[0].read_bytes() == (written / "run1" / "flight.ulg").read_bytes()


def test_mavsdk_log_files_from_fw_sim_is_byte_identical(written, tmp_path):
    pytest.importorskip("mavsdk")
    out = tmp_path / "mavsdk.ulg"
    served = ["--log-dir", str(written / "run1")]  # only the first run's folder
    with fw_sim_process("--out", str(tmp_path / "run3"), *served, speed=5.0) as (_, _, client_port):
        r = subprocess.run(
            [sys.executable, "-c", _SCRIPT, str(client_port), str(out)],
            capture_output=True,
            text=True,
            timeout=90,
            cwd=ROOT,
        )
    assert "RESULT SUCCESS" in r.stdout, r.stdout + r.stderr[-2000:]
    assert out.read_bytes() == (written / "run1" / "flight.ulg").read_bytes()


def test_interrupted_download_from_fw_sim_resumes(written, tmp_path):
    # fw-sim at half real time streams LOG_DATA at ~180 kB/s; the first try gives up early
    dl = tmp_path / "dl"
    served = ["--log-dir", str(written / "run1")]
    with fw_sim_process("--out", str(tmp_path / "run4"), *served, speed=0.5) as (_, _, port):
        cmd = [
            sys.executable,
            "-m",
            "fw_offboard.cli",
            "log",
            "download",
            "--latest",
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--out",
            str(dl),
        ]
        first = subprocess.run(
            [*cmd, "--give-up", "1.0"], capture_output=True, text=True, timeout=60, cwd=ROOT
        )
        parts = [(p, p.stat().st_size) for p in dl.glob("*.ulg.part")]
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert first.returncode == 1 and "incomplete" in first.stdout + first.stderr
    assert len(parts) == 1 and 0 < parts[0][1] < (written / "run1" / "flight.ulg").stat().st_size
    assert second.returncode == 0, second.stdout + second.stderr
    assert "resumed at" in second.stdout
    (got,) = [p for p in dl.iterdir() if p.suffix == ".ulg"]
    assert got.read_bytes() == (written / "run1" / "flight.ulg").read_bytes()
    assert not list(dl.glob("*.part"))
