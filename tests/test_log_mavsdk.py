"""MAVSDK's LogFiles plugin (the native ``mavsdk`` binding, v4) downloads a log from the
test autopilot's LogServer byte-identical. MAVSDK runs in a child process."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fw_offboard.cli import main
from tests.log_autopilot import LogAutopilot, free_port

pytest.importorskip("mavsdk")

_SCRIPT = r"""
import sys, threading
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.log_files import LogFiles

port, out = int(sys.argv[1]), sys.argv[2]
m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
m.add_any_connection(f"udpin://127.0.0.1:{port}")
system = m.first_autopilot(10.0)
assert system is not None, "no autopilot"
lf = LogFiles(system)
entries = lf.get_entries()
print("ENTRIES", [(e.id, e.size_bytes) for e in entries], flush=True)
done, res = threading.Event(), {}
def cb(result, progress, _ud):
    if result.name != "NEXT":
        res["r"] = result.name
        done.set()
lf.download_log_file_async(entries[-1], out, cb)
done.wait(40)
print("RESULT", res.get("r"), flush=True)
m.destroy()
"""


def test_mavsdk_log_files_downloads_byte_identical(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert main(["sim", "takeoff", "--no-plots", "--out", str(run)]) == 0
    served = tmp_path / "log" / "sess001"
    served.mkdir(parents=True)
    shutil.copyfile(run / "flight.ulg", served / "flight.ulg")
    port = free_port()
    ap = LogAutopilot(tmp_path / "log", target=("127.0.0.1", port)).start()
    out = tmp_path / "mavsdk.ulg"
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _SCRIPT, str(port), str(out)],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        ap.stop()
    size = (served / "flight.ulg").stat().st_size
    assert f"ENTRIES [(0, {size})]" in proc.stdout, proc.stdout + proc.stderr
    assert "RESULT SUCCESS" in proc.stdout, proc.stdout + proc.stderr[-2000:]
    assert out.read_bytes() == (served / "flight.ulg").read_bytes()
