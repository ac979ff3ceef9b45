"""With a matched model and unsaturated thrust, the logged errors follow the closed loop of
GUIDE section 4: de1/dt = -k_T sigma(e1), de2/dt = e3, de3/dt = -k_theta e2 - k_q e3.

The controller starts with its references at one state and the plant at a perturbed one,
so the errors start away from zero. The predictions are integrated here independently
(RK4 for e1, the matrix exponential for (e2, e3)). The law is sampled with a 2 ms control
period and held in between; the tolerance is 2 % of the initial error, the size of that
zero-order hold (k_T dt = 0.02).
"""

from dataclasses import replace

import numpy as np
import pytest

from fw_offboard.config import Config, Sim
from fw_offboard.controller import UnifiedController
from fw_offboard.law import sigma
from fw_offboard.links.embedded import EmbeddedLink
from sim_plant.dynamics import PlantState

K_T, K_TH, K_Q, L, M = 10.0, 3.3, 2.0, 0.9, 1.0
DT = 0.002


def _fly(scenario: str, nominal: PlantState, perturbed: PlantState, seconds: float, k_t=K_T):
    cfg = replace(
        Config(),
        law=replace(Config().law, k_T=k_t),
        sim=Sim(physics_dt_s=0.001, control_dt_s=DT),
        scenario=replace(Config().scenario, name=scenario),
    )
    ctl = UnifiedController(cfg, EmbeddedLink(cfg, nominal).receive())
    link = EmbeddedLink(cfg, perturbed)
    rows = []
    for _ in range(round(seconds / DT)):
        st = link.receive()
        step = ctl.step(st)
        link.send(step.command)
        rows.append(
            (
                st.timestamp_us * 1e-6,
                step.law.e1,
                step.law.e2,
                step.law.e3,
                step.law.thrust_saturated,
                st.on_ground,
                st.pitch_rad,
            )
        )
    return np.array(rows, dtype=float)


def _predict_e1(e0: float, t: np.ndarray, k_t: float = K_T) -> np.ndarray:
    out, e, h = [e0], e0, 1e-4
    f = lambda x: -k_t * sigma(x, L, M)  # noqa: E731
    for t0, t1 in zip(t[:-1], t[1:], strict=True):
        for _ in range(round((t1 - t0) / h)):
            k1 = f(e)
            k2 = f(e + 0.5 * h * k1)
            k3 = f(e + 0.5 * h * k2)
            k4 = f(e + h * k3)
            e += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(e)
    return np.array(out)


def _predict_pitch(e20: float, e30: float, t: np.ndarray) -> np.ndarray:
    A = np.array([[0.0, 1.0], [-K_TH, -K_Q]])
    w, V = np.linalg.eig(A)
    c = np.linalg.solve(V, np.array([e20, e30]))
    return np.real((V * c) @ np.exp(np.outer(w, t - t[0])))  # rows: e2, e3


def _check(rows: np.ndarray, e10: float, e20: float) -> None:
    t, e1, e2, e3, sat = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4]
    assert e1[0] == pytest.approx(e10, abs=1e-9) and e2[0] == pytest.approx(e20, abs=1e-9)
    assert not sat.any(), "the test needs unsaturated thrust throughout"
    assert np.max(np.abs(e1 - _predict_e1(e1[0], t))) <= 0.02 * abs(e10)
    pred = _predict_pitch(e2[0], e3[0], t)
    assert np.max(np.abs(e2 - pred[0])) <= 0.02 * abs(e20)
    assert np.max(np.abs(e3 - pred[1])) <= 0.02 * abs(e20) * np.sqrt(K_TH)
    # and the errors really decay (the test could fail on a wrong law)
    assert abs(e1[-1]) < 0.05 * abs(e10) and abs(e2[-1]) < 0.1 * abs(e20)


def test_in_the_air():
    nominal = PlantState(0.0, 50.0, 5.16, 0.0, 0.0, 0.0, False)
    # slower and pitched up: thrust rises but stays below T_max
    perturbed = replace(nominal, u_mps=4.96, pitch_rad=0.05)
    rows = _fly("landing", nominal, perturbed, 3.0)
    assert not rows[:, 5].any()
    _check(rows, -0.2, 0.05)


def test_on_the_ground():
    nominal = PlantState(0.0, 0.0, 2.0, 0.0, 0.0, 0.0, True)
    perturbed = PlantState(0.0, 0.0, 1.8 * np.cos(0.04), 1.8 * np.sin(0.04), 0.04, 0.0, True)
    rows = _fly("takeoff", nominal, perturbed, 3.0)
    assert rows[:, 5].all()
    # the nose gear ends the linear pitch dynamics when theta reaches 0: compare before it
    pred = _predict_pitch(rows[0, 2], rows[0, 3], rows[:, 0])
    stops = np.nonzero((pred[0] <= 1e-3) | (rows[:, 6] <= 1e-3))[0]
    n = stops[0] if len(stops) else len(rows)
    assert n > 100
    _check(rows[:n], rows[0, 1], 0.04)


def test_saturated_branch_of_sigma_in_the_air():
    # |e1| > L exercises the atan branch of sigma; with k_T = 2 the thrust it asks for
    # stays inside [0, T_max]
    nominal = PlantState(0.0, 50.0, 5.16, 0.0, 0.0, 0.0, False)
    perturbed = replace(nominal, u_mps=3.66)
    rows = _fly("landing", nominal, perturbed, 1.0, k_t=2.0)
    e1, t = rows[:, 1], rows[:, 0]
    assert e1[0] == pytest.approx(-1.5, abs=1e-9)
    assert not rows[:, 4].any()
    pred = _predict_e1(e1[0], t, k_t=2.0)
    assert np.max(np.abs(e1 - pred)) <= 0.02 * 1.5
    assert np.any(np.abs(e1) > L) and np.any(np.abs(e1) < L)  # crossed the corner
