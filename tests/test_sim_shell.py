"""The PX4-like shell of fw-sim, in-process: modes, ACKs, params, setpoints, failsafe."""

from __future__ import annotations

import math
import struct

import pytest
from test_sim_support import LOITER_MODE, OFFBOARD_MODE, Client, InProcessSim, acks

from fw_offboard.px4 import (
    custom_mode,
    pitch_from_quaternion,
    quaternion_from_pitch,
    unpack_custom_mode,
)
from sim_plant.attitude_loop import (
    AttitudeLoopGains,
    pitch_accel_from_attitude,
    pitch_accel_from_rate,
)
from sim_plant.server import ServerOptions
from sim_plant.telemetry import LandDetector, LandDetectorParams, StreamRates

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4


@pytest.fixture
def sim() -> InProcessSim:
    s = InProcessSim()
    s.server.step()
    return s


def test_custom_mode_packing_matches_px4() -> None:
    assert custom_mode(6) == 393216
    assert custom_mode(4, 6) == 100925440
    assert custom_mode(4, 2) == 33816576
    assert unpack_custom_mode(0x03040000) == (4, 3)


def test_attitude_loop_time_constants_match_offboard_mapping() -> None:
    from fw_offboard.config import Setpoint

    g = AttitudeLoopGains()
    sp = Setpoint()
    assert g.rate_time_constant_s == sp.rate_time_constant_s
    assert g.attitude_time_constant_s == sp.attitude_time_constant_s
    # The offboard side sends q_sp = q + 0.1 tau: the rate loop returns exactly tau.
    q, tau = 0.3, 1.7
    assert pitch_accel_from_rate(q + 0.1 * tau, q, g) == pytest.approx(tau)
    assert pitch_accel_from_attitude(0.1, 0.0, 0.0, g) == pytest.approx(0.25 / 0.1)
    assert pitch_accel_from_rate(100.0, 0.0, g) == g.tau_max_radps2
    assert pitch_from_quaternion(*quaternion_from_pitch(0.12)) == pytest.approx(0.12)


def test_heartbeat_is_px4_fixed_wing(sim: InProcessSim) -> None:
    sim.push(sim.client.heartbeat())  # the sim answers whoever sent to it
    sim.server.run_sim(1.0)
    hb = [m for m in sim.drain() if m.name == "HEARTBEAT"]
    assert hb, "no heartbeat in a second"
    f = hb[0].fields
    assert (f["type"], f["autopilot"], f["custom_mode"]) == (1, 12, LOITER_MODE)
    assert f["base_mode"] & 1 and not f["base_mode"] & 128
    assert f["system_status"] == 3


def test_offboard_refused_without_setpoints_accepted_with(sim: InProcessSim) -> None:
    c = sim.client
    out = sim.push(c.set_mode(6))
    assert acks(out, 176) == [TEMP_REJECTED]
    assert any(m.name == "STATUSTEXT" for m in out)
    assert sim.shell.custom_mode == LOITER_MODE
    sim.push(c.attitude_target(pitch_rad=0.0, throttle=0.0))
    assert acks(sim.push(c.set_mode(6)), 176) == [ACCEPTED]
    assert sim.shell.custom_mode == OFFBOARD_MODE
    # SET_MODE (msg 11) works the same way and is acked as DO_SET_MODE.
    frame = c.frame("SET_MODE", target_system=1, base_mode=1, custom_mode=LOITER_MODE)
    assert acks(sim.push(frame), 176) == [ACCEPTED]
    assert sim.shell.custom_mode == LOITER_MODE


def test_mode_switch_needs_custom_mode_flag_and_known_mode(sim: InProcessSim) -> None:
    c = sim.client
    sim.push(c.attitude_target(pitch_rad=0.0))
    assert acks(sim.push(c.command(176, 0.0, 6.0, 0.0)), 176) == [TEMP_REJECTED]
    assert acks(sim.push(c.set_mode(2)), 176) == [TEMP_REJECTED]  # ALTCTL needs RC
    assert acks(sim.push(c.set_mode(4, 4)), 176) == [TEMP_REJECTED]  # no mission
    # The packed word in param2 truncates and matches no mode (px4-facts section 1).
    assert acks(sim.push(c.command(176, 1.0, 393216.0, 0.0)), 176) == [TEMP_REJECTED]


def test_wrong_target_failed_unknown_command_unsupported(sim: InProcessSim) -> None:
    c = sim.client
    assert acks(sim.push(c.command(400, 1.0, target=7)), 400) == [FAILED]
    assert acks(sim.push(c.command(400, 1.0, comp=50)), 400) == [FAILED]
    assert not sim.shell.armed
    assert acks(sim.push(c.command(31000, 1.0)), 31000) == [UNSUPPORTED]
    assert acks(sim.push(c.command(246, 1.0)), 246) == [UNSUPPORTED]
    # COMMAND_INT takes the same path.
    frame = c.frame(
        "COMMAND_INT",
        target_system=1,
        target_component=1,
        frame=0,
        command=400,
        current=0,
        autocontinue=0,
        param1=1.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=0,
        y=0,
        z=0.0,
    )
    assert acks(sim.push(frame), 400) == [ACCEPTED]
    assert sim.shell.armed


def test_arm_disarm_and_preflight_checks() -> None:
    sim = InProcessSim(options=ServerOptions(scenario="landing"))
    sim.server.step()
    c = sim.client
    assert sim.shell.armed  # airborne start
    # Disarming in the air needs the force code.
    assert acks(sim.push(c.arm(False)), 400) == [TEMP_REJECTED]
    assert acks(sim.push(c.arm(True)), 400) == [ACCEPTED]  # already armed
    assert acks(sim.push(c.arm(False, force=True)), 400) == [ACCEPTED]
    assert not sim.shell.armed
    # On the ground at rest: arming works; garbage param1 is refused.
    ground = InProcessSim()
    ground.server.step()
    assert acks(ground.push(c.command(400, 3.0)), 400) == [TEMP_REJECTED]
    assert acks(ground.push(c.command(400, math.nan)), 400) == [TEMP_REJECTED]
    assert acks(ground.push(c.arm(True)), 400) == [ACCEPTED]
    assert acks(ground.push(c.arm(False)), 400) == [ACCEPTED]


def test_arm_refused_while_rolling() -> None:
    sim = InProcessSim()
    c = sim.client
    sp = c.attitude_target(pitch_rad=0.0, throttle=1.0)
    sim.push(sp)
    sim.push(c.arm())
    sim.push(c.set_mode(6))
    sim.run(6.0, sp)
    assert not sim.shell.landed
    sim.push(c.arm(False, force=True))
    sim.server.run_sim(0.1)  # disarmed: PX4's land detector says landed, yet it still rolls
    assert sim.shell.landed and sim.server.forces.ground_speed_mps > 1.0
    out = sim.push(c.arm(True))
    assert acks(out, 400) == [TEMP_REJECTED]


def test_param_list_read_set(sim: InProcessSim) -> None:
    c = sim.client
    out = sim.push(c.frame("PARAM_REQUEST_LIST", target_system=1, target_component=1))
    values = {m["param_id"]: m for m in out if m.name == "PARAM_VALUE"}
    for name in ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MAV_TYPE", "MAV_SYS_ID", "MAV_FWDEXTSP"):
        assert name in values
    assert values["COM_OF_LOSS_T"]["param_value"] == pytest.approx(1.0)
    assert values["COM_OF_LOSS_T"]["param_type"] == 9
    mav_type = values["MAV_TYPE"]
    assert mav_type["param_type"] == 6
    assert struct.unpack("<i", struct.pack("<f", mav_type["param_value"]))[0] == 1  # bytewise
    count = mav_type["param_count"]
    assert len(values) == count
    assert sorted(m["param_index"] for m in values.values()) == list(range(count))

    read = c.frame(
        "PARAM_REQUEST_READ",
        target_system=1,
        target_component=1,
        param_id=b"COM_OBL_RC_ACT",
        param_index=-1,
    )
    (pv,) = [m for m in sim.push(read) if m.name == "PARAM_VALUE"]
    assert pv["param_id"] == "COM_OBL_RC_ACT"

    def set_param(name: str, value: float, ptype: int = 9):
        wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if ptype == 6 else value
        f = c.frame(
            "PARAM_SET",
            target_system=1,
            target_component=1,
            param_id=name.encode(),
            param_value=wire,
            param_type=ptype,
        )
        return [m for m in sim.push(f) if m.name == "PARAM_VALUE"]

    (pv,) = set_param("COM_OF_LOSS_T", 2.5)
    assert pv["param_value"] == pytest.approx(2.5)
    assert sim.shell.params["COM_OF_LOSS_T"] == pytest.approx(2.5)
    (pv,) = set_param("COM_OBL_RC_ACT", 4, 6)
    assert sim.shell.params["COM_OBL_RC_ACT"] == 4
    (pv,) = set_param("COM_OF_LOSS_T", math.nan)  # refused: the unchanged value comes back
    assert pv["param_value"] == pytest.approx(2.5)
    set_param("SIM_MASS", 10.0)  # read-only
    assert sim.shell.params["SIM_MASS"] == pytest.approx(3.0)
    assert set_param("NO_SUCH_PARAM", 1.0) == []
    # The loop gains are parameters: FW_P_TC changes the attitude loop.
    set_param("FW_P_TC", 0.5)
    assert sim.shell.gains.attitude_time_constant_s == pytest.approx(0.5)


def test_type_mask_semantics(sim: InProcessSim) -> None:
    c = sim.client
    sim.push(c.attitude_target(pitch_rad=0.0, throttle=0.3))
    sim.push(c.arm())
    sim.push(c.set_mode(6))
    sh = sim.shell
    # Attitude only (rates ignored 1|2|4).
    sim.push(c.attitude_target(pitch_rad=0.1, throttle=0.4, type_mask=7))
    assert sh.setpoint.use_attitude and not sh.setpoint.use_rates
    assert sh.setpoint.pitch_sp_rad == pytest.approx(0.1)
    # Body rates: attitude ignored; roll and pitch rates not ignored.
    sim.push(c.attitude_target(pitch_rate_radps=0.2, throttle=0.5, type_mask=128 | 4))
    assert sh.setpoint.use_rates and not sh.setpoint.use_attitude
    assert sh.setpoint.body_rates_radps[1] == pytest.approx(0.2)
    assert math.isnan(sh.setpoint.body_rates_radps[2])
    # Ignoring the roll rate alone disables the rates (PX4: !(mask&1) && !(mask&2)).
    before = sh.setpoint
    sim.push(c.attitude_target(pitch_rate_radps=0.3, type_mask=128 | 1))
    assert sh.setpoint is before
    # Attitude + rates: attitude wins.
    sim.push(c.attitude_target(pitch_rad=0.05, pitch_rate_radps=0.9, type_mask=0))
    assert sh.setpoint.use_attitude and sh.setpoint.use_rates
    sim.server.step()
    assert sh.control.pitch_sp_rad == pytest.approx(0.05)
    # Throttle ignored: the last throttle stays, and it is not proof of life.
    t_before = sh.last_setpoint_us
    sim.server.run_sim(0.1)
    sim.push(c.attitude_target(pitch_rad=0.0, throttle=0.9, type_mask=7 | 64))
    assert sh.setpoint.throttle == pytest.approx(0.5)
    assert sh.last_setpoint_us == t_before
    sim.server.step()
    assert sh.control.throttle == pytest.approx(0.5)
    assert sh.control.thrust_n == pytest.approx(0.5 * sim.cfg.airframe.thrust_max_n)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"q": [math.nan, 0.0, 0.0, 0.0]},
        {"q": [math.inf, 0.0, 0.0, 0.0]},
        {"q": [0.5, 0.0, 0.0, 0.0]},
        {"q": [1.0, 0.0, 0.06, 0.0]},
        {"throttle": 1.5},
        {"throttle": -0.1},
        {"throttle": math.nan},
    ],
)
def test_bad_setpoints_rejected_vehicle_untouched(sim: InProcessSim, kwargs) -> None:
    c = sim.client
    sim.push(c.attitude_target(pitch_rad=0.0, throttle=0.2))
    sim.push(c.set_mode(6))
    sh = sim.shell
    before, t_before = sh.setpoint, sh.last_setpoint_us
    sim.server.run_sim(0.05)
    sim.push(c.attitude_target(pitch_rad=0.1, **{"throttle": 0.5, **kwargs}, type_mask=7))
    assert sh.setpoint is before
    assert sh.last_setpoint_us == t_before
    assert sh.counters.setpoints_rejected == 1


def test_nan_quaternion_ignored_when_mask_says_attitude_unused(sim: InProcessSim) -> None:
    c = sim.client
    sim.push(c.attitude_target(pitch_rate_radps=0.1, q=[math.nan] * 4, type_mask=128))
    assert sim.shell.counters.setpoints_rejected == 0
    assert sim.shell.setpoint is not None and sim.shell.setpoint.use_rates


def test_setpoint_for_other_system_ignored(sim: InProcessSim) -> None:
    c = sim.client
    sim.push(c.attitude_target(pitch_rad=0.0, target=42))
    assert sim.shell.setpoint is None and sim.shell.last_setpoint_us is None
    assert sim.shell.counters.setpoints_other_target == 1
    assert acks(sim.push(c.set_mode(6)), 176) == [TEMP_REJECTED]
    sim.push(c.attitude_target(pitch_rad=0.0, target=0))  # broadcast is ours
    assert sim.shell.setpoint is not None


def test_setpoints_flown_only_in_offboard(sim: InProcessSim) -> None:
    c = sim.client
    sp = c.attitude_target(pitch_rad=0.0, throttle=1.0)
    sim.push(sp)
    sim.push(c.arm())
    sim.run(2.0, sp)  # armed in Hold: the stream keeps proof of life but is not flown
    assert sim.shell.offboard_signal_ok(sim.server.time_us)
    assert sim.shell.control.throttle == 0.0
    assert sim.server.state.x_m == pytest.approx(0.0)
    sim.push(c.set_mode(6))
    sim.run(2.0, sp)
    assert sim.shell.control.throttle == 1.0
    assert sim.server.state.x_m > 1.0


def test_message_interval_and_request_message(sim: InProcessSim) -> None:
    c = sim.client
    assert acks(sim.push(c.command(511, 30.0, 100000.0)), 511) == [ACCEPTED]  # ATTITUDE 10 Hz
    assert sim.shell.rates.interval_us("ATTITUDE") == 100000
    assert acks(sim.push(c.command(511, 30.0, -1.0)), 511) == [ACCEPTED]
    assert sim.shell.rates.interval_us("ATTITUDE") == -1
    assert acks(sim.push(c.command(511, 30.0, 0.0)), 511) == [ACCEPTED]
    assert sim.shell.rates.interval_us("ATTITUDE") == 10000  # default 100 Hz
    assert acks(sim.push(c.command(511, 9999.0, 1000.0)), 511) == [FAILED]
    out = sim.push(c.command(512, 148.0))
    assert acks(out, 512) == [ACCEPTED]
    (av,) = [m for m in out if m.name == "AUTOPILOT_VERSION"]
    caps = av["capabilities"]
    for bit in (8192, 64, 2, 8, 4):  # MAVLINK2, SET_ATTITUDE_TARGET, PARAM_FLOAT, CMD_INT, M_INT
        assert caps & bit
    assert not caps & 128  # no SET_POSITION_TARGET_LOCAL_NED: the shell takes none
    out = sim.push(c.command(520, 1.0, target=0))  # legacy request, broadcast allowed
    assert acks(out, 520) == [ACCEPTED]
    assert any(m.name == "AUTOPILOT_VERSION" for m in out)
    out = sim.push(c.command(512, 242.0))
    assert acks(out, 512) == [ACCEPTED] and any(m.name == "HOME_POSITION" for m in out)
    assert acks(sim.push(c.command(512, 395.0)), 512) == [DENIED]


def test_timesync_answered_in_sim_time(sim: InProcessSim) -> None:
    sim.server.run_sim(1.0)
    out = sim.push(sim.client.frame("TIMESYNC", tc1=0, ts1=123456789))
    (ts,) = [m for m in out if m.name == "TIMESYNC"]
    assert ts["ts1"] == 123456789
    assert ts["tc1"] == sim.server.time_us * 1000
    assert sim.push(sim.client.frame("TIMESYNC", tc1=5, ts1=1)) == []


def test_stream_rates_scheduler() -> None:
    r = StreamRates()
    counts: dict[str, int] = {}
    for t in range(0, 1_000_000, 5000):
        for n in r.due(t):
            counts[n] = counts.get(n, 0) + 1
    assert counts["HEARTBEAT"] == 1
    assert counts["ATTITUDE"] == 100
    assert counts["LOCAL_POSITION_NED"] in (30, 31)
    assert counts["HOME_POSITION"] == 1


def test_land_detector_px4_timing() -> None:
    ld = LandDetector(landed=True)
    p = LandDetectorParams()
    t = 0
    for _ in range(50):  # fast: in the air at once
        ld.update(t, 10.0, 10.0, 0.0, True, p, alt_m=0.0)
        t += 20_000
    assert not ld.landed
    landed_at = None
    for _ in range(500):
        ld.update(t, 0.0, 0.0, 0.0, True, p, alt_m=0.0)
        if ld.landed and landed_at is None:
            landed_at = t
        t += 20_000
    assert landed_at is not None
    assert ld.update(t, 20.0, 20.0, 5.0, False, p) is True  # disarmed: always landed


def test_extended_sys_state_and_highres_imu_at_rest(sim: InProcessSim) -> None:
    c = sim.client
    out = sim.push(c.command(512, 245.0))
    (es,) = [m for m in out if m.name == "EXTENDED_SYS_STATE"]
    assert es["landed_state"] == 1
    out = sim.push(c.command(512, 105.0))
    (imu,) = [m for m in out if m.name == "HIGHRES_IMU"]
    assert (imu["xacc"], imu["zacc"]) == (pytest.approx(0.0, abs=1e-6), pytest.approx(-9.81))


def test_other_client_ids_and_own_echo_ignored(sim: InProcessSim) -> None:
    own = Client(system=1, component=1)
    assert sim.push(own.arm()) == []
    assert not sim.shell.armed


def test_the_shell_and_the_link_use_one_acceptance_rule() -> None:
    import fw_offboard.links.setpoint as link_setpoint
    import fw_offboard.px4_setpoint as rule
    import sim_plant.px4_shell.setpoint_filter as shell_filter

    assert shell_filter.decide_attitude_target is rule.decide_attitude_target
    assert link_setpoint.decide_attitude_target is rule.decide_attitude_target


def test_a_setpoint_without_thrust_changes_nothing(sim: InProcessSim) -> None:
    c = sim.client
    sim.push(c.attitude_target(pitch_rad=0.1, throttle=0.4, type_mask=7))
    sh = sim.shell
    before, t_before = sh.setpoint, sh.last_setpoint_us
    sim.push(c.attitude_target(pitch_rad=0.3, throttle=0.9, type_mask=7 | 64))
    assert sh.setpoint is before and sh.last_setpoint_us == t_before
    assert sh.counters.setpoints_no_thrust == 1


def test_observe_plant_is_what_telemetry_sees(sim: InProcessSim) -> None:
    from sim_plant.dynamics import PlantState

    sh = sim.shell
    state = PlantState(x_m=12.0, alt_m=3.0, u_mps=6.0, on_ground=False)
    sh.observe_plant(state, sim.server.forces)
    assert sh._plant is state and sh._forces is sim.server.forces


def test_shell_events_are_event_records(sim: InProcessSim) -> None:
    from fw_offboard.records import EventRecord

    sim.shell.drain_events()
    sim.shell.statustext("hello")
    (e,) = sim.shell.drain_events()
    assert isinstance(e, EventRecord) and (e.level, e.text) == ("INFO", "hello")
    assert e.timestamp == sim.server.time_us - sim.server.dt_us  # the last step's sim time
