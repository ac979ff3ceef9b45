"""Noise and latency on the measured state (``sensors.*``): the one model, in the embedded
link and in fw-sim's estimator streams; exact, sim time only."""

import math
from dataclasses import replace

import numpy as np
import pytest

from fw_offboard.config import Config, Sensors, load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.state import Command
from sim_plant.dynamics import PlantInputs, forces
from sim_plant.observe import vehicle_state
from sim_plant.plant import Plant
from sim_plant.px4_shell import Px4Shell
from sim_plant.state_errors import ESTIMATED_STREAMS, StateErrors, body_velocity

TYPICAL = Sensors(noise_scale=1.0, seed=7)
#: (VehicleState field, Sensors sigma) of the noisy quantities
NOISY = [
    ("alt_m", "alt_sigma_m"),
    ("ground_speed_mps", "speed_sigma_mps"),
    ("airspeed_mps", "airspeed_sigma_mps"),
    ("pitch_rad", "pitch_sigma_rad"),
    ("q_radps", "q_sigma_radps"),
    ("climb_rate_mps", "climb_rate_sigma_mps"),
]


def _landing_cfg(*sets):
    return load_config(sets=["scenario.name=landing", *sets])


def _cmd(t_us: int, thrust: float = 4.0, tau: float = 0.0) -> Command:
    return Command(t_us, thrust, thrust / 15.0, tau, 0.0, 0.0)


def _truth_and_measured(cfg, steps: int):
    """(truth, measured) VehicleState pairs of an embedded landing-start glide."""
    link = EmbeddedLink(cfg)
    out = []
    for _ in range(steps):
        st = link.receive()
        p = link.plant
        out.append((vehicle_state(p.state, p.forces, p.time_us), st))
        link.send(_cmd(st.timestamp_us, 5.0, -0.05 * st.q_radps))
    return out


def test_noise_sigmas_in_the_embedded_link():
    cfg = _landing_cfg("sensors.noise_scale=1", "sensors.seed=3")
    pairs = _truth_and_measured(cfg, 3000)
    s = cfg.sensors
    for name, sigma in NOISY:
        err = np.array([getattr(m, name) - getattr(t, name) for t, m in pairs])
        assert abs(err.mean()) < 4 * getattr(s, sigma) / math.sqrt(len(err)), name
        assert err.std() == pytest.approx(getattr(s, sigma), rel=0.05), name
    for t, m in pairs:  # the truth everywhere else; the time is now
        assert (m.x_m, m.on_ground, m.timestamp_us) == (t.x_m, t.on_ground, t.timestamp_us)


def test_noise_statistics_and_scale_of_the_model():
    af_cfg = _landing_cfg()
    s0 = Plant(af_cfg.airframe, af_cfg.environment, 0.002, None).state
    state = replace(s0, alt_m=10.0, u_mps=5.7, w_mps=0.3, pitch_rad=0.05, on_ground=False)
    f = forces(state, PlantInputs(3.0), af_cfg.airframe, af_cfg.environment)
    for scale in (1.0, 0.5):
        e = StateErrors(replace(TYPICAL, noise_scale=scale))
        ms = [e.measure(i * 2000, state, f) for i in range(20000)]
        got = {
            "alt_m": [m.state.alt_m - state.alt_m for m in ms],
            "ground_speed_mps": [m.forces.ground_speed_mps - f.ground_speed_mps for m in ms],
            "airspeed_mps": [m.forces.airspeed_mps - f.airspeed_mps for m in ms],
            "pitch_rad": [m.state.pitch_rad - state.pitch_rad for m in ms],
            "q_radps": [m.state.q_radps - state.q_radps for m in ms],
            "climb_rate_mps": [m.forces.climb_rate_mps - f.climb_rate_mps for m in ms],
        }
        for name, sigma in NOISY:
            assert np.std(got[name]) == pytest.approx(scale * getattr(TYPICAL, sigma), rel=0.03)
        for m in ms:  # u, w and alpha are those of the noisy quantities
            u, w = body_velocity(
                m.forces.ground_speed_mps, m.forces.climb_rate_mps, m.state.pitch_rad
            )
            assert (m.state.u_mps, m.state.w_mps) == (u, w)
            gamma = math.asin(
                (
                    f.airspeed_mps * math.sin(state.pitch_rad - f.alpha_rad)
                    + m.forces.climb_rate_mps
                    - f.climb_rate_mps
                )
                / m.forces.airspeed_mps
            )
            assert m.forces.alpha_rad == pytest.approx(m.state.pitch_rad - gamma, abs=1e-12)
        # the alpha error: the pitch error less the path-angle error, both small
        da = np.array([m.forces.alpha_rad - f.alpha_rad for m in ms])
        assert 0.01 * scale < da.std() < 0.05 * scale


def test_noise_is_seeded_and_off_by_default():
    a = _truth_and_measured(_landing_cfg("sensors.noise_scale=1", "sensors.seed=11"), 200)
    b = _truth_and_measured(_landing_cfg("sensors.noise_scale=1", "sensors.seed=11"), 200)
    c = _truth_and_measured(_landing_cfg("sensors.noise_scale=1", "sensors.seed=12"), 200)
    assert [m for _, m in a] == [m for _, m in b]
    assert [m for _, m in a] != [m for _, m in c]
    link = EmbeddedLink(_landing_cfg())
    assert link.errors is None and not StateErrors(Sensors()).active
    for t, m in _truth_and_measured(_landing_cfg(), 200):
        assert t == m


@pytest.mark.parametrize("latency_s", [0.04, 0.031])
def test_latency_is_the_truth_of_latency_ago_to_the_physics_step(latency_s):
    cfg = _landing_cfg(f"sensors.latency_s={latency_s}")
    link = EmbeddedLink(cfg)
    ref = Plant(link.plant.airframe, cfg.environment, link.plant.dt_s, link.plant.state)
    truth = {0: ref.state}
    dt_us = ref.dt_us
    for k in range(300):
        st = link.receive()
        t = st.timestamp_us
        assert t == link.plant.time_us == ref.time_us
        t_seen = max((t - round(latency_s * 1e6)) // dt_us * dt_us, 0)
        s = truth[t_seen]
        assert (st.alt_m, st.pitch_rad, st.q_radps, st.u_mps, st.w_mps, st.x_m) == (
            s.alt_m, s.pitch_rad, s.q_radps, s.u_mps, s.w_mps, s.x_m
        )  # fmt: skip
        cmd = _cmd(t, 3.0 + math.sin(k / 10.0), 0.2 * math.cos(k / 7.0))
        link.send(cmd)
        for _ in range(link.n_sub):
            ref.step(PlantInputs(cmd.thrust_n, cmd.pitch_accel_radps2))
            truth[ref.time_us] = ref.state
    assert link.plant.state == ref.state  # stepping one step at a time is the same flight


def test_a_latency_longer_than_the_ring_grows_it_and_keeps_the_order():
    # 0.3 s of latency: on 20 ms truths it keeps ~16 and wraps the ring around; then on ~1 ms
    # truths it keeps ~300, past the ring's first RING_ROWS (64), so it grows while wrapped.
    # A time already kept is ignored.
    from sim_plant.state_errors import RING_ROWS

    cfg = Config()
    rest = Plant(cfg.airframe, cfg.environment, 0.001).state
    f = forces(rest, PlantInputs(), cfg.airframe, cfg.environment)
    errors = StateErrors(Sensors(latency_s=0.3))
    rng = np.random.default_rng(3)
    pushed: list[tuple[int, float]] = []
    t = 0
    for k in range(2000):
        t += 20_000 if k < 200 else int(rng.integers(500, 1500))  # irregular steps
        errors.push(t, replace(rest, x_m=float(k)), f)
        errors.push(t, replace(rest, x_m=-1.0), f)  # the same time again
        pushed.append((t, float(k)))
        old = [p for p in pushed if p[0] <= t - 300_000]
        want = old[-1] if old else pushed[0]  # the newest that old, else the first
        got = errors.delayed(t)
        assert (got.time_us, got.state.x_m) == want
    assert errors._ring.shape[0] > RING_ROWS


def _shell_telemetry(cfg, steps: int):
    """fw-sim's shell fed a synthetic truth, one physics step at a time; its telemetry."""
    sh = Px4Shell(cfg, airborne=True)
    sh.rates.set_interval("VFR_HUD", 20_000, 0)
    af, env = cfg.airframe, cfg.environment
    out = []
    for k in range(1, steps + 1):
        t_us = k * 2000
        st = replace(
            Plant(af, env, 0.002).state,
            x_m=0.01 * k, alt_m=10.0 + 0.001 * k, u_mps=5.7, w_mps=0.2,
            pitch_rad=0.05 + 1e-5 * k, q_radps=0.01, on_ground=False,
        )  # fmt: skip
        f = forces(st, PlantInputs(3.0), af, env)
        sh.observe_plant(st, f)
        for o in sh.telemetry(t_us):
            out.append((t_us, st, f, o))
    return out


def test_fw_sim_estimator_streams_are_noisy_and_raw_sensors_are_not():
    cfg = _landing_cfg("sensors.noise_scale=1", "sensors.seed=5")
    rows = _shell_telemetry(cfg, 50000)
    by = {}
    for _t, st, f, o in rows:
        by.setdefault(o.name, []).append((st, f, o.fields))
    s = cfg.sensors
    z = [fl["z"] + st.alt_m for st, f, fl in by["LOCAL_POSITION_NED"]]
    vx = [fl["vx"] - f.ground_speed_mps for st, f, fl in by["LOCAL_POSITION_NED"]]
    vz = [fl["vz"] + f.climb_rate_mps for st, f, fl in by["LOCAL_POSITION_NED"]]
    pitch = [fl["pitch"] - st.pitch_rad for st, f, fl in by["ATTITUDE"]]
    q = [fl["pitchspeed"] - st.q_radps for st, f, fl in by["ATTITUDE"]]
    va = [fl["airspeed"] - f.airspeed_mps for st, f, fl in by["VFR_HUD"]]
    for err, sigma in (
        (z, s.alt_sigma_m),
        (vx, s.speed_sigma_mps),
        (vz, s.climb_rate_sigma_mps),
        (pitch, s.pitch_sigma_rad),
        (q, s.q_sigma_radps),
        (va, s.airspeed_sigma_mps),
    ):
        assert len(err) >= 3000
        assert np.std(err) == pytest.approx(sigma, rel=0.05)
    for st, _f, fl in by["HIGHRES_IMU"]:
        assert fl["ygyro"] == st.q_radps  # the raw sensors show the truth
    assert "HIGHRES_IMU" not in ESTIMATED_STREAMS


def test_fw_sim_latency_and_default_off():
    rows = _shell_telemetry(_landing_cfg("sensors.latency_s=0.04"), 2000)
    for t, _st, _f, o in rows:
        if o.name == "ATTITUDE":
            k_seen = max((t - 40_000) // 2000, 1)
            assert o.fields["pitch"] == 0.05 + 1e-5 * k_seen
            assert o.fields["time_boot_ms"] == t // 1000  # stamped when sent
    plain = _shell_telemetry(_landing_cfg(), 500)
    for _t, st, f, o in plain:
        if o.name == "ATTITUDE":
            assert o.fields["pitch"] == st.pitch_rad
        if o.name == "VFR_HUD":
            assert o.fields["airspeed"] == f.airspeed_mps
