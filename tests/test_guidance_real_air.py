"""Issue 9 flight-path guidance: the lift estimate, the height-based flare floor, the flare
pitch floor's anti-windup, and the two cases they are for (a heavy low-lift airframe, a
5 m/s headwind landing)."""

import math

import pytest

from fw_offboard.airframe import stall_speed_mps, trim_alpha_rad, truth_of
from fw_offboard.config import Airframe, Config, Environment, Reference, load_config
from fw_offboard.guidance import FlightPathLoop, LiftEstimate, flare_climb_floor_mps
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.runner import run
from fw_offboard.state import VehicleState
from fw_offboard.summary import RunSummary


def level(v_mps: float, alpha_rad: float, climb_rate_mps: float = 0.0) -> VehicleState:
    return VehicleState(
        timestamp_us=0,
        x_m=0.0,
        alt_m=10.0,
        ground_speed_mps=v_mps,
        climb_rate_mps=climb_rate_mps,
        u_mps=v_mps,
        w_mps=0.0,
        pitch_rad=alpha_rad,
        q_radps=0.0,
        airspeed_mps=v_mps,
        alpha_rad=alpha_rad,
        on_ground=False,
    )


def settle(est: LiftEstimate, st: VehicleState, af: Airframe, env: Environment) -> float:
    for _ in range(3000):  # 60 s at 50 Hz: 20 time constants
        est.update(st, st.climb_rate_mps, af, env, 0.02)
    return est.scale


def test_lift_estimate_is_one_on_the_model_and_the_weight_ratio_when_heavier():
    af, env = Airframe(), Environment()
    v = 5.7
    matched = trim_alpha_rad(v, af.mass_kg * env.g_mps2, af, env)
    assert settle(LiftEstimate(3.0, 1.7), level(v, matched), af, env) == pytest.approx(1.0)
    # 20 % heavier on the same lift curve: the airframe flies at the model's alpha for 1.2 m
    heavy = trim_alpha_rad(v, 1.2 * af.mass_kg * env.g_mps2, af, env)
    est = LiftEstimate(3.0, 1.7)
    assert settle(est, level(v, heavy), af, env) == pytest.approx(1.2, rel=1e-6)
    assert est.speed_factor() == pytest.approx(math.sqrt(1.2))


def test_lift_estimate_keeps_the_model_speeds_with_more_lift_and_ignores_unsteady_flight():
    af, env = Airframe(), Environment()
    light = trim_alpha_rad(5.7, 0.8 * af.mass_kg * env.g_mps2, af, env)
    est = LiftEstimate(3.0, 1.7)
    assert settle(est, level(5.7, light), af, env) < 1.0
    assert est.speed_factor() == 1.0
    off = LiftEstimate(3.0, 1.7)
    st = level(5.7, 0.15, climb_rate_mps=0.5)
    for _ in range(100):  # 0.5 m/s from the command: a capture, not a trim
        off.update(st, 0.0, af, env, 0.02)
    assert off.scale == 1.0


def test_flare_floor_runs_from_the_entry_sink_to_the_design_sink():
    ref = Reference(flare_sink_mps=0.15)
    assert flare_climb_floor_mps(ref.flare_height_m, 0.3, ref) == pytest.approx(-0.3)
    assert flare_climb_floor_mps(0.0, 0.3, ref) == pytest.approx(-ref.flare_sink_mps)
    assert flare_climb_floor_mps(0.6, 0.3, ref) == pytest.approx(-0.225)
    # entering slower than the design sink: the design sink all the way
    assert flare_climb_floor_mps(1.0, 0.05, ref) == pytest.approx(-ref.flare_sink_mps)


def test_the_trim_integral_does_not_wind_down_against_the_flare_pitch_floor():
    af, env, ref = Airframe(), Environment(), Reference()
    loop = FlightPathLoop(ref)
    st = level(5.5, 0.06, climb_rate_mps=-0.1)  # sinking less than commanded: wants nose down
    for _ in range(200):
        theta = loop.command(st, -0.3, af, env, 0.02, pitch_floor_rad=0.5)
    assert theta == 0.5
    assert loop.trim_rad == 0.0
    free = FlightPathLoop(ref)
    for _ in range(200):
        free.command(st, -0.3, af, env, 0.02)
    assert free.trim_rad < 0.0  # without the floor it learns


def fly(sets: list[str]) -> tuple[Config, RunSummary]:
    cfg = load_config(sets=sets)
    return cfg, run(cfg, EmbeddedLink(cfg)).summary


def test_a_heavy_low_lift_airframe_lands_gently():
    # drawn in the mismatch case (run 150 at seed 2026): 0.61 m/s before the lift estimate
    _, s = fly(
        [
            "scenario.name=mission",
            "truth.mass_kg=3.5977",
            "truth.cl_alpha_per_rad=4.5563",
            "truth.cl0=0.18615",
            "truth.cd0=0.052842",
            "truth.thrust_max_n=14.595",
            "truth.mu_roll=0.043851",
            "truth.jyy_kgm2=0.31903",
        ]
    )
    assert s.verdict == "success"
    assert s.touchdown_sink_mps <= 0.3 and abs(s.touchdown_miss_m) <= 5.0


def test_landing_in_a_5_mps_headwind_touches_down_at_the_stall_margin():
    cfg, s = fly(["scenario.name=landing", "environment.headwind_mps=5.0"])
    v_s = stall_speed_mps(truth_of(cfg.airframe, cfg.truth), cfg.environment)
    assert s.verdict == "success" and not s.go_arounds
    assert 1.05 * v_s <= s.touchdown_airspeed_mps <= 1.30 * v_s
    assert s.touchdown_sink_mps <= 0.25
