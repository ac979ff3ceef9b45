"""The link faults of :mod:`fw_offboard.links.faults` as kernels, for the compiled mission
(:mod:`fw_offboard.links.embedded_batch`): one direction's loss, bursts, latency and
jitter (:func:`offer_of`, :func:`take_of`), the outage (:func:`outage_now_of`) and its
trigger (:func:`watch_of`), each in the order :class:`~fw_offboard.links.faults.Channel`,
:class:`~fw_offboard.links.faults.FaultyLink` and
:class:`~fw_offboard.links.faults.TriggerWatch` take their steps (their equality is
``tests/test_embedded_batch.py``'s), with the numbers and generators they need.
"""

from __future__ import annotations

import numpy as np

from fw_offboard.config import Config
from fw_offboard.jit import kernel
from fw_offboard.links.faults import TriggerWatch, faults_on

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
# Trigger watch codes (``F`` tuple).
WATCH_NONE, WATCH_TIME, WATCH_ROTATION, WATCH_HEIGHT = 0, 1, 2, 3


@kernel
def offer_of(chan, q, d, now, msg, outage, F, rngs):
    """Channel.offer of ``msg`` (a tuple) at ``now``: the draws (from direction ``d``'s loss,
    burst and jitter generators in ``rngs``), then on its way or lost."""
    c = chan[d]
    lost = F[1] > 0.0 and rngs[3 * d].random() < F[1]
    if F[2] > 0.0:
        u = rngs[3 * d + 1].random()
        bad = u >= F[4] if c[C_BAD] > 0.0 else u < F[3]
        c[C_BAD] = 1.0 if bad else 0.0
    delay_s = F[5]
    if F[6] > 0.0:
        delay_s += rngs[3 * d + 2].uniform(-F[6], F[6])
    seq = c[C_SEQ]
    c[C_SEQ] = seq + 1.0
    if outage or lost or c[C_BAD] > 0.0:
        return True
    n = int(c[C_N])
    if n >= q.shape[1] - 1:  # the last row is _take's
        return False
    delay_us = round(delay_s * 1e6)
    q[d, n, Q_ARRIVAL] = now + (delay_us if delay_us > 0 else 0)
    q[d, n, Q_SEQ] = seq
    for k in range(len(msg)):
        q[d, n, Q_MSG + k] = msg[k]
    c[C_N] = n + 1
    return True


@kernel
def take_of(chan, q, d, now):
    """Channel.take: the queue row (moved to the end) of the newest message arrived by
    ``now`` and newer than the last taken, or -1."""
    c = chan[d]
    n = int(c[C_N])
    newest, newest_seq = -1, -1.0
    for r in range(n):
        if q[d, r, Q_ARRIVAL] <= now and q[d, r, Q_SEQ] > newest_seq:
            newest, newest_seq = r, q[d, r, Q_SEQ]
    if newest < 0:
        return -1
    kept = q.shape[1] - 1  # the taken one's row: the last, free since the queue is shorter
    q[d, kept] = q[d, newest]
    w = 0
    for r in range(n):  # what has not arrived stays, in order
        if q[d, r, Q_ARRIVAL] > now:
            if w != r:
                q[d, w] = q[d, r]
            w += 1
    c[C_N] = w
    if newest_seq <= c[C_LAST]:
        return -1  # stale: a newer one was taken before
    c[C_LAST] = newest_seq
    return kept


@kernel
def outage_now_of(lk, chan, F):
    """FaultyLink._outage_now at the link time ``lk``'s caller gave (drops what is on its
    way when an outage starts)."""
    now = lk[L_NOW]
    on = lk[L_HAS_START] > 0.0 and lk[L_START] <= now < lk[L_START] + F[7]
    if on and lk[L_IN_OUTAGE] == 0.0:
        chan[0, C_N] = 0.0
        chan[1, C_N] = 0.0
    lk[L_IN_OUTAGE] = 1.0 if on else 0.0
    return on


@kernel
def watch_of(lk, st, F):
    """TriggerWatch.update with the measured state ``st``: True where the trigger happens."""
    prev_has, prev_alt = lk[L_PREV_HAS] > 0.0, lk[L_PREV_ALT]
    lk[L_PREV_HAS], lk[L_PREV_ALT] = 1.0, st[2]
    if lk[L_T0_HAS] == 0.0:
        lk[L_T0_HAS], lk[L_T0] = 1.0, st[0]
    if lk[L_FIRED] > 0.0:
        return False
    code = F[8]
    hit = False
    if code == WATCH_TIME:
        hit = st[0] - lk[L_T0] >= F[9]
    elif code == WATCH_ROTATION:
        hit = st[10] > 0.0 and st[8] >= F[11]
    elif code == WATCH_HEIGHT:
        h = F[10]
        hit = prev_has and prev_alt > h >= st[2] and st[4] < 0.0
    if hit:
        lk[L_FIRED] = 1.0
    return hit


def new_channels() -> np.ndarray:
    """Both link directions before the first message (nothing taken yet: -1)."""
    chan = np.zeros((2, C_SIZE))
    chan[:, C_LAST] = -1.0
    return chan


def fault_numbers(cfg: Config) -> tuple[float, ...]:
    """The link faults' numbers for :func:`mission_kernel` (``F``)."""
    f = cfg.link
    on = faults_on(f)
    pi, r = f.burst_loss_prob, 1.0 / f.burst_length_mean
    watch, at_us, height, vr = WATCH_NONE, 0.0, 0.0, 0.0
    if on and f.outage_s > 0.0:
        w = TriggerWatch(f.outage_at, cfg)
        vr = w.vr_mps
        if w.at_us is not None:
            watch, at_us = WATCH_TIME, float(w.at_us)
        elif w.event == "rotation":
            watch = WATCH_ROTATION
        elif w.event is not None:
            watch, height = WATCH_HEIGHT, w.height_m[w.event]
    return (
        1.0 if on else 0.0,
        f.loss_prob,
        f.burst_loss_prob,
        r * pi / (1.0 - pi),
        r,
        f.latency_s,
        f.jitter_s,
        float(round(f.outage_s * 1e6)),
        float(watch),
        at_us,
        height,
        vr,
    )


def link_generators(cfg: Config) -> tuple[np.random.Generator, ...]:
    """FaultyLink's six generators: loss, burst and jitter of the states, then of the
    setpoints."""
    seeds = np.random.SeedSequence(cfg.link.seed).spawn(6)
    return tuple(np.random.default_rng(s) for s in seeds)
