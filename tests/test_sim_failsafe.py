"""Offboard loss: fw-sim leaves OFFBOARD within COM_OF_LOSS_T + 0.2 s and flies the failsafe."""

from __future__ import annotations

import json
import signal
import time

from test_sim_support import (
    LOITER_MODE,
    OFFBOARD_MODE,
    InProcessSim,
    UdpClient,
    fw_sim_process,
)

from sim_plant.server import ServerOptions

LAND_MODE = (4 << 16) | (6 << 24)


def _climb_then_lose(sim: InProcessSim, climb_to_m: float = 5.0) -> int:
    """Take off in OFFBOARD, climb to ``climb_to_m``, then stop the setpoints.

    Returns the sim time (us) at which the last setpoint arrived.
    """
    c = sim.client
    sp = c.attitude_target(pitch_rad=0.0, throttle=1.0)
    sim.push(sp)
    sim.push(c.arm())
    sim.push(c.set_mode(6))
    assert sim.shell.offboard
    climb = c.attitude_target(pitch_rad=0.12, throttle=0.8)
    t_end = sim.server.time_us + 60_000_000
    while sim.server.time_us < t_end:
        frame = climb if sim.server.state.x_m > 15.0 else sp
        sim.run(0.02, frame)
        if sim.server.state.alt_m >= climb_to_m:
            break
    assert sim.server.state.alt_m >= climb_to_m
    sim.push(climb)
    return sim.shell.last_setpoint_us


def test_offboard_loss_hold_in_process() -> None:
    sim = InProcessSim()
    t_last = _climb_then_lose(sim)
    sh = sim.shell
    while sh.offboard:
        sim.server.step()
    latency_s = (sim.server.time_us - t_last) * 1e-6
    loss_t = sh.params["COM_OF_LOSS_T"]
    print(f"in-process failsafe latency {latency_s:.3f} s (COM_OF_LOSS_T {loss_t})")
    assert loss_t < latency_s <= loss_t + 0.2
    assert sh.custom_mode == LOITER_MODE
    assert sh.failsafe and sh.system_status == 5  # CRITICAL while armed in failsafe
    alt0 = sh.hold_alt_m
    alts = []
    for _ in range(60):
        sim.run(1.0)
        alts.append(sim.server.state.alt_m)
        assert not sim.server.state.on_ground
    assert max(abs(a - alt0) for a in alts[20:]) < 1.0  # altitude held
    assert sim.server.forces.airspeed_mps > 1.2 * sh.v_stall_mps
    assert sh.armed and sh.counters.offboard_losses == 1
    # Back to OFFBOARD needs a fresh stream and an explicit request; it clears the failsafe.
    sp = sim.client.attitude_target(pitch_rad=0.05, throttle=0.5)
    sim.push(sp)
    sim.push(sim.client.set_mode(6))
    assert sh.offboard and sh.failsafe is None and sh.system_status == 4


def test_offboard_loss_land_action_lands_and_disarms() -> None:
    sim = InProcessSim(options=ServerOptions(params={"COM_OBL_RC_ACT": 4}))
    _climb_then_lose(sim, climb_to_m=4.0)
    sim.run(1.3)
    assert sim.shell.custom_mode == LAND_MODE
    for _ in range(200):
        sim.run(1.0)
        if not sim.shell.armed:
            break
    assert not sim.shell.armed
    assert sim.server.touched_down and sim.server.state.on_ground
    td = [e for e in sim.server.summary.contacts if e.kind == "touchdown"][0]
    assert td.sink_mps < 0.5


def test_offboard_loss_disarm_action() -> None:
    sim = InProcessSim(options=ServerOptions(params={"COM_OBL_RC_ACT": 7}))
    _climb_then_lose(sim, climb_to_m=2.0)
    sim.run(1.3)
    assert not sim.shell.armed and sim.shell.control.throttle == 0.0


def test_offboard_loss_on_the_runway_stops() -> None:
    sim = InProcessSim()
    c = sim.client
    sp = c.attitude_target(pitch_rad=0.0, throttle=1.0)
    sim.push(sp)
    sim.push(c.arm())
    sim.push(c.set_mode(6))
    sim.run(1.5, sp)
    assert sim.server.forces.ground_speed_mps > 1.0
    sim.run(1.3)
    assert sim.shell.custom_mode == LOITER_MODE
    sim.run(30.0)
    assert sim.server.state.on_ground and sim.server.forces.ground_speed_mps < 1e-3


def test_landing_scenario_held_until_offboard() -> None:
    sim = InProcessSim(options=ServerOptions(scenario="landing"))
    sim.server.run_sim(5.0)
    st = sim.server.state
    assert (st.alt_m, st.u_mps, st.x_m) == (50.0, 5.16, 0.0)  # frozen at Table IV
    assert sim.shell.armed and sim.shell.frozen
    sp = sim.client.attitude_target(pitch_rad=0.0, throttle=0.3)
    sim.push(sp)
    sim.push(sim.client.set_mode(6))
    sim.run(1.0, sp)
    assert sim.server.state.x_m > 4.0


def test_offboard_loss_real_process(tmp_path) -> None:
    """Two processes: the client stops mid-climb; HEARTBEAT (at 50 Hz) shows the switch."""
    out = tmp_path / "sim"
    with fw_sim_process("--out", str(out), speed=10.0) as (proc, sim_port, client_port):
        c = UdpClient(sim_port, client_port)
        try:
            assert c.wait_for(lambda m: m.name == "HEARTBEAT", 10.0), "no heartbeat"
            c.send(c.mav.command(511, 0.0, 20000.0))  # HEARTBEAT at 50 Hz (sim time)
            sp = c.mav.attitude_target(pitch_rad=0.0, throttle=1.0)
            climb = c.mav.attitude_target(pitch_rad=0.12, throttle=0.8)
            c.send(sp)
            c.send(c.mav.arm())
            c.send(sp)
            c.send(c.mav.set_mode(6))
            sim_t_ms, alt, x, offboard = 0, 0.0, 0.0, False
            deadline = time.monotonic() + 30.0
            while alt < 4.0 and time.monotonic() < deadline:
                c.send(climb if x > 15.0 else sp)
                for m in c.recv_all(0.004):  # ~ 25 Hz sim at x10 or faster
                    if m.name == "LOCAL_POSITION_NED":
                        sim_t_ms, x, alt = m["time_boot_ms"], m["x"], -m["z"]
                    if m.name == "HEARTBEAT":
                        offboard = offboard or m["custom_mode"] == OFFBOARD_MODE
                if not offboard and x == 0.0:
                    c.send(c.mav.set_mode(6))
            assert offboard and alt >= 4.0, f"did not climb (alt {alt:.2f} m)"
            c.send(climb)
            t_last_ms = sim_t_ms  # the last setpoint left after this telemetry sample
            hb = c.wait_for(
                lambda m: m.name == "HEARTBEAT" and m["custom_mode"] != OFFBOARD_MODE, 5.0
            )
            assert hb is not None, "never left OFFBOARD"
            assert hb["custom_mode"] == LOITER_MODE and hb["system_status"] == 5
            # Sim time of the switch: the latest telemetry stamp before this heartbeat.
            msgs = c.recv_all(0.05)
            switch_ms = min(
                (m["time_boot_ms"] for m in msgs if m.name == "LOCAL_POSITION_NED"),
                default=None,
            )
            assert switch_ms is not None
            latency_s = (switch_ms - t_last_ms) * 1e-3
            print(f"real-process failsafe latency {latency_s:.3f} s (sim time)")
            assert latency_s <= 1.0 + 0.2 + 0.05, latency_s  # + one telemetry period
            # The failsafe flies: over the next 10 s of sim time the altitude is held (on sim
            # time, with a generous wall limit: a busy machine only slows the sim down).
            alt_fs = next(  # where the failsafe took over: it holds that altitude
                -m["z"]
                for m in msgs
                if m.name == "LOCAL_POSITION_NED" and m["time_boot_ms"] == switch_ms
            )
            alts, t_ms = [], switch_ms
            deadline = time.monotonic() + 60.0
            while t_ms < switch_ms + 10_000 and time.monotonic() < deadline:
                for m in c.recv_all(0.05):
                    if m.name == "LOCAL_POSITION_NED":
                        t_ms = max(t_ms, m["time_boot_ms"])
                        alts.append(-m["z"])
            assert t_ms >= switch_ms + 10_000, "the sim did not run 10 s after the failsafe"
            assert alts and all(abs(a - alt_fs) < 2.0 and a > 1.0 for a in alts)
        finally:
            c.close()
        proc.send_signal(signal.SIGTERM)
        stdout, _stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stdout
    assert "offboard losses" in stdout and "logs in" in stdout
    for name in ("flight.ulg", "flight.csv", "summary.json", "flight.tlog"):
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["offboard_losses"] == 1 and summary["side"] == "plant"
    assert summary["liftoff_time_s"] is not None
    # the plant-side ULog shows the failsafe as PX4's would: OFFBOARD (14), then AUTO_LOITER
    # (4) with vehicle_status.failsafe set
    from pyulog import ULog

    status = ULog(str(out / "flight.ulg")).get_dataset("vehicle_status").data
    navs = [int(n) for n in status["nav_state"]]
    assert 14 in navs and navs[-1] == 4
    assert bool(status["failsafe"][-1]) and not status["failsafe"][navs.index(14)]
