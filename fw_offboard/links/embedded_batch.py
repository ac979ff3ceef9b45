"""The embedded flight compiled whole: the runner loop over the embedded plant, one mission
per kernel call, for campaigns.

:func:`fly_compiled` flies what ``runner.run(cfg, with_faults(EmbeddedLink(cfg), cfg))``
flies and returns the same :class:`~fw_offboard.runner.RunResult`, bit for bit
(``tests/test_embedded_batch.py``), at a fraction of the cost: the loop, the controller
(:func:`~fw_offboard.controller_core.controller_step`), the plant
(:func:`~sim_plant.dynamics_core.advance_kernel`), the wind (mean profile, Dryden, gust),
the measurement (:mod:`sim_plant.state_errors`: noise, latency), the link faults
(:mod:`fw_offboard.links.faults`: loss, bursts, latency, outages, and PX4's way of flying a
kept setpoint) and the summary's running figures
(:func:`~fw_offboard.summary_observe.observe_of`) are one numba kernel
(:func:`mission_kernel`) calling the kernels the single flight calls, in its order; the
plant side's kernels are in :mod:`fw_offboard.links.embedded_core`. Python builds the inputs
and the run's random generators (seeded as the single flight seeds them; the kernel draws
from them in the single flight's order, and numba's generators give numpy's numbers, bit for
bit), and judges the result with :class:`~fw_offboard.summary.SummaryBuilder`.
:func:`fly_compiled_all` flies many runs so, in passes (their inputs, their kernels, their
judging), which is how a campaign's batch flies them.

What it flies: the embedded plant with its rate-driven pitch (no elevator), which is what
campaigns fly. A run that outgrows the kernel's buffers (more than :data:`MAX_CONTACTS`
contact events, a latency buffer past :data:`MAX_DELAYED`, more messages in flight than
:data:`MAX_IN_FLIGHT`) is flown again by the single-flight path. No logs are written:
``fw-offboard campaign replay`` flies a row again with them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fw_offboard.airframe import estimate_of, stall_alpha_rad, truth_of
from fw_offboard.config import Config
from fw_offboard.controller_core import controller_step
from fw_offboard.controller_phase import controller_done, controller_start
from fw_offboard.controller_tables import Mem, abort_words, new_memory, tables
from fw_offboard.jit import OneSignature, kernel, uncounted_kernel
from fw_offboard.links.embedded import EmbeddedLink, kept_loops
from fw_offboard.links.embedded_core import (
    D_SIZE,
    H_ALT,
    H_GROUND,
    H_IN_T,
    H_IN_TAU,
    H_PITCH,
    H_T_US,
    RA_N_CONTACTS,
    RA_PLAN_FIRST,
    RA_PLAN_HAS,
    RA_PLAN_LAST,
    RA_SIZE,
    RA_STEPS,
    measure_of,
    new_host,
    period_of,
    sensor_numbers,
)
from fw_offboard.links.faults import with_faults
from fw_offboard.links.faults_core import (
    CMD_SIZE,
    L_HAS_CMD,
    L_HAS_START,
    L_NOW,
    L_START,
    LK_SIZE,
    Q_MSG,
    draws_of,
    fault_numbers,
    link_generators,
    new_channels,
    offer_of,
    outage_now_of,
    pass_through_of,
    take_of,
    watch_of,
)
from fw_offboard.records import ContactEvent, Phase
from fw_offboard.runner import RunResult, judged_run, run
from fw_offboard.state import VehicleState
from fw_offboard.summary import SummaryBuilder
from fw_offboard.summary_observe import Acc, observe_of
from fw_offboard.verdict import ABORTED_PREFIX
from sim_plant.dynamics import plant_constants
from sim_plant.dynamics_core import EVENT_KINDS

#: Contact events a mission keeps (lift-offs, touchdowns, stops, tail strikes).
MAX_CONTACTS = 4096
#: Physics steps of truth the sensor latency keeps.
MAX_DELAYED = 1024
#: Messages on their way in one direction of a faulty link.
MAX_IN_FLIGHT = 256

#: Why :func:`mission_kernel` returned: the scenario ended, the time ran out, or (the run is
#: then flown by the single-flight path) one of its buffers ran out.
ENDED, TIME_LIMIT, OUT_OF_BUFFER = 0, 1, 2


@uncounted_kernel
def mission_body(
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
    """:func:`mission_kernel`'s body, compiled without reference counts
    (:func:`~fw_offboard.jit.uncounted_kernel`)."""
    faulty = F[0] > 0.0
    ok, st = measure_of(pl, S, delayed, rng_sensors)
    if not ok:
        return OUT_OF_BUFFER
    lk[L_NOW] = st[0]
    if faulty:
        if watch_of(lk, st, F[8], F[9], F[10], F[11]) and lk[L_HAS_START] == 0.0:
            lk[L_HAS_START], lk[L_START] = 1.0, st[0]
        outage_now_of(lk, chan, F)
        pass_through_of(chan, 0)  # the first state always gets through
    for k in range(11):
        last[k] = st[k]
    controller_start(mem, st, K)
    if mem[Mem.HAS_PATH] > 0.0:
        run_acc[RA_PLAN_HAS] = 1.0
        run_acc[RA_PLAN_FIRST] = run_acc[RA_PLAN_LAST] = mem[Mem.PATH + 6]
    first_t = st[0]
    no_cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
    while True:
        out = controller_step(mem, st, K, A, G, R, L, chk)
        thrust, tau = out.thrust, out.tau
        cmd = (st[0], thrust, tau, out.q_sp, out.pitch_sp)
        rec_ground, rec_pitch, rec_alt = pl[H_GROUND] > 0.0, pl[H_PITCH], pl[H_ALT]
        deliver = True
        if faulty:  # FaultyLink.send
            outage = outage_now_of(lk, chan, F)
            u_loss, u_burst, jitter = draws_of(rngs_link, 1, F)
            if offer_of(chan, q, 1, lk[L_NOW], cmd, outage, F, u_loss, u_burst, jitter) < 0:
                return OUT_OF_BUFFER
            r, _stale = take_of(chan, q, 1, lk[L_NOW])
            deliver = r >= 0
            if deliver:
                c = q[1, r]
                cmd = (c[Q_MSG], c[Q_MSG + 1], c[Q_MSG + 2], c[Q_MSG + 3], c[Q_MSG + 4])
        if deliver:  # EmbeddedLink.send
            lk[L_HAS_CMD] = 1.0
            for k in range(CMD_SIZE):
                kept[k] = cmd[k]
            follow = cmd[0] < pl[H_T_US]  # computed on an older state
            thrust, tau = cmd[1], cmd[2]
        elif lk[L_HAS_CMD] > 0.0:  # EmbeddedLink.hold: the last command kept
            follow = True
            cmd = (kept[0], kept[1], kept[2], kept[3], kept[4])
        else:  # nothing yet: the inputs in force
            follow = False
            cmd, thrust, tau = no_cmd, pl[H_IN_T], pl[H_IN_TAU]
        ok, rec_alpha = period_of(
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
            out.phase,
            out.e1,
            out.e2,
            out.e3,
            out.saturated,
            st[2],
            T[4],
            stall_a,
        )
        if out.phase == Phase.APPROACH and out.changed:  # a new approach: its plan
            if run_acc[RA_PLAN_HAS] == 0.0:
                run_acc[RA_PLAN_FIRST] = mem[Mem.PATH + 6]
            run_acc[RA_PLAN_HAS], run_acc[RA_PLAN_LAST] = 1.0, mem[Mem.PATH + 6]
        run_acc[RA_STEPS] += 1.0
        if controller_done(mem, K):
            return ENDED
        if st[0] - first_t >= T[3]:
            return TIME_LIMIT
        ok, got = measure_of(pl, S, delayed, rng_sensors)  # FaultyLink.receive / EmbeddedLink's
        if not ok:
            return OUT_OF_BUFFER
        if faulty:
            lk[L_NOW] = got[0]
            if watch_of(lk, got, F[8], F[9], F[10], F[11]) and lk[L_HAS_START] == 0.0:
                lk[L_HAS_START], lk[L_START] = 1.0, got[0]
            outage = outage_now_of(lk, chan, F)
            u_loss, u_burst, jitter = draws_of(rngs_link, 0, F)
            if offer_of(chan, q, 0, got[0], got, outage, F, u_loss, u_burst, jitter) < 0:
                return OUT_OF_BUFFER
            r, _stale = take_of(chan, q, 0, got[0])
            if r >= 0:
                m = q[0, r, Q_MSG:]
                st = (m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10])
        else:
            st = got


@kernel
def mission_kernel(*args):  # type: ignore[no-untyped-def]
    """Fly one mission, from the first measurement to its end, as the runner flies
    ``with_faults(EmbeddedLink(cfg), cfg)``.

    ``args`` are :func:`mission_body`'s, in its order: ``mem`` is the controller's memory
    (empty), ``K`` ... ``chk`` its tables; ``P`` the plant's constants; ``T`` (physics dt s,
    physics dt us, substeps, max time us, target altitude m); ``S`` the sensor errors
    (active, noisy, latency us, six sigmas); ``E`` the kept-setpoint loops (attitude mode,
    attitude and rate time constants, rate limits up and down, tau limit); ``F`` the link
    faults (on, loss, burst, P(bad), P(good), latency, jitter, outage us, watch code, at us,
    height, rotation speed); ``W`` the wind (its gust's and Dryden filters' state are in
    ``pl``); ``rng_turb``, ``rng_sensors`` and ``rngs_link`` the generators the single
    flight draws from (turbulence; sensor noise; the link's six streams), drawn from in its
    order; ``stall_a`` the truth's stall angles; ``pl`` ... ``kept`` the plant host's
    (:mod:`~fw_offboard.links.embedded_core`), the measurement's and the link's state. Fills
    ``contacts``, ``acc`` (:attr:`~fw_offboard.summary.SummaryBuilder.acc`), ``run_acc`` and
    ``last`` (the last state given to the controller); returns ``ENDED``, ``TIME_LIMIT`` or
    ``OUT_OF_BUFFER``.

    Compiled with reference counts, around :func:`mission_body`: numba's unboxing of each
    generator takes a reference that only a counted kernel's wrapper gives back, so an
    uncounted kernel called from Python would keep every run's generators alive.
    """
    return mission_body(*args)


#: :func:`mission_kernel` as :func:`fly_compiled` calls it: it builds each argument the same
#: way every run, so numba types them once per process (:class:`~fw_offboard.jit.OneSignature`).
_MISSION = OneSignature(mission_kernel)


#: Stand-ins for the generators of sensors without noise and of a link without faults: the
#: kernel draws from those only when they are on (``S[1]``, ``F[0]``), and building the
#: seven a run would cost more than a tenth of a millisecond. The equality tests fly both.
_NEVER_DRAWN = tuple(np.random.default_rng(0) for _ in range(6))


@dataclass(frozen=True, slots=True)
class _Prepared:
    """A run made ready for :func:`mission_kernel`: its config, the kernel's arguments up to
    the plant host's state (``head``), and the arrays it fills that the judging reads."""

    cfg: Config
    head: tuple[Any, ...]
    summary: SummaryBuilder
    run_acc: np.ndarray
    last: np.ndarray

    @property
    def mem(self) -> np.ndarray:
        """The controller's memory (the kernel's first argument)."""
        return self.head[0]  # type: ignore[no-any-return]


def _prepare(cfg: Config) -> _Prepared:
    """The run's inputs, as the single flight builds them (its generators seeded alike)."""
    env, sc, sim = cfg.environment, cfg.scenario, cfg.sim
    af = truth_of(cfg.airframe, cfg.truth)
    n_sub = sim.substeps
    dt_s = sim.control_dt_s / n_sub
    P = plant_constants(af, env)
    pl, W, rng_turb = new_host(cfg, P, af)
    t = tables(cfg, estimate_of(cfg.airframe, cfg.estimate), env)
    mem = new_memory()
    timing = (dt_s, float(round(dt_s * 1e6)), float(n_sub), sc.max_time_s * 1e6, sc.target_alt_m)
    S, F = sensor_numbers(cfg), fault_numbers(cfg)
    head = (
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
        kept_loops(cfg),
        F,
        W,
        rng_turb,
        np.random.default_rng(cfg.sensors.seed) if S[1] > 0.0 else _NEVER_DRAWN[0],
        link_generators(cfg) if F[0] > 0.0 else _NEVER_DRAWN,
        stall_alpha_rad(af),
        pl,
    )
    return _Prepared(cfg, head, SummaryBuilder(cfg, af), np.zeros(RA_SIZE), np.zeros(11))


def _fly(p: _Prepared) -> tuple[int, np.ndarray]:
    """Fly a prepared run: :func:`mission_kernel`'s code and the contact events it kept (the
    buffers only the kernel reads are made here and dropped after it)."""
    contacts = np.zeros((MAX_CONTACTS, 6))
    code = _MISSION(
        *p.head,
        np.zeros((MAX_DELAYED, D_SIZE)),
        new_channels(),
        np.zeros((2, MAX_IN_FLIGHT, Q_MSG + 11)),
        np.zeros(LK_SIZE),
        np.zeros(CMD_SIZE),
        contacts,
        p.summary.acc,
        p.run_acc,
        p.last,
    )
    return int(code), contacts[: int(p.run_acc[RA_N_CONTACTS])].copy()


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
    return fly_compiled_all([cfg], clock=clock)[0]


#: Runs a pass of :func:`fly_compiled_all` takes at a time: enough for its Python to stay
#: warm, few enough that a batch of any size holds only this many runs' inputs (~7 KiB each).
PASS_RUNS = 64


def fly_compiled_all(
    cfgs: Sequence[Config], *, clock: Callable[[], float] = time.perf_counter
) -> list[RunResult]:
    """Fly each of ``cfgs`` as :func:`fly_compiled` does, in passes over up to
    :data:`PASS_RUNS` runs at a time: their inputs, then their kernels, then their judging.

    The same flights and results as one run after another (each run is its own: its
    generators, arrays and summary). In passes, the Python of a batch's runs is not each
    run's alone between two kernels, which leave the caches cold: about 15 % less time a run
    on this project's 2-core test machine (``docs/campaigns.md``).

    Parameters
    ----------
    cfgs
        The runs' configurations.
    clock
        Wall clock in seconds, for the reported wall times only (each run's: its inputs and
        its kernel, as :func:`fly_compiled` reports it).
    """
    results: list[RunResult] = []
    for first in range(0, len(cfgs), PASS_RUNS):
        results.extend(_passes(cfgs[first : first + PASS_RUNS], clock))
    return results


def _passes(cfgs: Sequence[Config], clock: Callable[[], float]) -> list[RunResult]:
    """:func:`fly_compiled_all` over one pass's runs."""
    wall = [0.0] * len(cfgs)
    prepared = []
    for i, cfg in enumerate(cfgs):
        t0 = clock()
        prepared.append(_prepare(cfg))
        wall[i] += clock() - t0
    flown = []
    for i, p in enumerate(prepared):
        t0 = clock()
        flown.append(_fly(p))
        wall[i] += clock() - t0
    results = []
    for i, (p, (code, contacts)) in enumerate(zip(prepared, flown, strict=True)):
        if code == OUT_OF_BUFFER:  # past this engine's buffers: the single flight
            results.append(run(p.cfg, with_faults(EmbeddedLink(p.cfg), p.cfg), clock=clock))
            continue
        results.append(_judge(p, contacts, code, wall[i]))
    return results


def _judge(p: _Prepared, contacts: np.ndarray, code: int, wall_s: float) -> RunResult:
    """The run judged as the runner judges it, from what :func:`mission_kernel` kept
    (``contacts``: its contact events)."""
    cfg, mem, summary, run_acc, last = p.cfg, p.mem, p.summary, p.run_acc, p.last
    summary.contacts = [
        ContactEvent(EVENT_KINDS[int(c[0])], int(c[1]), *(float(v) for v in c[2:]))
        for c in contacts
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
    if run_acc[RA_PLAN_HAS]:
        summary.plan(float(run_acc[RA_PLAN_FIRST]))
        summary.plan(float(run_acc[RA_PLAN_LAST]))
    summary.go_arounds = int(mem[Mem.GO_AROUNDS])
    completed, reason = False, "time limit reached"
    if code == ENDED:
        if mem[Mem.ABORTED] > 0.0:  # the last decision was the one that ended it
            reason = f"{ABORTED_PREFIX}: {abort_words(cfg, mem)}"
        else:
            reason, completed = f"{cfg.scenario.name} complete", True
    return judged_run(summary, cfg, wall_s, int(run_acc[RA_STEPS]), completed, reason)
