"""The embedded flight compiled whole: the runner loop over the embedded plant, one mission
per kernel call, for campaigns.

:func:`fly_compiled` flies what ``runner.run(cfg, EmbeddedLink(cfg))`` flies and returns the
same :class:`~fw_offboard.runner.RunResult`, bit for bit (``tests/test_embedded_batch.py``),
at a fraction of the cost: the loop, the controller
(:func:`~fw_offboard.controller_core.controller_step`), the plant
(:func:`~sim_plant.dynamics_core.advance_kernel`), the wind (mean profile, Dryden, gust) and
the summary's running figures are one numba kernel (:func:`mission_kernel`) calling the
kernels the single flight calls. Python builds the inputs, draws the turbulence noise from
the run's seed, and judges the result with :class:`~fw_offboard.summary.SummaryBuilder`.

What it flies: the embedded plant with its rate-driven pitch (no elevator), perfect state
measurement and a perfect link. A run whose config has sensor errors or link faults
(:func:`compiled`) is not for this engine: campaigns fly those through the single-flight
path. No logs are written: ``fw-offboard campaign replay`` flies a row again with them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from fw_offboard.airframe import stall_alphas, stall_speed_mps, truth_of
from fw_offboard.config import Config, trigger_time_s
from fw_offboard.controller import UnifiedController
from fw_offboard.controller_core import (
    WHY_TAKEOFF,
    Mem,
    controller_done,
    controller_step,
    decision_words,
    state_tuple,
)
from fw_offboard.jit import kernel
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.links.faults import faults_on
from fw_offboard.records import ContactEvent, Phase
from fw_offboard.runner import RunResult, judged_run, run
from fw_offboard.state import VehicleState
from fw_offboard.summary import Acc, SummaryBuilder, observe_of
from fw_offboard.verdict import ABORTED_PREFIX
from sim_plant.dryden import Dryden, dryden_step
from sim_plant.dynamics import plant_constants
from sim_plant.dynamics_core import EVENT_KINDS, advance_kernel, forces_kernel
from sim_plant.observe import initial_plant_state
from sim_plant.wind import SHORT_FINAL_M, gust_value_of, mean_headwind_of

#: Contact events a mission keeps (lift-offs, touchdowns, stops, tail strikes); a run with
#: more is flown again by the single-flight path.
MAX_CONTACTS = 4096

#: Gust start events (``Wind`` tuple): none or a time, rotation speed, a height crossed.
_GUST_NONE, _GUST_ROTATION, _GUST_HEIGHT = 0, 1, 2

# The run's own figures (``run_acc``); the summary's are SummaryBuilder's (``acc``).
_PLAN_HAS, _PLAN_FIRST, _PLAN_LAST, _STEPS, _N_CONTACTS, _RUN_ACC_SIZE = range(6)
#: Why :func:`mission_kernel` returned: the scenario ended, the time ran out, or (the run is
#: then flown by the single-flight path) the contact list or the turbulence noise ran out.
ENDED, TIME_LIMIT, CONTACTS_FULL, NOISE_SHORT = 0, 1, 2, 3


def compiled(cfg: Config) -> bool:
    """True when :func:`fly_compiled` flies ``cfg`` as the single flight would: no sensor
    errors, no link faults."""
    sensors = cfg.sensors
    return (
        not faults_on(cfg.link)
        and sensors.latency_s == 0.0
        and (sensors.noise_scale <= 0.0 or not _any_sigma(cfg))
    )


def _any_sigma(cfg: Config) -> bool:
    s = cfg.sensors
    sigmas = (
        s.alt_sigma_m,
        s.speed_sigma_mps,
        s.airspeed_sigma_mps,
        s.pitch_sigma_rad,
        s.q_sigma_radps,
        s.climb_rate_sigma_mps,
    )
    return any(v > 0.0 for v in sigmas)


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
def _wind(t_s, alt, on_ground, airspeed, dt_s, W, gust, x_u, x_w, w20, z, row, buf, out):
    """The wind of one physics step: WindField.sample's order (profile, turbulence, gust)."""
    head = mean_headwind_of(W[0], W[1] > 0.0, alt)
    up = 0.0
    q_g = 0.0
    if W[2] > 0.0:
        buf[0], buf[1] = alt, airspeed
        dryden_step(x_u, x_w, buf[0:1], buf[1:2], dt_s, z[row : row + 1], w20, W[3], out)
        head -= out[0, 0]  # u_g: air moving along +x, a tailwind
        up -= out[0, 1]
        q_g = out[0, 2]
    if W[4] > 0.0:
        if gust[0] == 0.0 and W[6] != _GUST_NONE:
            if W[6] == _GUST_ROTATION:
                hit = on_ground and airspeed >= W[8]
            else:
                hit = gust[2] > 0.0 and gust[3] > W[7] >= alt and not on_ground
            if hit:
                gust[0], gust[1] = 1.0, t_s
        if gust[0] > 0.0:
            g = gust_value_of(t_s - gust[1], W[9], W[10] > 0.0)
            head += g * W[12]
            up += g * W[11]
    gust[2], gust[3] = 1.0, alt
    return head, up, q_g


@kernel
def mission_kernel(
    mem,
    st0,
    K,
    A,
    G,
    R,
    L,
    chk,
    P,
    plant0,
    timing,
    W,
    gust,
    x_u,
    x_w,
    w20,
    z,
    stall_a,
    acc,
    run_acc,
    contacts,
    last,
):
    """Fly one mission from measured state ``st0`` (the plant's first, perfect) to its end.

    ``timing`` is (physics dt s, physics dt us, substeps, max time us, target altitude m);
    ``W`` the wind's numbers and ``gust`` its state; ``x_u``, ``x_w``, ``w20`` the Dryden
    filter (one aircraft) and ``z`` its noise, row 0 first; ``stall_a`` the truth's stall
    angles. Fills ``acc`` (:attr:`~fw_offboard.summary.SummaryBuilder.acc`), ``run_acc`` (the
    plans, steps and contacts counted), ``contacts`` and ``last`` (the last measured state);
    returns ``ENDED``, ``TIME_LIMIT``, ``CONTACTS_FULL`` or ``NOISE_SHORT``.
    """
    dt_s, dt_us, n_sub, max_us, target_alt = timing
    s = plant0
    t_us = 0.0
    hw, up, qg = W[0], 0.0, 0.0
    f = forces_kernel(s, 0.0, 0.0, False, 0.0, hw, up, qg, P)
    st = st0
    row = 0
    buf = np.empty(2)
    out = np.empty((1, 3))
    first_t = st0[0]
    while True:
        (
            thrust,
            tau,
            _q_sp,
            _pitch_sp,
            _u_d,
            _u_d_dot,
            _pitch_d,
            _q_d,
            _q_d_dot,
            e1,
            e2,
            e3,
            _thrust_cmd,
            _law_tau,
            saturated,
            phase,
            changed,
            _decided,
        ) = controller_step(mem, st, K, A, G, R, L, chk)
        # the period's record: the truth now, with the forces the command applies from it
        rec_alpha = forces_kernel(s, thrust, tau, False, 0.0, hw, up, qg, P)[1]
        rec_ground, rec_pitch, rec_alt = s[6], s[4], s[1]
        for i in range(n_sub):
            t0 = t_us
            if W[2] > 0.0 and row >= z.shape[0]:
                return NOISE_SHORT
            hw, up, qg = _wind(
                t0 * 1e-6, s[1], s[6], f[0], dt_s, W, gust, x_u, x_w, w20, z, row, buf, out
            )
            if W[2] > 0.0:
                row += 1
            s, _T, n_ev, ev, f_end = advance_kernel(s, thrust, tau, False, 0.0, dt_s, hw, up, qg, P)
            if i == n_sub - 1:
                f = f_end
            for j in range(n_ev):
                e = ev[j]
                ts = t0 + round(e[1] * 1e6)
                if not _record_contact(contacts, run_acc, e[0], ts, e[5], e[4], e[3], e[2]):
                    return CONTACTS_FULL
            t_us = t0 + dt_us
        # SummaryBuilder.observe, with the plant record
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
            target_alt,
            stall_a,
        )
        if phase == Phase.APPROACH and changed:  # a new approach: its plan
            if run_acc[_PLAN_HAS] == 0.0:
                run_acc[_PLAN_FIRST] = mem[Mem.PATH + 6]
            run_acc[_PLAN_HAS], run_acc[_PLAN_LAST] = 1.0, mem[Mem.PATH + 6]
        run_acc[_STEPS] += 1.0
        if controller_done(mem, K):
            return ENDED
        if st[0] - first_t >= max_us:
            return TIME_LIMIT
        # the next measurement: the plant's state now, perfectly
        st = (t_us, s[0], s[1], f[8], f[7], s[2], s[4], s[5], f[0], f[1], 1.0 if s[6] else 0.0)


def _wind_numbers(cfg: Config) -> tuple[tuple[float, ...], np.ndarray]:
    """The wind's numbers for :func:`mission_kernel` and its gust state."""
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
    gust = np.zeros(4)  # started, start time s, has a last height, last height m
    if start is not None:
        gust[0], gust[1] = 1.0, start
    return W, gust


def fly_compiled(cfg: Config, *, clock: Callable[[], float] = time.perf_counter) -> RunResult:
    """Fly ``cfg`` as ``runner.run(cfg, EmbeddedLink(cfg))`` does, compiled (module notes).

    Raises
    ------
    ValueError
        ``cfg`` has sensor errors or link faults (:func:`compiled` is False).
    """
    if not compiled(cfg):
        raise ValueError("sensor errors and link faults are flown by the single-flight path")
    wall0 = clock()
    env, sc, sim = cfg.environment, cfg.scenario, cfg.sim
    af = truth_of(cfg.airframe, cfg.truth)
    n_sub = sim.substeps
    dt_s = sim.control_dt_s / n_sub
    p0 = initial_plant_state(cfg)
    plant0 = (
        *(float(v) for v in (p0.x_m, p0.alt_m, p0.u_mps, p0.w_mps, p0.pitch_rad, p0.q_radps)),
        bool(p0.on_ground),
    )
    P = plant_constants(af, env)
    hw0 = env.headwind_mps
    f0 = forces_kernel(plant0, 0.0, 0.0, False, 0.0, hw0, 0.0, 0.0, P)
    first = VehicleState(
        0,
        p0.x_m,
        p0.alt_m,
        f0[8],
        f0[7],
        p0.u_mps,
        p0.w_mps,
        p0.pitch_rad,
        p0.q_radps,
        f0[0],
        f0[1],
        p0.on_ground,
    )
    controller = UnifiedController(cfg, first)
    W, gust = _wind_numbers(cfg)
    steps_max = math.ceil(sc.max_time_s / sim.control_dt_s) + 2
    x_u, x_w, w20 = np.zeros(1), np.zeros((1, 3)), np.zeros(1)
    z = np.zeros((0, 4))
    if W[2] > 0.0:  # WindField's draws: the filter's start, then four per physics step
        rng = np.random.default_rng(env.seed)
        alt0 = sc.landing_alt_m if sc.name == "landing" else 0.0
        v0 = sc.landing_u_mps if sc.name == "landing" else 0.0
        turb = Dryden(
            env.w20_mps, af.span_m, np.array([alt0]), np.array([v0]), rng.standard_normal((1, 4))
        )
        x_u, x_w, w20 = turb.x_u, turb.x_w, turb.w20_mps
        z = rng.standard_normal((steps_max * n_sub, 4))
    summary = SummaryBuilder(cfg)
    run_acc = np.zeros(_RUN_ACC_SIZE)
    contacts = np.zeros((MAX_CONTACTS, 6))
    last = np.zeros(11)
    if controller.path is not None:
        run_acc[_PLAN_HAS] = 1.0
        run_acc[_PLAN_FIRST] = run_acc[_PLAN_LAST] = controller.path.touchdown_x_m
    timing = (dt_s, float(round(dt_s * 1e6)), n_sub, sc.max_time_s * 1e6, sc.target_alt_m)
    K, A, G, R, L, chk = controller.kernel_tables
    code = mission_kernel(
        controller.memory,
        state_tuple(first),
        K,
        A,
        G,
        R,
        L,
        chk,
        P,
        plant0,
        timing,
        W,
        gust,
        x_u,
        x_w,
        w20,
        z,
        stall_alphas(af.cl0, af.cl_alpha_per_rad, af.cl_max),
        summary.acc,
        run_acc,
        contacts,
        last,
    )
    if code in (CONTACTS_FULL, NOISE_SHORT):  # past this engine's buffers: the scalar loop
        return run(cfg, EmbeddedLink(cfg), clock=clock)
    return _judge(cfg, controller, summary, run_acc, contacts, last, code, clock() - wall0)


def _judge(
    cfg: Config,
    controller: UnifiedController,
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
    mem = controller.memory
    summary.go_arounds = int(mem[Mem.GO_AROUNDS])
    completed, reason = False, "time limit reached"
    if code == ENDED:
        if mem[Mem.ABORTED] > 0.0:  # the last decision was the one that ended it
            why = decision_words(cfg, mem)
            if int(mem[Mem.WHY_KIND]) == WHY_TAKEOFF:
                reason = f"{ABORTED_PREFIX}: rejected take-off: {why}"
            else:
                reason = f"{ABORTED_PREFIX}: approach abandoned ({why}), holding"
        else:
            reason, completed = f"{cfg.scenario.name} complete", True
    return judged_run(summary, cfg, wall_s, int(run_acc[_STEPS]), completed, reason)
