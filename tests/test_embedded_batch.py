"""The compiled mission (``fly_compiled``) is the single flight: the same summary, bit for bit.

Each case is a run of a shipped campaign spec, flown by ``runner.run`` over the embedded link
(behind its link faults) and by the compiled loop; every summary figure (wall-clock ones
aside), the step count, the completion and the end reason must be equal. The cases cover the
paths of the loop: calm and log-profile wind, Dryden turbulence with bounces, a wrong
airframe, a 1-cosine gust, two go-arounds and an abandoned approach, rough air, a rejected
take-off, sensor noise and latency, independent and burst loss, latency with jitter (stale
and kept setpoints), outages at a time and at events, the attitude setpoint mode, and a plant
stepped several times per control period.
"""

import gc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import fw_offboard.links.embedded_batch as embedded_batch
from fw_offboard.campaign.batches import figures, summary_row
from fw_offboard.campaign.draws import run_config
from fw_offboard.campaign.spec import base_config, read_spec
from fw_offboard.config import Config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.links.embedded_batch import fly_compiled, fly_compiled_all
from fw_offboard.links.faults import with_faults
from fw_offboard.runner import run

SPECS = Path(__file__).resolve().parents[1] / "examples" / "campaigns"

CASES = [
    ("mismatch", 0),  # a mission, a wrong airframe
    ("wind-grid", 3),  # a mission in steady wind
    ("turbulence-w20-2", 5),  # Dryden, log profile: bounces in the roll-out
    ("turbulence-w20-4", 0),  # rough air: the approach abandoned
    ("gusts", 39),  # an updraft that stays: three approaches, abandoned
    ("gusts", 61),  # one go-around, then a landing
    ("thrust-capped-takeoff", 0),  # a rejected take-off
    ("sensors-typical-40ms", 0),  # noise and 40 ms of latency
    ("link-loss-10", 1),
    ("link-burst-20", 2),
    ("link-latency-50ms", 3),  # latency with jitter: stale states, kept setpoints
    ("link-outage-rotation", 0),  # an outage at an event
    ("link-outage-flare", 1),
]


def _cfg(name: str, k: int) -> Config:
    spec = read_spec(SPECS / f"{name}.toml")
    return run_config(spec, k, base_config(spec))[0]


def _same(cfg: Config) -> None:
    a = run(cfg, with_faults(EmbeddedLink(cfg), cfg))
    b = fly_compiled(cfg)
    assert (b.steps, b.completed, b.reason) == (a.steps, a.completed, a.reason)
    assert summary_row(figures(b.summary)) == summary_row(figures(a.summary))
    assert b.summary.verdict == a.summary.verdict


@pytest.mark.parametrize(("name", "k"), CASES)
def test_the_compiled_mission_is_the_single_flight(name, k):
    _same(_cfg(name, k))


@pytest.mark.parametrize(
    "case", [("turbulence-w20-2", 1), ("link-latency-50ms", 5), ("sensors-typical-40ms", 2)]
)
def test_the_compiled_mission_steps_the_plant_as_often_as_the_single_flight(case):
    cfg = _cfg(*case)
    cfg = replace(cfg, sim=replace(cfg.sim, physics_dt_s=0.005))  # four per control step
    # in turbulence, which reads the airspeed at each physics step's start
    env = replace(cfg.environment, turbulence="dryden", w20_mps=2.0, wind_profile="log")
    cfg = replace(cfg, environment=env)
    assert cfg.sim.substeps == 4
    _same(cfg)


def test_the_compiled_mission_flies_kept_attitude_setpoints_as_px4_does():
    cfg = _cfg("link-latency-50ms", 4)
    _same(replace(cfg, setpoint=replace(cfg.setpoint, mode="attitude")))


def test_the_compiled_mission_starts_an_outage_at_a_time_and_noise_without_latency():
    cfg = _cfg("link-outage-flare", 2)
    cfg = replace(cfg, link=replace(cfg.link, outage_at="31.5", outage_s=1.0))
    cfg = replace(cfg, sensors=replace(cfg.sensors, noise_scale=1.0, latency_s=0.0))
    _same(cfg)


def test_the_compiled_mission_is_the_single_flight_with_latencies_of_many_steps():
    # a link latency of 25 control periods and a sensor latency of 100 physics steps (5 ms):
    # FaultyLink's queues and StateErrors' ring grow past their first rows, the compiled
    # mission's arrays do not need to
    cfg = _cfg("link-latency-50ms", 0)
    cfg = replace(cfg, link=replace(cfg.link, latency_s=0.5, loss_prob=0.1))
    cfg = replace(cfg, sensors=replace(cfg.sensors, latency_s=0.5))
    cfg = replace(cfg, sim=replace(cfg.sim, physics_dt_s=0.005))
    _same(cfg)


def _live_generators() -> int:
    gc.collect()
    return sum(isinstance(o, np.random.Generator) for o in gc.get_objects())


def test_the_compiled_mission_keeps_no_run_s_generators_alive():
    # turbulence, sensor noise and a faulty link: each run builds its own generators, and a
    # campaign worker flies thousands of runs (an uncounted kernel called straight from
    # Python kept a reference to each generator it was given)
    cfg = _cfg("link-loss-10", 1)
    env = replace(cfg.environment, turbulence="dryden", w20_mps=2.0)
    cfg = replace(cfg, environment=env, sensors=replace(cfg.sensors, noise_scale=1.0))
    fly_compiled(cfg)
    before = _live_generators()
    for _ in range(4):
        fly_compiled(cfg)
    assert _live_generators() == before


def _figures(r):
    return (r.steps, r.completed, r.reason, summary_row(figures(r.summary)), r.summary.verdict)


@pytest.mark.parametrize("pass_runs", [embedded_batch.PASS_RUNS, 3])
def test_a_batch_in_passes_flies_each_run_as_it_flies_alone(monkeypatch, pass_runs):
    cfgs = [_cfg("mismatch", 0), _cfg("sensors-typical-40ms", 0), _cfg("link-burst-20", 2)]
    cfgs.append(cfgs[0])  # the same run twice in one batch: nothing carried over
    alone = [_figures(fly_compiled(c)) for c in cfgs]
    monkeypatch.setattr(embedded_batch, "PASS_RUNS", pass_runs)  # 3: two passes, 3 + 1
    assert [_figures(r) for r in fly_compiled_all(cfgs)] == alone
    assert alone[0] != alone[1]


def test_a_run_past_the_kernel_s_buffers_is_flown_by_the_single_flight(monkeypatch):
    # 40 ms of sensor latency needs three rows of the ring at a 20 ms physics step
    cfgs = [_cfg("mismatch", 0), _cfg("sensors-typical-40ms", 0)]
    want = [_figures(run(c, with_faults(EmbeddedLink(c), c))) for c in cfgs]
    flown = []
    monkeypatch.setattr(embedded_batch, "MAX_DELAYED", 2)
    monkeypatch.setattr(
        embedded_batch, "run", lambda cfg, link, clock: flown.append(cfg) or run(cfg, link)
    )
    assert [_figures(r) for r in fly_compiled_all(cfgs)] == want
    assert flown == [cfgs[1]]
