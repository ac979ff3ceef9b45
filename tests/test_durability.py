"""Logs survive the ways a run can end: SIGTERM/SIGINT close them properly, SIGKILL leaves a
readable prefix, and a full disk or an unwritable folder degrades logging, not the flight."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pyulog import ULog

# 10x finer steps make the landing run take a few seconds, long enough to be interrupted
SLOW = ["--set", "sim.control_dt_s=0.002", "--set", "sim.physics_dt_s=0.001"]


def _start(out: Path, *extra: str, **kw) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "fw_offboard.cli", "sim", "landing", "--no-plots"]
    return subprocess.Popen(
        [*cmd, "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


# Wall-clock bounds only catch a hung process: a first run after a source change compiles the
# kernels (about 15 s, more on a busy machine) before the flight writes anything.
TIMEOUT_S = 180.0


def _wait_for_data(path: Path, min_bytes: int, timeout_s: float = TIMEOUT_S) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if path.exists() and path.stat().st_size >= min_bytes:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} never reached {min_bytes} bytes")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_finishes_the_logs(tmp_path, sig):
    out = tmp_path / "run"
    proc = _start(out, *SLOW)
    try:
        _wait_for_data(out / "flight.ulg.part", 300_000)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "interrupted" and not summary["completed"]
    ulog = ULog(str(out / "flight.ulg"))  # the final name: closed properly
    law = ulog.get_dataset("fw_unified_law").data
    assert len(law["timestamp"]) > 100
    assert not list(out.glob("*.part"))


def test_sigkill_leaves_a_readable_prefix(tmp_path):
    out = tmp_path / "run"
    proc = _start(out, *SLOW)
    try:
        _wait_for_data(out / "flight.ulg.part", 600_000)
        proc.kill()
        proc.wait(timeout=10)
    finally:
        proc.kill()
    assert not (out / "flight.ulg").exists() and not (out / "summary.json").exists()
    ulog = ULog(str(out / "flight.ulg.part"))
    ts = ulog.get_dataset("fw_plant_state").data["timestamp"]
    assert len(ts) >= 250 and all(b > a for a, b in zip(ts, ts[1:], strict=False))


def _limit_file_size():
    # files past 400 kB fail with EFBIG, as a full disk fails with ENOSPC
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000))


def test_full_disk_degrades_logging_and_the_flight_goes_on(tmp_path):
    out = tmp_path / "run"
    proc = _start(out, preexec_fn=_limit_file_size)
    stdout, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 3, err
    assert "logging degraded" in err and len(err.strip().splitlines()) <= 2
    assert "landing complete" in stdout  # the flight finished all the same
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["touchdown_sink_mps"] <= 0.25
    assert "log_degraded_reason" in summary
    assert not (out / "flight.ulg").exists()  # never looks complete


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_folder_is_refused_before_flying(tmp_path):  # pragma: no cover - CI is root
    # issue 11: an --out that cannot be written is bad input, found before the flight
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    proc = _start(ro / "run")
    stdout, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 2 and "not writable" in err and len(err.strip().splitlines()) == 1
    assert not stdout and not (ro / "run").exists()


def test_unwritable_parent_is_refused_before_flying(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    proc = _start(blocker / "run")  # cannot create a folder under a file, even as root
    stdout, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 2, err
    assert "is a file" in err and len(err.strip().splitlines()) == 1 and not stdout


def test_the_controller_kernel_hands_python_a_plain_tuple():
    """numba hands a named tuple to Python by calling its class: a Ctrl-C whose handler ran
    in that call crashed ``sim`` (SIGSEGV in 3 of 60 interrupted runs). The step the runner
    calls comes back as a plain tuple, which is built without running Python code."""
    from fw_offboard.config import load_config
    from fw_offboard.controller import UnifiedController
    from fw_offboard.controller_core import controller_step_values
    from fw_offboard.controller_tables import StepOut, state_tuple
    from fw_offboard.state import VehicleState

    st = VehicleState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
    c = UnifiedController(load_config(), st)
    values = controller_step_values(c._mem, state_tuple(st), c._konst, *c._tables)
    assert type(values) is tuple and len(values) == len(StepOut._fields)
    assert c.step(st).command.thrust_n >= 0.0
