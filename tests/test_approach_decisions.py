"""Approach decisions in real air (issue 9, cases 3b and 4): the balked landing, judging the
air, and the gust increment of the hold."""

import math
import random

import pytest

from fw_offboard.airframe import stall_speed_mps
from fw_offboard.config import Airframe, Environment, load_config
from fw_offboard.decisions import (
    ApproachCheck,
    GustMeter,
    gust_alpha_margin_rad,
    gust_speed_mps,
    rough_air,
    unstable_approach,
)
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.runner import run
from fw_offboard.state import VehicleState

AF, ENV = Airframe(), Environment()
V_S = stall_speed_mps(AF, ENV)
CHECK = ApproachCheck(
    gate_m=15.0,
    flare_height_m=1.2,
    path_tolerance_m=3.0,
    min_airspeed_mps=1.1 * V_S,
    max_sink_mps=2.0,
    flare_max_sink_mps=0.8,
    flare_max_s=15.0,
    balloon_m=0.3,
    touchdown_zone_m=8.0,
)


def state(alt_m: float, climb_mps: float = -0.2, airspeed_mps: float = 5.5) -> VehicleState:
    return VehicleState(
        timestamp_us=0,
        x_m=0.0,
        alt_m=alt_m,
        ground_speed_mps=airspeed_mps,
        climb_rate_mps=climb_mps,
        u_mps=airspeed_mps,
        w_mps=0.0,
        pitch_rad=0.05,
        q_radps=0.0,
        airspeed_mps=airspeed_mps,
        alpha_rad=0.09,
        on_ground=False,
    )


def test_a_balloon_or_a_float_past_the_touchdown_zone_is_a_go_around():
    assert unstable_approach(state(0.8), 0.8, CHECK, True) is None
    why = unstable_approach(state(1.6, climb_mps=0.3), 0.5, CHECK, True)
    assert why is not None and "ballooned" in why
    why = unstable_approach(state(0.6), 0.0, CHECK, True, past_touchdown_m=9.0)
    assert why is not None and "past the touchdown point" in why
    # below a third of the flare height it lands (a climb-out can no longer be flown)
    assert unstable_approach(state(0.3), 0.0, CHECK, True, past_touchdown_m=9.0) is None


def test_rough_air_compares_a_gust_alpha_with_the_stall_margin_at_touchdown():
    vtd = 1.25 * V_S
    margin = gust_alpha_margin_rad(vtd, AF, ENV)
    assert 0.07 < margin < 0.09  # 0.182 rad stall, 0.10 rad trimmed at 1.25 V_s
    limit = margin * vtd / 1.6  # the sigma at which 1.6 sigma reaches the stall
    assert rough_air(0.95 * limit, vtd, 1.6, AF, ENV) is None
    why = rough_air(1.05 * limit, vtd, 1.6, AF, ENV)
    assert why is not None and "too rough" in why


def test_the_hold_speed_grows_with_the_gusts_and_keeps_alpha_off_the_stall():
    v2 = 1.2 * V_S
    assert gust_speed_mps(v2, 2 * V_S, 0.0, 3.0, AF, ENV) == v2  # calm air: unchanged
    v = gust_speed_mps(v2, 2 * V_S, 0.4, 3.0, AF, ENV)
    assert v2 < v <= 2 * V_S
    assert 3.0 * 0.4 / v <= gust_alpha_margin_rad(v, AF, ENV)


def test_the_gust_meter_measures_the_vertical_air_velocity():
    rng = random.Random(1)
    meter = GustMeter(4.0, 30.0)
    for k in range(6000):  # 120 s of white vertical gusts, sigma 0.3, at 50 Hz
        w = rng.gauss(0.0, 0.3)
        st = state(20.0, climb_mps=w)
        meter.step(st, 0.02 if k else 0.0)
    # the climb rate through the air is V sin(theta - alpha) = 5.5 sin(-0.04) here
    assert meter.sigma_vertical_mps == pytest.approx(0.3, rel=0.15)
    assert meter.sigma_airspeed_mps == 0.0


def landing(*sets: str):
    cfg = load_config(sets=["scenario.name=landing", *sets])
    return run(cfg, EmbeddedLink(cfg)).summary


def test_past_the_envelope_the_approach_is_abandoned_and_the_hold_is_safe():
    s = landing(
        "environment.turbulence=dryden",
        "environment.w20_mps=4",
        "environment.wind_profile=log",
        "environment.headwind_mps=4",
        "environment.seed=11",
    )
    assert s.verdict == "aborted" and "air too rough" in (s.end_reason or "")
    assert not s.stall


def test_a_persistent_downdraft_lands_under_the_pitch_limit():
    s = landing(
        "environment.gust_vertical_mps=-1",
        "environment.gust_shape=hold",
        "environment.gust_at=short_final",
    )
    assert s.verdict == "success"
    assert s.touchdown_pitch_rad is not None and s.touchdown_pitch_rad <= 0.2
    assert s.touchdown_sink_mps is not None and s.touchdown_sink_mps <= 0.6
    assert math.isfinite(s.touchdown_sink_mps)
