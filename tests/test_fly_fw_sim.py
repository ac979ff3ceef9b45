"""``fw-offboard fly`` (this link) against ``fw-sim`` (plant truth).

- the mission flown over MAVLink has the embedded mission's outcome within tolerances,
  judged from fw-sim's plant-side summary.json (in one process, on the harness's sim clock);
- two processes on loopback: killing fw-offboard mid-climb, fw-sim leaves OFFBOARD within
  COM_OF_LOSS_T + 0.2 s of the last setpoint and flies its failsafe (watched on fw-sim's
  GCS output).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fw_offboard.config import load_config
from fw_offboard.links import LinkLost
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.mavlink.adapter import MavCodec
from fw_offboard.runner import run
from sim_plant.server import ServerOptions
from tests.harness import LINK_ADDR, Harness
from tests.harness import fly as fly_on_harness
from tests.log_checks import check_csv, check_tlog, check_ulog
from tests.ports import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
# x10 works too, but a busy machine can stall the offboard process for 0.1 s of wall time,
# which at x10 is 1 s of flight without fresh setpoints
SPEED = 5
OFFBOARD = 6 << 16

pytest.importorskip("sim_plant.server")


def fw_sim(
    listen: int, target: int, out: Path, *extra: str, loss_timeout_s: float = 1.0
) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "sim_plant.cli",
        "--listen",
        f"127.0.0.1:{listen}",
        "--target",
        f"127.0.0.1:{target}",
        "--scenario",
        "takeoff",
        "--speed",
        str(SPEED),
        "--out",
        str(out),
        "--param",
        f"COM_OF_LOSS_T={loss_timeout_s}",
        *extra,
    ]
    return subprocess.Popen(
        cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def fly(scenario: str, port: int, out: Path, *extra: str) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "fw_offboard.cli",
        "fly",
        scenario,
        "--connect",
        f"udpin:127.0.0.1:{port}",
        "--out",
        str(out),
        *extra,
    ]
    return subprocess.Popen(
        cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _reap(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.communicate(timeout=10)


def test_mission_over_fw_sim_matches_embedded(tmp_path):
    """``fw-offboard fly mission`` (run_fly, logs and all) against fw-sim's server, both on
    the harness's one sim clock: exact, and no wall-clock window to miss."""
    d1, d2 = tmp_path / "D1", tmp_path / "D2"
    opts = ServerOptions(
        target=LINK_ADDR, out_dir=d1, exit_after_stop=True, params={"COM_OF_LOSS_T": 1.0}
    )
    h = Harness(load_config(), opts)
    args = argparse.Namespace(
        connect="udpin:127.0.0.1:14540", setpoint=None, rate=None, heartbeat_timeout=10.0,
        signing_key=None, out=d2,
    )  # fmt: skip
    assert fly_on_harness(args, load_config(sets=["scenario.name=mission"]), h) == 0
    h.server.close(0.0)
    truth = json.loads((d1 / "summary.json").read_text())
    mine = json.loads((d2 / "summary.json").read_text())
    # what must hold, from the plant's truth
    assert truth["touchdown_sink_mps"] <= 0.25
    assert 0.0 <= truth["touchdown_pitch_rad"] <= 0.2
    assert truth["stopped"] and truth["final_speed_mps"] <= 0.05
    assert truth["final_x_m"] <= mine["runway_end_x_m"]
    assert truth["offboard_losses"] == 0 and truth["setpoints_rejected"] == 0
    assert not truth["tail_strike"] and not truth["stall"]
    assert mine["completed"] and mine["clean_end"].startswith("disarmed on the runway")
    assert mine["setpoint_rate_measured_hz"] >= 49.0
    for name in ("flight.ulg", "flight.csv", "flight.tlog"):
        assert (d2 / name).stat().st_size > 10_000
    for side in (d1, d2):  # plant side (fw-sim) and offboard side: the real tools read them
        check_ulog(side / "flight.ulg", tmp_path)
        assert check_tlog(side / "flight.tlog") > 1000
        assert check_csv(side / "flight.csv") > 1000
    # the same outcome as the embedded mission (same config), within stated tolerances
    cfg = load_config(sets=["scenario.name=mission"])
    emb = run(cfg, EmbeddedLink(cfg)).summary.as_dict()
    tol = {
        "touchdown_sink_mps": 0.05,
        "touchdown_pitch_rad": 0.03,
        "touchdown_x_m": 10.0,
        "liftoff_distance_m": 5.0,
        "final_x_m": 10.0,
    }
    for key, t in tol.items():
        assert abs(truth[key] - emb[key]) <= t, (key, truth[key], emb[key])


def test_kill_offboard_mid_climb_failsafe_within_loss_time(tmp_path):
    """A relay between the two processes stamps each setpoint with the sim time of the
    telemetry it last forwarded; the failsafe STATUSTEXT is stamped the same way."""
    listen, port = free_udp_port(), free_udp_port()
    relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay.bind(("127.0.0.1", 0))
    relay.settimeout(0.05)
    sim_addr, fly_addr = ("127.0.0.1", listen), ("127.0.0.1", port)
    from_sim, from_fly = MavCodec(250, 190), MavCodec(250, 191)
    sim = fw_sim(listen, relay.getsockname()[1], tmp_path / "D1")
    off = fly("takeoff", port, tmp_path / "D2", "--set", "scenario.hold_time_s=60")
    t_ms = 0  # latest sim time forwarded (ATTITUDE / LOCAL_POSITION_NED)
    alt, mode = 0.0, 0
    t_sp_ms = t_kill_ms = t_fs_ms = None
    after: list[tuple[int, float, int]] = []
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline:
            try:
                data, addr = relay.recvfrom(65535)
            except TimeoutError:
                continue
            if addr[1] == port:
                relay.sendto(data, sim_addr)
                if any(m.name == "SET_ATTITUDE_TARGET" for m in from_fly.decode(data)):
                    t_sp_ms = t_ms
                continue
            relay.sendto(data, fly_addr)
            for m in from_sim.decode(data):
                if m.name in ("ATTITUDE", "LOCAL_POSITION_NED"):
                    t_ms = max(t_ms, m["time_boot_ms"])
                if m.name == "LOCAL_POSITION_NED":
                    alt = -m["z"]
                    if t_fs_ms is not None:
                        after.append((t_ms, alt, mode))
                elif m.name == "HEARTBEAT" and m.src_system == 1:
                    mode = m["custom_mode"]
                elif m.name == "STATUSTEXT" and "Failsafe" in m["text"] and t_kill_ms:
                    t_fs_ms = t_fs_ms or t_ms
                if t_kill_ms is None and mode == OFFBOARD and alt > 5.0:
                    assert off.poll() is None, off.communicate()[1]
                    off.send_signal(signal.SIGKILL)
                    t_kill_ms = t_ms
            if after and after[-1][0] - t_fs_ms > 5000:
                break
    finally:
        relay.close()
        sim.send_signal(signal.SIGINT)
        try:
            sim.communicate(timeout=15)
        finally:
            _reap(off, sim)
    assert t_kill_ms is not None, "never climbed past 5 m in OFFBOARD"
    assert t_fs_ms is not None and t_sp_ms is not None, "no failsafe STATUSTEXT"
    delay_s = (t_fs_ms - t_sp_ms) * 1e-3
    print(
        f"last setpoint -> failsafe: {delay_s:.3f} s (sim), kill -> failsafe "
        f"{(t_fs_ms - t_kill_ms) * 1e-3:.3f} s"
    )
    # COM_OF_LOSS_T = 1 s; stamps are at most one telemetry period (20 ms) early
    assert 1.0 - 0.03 <= delay_s <= 1.0 + 0.2, delay_s
    # flies the failsafe: out of OFFBOARD, still flying 5 s of sim time later
    later = [(a, md) for t, a, md in after if t - t_fs_ms > 1500]
    assert later and min(a for a, _ in later) > 3.0
    assert all(md != OFFBOARD for _, md in later)
    truth = json.loads((tmp_path / "D1" / "summary.json").read_text())
    assert truth["offboard_losses"] == 1


class _KillWhenClimbing:
    """The runner's link until the first state above 5 m in OFFBOARD: then it "dies"."""

    def __init__(self, link) -> None:
        self.link = link

    def __getattr__(self, name):
        return getattr(self.link, name)

    def receive(self):
        st = self.link.receive()
        if st.offboard and st.alt_m > 5.0:
            raise LinkLost("killed mid-climb")
        return st


def test_kill_offboard_mid_climb_failsafe_exact_on_the_harness():
    """The kill test in one process on one sim clock: PX4's COM_OF_LOSS_T to the step."""
    cfg = load_config(sets=["scenario.name=takeoff", "scenario.hold_time_s=60"])
    h = Harness(cfg, ServerOptions(target=LINK_ADDR, params={"COM_OF_LOSS_T": 1.0}))
    h.link.connect()
    h.link.start()
    run(cfg, _KillWhenClimbing(h.link))
    t_sp_s = h.link.stats.last_setpoint_wall_s  # the link's clock is the sim clock
    h.kill_link()
    shell = h.server.shell
    assert shell.offboard and shell.failsafe is None
    assert h.run_until(lambda: shell.failsafe is not None, 5.0), "no failsafe"
    dt = cfg.sim.physics_dt_s
    # the shell decides at the start of a step (the clock reads its end): COM_OF_LOSS_T = 1 s
    # is exceeded at the first step that starts more than 1 s after the last setpoint
    delay_s = h.clock.t_s - dt - t_sp_s
    assert 1.0 < delay_s <= 1.0 + dt + 1e-9, delay_s
    assert 1.0 - 0.03 <= delay_s <= 1.0 + 0.2  # the two-process test's bound
    t_fs = h.clock.t_s
    alts = []
    while h.clock.t_s - t_fs < 5.0:
        h.run_sim(0.1)
        if h.clock.t_s - t_fs > 1.5:
            alts.append(h.server.state.alt_m)
            assert not shell.offboard
    assert min(alts) > 3.0
    assert shell.counters.offboard_losses == 1
