"""Log download over MAVLink from the test autopilot: list, byte-identical download,
re-requests of dropped chunks, stalls left as ``.part``, and resume after a kill."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fw_offboard.cli import main
from fw_offboard.logs.download import (
    ByteRanges,
    LogClient,
    LogEntry,
    MavlinkLogLink,
    parse_sidecar,
    sidecar_path,
    sidecar_text,
)
from tests.log_autopilot import LogAutopilot

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sim_ulog(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run") / "takeoff"
    assert main(["sim", "takeoff", "--no-plots", "--out", str(out)]) == 0
    return out / "flight.ulg"


@pytest.fixture
def log_dir(tmp_path: Path, sim_ulog: Path) -> Path:
    """Two logs: an old small one (id 0) and the sim flight (id 1)."""
    d = tmp_path / "vehicle" / "log"
    (d / "2024-01-01").mkdir(parents=True)
    (d / "2024-01-02").mkdir(parents=True)
    small = d / "2024-01-01" / "small.ulg"
    small.write_bytes(os.urandom(20_000 + 37))
    os.utime(small, (1_700_000_000, 1_700_000_000))
    shutil.copyfile(sim_ulog, d / "2024-01-02" / "flight.ulg")
    (d / "2024-01-02" / "partial.ulg.part").write_bytes(b"not served")
    return d


def _client(ap: LogAutopilot, **kw: float) -> LogClient:
    c = LogClient(MavlinkLogLink(f"udpout:127.0.0.1:{ap.address[1]}"), **kw)
    c.wait_vehicle(3.0)
    return c


def test_byte_ranges_merge_and_holes() -> None:
    r = ByteRanges()
    for a, b in [(0, 90), (180, 270), (90, 180), (500, 600), (400, 450)]:
        r.add(a, b)
    assert r.ranges == ((0, 270), (400, 450), (500, 600))
    assert r.holes(700) == [(270, 400), (450, 500), (600, 700)]
    assert r.total() == 420 and not r.covers(700)
    r.add(260, 700)
    assert r.covers(700) and r.ranges == ((0, 700),)


def test_sidecar_round_trip_and_foreign() -> None:
    e = LogEntry(3, 1000, 1_700_000_000)
    r = ByteRanges([(0, 90), (180, 360)])
    assert parse_sidecar(sidecar_text(e, r), e).ranges == r.ranges  # type: ignore[union-attr]
    assert parse_sidecar(sidecar_text(e, r), LogEntry(3, 999, 1_700_000_000)) is None
    assert parse_sidecar("{not json", e) is None


def test_cli_list_and_download_all_byte_identical(
    log_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ap = LogAutopilot(log_dir).start()
    try:
        url = f"udpout:127.0.0.1:{ap.address[1]}"
        assert main(["log", "list", "--connect", url]) == 0
        listing = capsys.readouterr().out.splitlines()
        assert len(listing) == 2
        assert listing[0].split()[0] == "0" and listing[0].split()[2] == "20037"
        out = tmp_path / "dl"
        assert main(["log", "download", "--all", "--connect", url, "--out", str(out)]) == 0
    finally:
        ap.stop()
    got = sorted(out.iterdir())
    assert [p.suffix for p in got] == [".ulg", ".ulg"]
    assert got[0].read_bytes() == (log_dir / "2024-01-01" / "small.ulg").read_bytes()
    assert got[1].read_bytes() == (log_dir / "2024-01-02" / "flight.ulg").read_bytes()


def test_dropped_chunks_are_requested_again(log_dir: Path, tmp_path: Path) -> None:
    seen: set[int] = set()

    def drop_once(fields: dict) -> bool:  # ~3% of the chunks, each lost the first time
        ofs = fields["ofs"]
        if (ofs // 90) % 33 == 5 and ofs not in seen:
            seen.add(ofs)
            return True
        return False

    ap = LogAutopilot(log_dir, drop=drop_once).start()
    try:
        c = _client(ap)
        entry = c.list_entries()[1]
        r = c.download(entry, tmp_path / "dl")
    finally:
        ap.stop()
    chunks = -(-(log_dir / "2024-01-02" / "flight.ulg").stat().st_size // 90)
    assert ap.dropped == len(range(5, chunks, 33)) > 100  # every 33rd chunk, once each
    assert r.complete and r.re_requests >= 1
    assert r.path.read_bytes() == (log_dir / "2024-01-02" / "flight.ulg").read_bytes()


def test_stalled_download_stays_part_then_resumes(
    log_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    served = (log_dir / "2024-01-02" / "flight.ulg").read_bytes()
    ap = LogAutopilot(log_dir, stall_after_bytes=300_000).start()
    out = tmp_path / "dl"
    try:
        url = f"udpout:127.0.0.1:{ap.address[1]}"
        c = _client(ap, data_timeout_s=0.1, max_retries=3)
        entry = c.list_entries()[1]
        r = c.download(entry, out)
        assert not r.complete and r.path.name.endswith(".ulg.part")
        assert 0 < r.bytes_received <= 300_090 and "re-requests" in r.reason
        final = out / entry.file_name
        assert not final.exists() and sidecar_path(final).exists()
        # the CLI reports the same stall as an error, exit status 1, nothing renamed
        rc = main(["log", "download", "1", "--connect", url, "--out", str(out), "--give-up", "1"])
        assert rc == 1 and "incomplete" in capsys.readouterr().err
        assert not final.exists()
        # the link comes back: a rerun continues from the sidecar
        ap.stall_after_bytes = None
        kept = parse_sidecar(sidecar_path(final).read_text(), entry)
        assert kept is not None and kept.total() == r.bytes_received
        asked_before = len(ap.requests)
        r2 = c.download(entry, out)
        # it resumes from exactly what the first try received (UDP may have lost some of
        # the 300 kB sent before the stall on a busy machine: those holes are asked again)
        assert r2.complete and r2.resumed_from_bytes == r.bytes_received > 100_000
        # and it does not start over: no request of the rerun asks for a byte it kept (how
        # many requests there are depends on UDP losses; what they ask for does not)
        asks = [q for q in ap.requests[asked_before:] if q["name"] == "LOG_REQUEST_DATA"]
        assert asks
        for q in asks:
            lo, hi = int(q["ofs"]), int(q["ofs"]) + int(q["count"])
            assert all(hi <= a or lo >= b for a, b in kept.ranges), (lo, hi, kept.ranges)
        assert final.read_bytes() == served and not sidecar_path(final).exists()
    finally:
        ap.stop()


def test_size_check_refuses_short_log(log_dir: Path, tmp_path: Path) -> None:
    ap = LogAutopilot(log_dir).start()
    try:
        c = _client(ap, data_timeout_s=0.1, max_retries=2)
        real = c.list_entries()[0]
        liar = LogEntry(real.log_id, real.size_bytes + 500, real.time_utc_s)
        r = c.download(liar, tmp_path)
    finally:
        ap.stop()
    assert not r.complete and r.bytes_received == real.size_bytes
    assert r.path.name.endswith(".part") and not (tmp_path / liar.file_name).exists()


def test_killed_client_resumes_byte_identical(log_dir: Path, tmp_path: Path) -> None:
    served = (log_dir / "2024-01-02" / "flight.ulg").read_bytes()
    ap = LogAutopilot(log_dir, rate_msgs_per_s=1500).start()
    out = tmp_path / "dl"
    try:
        url = f"udpout:127.0.0.1:{ap.address[1]}"
        cmd = [sys.executable, "-m", "fw_offboard.cli", "log", "download", "1"]
        proc = subprocess.Popen(
            [*cmd, "--connect", url, "--out", str(out)],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        held = 0
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and held < 150_000:
            time.sleep(0.1)
            for side in out.glob("*.part.json"):
                with contextlib.suppress(ValueError, OSError):
                    held = sum(b - a for a, b in json.loads(side.read_text())["ranges"])
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=5)
        assert held >= 150_000, "the download did not progress before the kill"
        assert not list(out.glob("*.ulg")) and list(out.glob("*.ulg.part"))
        ap.rate = 20000
        c = _client(ap)
        r = c.download(c.list_entries()[1], out)
    finally:
        ap.stop()
    assert r.complete and r.resumed_from_bytes >= 150_000
    assert r.path.read_bytes() == served
