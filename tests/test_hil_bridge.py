"""The lockstep core: one physics step and one HIL_SENSOR per actuator message."""

from __future__ import annotations

import math

import pytest

from fw_offboard.config import Config, load_config
from hil.bridge import ChannelMap, LockstepBridge, map_actuators

CFG = Config()
ARMED = 1 | 128


def _controls(throttle: float = 0.0, elevator: float = 0.0) -> list[float]:
    c = [0.0] * 16
    c[4], c[7] = throttle, elevator
    return c


def test_free_run_then_exactly_one_sensor_per_actuator_message():
    b = LockstepBridge(CFG)
    times = [b.free_run_tick().sensor.time_usec for _ in range(5)]
    assert not b.in_lockstep
    n = 1000
    for _ in range(n):
        out = b.on_actuator_controls(_controls(0.8, 0.1), ARMED)
        assert out is not None  # one StepOutput holds exactly one HIL_SENSOR
        times.append(out.sensor.time_usec)
    assert b.in_lockstep
    assert b.stats.lockstep_steps == n and b.stats.sensors_sent == n + 5
    assert {t1 - t0 for t0, t1 in zip(times, times[1:], strict=False)} == {b.dt_us}
    assert b.dt_us == 4000 and times[0] == 4000


def test_answers_to_sensors_older_than_the_last_one_step_nothing():
    """Free-run sensors that crossed PX4's first answers: PX4 answers each one, stamped with
    the time of the sensor it ran on; only the answer to the newest sensor steps."""
    b = LockstepBridge(CFG)
    sent = [b.free_run_tick().sensor.time_usec for _ in range(4)]  # PX4 not answering yet
    first = b.on_actuator_controls(_controls(0.3), ARMED, time_usec=sent[0])
    assert first is not None and b.in_lockstep  # lockstep starts on the first answer
    newest = first.sensor.time_usec
    for t in sent[1:]:  # PX4's answers to the older free-run sensors
        assert b.on_actuator_controls(_controls(0.4), ARMED, time_usec=t) is None
    assert b.stats.stale_actuators == 3 and b.throttle == pytest.approx(0.4)  # inputs taken
    out = b.on_actuator_controls(_controls(0.5), ARMED, time_usec=newest)
    assert out is not None and out.sensor.time_usec == newest + b.dt_us
    assert b.stats.lockstep_steps == 2 and b.stats.sensors_sent == 6
    # unstamped answers (time_usec 0) always step
    assert b.on_actuator_controls(_controls(0.5), ARMED) is not None


def test_gps_at_10hz_and_state_quaternion_at_the_requested_interval():
    b = LockstepBridge(CFG)
    b.set_state_quaternion_interval(20_000)
    outs = [b.on_actuator_controls(_controls(), ARMED) for _ in range(250)]  # 1 s
    gps_t = [o.gps.time_usec for o in outs if o.gps is not None]
    assert {t1 - t0 for t0, t1 in zip(gps_t[1:], gps_t[2:], strict=False)} == {100_000}
    assert len(gps_t) in (10, 11)  # 10 Hz over 1 s
    assert sum(o.state_quaternion is not None for o in outs) in (50, 51)  # 50 Hz over 1 s
    b.set_state_quaternion_interval(-1)
    assert all(
        b.on_actuator_controls(_controls(), ARMED).state_quaternion is None for _ in range(10)
    )


def test_mapping_throttle_and_elevator_sign():
    af = CFG.airframe
    m = map_actuators(_controls(0.5, 1.0), ARMED, ChannelMap(), af.thrust_max_n, 0.35)
    assert m.inputs.thrust_n == pytest.approx(7.5)
    assert m.inputs.elevator_rad == pytest.approx(-0.35)  # PX4 +1 = nose up = delta_e < 0
    m = map_actuators(_controls(0.5, 1.0), ARMED, ChannelMap(elevator_sign=1.0), 15.0, 0.35)
    assert m.inputs.elevator_rad == pytest.approx(0.35)
    custom = ChannelMap(throttle_index=3, elevator_index=1)
    c = [0.0] * 16
    c[3], c[1] = 1.0, -0.5
    m = map_actuators(c, ARMED, custom, 15.0, 0.35)
    assert (m.inputs.thrust_n, m.inputs.elevator_rad) == pytest.approx((15.0, 0.175))
    with pytest.raises(ValueError):
        ChannelMap(throttle_index=16)
    with pytest.raises(ValueError):
        ChannelMap(elevator_sign=0.5)


def test_positive_px4_elevator_pitches_the_nose_up():
    b = LockstepBridge(CFG, state=None)
    b.plant.state = type(b.state)(alt_m=20.0, u_mps=6.0, on_ground=False)
    for _ in range(25):
        out = b.on_actuator_controls(_controls(0.5, 1.0), ARMED)
    assert out.truth.state.q_radps > 0.0 and out.truth.state.pitch_rad > 0.0


def test_disarmed_means_zero_inputs():
    b = LockstepBridge(CFG)
    b.on_actuator_controls(_controls(1.0, 0.5), ARMED)
    assert b.inputs.thrust_n == 15.0
    out = b.on_actuator_controls(_controls(1.0, 0.5), 1)  # mode without 128: disarmed
    assert b.inputs.thrust_n == 0.0 and b.inputs.elevator_rad == 0.0
    assert b.stats.disarmed_messages == 1 and out.record.thrust_n == 0.0
    texts = [e.text for e in out.events]
    assert "PX4 disarmed: actuators zero" in texts


@pytest.mark.parametrize(
    "bad",
    [
        _controls(float("nan"), 0.0),
        _controls(0.5, float("inf")),
        _controls(1.5, 0.0),
        _controls(0.5, -1.2),
        _controls(-0.2, 0.0),
    ],
)
def test_invalid_actuator_message_holds_the_last_valid_input_and_is_reported(bad):
    b = LockstepBridge(CFG)
    b.on_actuator_controls(_controls(0.6, 0.2), ARMED)
    held = b.inputs
    out = b.on_actuator_controls(bad, ARMED)
    assert out is not None  # still one step, one sensor: lockstep is not broken
    assert b.inputs == held and out.record.thrust_n == pytest.approx(0.6 * 15.0)
    assert b.stats.rejected_actuators == 1 and b.stats.last_reject_reason
    assert any("rejected" in e.text and e.level == "WARNING" for e in out.events)


def test_invalid_before_any_valid_input_is_zero():
    b = LockstepBridge(CFG)
    b.on_actuator_controls(_controls(float("nan"), float("nan")), ARMED)
    assert b.inputs.thrust_n == 0.0 and b.inputs.elevator_rad == 0.0
    assert b.stats.rejected_actuators == 1


def test_landing_scenario_is_held_until_armed():
    cfg = load_config(sets=["scenario.name=landing"])
    b = LockstepBridge(cfg)
    s0 = b.state
    for _ in range(50):
        out = b.free_run_tick()
    assert b.state == s0 and out.sensor.accel_frd_mps2 == pytest.approx((0.0, 0.0, -9.81))
    b.on_actuator_controls(_controls(), 1)  # disarmed: still held
    assert b.state == s0
    b.on_actuator_controls(_controls(0.5, 0.0), ARMED)
    assert b.state != s0 and not b.held
    assert not math.isclose(b.state.x_m, s0.x_m)


def test_realtime_mode_only_updates_inputs():
    b = LockstepBridge(CFG, lockstep=False)
    assert b.on_actuator_controls(_controls(1.0, 0.0), ARMED) is None
    assert b.time_us == 0 and b.inputs.thrust_n == 15.0
    out = b.free_run_tick()
    assert out.record.thrust_n == 15.0 and b.time_us == b.dt_us
