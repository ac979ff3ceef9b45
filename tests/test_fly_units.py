"""Unit tests of the MAVLink link's pure cores: telemetry -> state, setpoint encoding, modes."""

from __future__ import annotations

import math

import pytest

from fw_offboard.links.mavlink import (
    ATTITUDE_TYPE_MASK,
    OFFBOARD_CUSTOM_MODE,
    RATES_TYPE_MASK,
    ContactTracker,
    LatencyRecorder,
    Telemetry,
    attitude_target,
    body_velocity,
    px4_check_attitude_target,
    px4_custom_mode,
    px4_mode_name,
    vehicle_state,
)
from fw_offboard.mavlink.adapter import MavCodec
from fw_offboard.state import Command, VehicleState


def _cmd(throttle=0.4, rate=0.05, pitch=0.12) -> Command:
    return Command(1000, throttle * 15, throttle, 0.3, rate, pitch)


def test_body_velocity_inverts_the_kinematics():
    u, w, th = 5.0, 0.4, 0.12
    dx = u * math.cos(th) + w * math.sin(th)
    dh = u * math.sin(th) - w * math.cos(th)
    assert body_velocity(dx, dh, th) == pytest.approx((u, w), abs=1e-12)


def test_vehicle_state_from_telemetry():
    tel = Telemetry(
        time_ms=12340,
        x_m=100.0,
        z_m=-7.5,
        vx_mps=5.0,
        vz_mps=-1.0,
        pitch_rad=0.1,
        pitch_rate_radps=0.02,
        airspeed_mps=5.1,
        landed_state=1,
        armed=True,
        offboard=True,
    )
    st = vehicle_state(tel)
    assert st.timestamp_us == 12_340_000
    assert (st.x_m, st.alt_m, st.ground_speed_mps, st.climb_rate_mps) == (100.0, 7.5, 5.0, 1.0)
    assert st.u_mps == pytest.approx(5 * math.cos(0.1) + 1 * math.sin(0.1))
    assert st.w_mps == pytest.approx(5 * math.sin(0.1) - 1 * math.cos(0.1))
    assert st.alpha_rad == pytest.approx(math.atan2(st.w_mps, st.u_mps))
    assert (st.pitch_rad, st.q_radps, st.airspeed_mps) == (0.1, 0.02, 5.1)
    # landed_state ON_GROUND does not make a flying aircraft "on ground" (module notes)
    assert not st.on_ground and st.armed and st.offboard


def test_on_ground_threshold_and_rest():
    tel = Telemetry(0, 0.0, -0.015, 0.0, 0.0, 0.0, 0.0, 0.0)
    st = vehicle_state(tel)
    assert st.on_ground and st.alpha_rad == 0.0 and st.u_mps == 0.0
    assert not vehicle_state(Telemetry(0, 0.0, -0.03, 0.0, 0.0, 0.0, 0.0, 0.0)).on_ground


def _roundtrip(fields: dict) -> dict:
    tx, rx = MavCodec(245, 191), MavCodec(1, 1)
    frame = tx.encode(
        "SET_ATTITUDE_TARGET", time_boot_ms=5, target_system=1, target_component=1, **fields
    )
    (m,) = rx.decode(frame)
    assert m.name == "SET_ATTITUDE_TARGET" and m.src_system == 245
    return m.fields


def _fields(sp) -> dict:
    return dict(
        type_mask=sp.type_mask,
        q=list(sp.q),
        body_roll_rate=sp.body_roll_rate_radps,
        body_pitch_rate=sp.body_pitch_rate_radps,
        body_yaw_rate=sp.body_yaw_rate_radps,
        thrust=sp.thrust,
    )


def test_rates_setpoint_encoding_and_px4_rules():
    m = _roundtrip(_fields(attitude_target(_cmd(), "rates")))
    assert m["type_mask"] == RATES_TYPE_MASK == 128
    # PX4 takes the body-rate branch only with bits 1 and 2 clear; thrust not ignored
    assert not m["type_mask"] & (1 | 2 | 64)
    assert m["q"] == pytest.approx([1.0, 0.0, 0.0, 0.0])
    assert (m["body_roll_rate"], m["body_yaw_rate"]) == (0.0, 0.0)
    assert m["body_pitch_rate"] == pytest.approx(0.05)
    assert m["thrust"] == pytest.approx(0.4)
    rates = (m["body_roll_rate"], m["body_pitch_rate"], m["body_yaw_rate"])
    assert px4_check_attitude_target(m["type_mask"], m["q"], rates, m["thrust"]) is None


def test_attitude_setpoint_encoding_and_px4_rules():
    m = _roundtrip(_fields(attitude_target(_cmd(pitch=0.12), "attitude")))
    assert m["type_mask"] == ATTITUDE_TYPE_MASK == 7
    q = m["q"]
    assert q == pytest.approx([math.cos(0.06), 0.0, math.sin(0.06), 0.0], abs=1e-7)
    assert math.sqrt(sum(v * v for v in q)) == pytest.approx(1.0, abs=1e-6)
    assert 2 * math.atan2(q[2], q[0]) == pytest.approx(0.12, abs=1e-6)
    assert m["thrust"] == pytest.approx(0.4)
    rates = (m["body_roll_rate"], m["body_pitch_rate"], m["body_yaw_rate"])
    assert px4_check_attitude_target(m["type_mask"], q, rates, m["thrust"]) is None


@pytest.mark.parametrize("throttle, sent", [(1.3, 1.0), (-0.2, 0.0), (math.nan, 0.0)])
def test_thrust_is_clamped_to_what_px4_accepts(throttle, sent):
    for mode in ("rates", "attitude"):
        sp = attitude_target(_cmd(throttle=throttle, rate=math.inf), mode)
        assert sp.thrust == sent
        assert (
            px4_check_attitude_target(
                sp.type_mask,
                sp.q,
                (sp.body_roll_rate_radps, sp.body_pitch_rate_radps, sp.body_yaw_rate_radps),
                sp.thrust,
            )
            is None
        )


def test_px4_rules_reject_bad_setpoints():
    q1 = (1.0, 0.0, 0.0, 0.0)
    assert px4_check_attitude_target(128 | 1, q1, (0, 0, 0), 0.5) is not None  # nothing used
    assert px4_check_attitude_target(7, (0.9, 0, 0, 0), (0, 0, 0), 0.5) == "quaternion not unit"
    assert px4_check_attitude_target(7, q1, (0, 0, 0), 1.5) == "thrust outside [0, 1]"
    assert px4_check_attitude_target(7 | 64, q1, (0, 0, 0), 0.5) is not None
    assert px4_check_attitude_target(128, q1, (0, math.nan, 0), 0.5) is not None
    with pytest.raises(ValueError):
        attitude_target(_cmd(), "torque")  # type: ignore[arg-type]


def test_px4_modes():
    assert OFFBOARD_CUSTOM_MODE == px4_custom_mode(6) == 393216
    assert px4_mode_name(393216) == "OFFBOARD"
    assert px4_mode_name(px4_custom_mode(4, 3)) == "AUTO_LOITER"
    assert px4_mode_name(100925440) == "AUTO_LAND"
    assert px4_mode_name(0x30000) == "POSCTL"


def _st(t, alt, vx, climb=0.0, pitch=0.0) -> VehicleState:
    return VehicleState(t, vx * t * 1e-6, alt, vx, climb, vx, 0.0, pitch, 0.0, vx, 0.0, alt <= 0.02)


def test_contact_tracker_transitions():
    tr = ContactTracker(stop_speed_mps=0.05)
    seq = [
        _st(0, 0.0, 4.0),
        _st(1, 0.1, 5.0, 0.5),
        _st(2, 1.0, 5.0),
        _st(3, 0.05, 5.0, -0.2, 0.1),
        _st(4, 0.0, 4.0, 0.0, 0.1),
        _st(5, 0.0, 0.04),
    ]
    kinds = [[e.kind for e in tr.update(s)] for s in seq]
    assert kinds == [[], ["liftoff"], [], [], ["touchdown"], ["stopped"]]
    tr2 = ContactTracker(0.05)
    tr2.update(seq[3])
    (td,) = tr2.update(seq[4])
    assert td.sink_mps == pytest.approx(0.2) and td.pitch_rad == 0.1


def test_latency_recorder_percentiles():
    rec = LatencyRecorder()
    assert math.isnan(rec.percentile_ms(50))
    for ns in range(1, 101):
        rec.add(ns * 10_000)
    assert rec.percentile_ms(50) == pytest.approx(0.5)
    assert rec.percentile_ms(99) == pytest.approx(0.99)
    assert rec.percentile_ms(100) == pytest.approx(1.0)


def test_px4_setpoint_rule_verdicts():
    from fw_offboard.px4_setpoint import Verdict, decide_attitude_target

    q1 = (1.0, 0.0, 0.0, 0.0)
    d = decide_attitude_target(128, q1, (0.0, 0.05, 0.0), 0.4)
    assert d.accepted and d.use_rates and not d.use_attitude and d.throttle == 0.4
    assert d.body_rates_radps == (0.0, 0.05, 0.0)
    d = decide_attitude_target(7, q1, (math.nan, math.nan, math.nan), 0.4)
    assert d.accepted and d.use_attitude and math.isnan(d.body_rates_radps[1])
    # attitude wins when both are given: the roll/pitch rates are not used (nor checked)
    d = decide_attitude_target(0, q1, (math.nan, math.nan, 0.1), 0.4)
    assert d.accepted and d.use_attitude and not d.use_rates and d.rates_given
    assert d.body_rates_radps[2] == 0.1
    assert decide_attitude_target(128 | 2, q1, (0, 0, 0), 0.5).verdict is Verdict.NO_SETPOINT
    # no thrust source: neither proof of life nor flown (PX4 PR #27627)
    d = decide_attitude_target(7 | 64, q1, (0, 0, 0), 0.5)
    assert d.verdict is Verdict.NO_THRUST and not d.proof_of_life
    # THRUST_BODY_SET: thrust_body[0] is the forward throttle; absent, no thrust
    assert decide_attitude_target(7 | 64 | 32, q1, (0, 0, 0), 0.9, (0.3, 0, 0)).throttle == 0.3
    assert not decide_attitude_target(7 | 32, q1, (0, 0, 0), 0.9).accepted
    assert decide_attitude_target(7, (0.9, 0, 0, 0), (0, 0, 0), 0.5).verdict is Verdict.REJECTED


def test_mavlink_constants_come_from_pymavlink_enums():
    from fw_offboard import px4_setpoint as rule
    from fw_offboard.links import mavlink as ml
    from fw_offboard.mavlink.adapter import AttitudeTargetTypemask as T
    from fw_offboard.mavlink.adapter import enum_value

    assert ml.MAV_CMD_DO_SET_MODE == enum_value("MAV_CMD_DO_SET_MODE") == 176
    assert enum_value("MAV_CMD_COMPONENT_ARM_DISARM") == ml.MAV_CMD_COMPONENT_ARM_DISARM
    assert enum_value("MAV_CMD_SET_MESSAGE_INTERVAL") == ml.MAV_CMD_SET_MESSAGE_INTERVAL
    assert enum_value("MAV_RESULT_IN_PROGRESS") == ml.MAV_RESULT_IN_PROGRESS
    assert enum_value("MAV_MODE_FLAG_SAFETY_ARMED") == ml.MAV_MODE_FLAG_SAFETY_ARMED
    assert ml.result_name(1) == "TEMPORARILY_REJECTED" and ml.result_name(9) == "RESULT_9"
    assert (rule.ROLL_RATE_IGNORE, rule.PITCH_RATE_IGNORE, rule.YAW_RATE_IGNORE) == (
        T.BODY_ROLL_RATE_IGNORE,
        T.BODY_PITCH_RATE_IGNORE,
        T.BODY_YAW_RATE_IGNORE,
    )
    assert (rule.THRUST_BODY_SET, rule.THROTTLE_IGNORE, rule.ATTITUDE_IGNORE) == (
        T.THRUST_BODY_SET,
        T.THROTTLE_IGNORE,
        T.ATTITUDE_IGNORE,
    )


def test_alpha_from_the_air_relative_velocity():
    pitch, vx, climb = 0.15, 6.0, 0.8
    calm = vehicle_state(Telemetry(0, 0.0, -10.0, vx, -climb, pitch, 0.0, math.hypot(vx, climb)))
    assert calm.alpha_rad == pytest.approx(pitch - math.atan2(climb, vx), abs=1e-12)
    # 2 m/s of head wind: 2 m/s more airspeed than ground speed, same attitude and climb
    va = math.hypot(vx + 2.0, climb)
    windy = vehicle_state(Telemetry(0, 0.0, -10.0, vx, -climb, pitch, 0.0, va))
    assert windy.alpha_rad == pytest.approx(pitch - math.atan2(climb, vx + 2.0), abs=1e-12)
    assert (windy.u_mps, windy.w_mps) == (calm.u_mps, calm.w_mps)  # inertial, unchanged
    # a reported wind is used as it is (tail wind of 1 m/s)
    tel = Telemetry(0, 0.0, -10.0, vx, -climb, pitch, 0.0, 0.0, wind_n_mps=1.0)
    assert vehicle_state(tel).alpha_rad == pytest.approx(pitch - math.atan2(climb, vx - 1.0))
    # calm air within the airspeed reading's resolution: exactly the inertial alpha
    near = vehicle_state(Telemetry(0, 0.0, -10.0, vx, -climb, pitch, 0.0, calm.airspeed_mps + 0.05))
    u, w = body_velocity(vx, climb, pitch)
    assert near.alpha_rad == math.atan2(w, u)
