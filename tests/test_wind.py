"""The air the plant flies in: Dryden statistics, the log profile, gusts, and the wind in
the plant's airspeed, alpha and records."""

import math

import numpy as np
import pytest

from fw_offboard.config import Environment, load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.runner import run
from sim_plant.dryden import Dryden, _discretise, _stationary_of, _times
from sim_plant.dynamics import PlantInputs, PlantState, WindSample, forces
from sim_plant.plant import Plant
from sim_plant.wind import gust_value, mean_headwind_mps

FT = 0.3048


@pytest.mark.parametrize("dt", [0.002, 0.01, 0.05])
def test_dryden_sigmas_match_mil_f_8785c_at_any_step(dt):
    n, h, v, w20 = 1000, 3.0, 10.0, 2.0  # below 10 ft: the 10 ft scales
    rng = np.random.default_rng(7)
    hs, vs = np.full(n, h), np.full(n, v)
    d = Dryden(w20, 3.0, hs, vs, rng.standard_normal((n, 4)))
    us, ws = [], []
    for k in range(200):
        u, w, _q = d.step(hs, vs, dt, rng.standard_normal((n, 4)))
        if k % 50 == 49:
            us.append(u)
            ws.append(w)
    sigma_w = 0.1 * w20  # MIL-F-8785C low altitude, h = 10 ft
    sigma_u = sigma_w / (0.177 + 0.000823 * 10.0) ** 0.4
    assert np.std(us) == pytest.approx(sigma_u, rel=0.05)
    assert np.std(ws) == pytest.approx(sigma_w, rel=0.05)


def test_dryden_correlation_time_is_the_filters():
    """u_g is first order: its autocorrelation after one time constant is 1/e."""
    n, h, v = 4000, 3.0, 10.0
    length_u = 10.0 / (0.177 + 0.000823 * 10.0) ** 1.2 * FT
    tau = length_u / v
    rng = np.random.default_rng(3)
    hs, vs = np.full(n, h), np.full(n, v)
    d = Dryden(2.0, 3.0, hs, vs, rng.standard_normal((n, 4)))
    u0, _, _ = d.step(hs, vs, 0.01, rng.standard_normal((n, 4)))
    steps = round(tau / 0.05)
    for _ in range(steps):
        u1, _, _ = d.step(hs, vs, 0.05, rng.standard_normal((n, 4)))
    rho = float(np.corrcoef(u0, u1)[0, 1])
    assert rho == pytest.approx(math.exp(-steps * 0.05 / tau), abs=0.04)


def test_log_profile_gives_w20_at_20_ft_and_holds_below_3_ft():
    env = Environment(headwind_mps=6.0, wind_profile="log")
    z0 = 0.15 * FT
    assert mean_headwind_mps(env, 20 * FT) == pytest.approx(6.0)
    expected_2m = 6.0 * math.log(2.0 / z0) / math.log(20 * FT / z0)
    assert mean_headwind_mps(env, 2.0) == pytest.approx(expected_2m)
    assert mean_headwind_mps(env, 0.0) == mean_headwind_mps(env, 3 * FT)
    assert mean_headwind_mps(Environment(headwind_mps=6.0), 50.0) == 6.0


def test_one_minus_cosine_shapes():
    assert gust_value(0.0, 2.0, "pass") == 0.0
    assert gust_value(2.0, 2.0, "pass") == pytest.approx(1.0)
    assert gust_value(4.0, 2.0, "pass") == 0.0
    assert gust_value(1.0, 2.0, "pass") == pytest.approx(0.5)
    assert gust_value(2.0, 2.0, "hold") == 1.0 and gust_value(60.0, 2.0, "hold") == 1.0


def test_airspeed_and_alpha_come_from_the_air_relative_velocity():
    cfg = load_config()
    af, env = cfg.airframe, cfg.environment
    at_rest = PlantState()
    f = forces(at_rest, PlantInputs(), af, env, WindSample(headwind_mps=2.0))
    assert f.airspeed_mps == pytest.approx(2.0) and f.ground_speed_mps == 0.0
    level = PlantState(alt_m=10.0, u_mps=5.0, on_ground=False)
    f = forces(level, PlantInputs(), af, env, WindSample(updraft_mps=0.5))
    assert f.alpha_rad == pytest.approx(math.atan2(0.5, 5.0))
    assert f.airspeed_mps == pytest.approx(math.hypot(5.0, 0.5))


def _landing(*sets: str):
    cfg = load_config(sets=["scenario.name=landing", "scenario.landing_alt_m=6", *sets])
    link = EmbeddedLink(cfg)
    rows = []

    class Rows:
        def write_step(self, st, cmd, plant, law, /):
            rows.append(plant)

        def event(self, e):
            pass

        def flush(self):
            pass

    result = run(cfg, link, Rows())
    return result, rows, cfg


def test_a_gust_at_the_flare_starts_when_the_plant_descends_through_the_flare_height():
    result, rows, cfg = _landing(
        "environment.gust_vertical_mps=0.5",
        "environment.gust_at=flare",
        "environment.gust_length_s=1",
    )
    h_flare = cfg.reference.flare_height_m
    first = next(r for r in rows if r.wind_updraft_mps > 0.0)
    before = [r for r in rows if r.timestamp < first.timestamp]
    assert all(r.wind_updraft_mps == 0.0 for r in before)
    assert before[-1].alt_m > h_flare - 0.05 and first.alt_m <= h_flare
    assert max(r.wind_updraft_mps for r in rows) == pytest.approx(0.5, abs=0.01)


def test_turbulence_is_seeded_and_logged():
    turb = ["environment.turbulence=dryden", "environment.w20_mps=2"]
    a, rows_a, _ = _landing(*turb, "environment.seed=1")
    b, rows_b, _ = _landing(*turb, "environment.seed=1")
    c, _, _ = _landing(*turb, "environment.seed=2")
    assert a.summary.touchdown_x_m == b.summary.touchdown_x_m
    assert a.summary.touchdown_x_m != c.summary.touchdown_x_m
    assert np.std([r.wind_headwind_mps for r in rows_a]) > 0.05
    assert [r.wind_updraft_mps for r in rows_a] == [r.wind_updraft_mps for r in rows_b]


def test_a_plant_in_calm_air_has_no_wind_model():
    assert Plant.for_config(load_config(), 0.02).wind is None
    windy = load_config(sets=["environment.turbulence=dryden", "environment.w20_mps=1"])
    assert Plant.for_config(windy, 0.02).wind is not None


def test_the_wind_fields_turbulence_is_the_one_draw_per_step_stream():
    # the field draws its normals ahead in blocks: across a block boundary the gusts must be
    # those of a Dryden fed four fresh normals per step from the same seed
    from fw_offboard.airframe import truth_of
    from sim_plant.wind import NORMALS_BLOCK, WindField

    cfg = load_config(sets=["environment.turbulence=dryden", "environment.w20_mps=2"])
    af = truth_of(cfg.airframe, cfg.truth)
    field = WindField(cfg, af)
    rng = np.random.default_rng(cfg.environment.seed)
    ref = Dryden(2.0, af.span_m, np.array([0.0]), np.array([0.0]), rng.standard_normal((1, 4)))
    steps = NORMALS_BLOCK + 40
    for i in range(steps):
        alt, speed = 0.01 * i, 0.02 * i
        got = field.sample(0.01 * i, alt, alt == 0.0, speed, 0.01)
        ug, wg, qg = ref.step(np.array([alt]), np.array([speed]), 0.01, rng.standard_normal((1, 4)))
        assert (got.updraft_mps, got.q_gust_radps) == (-float(wg[0]), float(qg[0]))
        assert got.headwind_mps == mean_headwind_mps(cfg.environment, alt) - float(ug[0])


def test_the_vertical_air_fades_to_the_runway_below_its_height_and_nothing_else_changes():
    # environment.updraft_fade_m: w_g, q_g and the vertical gust times min(h / fade, 1), the
    # turbulence's own state and the headwind untouched; the default (0) is MIL as given
    from fw_offboard.airframe import truth_of
    from fw_offboard.config import ConfigError
    from sim_plant.wind import WindField

    base = ["environment.turbulence=dryden", "environment.w20_mps=2"]
    base += ["environment.gust_vertical_mps=0.4", "environment.gust_shape=hold"]
    base += ["environment.gust_at=0.5"]
    plain = load_config(sets=base)
    faded = load_config(sets=[*base, "environment.updraft_fade_m=0.5"])
    af = truth_of(plain.airframe, plain.truth)
    a, b = WindField(plain, af), WindField(faded, af)
    seen = set()
    for i in range(400):  # from 2 m down to the runway and 100 steps on it
        alt = max(2.0 - 0.0067 * i, 0.0)
        got_a = a.sample(0.01 * i, alt, alt == 0.0, 5.5, 0.01)
        got_b = b.sample(0.01 * i, alt, alt == 0.0, 5.5, 0.01)
        fade = min(alt / 0.5, 1.0)
        assert got_b.headwind_mps == got_a.headwind_mps
        assert got_b.updraft_mps == got_a.updraft_mps * fade
        assert got_b.q_gust_radps == got_a.q_gust_radps * fade
        seen.add("above" if fade == 1.0 else "fading" if fade > 0.0 else "runway")
        if fade == 0.0:
            assert got_b.updraft_mps == 0.0 and abs(got_a.updraft_mps) > 0.0
    assert seen == {"above", "fading", "runway"}
    assert plain.environment.updraft_fade_m == 0.0
    with pytest.raises(ConfigError, match="updraft_fade_m"):
        load_config(sets=["environment.updraft_fade_m=-0.1"])


def _lyapunov(t_w: float, t_q: float) -> np.ndarray:
    """The w/q filter's stationary covariance solved numerically (A P + P A' + B B' = 0 as
    one linear system), independent of the closed form the filter uses."""
    a, c = 1.0 / t_w, 1.0 / t_q
    A = _w_matrix(a, c)
    eye = np.eye(3)
    rhs = np.zeros(9)
    rhs[0] = -a  # B B' with B = [sqrt(a), 0, 0]
    p = np.linalg.solve(np.kron(A, eye) + np.kron(eye, A), rhs).reshape(3, 3)
    return 0.5 * (p + p.T)


def _expm(M: np.ndarray) -> np.ndarray:
    """e^M by scaling and squaring a Taylor series: independent of the closed form."""
    s = max(0, math.ceil(math.log2(max(np.abs(M).sum(axis=1).max(), 1e-300) / 0.1)))
    Ms = M / 2.0**s
    e, term = np.eye(len(M)), np.eye(len(M))
    for k in range(1, 30):
        term = term @ Ms / k
        e = e + term
    for _ in range(s):
        e = e @ e
    return e


def _w_matrix(a: float, c: float) -> np.ndarray:
    r3 = math.sqrt(3.0)
    return np.array([[-a, 0.0, 0.0], [a, -a, 0.0], [r3 * c, (1.0 - r3) * c, -c]])


def _full(tri: tuple[float, ...]) -> np.ndarray:
    m = np.zeros((3, 3))
    m[np.tril_indices(3)] = tri
    return m + np.tril(m, -1).T


@pytest.mark.parametrize("dt", [0.001, 0.02, 0.2, 1.0])
def test_dryden_discretisation_is_the_exact_one(dt):
    """The w/q filter's step against what it must be: the transition's closed-form entries,
    and the noise covariance that keeps the stationary covariance P stationary,
    P = phi P phi' + q (Lyapunov), for close, equal and distinct poles; P itself against a
    numerical solve of the Lyapunov equation, and q against Van Loan's exponential (which
    knows nothing of P)."""
    for t_w, t_q in [(0.3, 0.17), (2.0, 0.2), (0.25, 0.25 * (1 + 1e-7)), (5.0, 5.0), (0.5, 2.0)]:
        a, c = 1.0 / t_w, 1.0 / t_q
        (f00, f10, f11, f20, f21, f22), q6 = _discretise(a, c, math.sqrt(a), dt)
        ea, ec = math.exp(-a * dt), math.exp(-c * dt)
        assert (f00, f10, f11, f22) == pytest.approx((ea, a * dt * ea, ea, ec), rel=1e-13)
        phi = np.array([[f00, 0, 0], [f10, f11, 0], [f20, f21, f22]])
        A = _w_matrix(a, c)
        e = _expm(A * dt)  # the transition against the matrix exponential
        assert np.abs(phi - e).max() <= 1e-12 * np.abs(e).max()
        if abs(a - c) > 0.1 * a:  # the divided difference is well conditioned here
            f21_exact = (1.0 - math.sqrt(3.0)) * c * (ea - ec) / (c - a)
            assert f21 == pytest.approx(f21_exact, rel=1e-12)
        P = _lyapunov(t_w, t_q)
        assert np.abs(_full(_stationary_of(a, c, math.sqrt(a))) - P).max() <= 1e-14
        q = _full(q6)
        assert np.abs(P - phi @ P @ phi.T - q).max() <= 1e-10 * np.abs(q).max()
        # Van Loan: e^([[-A, B B'], [0, A']] dt) = [[., G], [0, phi']] and q = phi G
        bb = np.zeros((3, 3))
        bb[0, 0] = a
        van_loan = _expm(np.block([[-A, bb], [np.zeros((3, 3)), A.T]]) * dt)
        q_vl = van_loan[3:, 3:].T @ van_loan[:3, 3:]
        assert np.abs(q - q_vl).max() <= 1e-10 * np.abs(q_vl).max()
        assert np.all(np.linalg.eigvalsh(q + 1e-15 * np.eye(3)) > 0)


def test_dryden_starts_from_its_stationary_distribution():
    """The filters' first state, over many aircraft, has the stationary covariance (the
    numerical Lyapunov solve, not the closed form the filter draws with)."""
    n = 40_000
    rng = np.random.default_rng(7)
    alt, speed = 2.0, 5.5  # low: T_w and T_q close (the double pole is near 3.8 m)
    turb = Dryden(2.0, 3.0, np.full(n, alt), np.full(n, speed), rng.standard_normal((n, 4)))
    _t_u, t_w, t_q, _k04 = _times(alt, speed, 3.0)
    P = _lyapunov(t_w, t_q)
    C = np.cov(turb.x_w.T)
    # a sample covariance of n draws: each entry within 4 standard errors
    se = np.sqrt((P**2 + np.outer(np.diag(P), np.diag(P))) / n)
    assert np.all(np.abs(C - P) <= 4.0 * se)
    assert np.abs(turb.x_u.var() - 1.0) <= 4.0 * math.sqrt(2.0 / n)
