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
    """A first fw-sim run writes its plant-side log (3 s of sim time)."""
    base = tmp_path_factory.mktemp("simlogs")
    with fw_sim_process("--out", str(base / "run1"), "--duration", "3", speed=20.0) as (p, _, _):
        p.wait(timeout=60)
    log = base / "run1" / "flight.ulg"
    assert log.is_file() and log.stat().st_size > 10_000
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
