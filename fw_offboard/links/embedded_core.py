"""The embedded link's plant side, compiled, for :mod:`fw_offboard.links.embedded_batch`: the
plant host's state as one array (``pl``: the layout below), one physics step with its wind
(``Plant.step``), the measurement with its latency and noise
(``EmbeddedLink.receive``, ``StateErrors``), and one control period (``EmbeddedLink``'s
``_apply`` and ``_follow``), each in the single flight's order, calling the single flight's
own kernels (the dynamics, the Dryden filters, the noise, PX4's kept setpoint). Also what
builds their inputs from a config: :func:`new_host` and :func:`sensor_numbers`.
The wind is :func:`sim_plant.wind.wind_of`, WindField's own kernel, on its block of the
host's array.
"""

from __future__ import annotations

import numpy as np

from fw_offboard.config import Airframe, Config
from fw_offboard.jit import inlined_kernel
from fw_offboard.links.embedded import kept_tau_of
from sim_plant.dynamics_core import advance_kernel, forces_kernel
from sim_plant.observe import initial_plant_state
from sim_plant.state_errors import RING_FULL, delayed_row_of, error_numbers, keep_of, noisy_of
from sim_plant.wind import NO_NORMALS, W_TURB, WS_SIZE, wind_numbers, wind_of, wind_start

# The run's own figures (``run_acc``); the summary's are SummaryBuilder's (``acc``).
RA_PLAN_HAS, RA_PLAN_FIRST, RA_PLAN_LAST, RA_STEPS, RA_N_CONTACTS, RA_SIZE = range(6)

# The plant host's state (``pl``): the state, sim time, the wind of the last step, the
# inputs in force, the forces at the end of the last full step; then the wind's state
# (``sim_plant.wind``'s block) and the measurement's bookkeeping. One array, because numba
# counts a reference in and out for each array a kernel is given, and these are given every
# step.
H_X, H_ALT, H_U, H_W, H_PITCH, H_Q, H_GROUND, H_T_US, H_HW, H_UP, H_QG, H_IN_T, H_IN_TAU = range(13)
H_F = 13  # 9 forces: airspeed, alpha, lift, drag, R, friction, tau, climb rate, ground speed
H_WIND = H_F + 9  # the wind's state: WS_SIZE numbers
# the measurement's latency buffer: its first row kept, rows kept
H_M_HEAD, H_M_COUNT = H_WIND + WS_SIZE, H_WIND + WS_SIZE + 1
H_SIZE = H_M_COUNT + 1
# A truth kept for the sensor latency (a row of ``delayed``, the ring of
# ``sim_plant.state_errors.keep_of``, which reads the time in column 0): time, the state,
# the forces.
D_T, D_STATE, D_F, D_SIZE = 0, 1, 8, 17


@inlined_kernel
def record_contact(contacts, run_acc, kind, ts, x, airspeed, pitch, sink):
    """Plant._note: one contact event kept (``False``: ``contacts`` is full)."""
    n = int(run_acc[RA_N_CONTACTS])
    if n >= contacts.shape[0]:
        return False
    contacts[n, 0], contacts[n, 1], contacts[n, 2] = kind, ts, x
    contacts[n, 3], contacts[n, 4], contacts[n, 5] = airspeed, pitch, sink
    run_acc[RA_N_CONTACTS] = n + 1
    return True


@inlined_kernel
def host_state_of(pl):
    """The plant's state tuple (:func:`~sim_plant.dynamics_core.advance_kernel`'s) in ``pl``."""
    return (pl[H_X], pl[H_ALT], pl[H_U], pl[H_W], pl[H_PITCH], pl[H_Q], pl[H_GROUND] > 0.0)


@inlined_kernel
def plant_step_of(pl, thrust, tau, with_forces, P, T, W, rng, contacts, run_acc):
    """Plant.step: the wind of the step (its four turbulence normals drawn from ``rng`` as
    WindField draws them), the dynamics, the contact events, the time."""
    dt_s, dt_us = T[0], T[1]
    t0 = pl[H_T_US]
    pl[H_IN_T], pl[H_IN_TAU] = thrust, tau
    z = NO_NORMALS
    if W[W_TURB] > 0.0:
        z0 = rng.standard_normal()
        z1 = rng.standard_normal()
        z2 = rng.standard_normal()
        z = (z0, z1, z2, rng.standard_normal())
    hw, up, qg = wind_of(pl, H_WIND, t0 * 1e-6, pl[H_ALT], pl[H_GROUND] > 0.0, pl[H_F], dt_s, W, z)
    pl[H_HW], pl[H_UP], pl[H_QG] = hw, up, qg
    s, _T, n_ev, ev, f = advance_kernel(
        host_state_of(pl), thrust, tau, False, 0.0, dt_s, hw, up, qg, P
    )
    pl[H_X], pl[H_ALT], pl[H_U], pl[H_W], pl[H_PITCH], pl[H_Q] = s[0], s[1], s[2], s[3], s[4], s[5]
    pl[H_GROUND] = 1.0 if s[6] else 0.0
    if with_forces:
        for k in range(9):
            pl[H_F + k] = f[k]
    for j in range(n_ev):
        e = ev[j]
        ts = t0 + round(e[1] * 1e6)
        if not record_contact(contacts, run_acc, e[0], ts, e[5], e[4], e[3], e[2]):
            return False
    pl[H_T_US] = t0 + dt_us
    return True


@inlined_kernel
def push_of(pl, delayed, latency_us):
    """StateErrors.push of the truth now (a time already kept is ignored); False when the
    latency ring is full."""
    r = keep_of(delayed, pl, H_M_HEAD, pl[H_T_US], latency_us)
    if r == RING_FULL:
        return False
    if r >= 0:
        for k in range(7):  # the state, in the host's order (H_X ... H_GROUND)
            delayed[r, D_STATE + k] = pl[k]
        for k in range(9):
            delayed[r, D_F + k] = pl[H_F + k]
    return True


@inlined_kernel
def measure_of(pl, S, delayed, rng):
    """EmbeddedLink.receive: the state now as measured (StateErrors.measure, its noise drawn
    from ``rng``), as a state tuple; ``ok`` False when the latency buffer ran out."""
    active, noisy, latency_us = S[0] > 0.0, S[1] > 0.0, S[2]
    now = pl[H_T_US]
    if not active:
        gs, climb, airspeed, alpha = pl[H_F + 8], pl[H_F + 7], pl[H_F], pl[H_F + 1]
        return True, (
            now,
            pl[H_X],
            pl[H_ALT],
            gs,
            climb,
            pl[H_U],
            pl[H_PITCH],
            pl[H_Q],
            airspeed,
            alpha,
            pl[H_GROUND],
        )
    ok = push_of(pl, delayed, latency_us)
    b = delayed_row_of(delayed, pl, H_M_HEAD, now, latency_us)  # read in place: a row view
    # would cost numba a reference count
    x, alt, u = delayed[b, D_STATE + H_X], delayed[b, D_STATE + H_ALT], delayed[b, D_STATE + H_U]
    pitch, q = delayed[b, D_STATE + H_PITCH], delayed[b, D_STATE + H_Q]
    ground = delayed[b, D_STATE + H_GROUND]
    airspeed, alpha = delayed[b, D_F], delayed[b, D_F + 1]
    climb, gs = delayed[b, D_F + 7], delayed[b, D_F + 8]
    if noisy:  # StateErrors.noise: six normals, in the documented order
        e_h = rng.standard_normal() * S[3]
        e_gs = rng.standard_normal() * S[4]
        e_v = rng.standard_normal() * S[5]
        e_th = rng.standard_normal() * S[6]
        e_q = rng.standard_normal() * S[7]
        e_c = rng.standard_normal() * S[8]
        alt, u, _w, pitch, q, airspeed, alpha, climb, gs = noisy_of(
            alt, pitch, q, airspeed, alpha, climb, gs, e_h, e_gs, e_v, e_th, e_q, e_c
        )
    return ok, (now, x, alt, gs, climb, u, pitch, q, airspeed, alpha, ground)


@inlined_kernel
def kept_inputs_of(pl, cmd, E, dt_s):
    """EmbeddedLink._kept_inputs: what PX4's loops make of a kept setpoint now."""
    return cmd[1], kept_tau_of(pl[H_PITCH], pl[H_Q], cmd[3], cmd[4], E, dt_s)


@inlined_kernel
def period_of(pl, follow, cmd, thrust, tau, P, T, S, E, W, rng, delayed, contacts, run_acc):
    """One control period on the embedded link: ``_apply`` (the inputs given) or ``_follow``
    (a kept command, through PX4's loops). Returns (ok, the record's alpha)."""
    n_sub = int(T[2])
    latency = S[0] > 0.0 and S[2] > 0.0
    if follow:
        thrust, tau = kept_inputs_of(pl, cmd, E, T[0])
    # The record's alpha (Plant.forces_under the new inputs) is the one the last step ended
    # with: the same state and wind, and alpha does not depend on the inputs.
    rec_alpha = pl[H_F + 1]
    for i in range(n_sub):
        if follow and i > 0:  # the rate loop runs on each physics step's pitch rate
            thrust, tau = kept_inputs_of(pl, cmd, E, T[0])
        full = follow or latency or i == n_sub - 1
        if not plant_step_of(pl, thrust, tau, full, P, T, W, rng, contacts, run_acc):
            return False, rec_alpha
        if latency and not push_of(pl, delayed, S[2]):
            return False, rec_alpha
    return True, rec_alpha


def sensor_numbers(cfg: Config) -> tuple[float, ...]:
    """The sensor errors' numbers for :func:`measure_of` (``S``): active, noisy, latency
    us, the six sigmas."""
    e = error_numbers(cfg.sensors)
    return (1.0 if e.active else 0.0, 1.0 if e.noisy else 0.0, float(e.latency_us), *e.sigmas)


def new_host(
    cfg: Config, P: tuple[float, ...], af: Airframe
) -> tuple[np.ndarray, tuple[float, ...], np.random.Generator]:
    """The plant host at the run's start: its state array (``pl``), the wind's numbers
    (``W``) and the turbulence generator, with the draws WindField makes at its start
    already made (the filters' first state); ``P`` the plant's constants, ``af`` its
    airframe (``truth_of(cfg.airframe, cfg.truth)``)."""
    env = cfg.environment
    p0 = initial_plant_state(cfg)
    pl = np.zeros(H_SIZE)
    pl[:6] = (p0.x_m, p0.alt_m, p0.u_mps, p0.w_mps, p0.pitch_rad, p0.q_radps)
    pl[H_GROUND] = 1.0 if p0.on_ground else 0.0
    pl[H_HW] = env.headwind_mps  # the plant's first wind: the config's, uniform
    s0 = (*(float(v) for v in pl[:6]), bool(p0.on_ground))
    pl[H_F : H_F + 9] = forces_kernel(s0, 0.0, 0.0, False, 0.0, pl[H_HW], 0.0, 0.0, P)
    W = wind_numbers(cfg, af)
    rng_turb = np.random.default_rng(env.seed)
    pl[H_WIND : H_WIND + WS_SIZE] = wind_start(cfg, af, rng_turb)  # WindField's first draws
    return pl, W, rng_turb
