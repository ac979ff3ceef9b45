"""``fw-offboard fly`` against the in-process fake PX4 peer (tests/fly_fake_autopilot.py).

Covers: no heartbeat -> clear error and exit 2, a non-fixed-wing refused, leaving OFFBOARD and
stale telemetry -> LinkLost with the reason, the safe action and exit 5 (logs finished),
signing, and a full take-off with --out.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from tests.log_checks import check_csv, check_tlog, check_ulog

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fly_fake_autopilot import FakeAutopilot, FakeOptions  # noqa: E402

from fw_offboard.cli.fly import EXIT_LINK_LOST, EXIT_OK, EXIT_SETUP, run_fly  # noqa: E402
from fw_offboard.config import load_config  # noqa: E402
from tests.ports import free_udp_port

ROOT = Path(__file__).resolve().parents[1]


# The fake PX4 runs in this process at x10: its 1 s proof-of-life window would be 100 ms of
# wall time, shorter than a GIL or scheduler stall on a busy 2-core machine. These tests are
# not about that window (fw-sim's tests are), so the fake's is 5 s of sim time.
LOSS_S = 5.0
# The flights that must succeed run the fake in lockstep: sim time waits for fw-offboard's
# setpoints (at most 0.1 s of sim time ahead), so a stall on a busy machine cannot fly the
# aircraft on an old command and turn a load spike into an unsafe verdict.
LOCKSTEP_S = 0.1


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    # a flight without --out logs to ./runs/: keep that out of the source tree
    monkeypatch.chdir(tmp_path)


def _args(port: int, out: Path | None = None, **kw) -> argparse.Namespace:
    ns = dict(
        connect=f"udpin:127.0.0.1:{port}",
        setpoint=None,
        rate=None,
        heartbeat_timeout=3.0,
        signing_key=None,
        out=out,
    )
    ns.update(kw)
    return argparse.Namespace(**ns)


def _cfg(scenario: str = "takeoff", *sets: str):
    return load_config(sets=[f"scenario.name={scenario}", *sets])


def test_no_heartbeat_is_a_clear_error_and_exit_2():
    port = free_udp_port()
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "fw_offboard.cli",
            "fly",
            "takeoff",
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--heartbeat-timeout",
            "0.5",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert p.returncode == EXIT_SETUP
    line = p.stderr.strip().splitlines()[-1]
    assert f"udpin:127.0.0.1:{port}" in line and "0.5 s" in line and "HEARTBEAT" in line


def test_not_a_fixed_wing_is_refused(capsys):
    port = free_udp_port()
    with FakeAutopilot(("127.0.0.1", port), FakeOptions(mav_type=2, speed=10)) as fake:
        rc = run_fly(_args(port), _cfg())
    assert rc == EXIT_SETUP
    err = capsys.readouterr().err
    assert "MAV_TYPE 2" in err and "not a fixed wing" in err
    assert fake.setpoints == 0 and not fake.armed


def test_leaving_offboard_on_the_runway_is_link_lost_with_throttle_cut(tmp_path, capsys):
    port = free_udp_port()
    out = tmp_path / "run"
    opts = FakeOptions(speed=10, of_loss_t_s=LOSS_S, leave_offboard_at_s=3.0)
    with FakeAutopilot(("127.0.0.1", port), opts) as fake:
        rc = run_fly(_args(port, out), _cfg())
    assert rc == EXIT_LINK_LOST
    err = capsys.readouterr().err.strip().splitlines()
    assert "autopilot left OFFBOARD: now MANUAL" in err[-1]
    # on the runway before rotation: rejected take-off, the last setpoints cut the throttle
    assert fake.sp is not None and fake.sp[3] == 0.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "autopilot left OFFBOARD: now MANUAL"
    assert "throttle 0" in summary["safe_action"]
    assert (out / "flight.ulg").exists() and (out / "flight.tlog").exists()


def test_stale_telemetry_in_the_air_stops_commanding(tmp_path, capsys):
    port = free_udp_port()
    opts = FakeOptions(speed=10, of_loss_t_s=LOSS_S, mute_after_s=14.0)  # climbing by then
    with FakeAutopilot(("127.0.0.1", port), opts) as fake:
        rc = run_fly(_args(port, tmp_path / "r"), _cfg())
        last_sp = fake.last_sp_t
        thrust = fake.sp[3]
        # the autopilot's own failsafe takes over after COM_OF_LOSS_T
        import time

        t_end = time.monotonic() + 2.0
        while fake.offboard_left_at is None and time.monotonic() < t_end:
            time.sleep(0.01)
    assert rc == EXIT_LINK_LOST
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "telemetry stale" in err and "in the air" in err
    assert thrust > 0.0  # no throttle cut in the air
    assert fake.offboard_left_at is not None
    assert fake.offboard_left_at - last_sp <= opts.of_loss_t_s + 0.05
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["end_reason"].startswith("telemetry stale")


def _key(tmp_path: Path, hexkey: str = "ab" * 32) -> Path:
    p = tmp_path / "key.hex"
    p.write_text(hexkey + "\n")
    return p


def test_signed_link_flies_a_keyed_peer_and_unsigned_is_ignored(tmp_path, capsys):
    key = bytes.fromhex("ab" * 32)
    port = free_udp_port()
    opts = FakeOptions(speed=10, of_loss_t_s=LOSS_S, signing_key=key, lockstep_s=LOCKSTEP_S)
    cfg = _cfg("takeoff", "scenario.hold_time_s=2.0")
    with FakeAutopilot(("127.0.0.1", port), opts) as fake:
        rc = run_fly(_args(port, tmp_path / "s", signing_key=_key(tmp_path)), cfg)
    assert rc == EXIT_OK, capsys.readouterr().err
    assert fake.setpoints > 500 and fake.codec.stats.bad_signature == 0
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["signed"] and summary["completed"]
    # an unsigned client is ignored by the keyed peer: its commands get no ACK
    port = free_udp_port()
    with FakeAutopilot(
        ("127.0.0.1", port), FakeOptions(speed=10, of_loss_t_s=LOSS_S, signing_key=key)
    ) as fake:
        rc = run_fly(_args(port), cfg)
    assert rc == EXIT_SETUP
    assert "no COMMAND_ACK" in capsys.readouterr().err
    assert fake.codec.stats.bad_signature > 0 and not fake.armed


@pytest.mark.parametrize("mode", ["rates", "attitude"])
def test_takeoff_over_the_fake_peer_with_logs(tmp_path, mode):
    port = free_udp_port()
    out = tmp_path / mode
    cfg = _cfg("takeoff", "scenario.hold_time_s=3.0")
    opts = FakeOptions(speed=10, of_loss_t_s=LOSS_S, lockstep_s=LOCKSTEP_S)
    with FakeAutopilot(("127.0.0.1", port), opts) as fake:
        rc = run_fly(_args(port, out, setpoint=mode), cfg)
    assert rc == EXIT_OK
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] and s["clean_end"] == "switched to AUTO_LOITER"
    assert s["setpoint_mode"] == mode and s["setpoint_rate_measured_hz"] >= 49.0
    assert not s["tail_strike"] and s["liftoff_distance_m"] > 0
    assert fake.rejected_setpoints == 0
    assert fake.mode == (4 << 16) | (3 << 24)
    for name in ("flight.ulg", "flight.csv", "flight.tlog"):
        assert (out / name).stat().st_size > 1000
    check_ulog(out / "flight.ulg", tmp_path)
    assert check_tlog(out / "flight.tlog") > 100
    assert check_csv(out / "flight.csv") > 100


def test_garbage_on_the_link_does_not_take_the_flight_down(tmp_path):
    """Random bytes, truncated and bit-flipped frames, unknown ids and messages from other
    systems, sent to fw-offboard's port while it flies: the take-off still completes."""
    import random
    import threading
    import time

    from fw_offboard.mavlink.adapter import MavCodec

    port = free_udp_port()
    rng = random.Random(7)
    other = MavCodec(42, 1)  # another system: its telemetry must not steer this flight
    frames = [
        other.encode(
            "ATTITUDE",
            time_boot_ms=1,
            roll=0.0,
            pitch=1.0,
            yaw=0.0,
            rollspeed=0.0,
            pitchspeed=2.0,
            yawspeed=0.0,
        ),
        other.encode(
            "HEARTBEAT",
            type=6,
            autopilot=8,
            base_mode=0,
            custom_mode=0,
            system_status=4,
            mavlink_version=3,
        ),
    ]
    stop, sent = threading.Event(), [0]

    def inject():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set():
                kind = rng.randrange(4)
                valid = rng.choice(frames)
                if kind == 0:
                    data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
                elif kind == 1:
                    data = valid[: rng.randrange(1, len(valid))]
                elif kind == 2:
                    b = bytearray(valid)
                    b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
                    data = bytes(b)
                else:
                    data = valid
                s.sendto(data, ("127.0.0.1", port))
                sent[0] += 1
                time.sleep(0.0005)

    cfg = _cfg("takeoff", "scenario.hold_time_s=3.0")
    t = threading.Thread(target=inject, daemon=True)
    opts = FakeOptions(speed=10, of_loss_t_s=LOSS_S, lockstep_s=LOCKSTEP_S)
    with FakeAutopilot(("127.0.0.1", port), opts) as fake:
        t.start()
        try:
            rc = run_fly(_args(port, tmp_path / "g"), cfg)
        finally:
            stop.set()
            t.join(timeout=5)
    assert sent[0] > 1000
    assert rc == EXIT_OK
    s = json.loads((tmp_path / "g" / "summary.json").read_text())
    assert s["completed"] and not s["tail_strike"]
    assert fake.rejected_setpoints == 0
