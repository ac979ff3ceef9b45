"""The link faults, one implementation for both hosts: one direction's loss, bursts, latency
and jitter (:func:`offer_of`, :func:`take_of`), the outage (:func:`outage_now_of`) and its
trigger (:func:`watch_of`), as kernels on arrays, with the numbers they read
(:func:`fault_numbers`, :func:`watch_numbers`).

Two hosts call them. :class:`~fw_offboard.links.faults.FaultyLink` (Python, around any
link) keeps its messages by sequence number beside the queue and counts what was injected
for the event log; the compiled mission (:mod:`fw_offboard.links.embedded_batch`) keeps
its messages in the queue's rows. Each host makes the random draws of a message itself, in
the documented order, from the same six generators (:func:`link_generators`): the
compiled mission with :func:`draws_of`, FaultyLink with numpy, because numba takes a
generator handed over from Python at about 20 us a call, more than a control period's
budget for the rest of the link.
"""

from __future__ import annotations

import numpy as np

from fw_offboard.airframe import estimate_of, stall_speed_mps
from fw_offboard.config import (
    TRIGGER_EVENTS,
    Config,
    LinkFaults,
    trigger_height_m,
    trigger_time_s,
)
from fw_offboard.controller_tables import ST_ALT, ST_AS, ST_CLIMB, ST_GROUND, ST_T
from fw_offboard.jit import inlined_kernel

# One link direction (``chan`` rows): Gilbert state, next sequence number, last taken, queued.
C_BAD, C_SEQ, C_LAST, C_N, C_SIZE = range(5)
# Queue rows: arrival us, sequence number, then the message (a state tuple or a command).
Q_ARRIVAL, Q_SEQ, Q_MSG = 0, 1, 2
# The link's own state (``lk``): outage start known, its time, in an outage; the trigger
# watch (first time known, its time, a previous state, its altitude, fired); the embedded
# link's last command known (it is in ``kept``); the link time now.
(
    L_HAS_START,
    L_START,
    L_IN_OUTAGE,
    L_T0_HAS,
    L_T0,
    L_PREV_HAS,
    L_PREV_ALT,
    L_FIRED,
    L_HAS_CMD,
    L_NOW,
    LK_SIZE,
) = range(11)
# A command as the link carries it: timestamp, thrust, tau, pitch-rate setpoint, pitch setpoint.
CMD_SIZE = 5
# Trigger watch codes (:func:`watch_numbers`).
WATCH_NONE, WATCH_TIME, WATCH_ROTATION, WATCH_HEIGHT = 0, 1, 2, 3
# What became of a message offered (:func:`offer_of`): on its way, lost in an outage, lost
# (independent), lost in a burst; or the queue had no row for it (the host's queue is short).
SENT, IN_OUTAGE, LOST, BURST, QUEUE_FULL = 0, 1, 2, 3, -1


def faults_on(f: LinkFaults) -> bool:
    """Whether ``f`` injects anything."""
    outage = f.outage_s > 0.0 and f.outage_at != ""
    return f.loss_prob > 0 or f.burst_loss_prob > 0 or f.latency_s > 0 or f.jitter_s > 0 or outage


@inlined_kernel
def draws_of(rngs, d, F):
    """A message's draws in direction ``d`` (from ``rngs[3 d:3 d + 3]``: loss, burst, jitter),
    each only when its fault is on: (u_loss, u_burst, jitter s)."""
    u_loss = rngs[3 * d].random() if F[1] > 0.0 else 1.0
    u_burst = rngs[3 * d + 1].random() if F[2] > 0.0 else 0.0
    jitter_s = rngs[3 * d + 2].uniform(-F[6], F[6]) if F[6] > 0.0 else 0.0
    return u_loss, u_burst, jitter_s


@inlined_kernel
def offer_of(chan, q, d, now, msg, outage, F, u_loss, u_burst, jitter_s):
    """Send ``msg`` (a tuple of floats, kept in its queue row) in direction
    ``d`` at ``now`` with the message's draws: the Gilbert chain stepped, then on its way
    (``SENT``) or lost (``IN_OUTAGE``, ``LOST``, ``BURST``, in that precedence);
    ``QUEUE_FULL`` when the queue has no row left."""
    c = chan[d]
    lost = F[1] > 0.0 and u_loss < F[1]
    if F[2] > 0.0:
        bad = u_burst >= F[4] if c[C_BAD] > 0.0 else u_burst < F[3]
        c[C_BAD] = 1.0 if bad else 0.0
    delay_s = F[5]
    if F[6] > 0.0:
        delay_s += jitter_s
    seq = c[C_SEQ]
    if outage or lost or c[C_BAD] > 0.0:
        c[C_SEQ] = seq + 1.0
        return IN_OUTAGE if outage else LOST if lost else BURST
    n = int(c[C_N])
    if n >= q.shape[1] - 1:  # the last row is take_of's
        return QUEUE_FULL
    c[C_SEQ] = seq + 1.0
    delay_us = round(delay_s * 1e6)
    q[d, n, Q_ARRIVAL] = now + (delay_us if delay_us > 0 else 0)
    q[d, n, Q_SEQ] = seq
    for k in range(len(msg)):
        q[d, n, Q_MSG + k] = msg[k]
    c[C_N] = n + 1
    return SENT


@inlined_kernel
def _move_row(q, d, dst, src):
    """Queue row ``src`` of direction ``d`` copied onto row ``dst``, element by element (a
    slice copy allocates, and the compiled mission allocates nothing)."""
    for j in range(q.shape[2]):
        q[d, dst, j] = q[d, src, j]


@inlined_kernel
def take_of(chan, q, d, now):
    """The newest message of direction ``d`` arrived by ``now`` and newer than the last one
    taken: (its queue row, moved to the end, or -1; how many arrived messages were dropped as
    stale). What has not arrived stays queued, in order."""
    c = chan[d]
    n = int(c[C_N])
    newest, newest_seq, arrived = -1, -1.0, 0
    for r in range(n):
        if q[d, r, Q_ARRIVAL] <= now:
            arrived += 1
            if q[d, r, Q_SEQ] > newest_seq:
                newest, newest_seq = r, q[d, r, Q_SEQ]
    if newest < 0:
        return -1, 0
    kept = q.shape[1] - 1  # the taken one's row: the last, free since the queue is shorter
    _move_row(q, d, kept, newest)
    w = 0
    for r in range(n):
        if q[d, r, Q_ARRIVAL] > now:
            if w != r:
                _move_row(q, d, w, r)
            w += 1
    c[C_N] = w
    if newest_seq <= c[C_LAST]:
        return -1, arrived  # stale: a newer one was taken before
    c[C_LAST] = newest_seq
    return kept, arrived - 1


@inlined_kernel
def pass_through_of(chan, d):
    """A message of direction ``d`` that gets through at once, whatever the faults (the
    first state): taken, and its sequence number used."""
    chan[d, C_LAST] = chan[d, C_SEQ]
    chan[d, C_SEQ] += 1.0


@inlined_kernel
def outage_now_of(lk, chan, F):
    """Whether the link is in its outage at the link time ``lk[L_NOW]``; as one starts, what
    is on its way in both directions is lost (``chan``'s queues emptied)."""
    now = lk[L_NOW]
    on = lk[L_HAS_START] > 0.0 and lk[L_START] <= now < lk[L_START] + F[7]
    if on and lk[L_IN_OUTAGE] == 0.0:
        chan[0, C_N] = 0.0
        chan[1, C_N] = 0.0
    lk[L_IN_OUTAGE] = 1.0 if on else 0.0
    return on


@inlined_kernel
def watch_of(lk, st, code, at_us, height_m, vr_mps):
    """The trigger watch (:func:`watch_numbers`' ``code, at_us, height_m, vr_mps``) given the
    next measured state ``st`` (a
    :func:`~fw_offboard.controller_tables.state_tuple`): True at the one where the trigger happens,
    once."""
    prev_has, prev_alt = lk[L_PREV_HAS] > 0.0, lk[L_PREV_ALT]
    lk[L_PREV_HAS], lk[L_PREV_ALT] = 1.0, st[ST_ALT]
    if lk[L_T0_HAS] == 0.0:
        lk[L_T0_HAS], lk[L_T0] = 1.0, st[ST_T]
    if lk[L_FIRED] > 0.0:
        return False
    hit = False
    if code == WATCH_TIME:
        hit = st[ST_T] - lk[L_T0] >= at_us
    elif code == WATCH_ROTATION:
        hit = st[ST_GROUND] > 0.0 and st[ST_AS] >= vr_mps
    elif code == WATCH_HEIGHT:
        hit = prev_has and prev_alt > height_m >= st[ST_ALT] and st[ST_CLIMB] < 0.0
    if hit:
        lk[L_FIRED] = 1.0
    return hit


def watch_numbers(
    trigger: str, cfg: Config, key: str = "link.outage_at"
) -> tuple[float, float, float, float]:
    """What :func:`watch_of` watches for: (code, time us after the first state, height m,
    rotation speed m/s).

    Events (``fw_offboard.config.TRIGGER_EVENTS``): "rotation", on the ground at an airspeed
    >= ``reference.vr_frac`` x the law's stall speed; "short_final", "flare" and
    "mid_flare", descending (climb rate < 0) through their height
    (:func:`~fw_offboard.config.trigger_height_m`). A time counts from the first state; ""
    never happens.

    Parameters
    ----------
    trigger
        The trigger.
    cfg
        For the law's stall speed and the flare height.
    key
        The config key, for the error message of a bad trigger.

    Raises
    ------
    ConfigError
        ``trigger`` is neither a time, an event nor "".
    """
    at_s = trigger_time_s(key, trigger)
    vr = cfg.reference.vr_frac * stall_speed_mps(
        estimate_of(cfg.airframe, cfg.estimate), cfg.environment
    )
    if at_s is not None:
        return float(WATCH_TIME), float(round(at_s * 1e6)), 0.0, vr
    if trigger == "rotation":
        return float(WATCH_ROTATION), 0.0, 0.0, vr
    if trigger in TRIGGER_EVENTS:
        return float(WATCH_HEIGHT), 0.0, trigger_height_m(cfg, trigger), vr
    return float(WATCH_NONE), 0.0, 0.0, vr


def new_channels() -> np.ndarray:
    """Both link directions before the first message (nothing taken yet: -1)."""
    chan = np.zeros((2, C_SIZE))
    chan[:, C_LAST] = -1.0
    return chan


def fault_numbers(cfg: Config) -> tuple[float, ...]:
    """The link faults' numbers (``F``): on, loss, burst, P(good -> bad), P(bad -> good),
    latency s, jitter s, outage us, then the outage's trigger (:func:`watch_numbers`)."""
    f = cfg.link
    on = faults_on(f)
    pi, r = f.burst_loss_prob, 1.0 / f.burst_length_mean
    watch = (float(WATCH_NONE), 0.0, 0.0, 0.0)
    if on and f.outage_s > 0.0:
        watch = watch_numbers(f.outage_at, cfg)
    return (
        1.0 if on else 0.0,
        f.loss_prob,
        f.burst_loss_prob,
        r * pi / (1.0 - pi),
        r,
        f.latency_s,
        f.jitter_s,
        float(round(f.outage_s * 1e6)),
        *watch,
    )


def link_generators(cfg: Config) -> tuple[np.random.Generator, ...]:
    """The link's six generators: loss, burst and jitter of the states, then of the
    setpoints."""
    seeds = np.random.SeedSequence(cfg.link.seed).spawn(6)
    return tuple(np.random.default_rng(s) for s in seeds)
