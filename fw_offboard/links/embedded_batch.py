"""The embedded flight compiled whole: the runner loop over the embedded plant, one mission
per kernel call, for campaigns.

:func:`fly_compiled` flies what
``runner.run(cfg, with_faults(EmbeddedLink(cfg), cfg))`` flies and returns the same
:class:`~fw_offboard.runner.RunResult`, bit for bit (``tests/test_embedded_batch.py``), at
a fraction of the cost: the loop, the controller
(:func:`~fw_offboard.controller_core.controller_step`), the plant
(:func:`~sim_plant.dynamics_core.advance_kernel`), the wind (mean profile, Dryden, gust),
the measurement (:mod:`sim_plant.state_errors`: noise, latency), the link faults
(:mod:`fw_offboard.links.faults`: loss, bursts, latency, outages, and PX4's way of flying a
kept setpoint) and the summary's running figures (:func:`~fw_offboard.summary.observe_of`)
are one numba kernel (:func:`mission_kernel`) calling the kernels the single flight calls,
in its order. Python builds the inputs and the run's random generators (seeded as the single
flight seeds them; the kernel draws from them in the single flight's order, and numba's
generators give numpy's numbers, bit for bit), and judges the result with
:class:`~fw_offboard.summary.SummaryBuilder`.

What it flies: the embedded plant with its rate-driven pitch (no elevator), which is what
campaigns fly. A run that outgrows the kernel's buffers (more than :data:`MAX_CONTACTS`
contact events, a latency buffer past :data:`MAX_DELAYED`, more messages in flight than
:data:`MAX_IN_FLIGHT`) is flown again by the single-flight path. No logs are written:
``fw-offboard campaign replay`` flies a row again with them.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from fw_offboard.airframe import estimate_of, stall_alphas, stall_speed_mps, truth_of
from fw_offboard.config import Config, trigger_time_s
from fw_offboard.controller_core import controller_step
from fw_offboard.controller_phase import controller_done, controller_start
from fw_offboard.controller_tables import Mem, abort_words, new_memory, tables
from fw_offboard.jit import kernel
from fw_offboard.links.embedded import EmbeddedLink, kept_loops, kept_tau_of
from fw_offboard.links.faults import with_faults
from fw_offboard.links.faults_core import (
    C_LAST,
    C_SEQ,
    CMD_SIZE,
    L_HAS_CMD,
    L_HAS_START,
    L_NOW,
    L_START,
    LK_SIZE,
    Q_MSG,
    fault_numbers,
    link_generators,
    new_channels,
    offer_of,
    outage_now_of,
    take_of,
    watch_of,
)
from fw_offboard.records import ContactEvent, Phase
from fw_offboard.runner import RunResult, judged_run, run
from fw_offboard.state import VehicleState
from fw_offboard.summary import SummaryBuilder
from fw_offboard.summary_observe import Acc, observe_of
from fw_offboard.verdict import ABORTED_PREFIX
from sim_plant.dryden import Dryden, dryden_advance
from sim_plant.dynamics import plant_constants
from sim_plant.dynamics_core import EVENT_KINDS, advance_kernel, forces_kernel
from sim_plant.observe import initial_plant_state
from sim_plant.state_errors import StateErrors, noisy_of
from sim_plant.wind import SHORT_FINAL_M, gust_value_of, mean_headwind_of

#: Contact events a mission keeps (lift-offs, touchdowns, stops, tail strikes).
MAX_CONTACTS = 4096
#: Physics steps of truth the sensor latency keeps.
MAX_DELAYED = 1024
#: Messages on their way in one direction of a faulty link.
MAX_IN_FLIGHT = 256

#: Gust start events (``Wind`` tuple): none or a time, rotation speed, a height crossed.
_GUST_NONE, _GUST_ROTATION, _GUST_HEIGHT = 0, 1, 2

# The run's own figures (``run_acc``); the summary's are SummaryBuilder's (``acc``).
_PLAN_HAS, _PLAN_FIRST, _PLAN_LAST, _STEPS, _N_CONTACTS, _RUN_ACC_SIZE = range(6)
#: Why :func:`mission_kernel` returned: the scenario ended, the time ran out, or (the run is
#: then flown by the single-flight path) one of its buffers ran out.
ENDED, TIME_LIMIT, OUT_OF_BUFFER = 0, 1, 2

# The plant host's state (``pl``): the state, sim time, the wind of the last step, the
# inputs in force, the forces at the end of the last full step; then the gust's state, the
# Dryden filters' and the measurement's bookkeeping. One array, because numba counts a
# reference in and out for each array a kernel is given, and these are given every step.
_X, _ALT, _U, _W, _PITCH, _Q, _GROUND, _T_US, _HW, _UP, _QG, _IN_T, _IN_TAU = range(13)
_F = 13  # 9 forces: airspeed, alpha, lift, drag, R, friction, tau, climb rate, ground speed
# the gust: started, its start time s, a last height kept, that height m
_G_ON, _G_T0, _G_HAS_ALT, _G_ALT = range(_F + 9, _F + 13)
# the Dryden filters' unit-variance states (u; w/q: three) and their W20
_TB_U, _TB_W0, _TB_W1, _TB_W2, _TB_W20 = range(_F + 13, _F + 18)
# the measurement's latency buffer: its first row kept, rows kept
_M_HEAD, _M_COUNT = _F + 18, _F + 19
_PL_SIZE = _F + 20
# A truth kept for the sensor latency (a row of ``delayed``): time, the state, the forces.
_D_T, _D_STATE, _D_F, _D_SIZE = 0, 1, 8, 17


@kernel
def _record_contact(contacts, run_acc, kind, ts, x, airspeed, pitch, sink):
    n = int(run_acc[_N_CONTACTS])
    if n >= contacts.shape[0]:
        return False
    contacts[n, 0], contacts[n, 1], contacts[n, 2] = kind, ts, x
    contacts[n, 3], contacts[n, 4], contacts[n, 5] = airspeed, pitch, sink
    run_acc[_N_CONTACTS] = n + 1
    return True


@kernel
def _wind(pl, t_s, alt, on_ground, airspeed, dt_s, W, z):
    """The wind of one physics step: WindField.sample's order (profile, turbulence, gust);
    ``z`` the step's four turbulence normals."""
    head = mean_headwind_of(W[0], W[1] > 0.0, alt)
    up = 0.0
    q_g = 0.0
    if W[2] > 0.0:
        x_u, x0, x1, x2, u_g, w_g, q_g = dryden_advance(
            pl[_TB_U],
            pl[_TB_W0],
            pl[_TB_W1],
            pl[_TB_W2],
            alt,
            airspeed,
            dt_s,
            z[0],
            z[1],
            z[2],
            z[3],
            pl[_TB_W20],
            W[3],
        )
        pl[_TB_U], pl[_TB_W0], pl[_TB_W1], pl[_TB_W2] = x_u, x0, x1, x2
        head -= u_g  # u_g: air moving along +x, a tailwind
        up -= w_g
    if W[4] > 0.0:
        if pl[_G_ON] == 0.0 and W[6] != _GUST_NONE:
            if W[6] == _GUST_ROTATION:
                hit = on_ground and airspeed >= W[8]
            else:
                hit = pl[_G_HAS_ALT] > 0.0 and pl[_G_ALT] > W[7] >= alt and not on_ground
            if hit:
                pl[_G_ON], pl[_G_T0] = 1.0, t_s
        if pl[_G_ON] > 0.0:
            g = gust_value_of(t_s - pl[_G_T0], W[9], W[10] > 0.0)
            head += g * W[12]
            up += g * W[11]
    pl[_G_HAS_ALT], pl[_G_ALT] = 1.0, alt
    return head, up, q_g


@kernel
def _state_of(pl):
    return (pl[_X], pl[_ALT], pl[_U], pl[_W], pl[_PITCH], pl[_Q], pl[_GROUND] > 0.0)


@kernel
def _plant_step(pl, thrust, tau, with_forces, P, T, W, rng, contacts, run_acc):
    """Plant.step: the wind of the step (its four turbulence normals drawn from ``rng`` as
    WindField draws them), the dynamics, the contact events, the time."""
    dt_s, dt_us = T[0], T[1]
    t0 = pl[_T_US]
    pl[_IN_T], pl[_IN_TAU] = thrust, tau
    z = (0.0, 0.0, 0.0, 0.0)
    if W[2] > 0.0:
        z0 = rng.standard_normal()
        z1 = rng.standard_normal()
        z2 = rng.standard_normal()
        z = (z0, z1, z2, rng.standard_normal())
    hw, up, qg = _wind(pl, t0 * 1e-6, pl[_ALT], pl[_GROUND] > 0.0, pl[_F], dt_s, W, z)
    pl[_HW], pl[_UP], pl[_QG] = hw, up, qg
    s, _T, n_ev, ev, f = advance_kernel(_state_of(pl), thrust, tau, False, 0.0, dt_s, hw, up, qg, P)
    pl[_X], pl[_ALT], pl[_U], pl[_W], pl[_PITCH], pl[_Q] = s[0], s[1], s[2], s[3], s[4], s[5]
    pl[_GROUND] = 1.0 if s[6] else 0.0
    if with_forces:
        for k in range(9):
            pl[_F + k] = f[k]
    for j in range(n_ev):
        e = ev[j]
        ts = t0 + round(e[1] * 1e6)
        if not _record_contact(contacts, run_acc, e[0], ts, e[5], e[4], e[3], e[2]):
            return False
    pl[_T_US] = t0 + dt_us
    return True


@kernel
def _push(pl, delayed, latency_us):
    """StateErrors.push of the truth now (a time already kept is ignored)."""
    head, count = int(pl[_M_HEAD]), int(pl[_M_COUNT])
    n = delayed.shape[0]
    t = pl[_T_US]
    if count > 0 and t <= delayed[(head + count - 1) % n, _D_T]:
        return True
    if count == n:
        return False
    r = (head + count) % n
    delayed[r, _D_T] = t
    for k in range(7):
        delayed[r, _D_STATE + k] = pl[k]
    for k in range(9):
        delayed[r, _D_F + k] = pl[_F + k]
    count += 1
    cut = t - latency_us
    while count >= 2 and delayed[(head + 1) % n, _D_T] <= cut:  # the newest at or before it
        head = (head + 1) % n
        count -= 1
    pl[_M_HEAD], pl[_M_COUNT] = head, count
    return True


@kernel
def _measure(pl, S, delayed, rng):
    """EmbeddedLink.receive: the state now as measured (StateErrors.measure, its noise drawn
    from ``rng``), as a state tuple; ``ok`` False when the latency buffer ran out."""
    active, noisy, latency_us = S[0] > 0.0, S[1] > 0.0, S[2]
    now = pl[_T_US]
    if not active:
        gs, climb, airspeed, alpha = pl[_F + 8], pl[_F + 7], pl[_F], pl[_F + 1]
        return True, (
            now,
            pl[_X],
            pl[_ALT],
            gs,
            climb,
            pl[_U],
            pl[_PITCH],
            pl[_Q],
            airspeed,
            alpha,
            pl[_GROUND],
        )
    ok = _push(pl, delayed, latency_us)
    head, count, n = int(pl[_M_HEAD]), int(pl[_M_COUNT]), delayed.shape[0]
    cut = now - latency_us
    best = head
    for i in range(count):
        r = (head + i) % n
        if delayed[r, _D_T] > cut:
            break
        best = r
    x, alt, u = delayed[best, 1], delayed[best, 2], delayed[best, 3]
    pitch, q, ground = delayed[best, 5], delayed[best, 6], delayed[best, 7]
    airspeed, alpha = delayed[best, _D_F], delayed[best, _D_F + 1]
    climb, gs = delayed[best, _D_F + 7], delayed[best, _D_F + 8]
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


@kernel
def _kept_inputs(pl, cmd, E, dt_s):
    """EmbeddedLink._kept_inputs: what PX4's loops make of a kept setpoint now."""
    return cmd[1], kept_tau_of(pl[_PITCH], pl[_Q], cmd[3], cmd[4], E, dt_s)


@kernel
def _period(pl, follow, cmd, thrust, tau, P, T, S, E, W, rng, delayed, contacts, run_acc):
    """One control period on the embedded link: ``_apply`` (the inputs given) or ``_follow``
    (a kept command, through PX4's loops). Returns (ok, the record's alpha)."""
    n_sub = int(T[2])
    latency = S[0] > 0.0 and S[2] > 0.0
    if follow:
        thrust, tau = _kept_inputs(pl, cmd, E, T[0])
    # The record's alpha (Plant.forces_under the new inputs) is the one the last step ended
    # with: the same state and wind, and alpha does not depend on the inputs.
    rec_alpha = pl[_F + 1]
    for i in range(n_sub):
        if follow and i > 0:  # the rate loop runs on each physics step's pitch rate
            thrust, tau = _kept_inputs(pl, cmd, E, T[0])
        full = follow or latency or i == n_sub - 1
        if not _plant_step(pl, thrust, tau, full, P, T, W, rng, contacts, run_acc):
            return False, rec_alpha
        if latency and not _push(pl, delayed, S[2]):
            return False, rec_alpha
    return True, rec_alpha


@kernel
def mission_kernel(
    mem,
    K,
    A,
    G,
    R,
    L,
    chk,
    P,
    T,
    S,
    E,
    F,
    W,
    rng_turb,
    rng_sensors,
    rngs_link,
    stall_a,
    pl,
    delayed,
    chan,
    q,
    lk,
    kept,
    contacts,
    acc,
    run_acc,
    last,
):
    """Fly one mission, from the first measurement to its end, as the runner flies
    ``with_faults(EmbeddedLink(cfg), cfg)``.

    ``mem`` is the controller's memory (empty), ``K`` ... ``chk`` its tables; ``P`` the
    plant's constants; ``T`` (physics dt s, physics dt us, substeps, max time us, target
    altitude m); ``S`` the sensor errors (active, noisy, latency us, six sigmas); ``E`` the
    kept-setpoint loops (attitude mode, attitude and rate time constants, rate limits up and
    down, tau limit); ``F`` the link faults (on, loss, burst, P(bad), P(good), latency,
    jitter, outage us, watch code, at us, height, rotation speed); ``W`` the wind (its gust's
    and Dryden filters' state are in ``pl``); ``rng_turb``, ``rng_sensors`` and
    ``rngs_link`` the generators the single flight draws from (turbulence; sensor noise; the
    link's six streams), drawn from in its order; ``stall_a`` the truth's stall angles; ``pl`` ...
    ``kept`` the plant host's, the measurement's and the link's state (module notes). Fills
    ``contacts``, ``acc`` (:attr:`~fw_offboard.summary.SummaryBuilder.acc`), ``run_acc`` and
    ``last`` (the last state given to the controller); returns ``ENDED``, ``TIME_LIMIT`` or
    ``OUT_OF_BUFFER``.
    """
    faulty = F[0] > 0.0
    ok, st = _measure(pl, S, delayed, rng_sensors)
    if not ok:
        return OUT_OF_BUFFER
    lk[L_NOW] = st[0]
    if faulty:
        if watch_of(lk, st, F) and lk[L_HAS_START] == 0.0:
            lk[L_HAS_START], lk[L_START] = 1.0, st[0]
        outage_now_of(lk, chan, F)
        chan[0, C_LAST] = chan[0, C_SEQ]  # the first state always gets through
        chan[0, C_SEQ] += 1.0
    for k in range(11):
        last[k] = st[k]
    controller_start(mem, st, K)
    if mem[Mem.HAS_PATH] > 0.0:
        run_acc[_PLAN_HAS] = 1.0
        run_acc[_PLAN_FIRST] = run_acc[_PLAN_LAST] = mem[Mem.PATH + 6]
    first_t = st[0]
    no_cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
    while True:
        out = controller_step(mem, st, K, A, G, R, L, chk)
        thrust, tau, q_sp, pitch_sp = out[0], out[1], out[2], out[3]
        e1, e2, e3, saturated, phase, changed = out[9], out[10], out[11], out[14], out[15], out[16]
        cmd = (st[0], thrust, tau, q_sp, pitch_sp)
        rec_ground, rec_pitch, rec_alt = pl[_GROUND] > 0.0, pl[_PITCH], pl[_ALT]
        deliver = True
        if faulty:  # FaultyLink.send
            if not offer_of(chan, q, 1, lk[L_NOW], cmd, outage_now_of(lk, chan, F), F, rngs_link):
                return OUT_OF_BUFFER
            r = take_of(chan, q, 1, lk[L_NOW])
            deliver = r >= 0
            if deliver:
                c = q[1, r]
                cmd = (c[Q_MSG], c[Q_MSG + 1], c[Q_MSG + 2], c[Q_MSG + 3], c[Q_MSG + 4])
        if deliver:  # EmbeddedLink.send
            lk[L_HAS_CMD] = 1.0
            for k in range(CMD_SIZE):
                kept[k] = cmd[k]
            follow = cmd[0] < pl[_T_US]  # computed on an older state
            thrust, tau = cmd[1], cmd[2]
        elif lk[L_HAS_CMD] > 0.0:  # EmbeddedLink.hold: the last command kept
            follow = True
            cmd = (kept[0], kept[1], kept[2], kept[3], kept[4])
        else:  # nothing yet: the inputs in force
            follow = False
            cmd, thrust, tau = no_cmd, pl[_IN_T], pl[_IN_TAU]
        ok, rec_alpha = _period(
            pl,
            follow,
            cmd,
            thrust,
            tau,
            P,
            T,
            S,
            E,
            W,
            rng_turb,
            delayed,
            contacts,
            run_acc,
        )
        if not ok:
            return OUT_OF_BUFFER
        for k in range(11):
            last[k] = st[k]
        observe_of(
            acc,
            st[0],
            rec_ground,
            rec_pitch,
            rec_alpha,
            rec_alt,
            True,
            phase,
            e1,
            e2,
            e3,
            saturated,
            st[2],
            T[4],
            stall_a,
        )
        if phase == Phase.APPROACH and changed:  # a new approach: its plan
            if run_acc[_PLAN_HAS] == 0.0:
                run_acc[_PLAN_FIRST] = mem[Mem.PATH + 6]
            run_acc[_PLAN_HAS], run_acc[_PLAN_LAST] = 1.0, mem[Mem.PATH + 6]
        run_acc[_STEPS] += 1.0
        if controller_done(mem, K):
            return ENDED
        if st[0] - first_t >= T[3]:
            return TIME_LIMIT
        ok, got = _measure(pl, S, delayed, rng_sensors)  # FaultyLink.receive / EmbeddedLink's
        if not ok:
            return OUT_OF_BUFFER
        if faulty:
            lk[L_NOW] = got[0]
            if watch_of(lk, got, F) and lk[L_HAS_START] == 0.0:
                lk[L_HAS_START], lk[L_START] = 1.0, got[0]
            if not offer_of(chan, q, 0, got[0], got, outage_now_of(lk, chan, F), F, rngs_link):
                return OUT_OF_BUFFER
            r = take_of(chan, q, 0, got[0])
            if r >= 0:
                m = q[0, r, Q_MSG:]
                st = (m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10])
        else:
            st = got


def _wind_numbers(cfg: Config) -> tuple[tuple[float, ...], float | None]:
    """The wind's numbers for :func:`mission_kernel`, and the gust's start time when it is
    given as one."""
    env = cfg.environment
    af = truth_of(cfg.airframe, cfg.truth)
    start = trigger_time_s("environment.gust_at", env.gust_at)
    event = env.gust_at if start is None and env.gust_at else ""
    heights = {
        "short_final": SHORT_FINAL_M,
        "flare": cfg.reference.flare_height_m,
        "mid_flare": 0.5 * cfg.reference.flare_height_m,
    }
    code = _GUST_NONE if not event else _GUST_ROTATION if event == "rotation" else _GUST_HEIGHT
    W = (
        env.headwind_mps,
        1.0 if env.wind_profile == "log" else 0.0,
        1.0 if env.turbulence == "dryden" and env.w20_mps > 0.0 else 0.0,
        af.span_m,
        1.0 if env.gust_vertical_mps != 0.0 or env.gust_horizontal_mps != 0.0 else 0.0,
        0.0,
        float(code),
        heights.get(event, 0.0),
        cfg.reference.vr_frac * stall_speed_mps(af, env),
        env.gust_length_s,
        1.0 if env.gust_shape == "hold" else 0.0,
        env.gust_vertical_mps,
        env.gust_horizontal_mps,
    )
    return W, start


def fly_compiled(cfg: Config, *, clock: Callable[[], float] = time.perf_counter) -> RunResult:
    """Fly ``cfg`` as ``runner.run(cfg, with_faults(EmbeddedLink(cfg), cfg))`` does,
    compiled (module notes).

    Parameters
    ----------
    cfg
        The run's configuration.
    clock
        Wall clock in seconds, for the reported wall time only.
    """
    wall0 = clock()
    env, sc, sim = cfg.environment, cfg.scenario, cfg.sim
    af = truth_of(cfg.airframe, cfg.truth)
    n_sub = sim.substeps
    dt_s = sim.control_dt_s / n_sub
    P = plant_constants(af, env)
    p0 = initial_plant_state(cfg)
    pl = np.zeros(_PL_SIZE)
    pl[:6] = (p0.x_m, p0.alt_m, p0.u_mps, p0.w_mps, p0.pitch_rad, p0.q_radps)
    pl[_GROUND] = 1.0 if p0.on_ground else 0.0
    pl[_HW] = env.headwind_mps  # the plant's first wind: the config's, uniform
    s0 = (*(float(v) for v in pl[:6]), bool(p0.on_ground))
    pl[_F : _F + 9] = forces_kernel(s0, 0.0, 0.0, False, 0.0, pl[_HW], 0.0, 0.0, P)
    W, gust_start = _wind_numbers(cfg)
    if gust_start is not None:
        pl[_G_ON], pl[_G_T0] = 1.0, gust_start
    rng_turb = np.random.default_rng(env.seed)
    if W[2] > 0.0:  # WindField's draws: the filter's start, then four per physics step
        alt0 = sc.landing_alt_m if sc.name == "landing" else 0.0
        v0 = sc.landing_u_mps if sc.name == "landing" else 0.0
        start = rng_turb.standard_normal((1, 4))
        turb = Dryden(env.w20_mps, af.span_m, np.array([alt0]), np.array([v0]), start)
        pl[_TB_U], pl[_TB_W20] = turb.x_u[0], turb.w20_mps[0]
        pl[_TB_W0], pl[_TB_W1], pl[_TB_W2] = turb.x_w[0]
    errors = StateErrors(cfg.sensors)
    S = (
        1.0 if errors.active else 0.0,
        1.0 if errors.noisy else 0.0,
        float(errors.latency_us),
        *(float(v) for v in errors.sigmas),
    )
    E = kept_loops(cfg)
    t = tables(cfg, estimate_of(cfg.airframe, cfg.estimate), env)
    mem = new_memory()
    summary = SummaryBuilder(cfg)
    run_acc = np.zeros(_RUN_ACC_SIZE)
    contacts = np.zeros((MAX_CONTACTS, 6))
    last = np.zeros(11)
    timing = (dt_s, float(round(dt_s * 1e6)), float(n_sub), sc.max_time_s * 1e6, sc.target_alt_m)
    code = mission_kernel(
        mem,
        t.konst,
        t.law_airframe,
        t.gains,
        t.path,
        t.limits,
        t.check,
        P,
        timing,
        S,
        E,
        fault_numbers(cfg),
        W,
        rng_turb,
        np.random.default_rng(cfg.sensors.seed),
        link_generators(cfg),
        stall_alphas(af.cl0, af.cl_alpha_per_rad, af.cl_max),
        pl,
        np.zeros((MAX_DELAYED, _D_SIZE)),
        new_channels(),
        np.zeros((2, MAX_IN_FLIGHT, Q_MSG + 11)),
        np.zeros(LK_SIZE),
        np.zeros(CMD_SIZE),
        contacts,
        summary.acc,
        run_acc,
        last,
    )
    if code == OUT_OF_BUFFER:  # past this engine's buffers: the single flight
        return run(cfg, with_faults(EmbeddedLink(cfg), cfg), clock=clock)
    return _judge(cfg, mem, summary, run_acc, contacts, last, code, clock() - wall0)


def _judge(
    cfg: Config,
    mem: np.ndarray,
    summary: SummaryBuilder,
    run_acc: np.ndarray,
    contacts: np.ndarray,
    last: np.ndarray,
    code: int,
    wall_s: float,
) -> RunResult:
    """The run judged as the runner judges it, from what :func:`mission_kernel` kept."""
    summary.contacts = [
        ContactEvent(EVENT_KINDS[int(c[0])], int(c[1]), *(float(v) for v in c[2:]))
        for c in contacts[: int(run_acc[_N_CONTACTS])]
    ]
    if summary.acc[Acc.HAS_T]:
        x, alt, gs, climb, u, pitch, q, airspeed, alpha = (float(v) for v in last[1:10])
        summary.last = VehicleState(  # w is not kept: no figure reads it
            timestamp_us=int(last[0]),
            x_m=x,
            alt_m=alt,
            ground_speed_mps=gs,
            climb_rate_mps=climb,
            u_mps=u,
            w_mps=0.0,
            pitch_rad=pitch,
            q_radps=q,
            airspeed_mps=airspeed,
            alpha_rad=alpha,
            on_ground=bool(last[10]),
        )
    if run_acc[_PLAN_HAS]:
        summary.plan(float(run_acc[_PLAN_FIRST]))
        summary.plan(float(run_acc[_PLAN_LAST]))
    summary.go_arounds = int(mem[Mem.GO_AROUNDS])
    completed, reason = False, "time limit reached"
    if code == ENDED:
        if mem[Mem.ABORTED] > 0.0:  # the last decision was the one that ended it
            reason = f"{ABORTED_PREFIX}: {abort_words(cfg, mem)}"
        else:
            reason, completed = f"{cfg.scenario.name} complete", True
    return judged_run(summary, cfg, wall_s, int(run_acc[_STEPS]), completed, reason)
