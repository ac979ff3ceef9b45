"""The compiled mission (``fly_compiled``) is the single flight: the same summary, bit for bit.

Each case is a run of a shipped campaign spec, flown by ``runner.run`` over the embedded link
and by the compiled loop; every summary figure (wall-clock ones aside), the step count, the
completion and the end reason must be equal. The cases cover the paths of the loop: calm and
log-profile wind, Dryden turbulence with bounces, a wrong airframe, a 1-cosine gust, two
go-arounds and an abandoned approach, rough air, a rejected take-off, and a plant stepped
several times per control period.
"""

from dataclasses import replace
from pathlib import Path

import pytest

from fw_offboard.campaign.batches import figures, summary_row
from fw_offboard.campaign.draws import run_config
from fw_offboard.campaign.spec import base_config, read_spec
from fw_offboard.config import Config, load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.links.embedded_batch import compiled, fly_compiled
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
]


def _cfg(name: str, k: int) -> Config:
    spec = read_spec(SPECS / f"{name}.toml")
    return run_config(spec, k, base_config(spec))[0]


def _same(cfg: Config) -> None:
    a = run(cfg, EmbeddedLink(cfg))
    b = fly_compiled(cfg)
    assert (b.steps, b.completed, b.reason) == (a.steps, a.completed, a.reason)
    assert summary_row(figures(b.summary)) == summary_row(figures(a.summary))
    assert b.summary.verdict == a.summary.verdict


@pytest.mark.parametrize(("name", "k"), CASES)
def test_the_compiled_mission_is_the_single_flight(name, k):
    _same(_cfg(name, k))


def test_the_compiled_mission_steps_the_plant_as_often_as_the_single_flight():
    cfg = _cfg("turbulence-w20-2", 1)
    cfg = replace(cfg, sim=replace(cfg.sim, physics_dt_s=0.005))  # four per control step
    assert cfg.sim.substeps == 4
    _same(cfg)


def test_runs_with_sensor_errors_or_link_faults_are_not_for_it():
    cfg = load_config()
    assert compiled(cfg)
    noisy = replace(cfg, sensors=replace(cfg.sensors, noise_scale=1.0))
    lossy = replace(cfg, link=replace(cfg.link, loss_prob=0.1))
    late = replace(cfg, sensors=replace(cfg.sensors, latency_s=0.04))
    for c in (noisy, lossy, late):
        assert not compiled(c)
        with pytest.raises(ValueError, match="single-flight path"):
            fly_compiled(c)
