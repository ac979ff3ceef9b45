"""Issue 9 take-off and roll-out mechanisms: take-off power from near the lift-off to
0.3 m, the rotation's limited pitch acceleration, idle thrust on the runway after touchdown.
Each is checked against the same flight with the mechanism off."""

from pathlib import Path

import numpy as np
import pytest

from fw_offboard.api import simulate
from fw_offboard.campaign.batches import fly_run
from fw_offboard.campaign.spec import base_config, read_spec
from fw_offboard.config import load_config, validate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "campaigns"
NOISY = ["scenario.name=takeoff", "sensors.noise_scale=1", "sensors.latency_s=0.04"]


def _liftoff_window(series) -> slice:
    """From the first airborne sample until the true altitude reaches 0.3 m."""
    i0 = int(np.argmax(series["on_ground"] == 0))
    return slice(i0, i0 + int(np.argmax(series["alt_m"][i0:] >= 0.3)))


@pytest.mark.parametrize("seed", [1, 2])
def test_takeoff_power_holds_full_thrust_through_the_liftoff_under_sensor_noise(seed):
    on = simulate([*NOISY, f"sensors.seed={seed}"])
    w = _liftoff_window(on.series)
    t_max = on.config.airframe.thrust_max_n
    assert w.stop > w.start
    assert np.all(on.series["thrust_n"][w] == t_max)  # no noise in it
    assert on.summary.takeoff_recontacts == 0 and on.summary.verdict == "success"
    off = simulate([*NOISY, f"sensors.seed={seed}", "phases.takeoff_thrust_frac=0"])
    assert off.series["thrust_n"][_liftoff_window(off.series)].min() < 0.5 * t_max  # chatter


def test_rotation_pitch_acceleration_is_limited():
    def peak(keys: list[str]) -> float:
        f = simulate(["scenario.name=takeoff", *keys])
        rotation = np.array(f.phase_names) == "rotation"
        return float(np.abs(f.series["q_d_dot_radps2"][rotation]).max())

    assert peak([]) <= 0.6 + 1e-12
    assert peak(["phases.rotation_pitch_accel_max_radps2=0"]) > 2.0  # the step it replaces


def test_thrust_is_idle_on_the_runway_after_touchdown_in_a_headwind():
    f = simulate(["scenario.name=landing", "environment.headwind_mps=2"])
    phase = np.array(f.phase_names)
    rolling = (phase == "touchdown") | (phase == "ground_roll")
    assert rolling.sum() > 50
    assert np.all(f.series["thrust_n"][rolling] == 0.0)
    assert f.series["thrust_cmd_n"][rolling].max() > 0.0  # the law still asks for some
    assert f.summary.bounces == 0 and f.summary.verdict == "success"


def test_fast_lift_dump_keeps_a_gust_at_contact_from_lifting_the_aircraft_again():
    # A +0.5 m/s updraft over 0.5 s from 0.1 s before the calm landing's touchdown: at 5.5 m/s
    # and 0.08 rad of pitch it lifts the aircraft again while the nose comes down; at 5 rad/s
    # it skipped twice.
    calm = simulate(["scenario.name=landing"]).summary.touchdown_time_s
    assert calm is not None
    gust = [
        "scenario.name=landing",
        f"environment.gust_at={calm - 0.1:.2f}",
        "environment.gust_vertical_mps=0.5",
        "environment.gust_length_s=0.5",
    ]
    slow = simulate([*gust, "reference.derotate_omega_radps=5"])
    fast = simulate(gust)
    assert slow.summary.bounces is not None and slow.summary.bounces > 1
    assert fast.summary.bounces == 0 and fast.summary.verdict == "success"
    phase = np.array(fast.phase_names)
    dump = fast.time_s[phase == "touchdown"]
    assert dump[-1] - dump[0] < 0.4  # nose on its gear within 0.4 s of the contact


def test_lift_dump_acceleration_limit_applies_and_the_roll_starts_at_rest():
    f = simulate(["scenario.name=landing", "reference.derotate_pitch_accel_max_radps2=4"])
    phase = np.array(f.phase_names)
    dump = phase == "touchdown"
    assert dump.sum() > 3
    assert np.abs(f.series["q_d_dot_radps2"][dump]).max() <= 4.0 + 1e-12
    unlimited = simulate(["scenario.name=landing"])  # the default: not limited
    dump0 = np.array(unlimited.phase_names) == "touchdown"
    assert np.abs(unlimited.series["q_d_dot_radps2"][dump0]).max() > 6.0
    roll = np.flatnonzero(phase == "ground_roll")[0]
    assert f.series["q_d_radps"][roll] == 0.0  # the nose is on its gear: reference at rest


def _burst_run(k: int, *sets: str):
    spec = read_spec(EXAMPLES / "link-burst-20.toml")
    base = validate(load_config(sets=list(sets), base=base_config(spec)))
    return fly_run(spec, k, base=base)[0]


def test_no_nose_up_rate_setpoint_on_the_runway_so_a_lossy_link_keeps_none():
    # link-burst-20 run 288: a burst right after the law braked the lift dump's rotation
    # (tau = +14.9 rad/s^2 on q = -0.33 rad/s, sent as q_sp = +1.16 rad/s)
    capped = _burst_run(288)
    assert capped["verdict"] == "success" and not capped["tail_strike"]
    off = _burst_run(288, "reference.rollout_rate_sp_max_radps=1e9")
    assert off["verdict"] == "unsafe" and off["tail_strike"]
