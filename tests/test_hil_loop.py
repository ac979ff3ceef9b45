"""Closed loop through the PX4 stand-in over real TCP sockets, and the fault cases."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from fw_offboard.config import Config
from fw_offboard.records import EventRecord
from hil.bridge import LockstepBridge, StepOutput
from hil.transport import SimulatorSession, TcpEndpoint, TcpServer
from tests.log_checks import check_tlog, check_ulog
from tests.ports import free_tcp_port as _free_port
from tests.px4_standin import Px4StandIn, StandInReport

ROOT = Path(__file__).resolve().parents[1]
TAIL_STRIKE_RAD = Config().airframe.tail_strike_pitch_rad


@dataclass
class Running:
    bridge: LockstepBridge
    session: SimulatorSession
    port: int
    events: list[EventRecord] = field(default_factory=list)
    steps: list[StepOutput] = field(default_factory=list)

    def texts(self) -> list[str]:
        return [e.text for e in self.events]


@contextmanager
def running_bridge(speed: float = 0.0, stall_timeout_s: float = 1.0) -> Iterator[Running]:
    """The real server and session in a thread, on a free port; always cleaned up."""
    bridge = LockstepBridge(Config())
    server = TcpServer(TcpEndpoint("127.0.0.1", 0))
    run = Running(bridge, None, server.port)  # type: ignore[arg-type]
    run.session = SimulatorSession(
        bridge,
        speed=speed,
        on_event=run.events.append,
        on_step=run.steps.append,
        stall_timeout_s=stall_timeout_s,
    )
    thread = threading.Thread(target=run.session.serve_tcp, args=(server,), daemon=True)
    thread.start()
    try:
        yield run
    finally:
        run.session.stop()
        thread.join(5.0)
        server.close()
        assert not thread.is_alive()


def _assert_clean(rep: StandInReport, step_us: int = 4000) -> None:
    assert rep.errors == []
    assert rep.bad_fields_updated == 0 and rep.nonmonotonic_time == 0
    assert rep.lockstep_violations == 0
    assert rep.step_us == {step_us}
    assert rep.acks == 1  # SET_MESSAGE_INTERVAL answered


def _max_ground_pitch(steps: list[StepOutput]) -> float:
    return max((s.truth.state.pitch_rad for s in steps if s.truth.state.on_ground), default=0.0)


def test_takeoff_and_climb_in_lockstep_unpaced():
    with running_bridge(speed=0.0) as run:
        standin = Px4StandIn("127.0.0.1", run.port, stop_sim_s=30.0, stop_alt_m=8.0)
        t0 = time.perf_counter()
        rep = standin.run()
        wall = time.perf_counter() - t0
        time.sleep(0.05)
    _assert_clean(rep)
    st = run.bridge.stats
    assert rep.liftoff_time_s is not None and rep.max_alt_m >= 8.0
    assert any(t.startswith("lift-off") for t in run.texts())
    assert _max_ground_pitch(run.steps) < TAIL_STRIKE_RAD
    # one physics step and one HIL_SENSOR per actuator message; answers to free-run sensors
    # that crossed the first answers (a busy machine) update the inputs and step nothing
    assert st.lockstep_steps + st.stale_actuators == rep.actuators_sent == st.actuator_messages
    assert rep.quiet_checks == 2 and rep.startup_extras <= 2
    assert st.stall_steps == 0 and st.rejected_actuators == 0
    sim_s = st.lockstep_steps * run.bridge.dt_us * 1e-6
    print(f"lockstep {st.lockstep_steps} steps, {sim_s:.2f} s sim in {wall:.2f} s wall")
    # at speed 0 nothing holds sim time back (SimulatorSession._pace returns at once); how
    # fast the loop then runs on a machine is a benchmark's figure, not a test's


def test_speed_factor_paces_sim_time():
    with running_bridge(speed=4.0) as run:
        t0 = time.perf_counter()
        rep = Px4StandIn("127.0.0.1", run.port, stop_sim_s=2.0).run()
        wall = time.perf_counter() - t0
    _assert_clean(rep)
    sim_s = run.bridge.stats.lockstep_steps * run.bridge.dt_us * 1e-6
    # Pacing holds sim time back to 4x the wall clock; a busy machine can only slow it
    # further, so only the upper bound is a property of the code.
    assert sim_s / wall <= 4.4


def test_px4_disconnects_and_reconnects_mid_climb():
    with running_bridge() as run:
        first = Px4StandIn("127.0.0.1", run.port, stop_sim_s=30.0, stop_alt_m=3.0).run()
        alt_at_drop = run.bridge.state.alt_m
        time.sleep(0.1)  # PX4 "restarting": the bridge free-runs, inputs held
        second = Px4StandIn("127.0.0.1", run.port, stop_sim_s=30.0, stop_alt_m=8.0).run()
        time.sleep(0.05)
    _assert_clean(first)
    _assert_clean(second)
    assert alt_at_drop >= 3.0 and second.max_alt_m >= 8.0
    st = run.bridge.stats
    assert st.connections == 2 and st.disconnects >= 1 and st.free_run_steps > 0
    texts = run.texts()
    assert any(t.startswith("PX4 disconnected") for t in texts)
    assert any("connection 2" in t for t in texts)
    assert not any(t.startswith("touchdown") for t in texts)  # it flew on
    times = [s.sensor.time_usec for s in run.steps]
    assert all(b - a == run.bridge.dt_us for a, b in zip(times, times[1:], strict=False))


def test_garbage_on_the_link_is_skipped_and_reported():
    """Garbage holding MAVLink magic bytes: pymavlink's parser consumes the length a fake
    header claims, so a few real actuator frames behind it are lost too; the stall
    watchdog steps once per lost frame and says so, and the flight goes on."""
    with running_bridge(stall_timeout_s=0.5) as run:
        rep = Px4StandIn(
            "127.0.0.1", run.port, stop_sim_s=30.0, stop_alt_m=5.0, garbage_at_step=100
        ).run()
        time.sleep(0.05)
    _assert_clean(rep)
    assert rep.max_alt_m >= 5.0
    assert run.session.codec.stats.bad_frames > 0
    assert any("malformed frame" in t for t in run.texts())
    stalls = run.bridge.stats.stall_steps
    assert stalls <= 8  # at most the frames the garbage swallowed
    assert (stalls == 0) or any(t.startswith("lockstep stalled") for t in run.texts())


def test_nan_actuator_message_holds_the_last_valid_input():
    with running_bridge() as run:
        standin = Px4StandIn(
            "127.0.0.1", run.port, stop_sim_s=30.0, stop_alt_m=5.0, nan_at_step=300
        )
        rep = standin.run()
        time.sleep(0.05)
    _assert_clean(rep)
    st = run.bridge.stats
    assert st.rejected_actuators == 1 and "non-finite" in st.last_reject_reason
    assert any("rejected" in t and "holding last valid input" in t for t in run.texts())
    by_time = {s.sensor.time_usec: s for s in run.steps}
    t_nan = standin.nan_sent_at_usec
    held = by_time[t_nan + run.bridge.dt_us].record.thrust_n
    assert held == by_time[t_nan].record.thrust_n > 0.0
    assert rep.max_alt_m >= 5.0  # and the flight went on


def test_fw_hil_subprocess_closed_loop_with_logs(tmp_path):
    pyulog = pytest.importorskip("pyulog")
    port = _free_port()
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "hil.cli", "--px4", f"tcpin:127.0.0.1:{port}", "--speed", "0"]
    cmd += ["--out", str(out), "--max-time", "120", "--hil-set", "home_alt_m=100"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
    try:
        rep = Px4StandIn("127.0.0.1", port, home_alt_m=100.0, stop_sim_s=30.0, stop_alt_m=8.0).run()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    assert proc.returncode == 0, err
    _assert_clean(rep)
    assert rep.max_alt_m >= 8.0
    assert "lockstep steps" in err and "serving the takeoff plant" in err
    log = pyulog.ULog(str(out / "flight.ulg"))
    plant = log.get_dataset("fw_plant_state").data
    assert plant["alt_m"].max() >= 8.0
    on_ground = plant["on_ground"] == 1
    assert plant["pitch_rad"][on_ground].max() < TAIL_STRIKE_RAD
    assert {d.name for d in log.data_list} >= {"fw_plant_state", "vehicle_local_position"}
    assert (out / "hil.tlog").stat().st_size > 1000
    assert (out / "summary.json").exists()
    check_ulog(out / "flight.ulg", tmp_path)
    assert check_tlog(out / "hil.tlog") > 100


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--px4", "udp:127.0.0.1:4560"], "expected tcpin:HOST:PORT"),
        (["--px4", "tcpin:127.0.0.1:notaport"], "is not a number"),
        (["--speed", "-1"], "--speed"),
        (["--set", "airframe.nope=1"], "airframe.nope: unknown key"),
        (["--hil-set", "nope=1"], "--hil-set nope: unknown key"),
        (["--hil-set", "elevator_sign=0.5"], "elevator_sign"),
        (["--dt", "0"], "--dt"),
    ],
)
def test_bad_input_is_a_one_line_error(args, needle, capsys):
    from hil.cli import main

    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fw-hil: error:") and needle in err and "\n" not in err


def test_port_in_use_is_a_one_line_error(capsys):
    from hil.cli import main

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        assert main(["--px4", f"tcpin:127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fw-hil: error: cannot listen") and "\n" not in err
