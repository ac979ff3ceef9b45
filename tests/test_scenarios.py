"""The default scenarios in calm air, flown end to end in-process (issue 2's figures)."""

import math
from dataclasses import replace

import pytest

from fw_offboard.config import Config, load_config, paper_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.runner import run
from fw_offboard.summary import RunSummary

# sqrt(2 m g / (rho C_Lmax S)) with Table I
V_STALL = math.sqrt(2 * 3.0 * 9.81 / (1.22 * 1.25 * 2.0))


def fly(cfg: Config) -> RunSummary:
    return run(cfg, EmbeddedLink(cfg)).summary


@pytest.fixture(scope="module")
def takeoff():
    return fly(load_config(sets=["scenario.name=takeoff"]))


@pytest.fixture(scope="module")
def landing():
    return fly(load_config(sets=["scenario.name=landing"]))


@pytest.fixture(scope="module")
def mission():
    return fly(load_config())


def test_stall_speed_is_tables_value(takeoff):
    assert takeoff.v_stall_mps == pytest.approx(4.39, abs=0.005)


def test_takeoff(takeoff):
    s = takeoff
    assert s.completed
    assert 1.05 * V_STALL <= s.liftoff_airspeed_mps <= 1.3 * V_STALL
    assert not s.tail_strike and s.max_pitch_on_ground_rad < 0.26
    assert not s.stall
    assert s.alt_hold_error_max_m is not None and s.alt_hold_error_max_m <= 0.5


def test_landing_from_table_iv(landing):
    s = landing
    assert s.completed
    assert 0.0 < s.touchdown_sink_mps <= 0.25
    assert 0.0 <= s.touchdown_pitch_rad <= 0.2
    assert abs(s.touchdown_miss_m) <= 10.0
    assert s.bounces == 0
    assert s.stopped_on_runway and s.final_speed_mps <= 0.05
    assert not s.stall and not s.tail_strike


def test_mission_takes_off_and_lands(mission):
    s = mission
    assert s.completed and s.liftoff_time_s < s.touchdown_time_s
    assert 0.0 < s.touchdown_sink_mps <= 0.25
    assert 0.0 <= s.touchdown_pitch_rad <= 0.2
    assert s.bounces == 0 and s.stopped_on_runway


def test_headwind_landing_still_within_limits():
    cfg = load_config(sets=["scenario.name=landing", "environment.headwind_mps=1.0"])
    s = fly(cfg)
    assert s.completed and 0.0 < s.touchdown_sink_mps <= 0.25 and s.bounces == 0


def test_mismatched_mass_still_lands():
    cfg = load_config(sets=["scenario.name=landing", "estimate.mass_scale=1.1"])
    s = fly(cfg)
    assert s.completed and s.touchdown_sink_mps <= 0.4 and s.stopped_on_runway


def test_papers_gaussian_setup_runs_and_is_reported():
    # the paper's own profile: no altitude control, so the figures are what they are;
    # the run must still end cleanly and say what happened
    cfg = replace(paper_config("takeoff"), scenario=replace(Config().scenario, name="takeoff"))
    cfg = replace(cfg, reference=replace(cfg.reference, pitch_profile="gaussian"))
    s = fly(cfg)
    assert s.pitch_profile == "gaussian"
    assert s.liftoff_airspeed_mps is not None
    assert s.max_pitch_on_ground_rad > 0.2  # theta_d ~ theta_lim from the start


def test_figures_do_not_depend_on_the_physics_step(landing):
    # the default step (one RK4 step per 50 Hz period) against 4 ms steps
    fine = fly(load_config(sets=["scenario.name=landing", "sim.physics_dt_s=0.004"]))
    for key in ("touchdown_sink_mps", "touchdown_pitch_rad", "touchdown_x_m", "final_x_m"):
        assert getattr(fine, key) == pytest.approx(getattr(landing, key), rel=1e-5, abs=1e-5), key
