"""Link faults between the controller and the plant (or the socket), injected in-process.

:class:`FaultyLink` is a :class:`~fw_offboard.links.Link` around another one (the embedded
plant, or a MAVLink link) that applies ``cfg.link`` (``real-air.md`` section 5) to the two
directions, each on its own:

- Loss: each message is lost with ``loss_prob`` (independent), or in a two-state Gilbert
  burst: a Good/Bad chain stepped once a message, every message lost in Bad, with
  P(Good -> Bad) = r pi / (1 - pi) and P(Bad -> Good) = r = 1 / ``burst_length_mean``, so
  the long-run share lost is pi = ``burst_loss_prob`` and a burst lasts
  ``burst_length_mean`` messages on average.
- Latency: a message arrives ``latency_s`` + U(-``jitter_s``, +``jitter_s``) (at least 0)
  after it was sent. The receiver takes, at each step, the newest message that has arrived;
  older ones that arrive after a newer one are stale and dropped (so the controller never
  sees time run backwards: its ``dt`` stays >= 0).
- Outage: nothing gets through, in either direction, for ``outage_s`` from ``outage_at``: a
  time in s (from the run's first state) or an event seen in the measured states
  (:class:`TriggerWatch`).

Time is the link's: the timestamp of the newest state the inner link gave (the plant's sim
time, or the autopilot's clock), never the wall clock. A message is delivered at the first
control step at or after its arrival, so latencies show at the control period's
granularity. What the controller and the plant see when nothing new arrives:

- a state lost or late: the controller is given the previous state again (same
  timestamp), or, later, the late one;
- a setpoint lost or late: the plant keeps the last setpoint (the embedded link's
  ``hold()`` flies it as PX4 does, through the rate loop on the pitch rate of now; so does
  a command computed on a state that was lost or late); over MAVLink nothing is sent (PX4
  keeps the last setpoint, and after COM_OF_LOSS_T flies its offboard-loss failsafe, which
  the MAVLink link reports as leaving OFFBOARD).

The very first state always gets through (the runner needs it to start). All randomness is
``np.random.default_rng`` seeded from ``link.seed``: six streams (loss, burst, jitter; per
direction), each drawn once a message when its fault is on. What was injected goes into
the event log (:meth:`FaultyLink.drain_events`): each outage as it starts and ends, and a
tally of the counts every :data:`TALLY_EVERY_S` of link time when it changed and at the
run's end (the runner's last ``drain_events``, the one after its last ``receive``).

The model itself is :mod:`fw_offboard.links.faults_core`'s kernels, which the compiled
mission calls too; this module hosts them around a link: the queues and the link's state
in arrays, the messages on their way by sequence number, the counts and the events.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass
from typing import Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

from fw_offboard.config import Config
from fw_offboard.controller_tables import state_tuple
from fw_offboard.links import Link
from fw_offboard.links.faults_core import (
    BURST,
    C_LAST,
    C_N,
    C_SEQ,
    IN_OUTAGE,
    L_HAS_START,
    L_IN_OUTAGE,
    L_NOW,
    L_START,
    LK_SIZE,
    LOST,
    Q_MSG,
    Q_SEQ,
    SENT,
    WATCH_NONE,
    fault_numbers,
    faults_on,
    link_generators,
    new_channels,
    offer_of,
    outage_now_of,
    pass_through_of,
    take_of,
    watch_numbers,
    watch_of,
)
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState

#: How often (link time) the tally of injected faults is logged while it changes.
TALLY_EVERY_S = 5.0
#: Queue rows a direction starts with (it grows when a long latency needs more).
QUEUE_ROWS = 16
#: What a queue row carries of a message here: nothing (one unused number; the message is
#: kept by its sequence number).
NO_MSG = (0.0,)

M = TypeVar("M")

__all__ = ["Counts", "FaultyLink", "TriggerWatch", "faults_on", "with_faults"]


@runtime_checkable
class HoldingLink(Protocol):
    """A link whose plant can fly one control period on the inputs in force."""

    def hold(self) -> None: ...


def with_faults(link: Link, cfg: Config) -> Link:
    """``link`` behind ``cfg.link``'s faults, or ``link`` itself when there are none."""
    return FaultyLink(link, cfg) if faults_on(cfg.link) else link


class TriggerWatch:
    """When a :data:`~fw_offboard.config.Trigger` happens, seen in successive states: the
    kernel :func:`~fw_offboard.links.faults_core.watch_of` on its own state (what it watches
    for: :func:`~fw_offboard.links.faults_core.watch_numbers`). Each trigger fires once.

    Parameters
    ----------
    trigger : str
        The trigger ("" never).
    cfg : Config
        For the law's stall speed and the flare height.
    key : str
        The config key, for the error message of a bad trigger.
    """

    def __init__(self, trigger: str, cfg: Config, key: str = "link.outage_at") -> None:
        self.numbers = watch_numbers(trigger, cfg, key)
        #: The time of the state the trigger fired at, None before.
        self.fired_us: int | None = None
        self._lk = np.zeros(LK_SIZE)

    def update(self, st: VehicleState) -> bool:
        """Take the next state; True at the one where the trigger happens (once)."""
        if self.numbers[0] == WATCH_NONE:
            return False
        hit = bool(watch_of(self._lk, state_tuple(st), *self.numbers))
        if hit:
            self.fired_us = st.timestamp_us
        return hit


@dataclass
class Counts:
    """What one direction's faults did (messages)."""

    sent: int = 0
    lost: int = 0  # independent loss
    burst: int = 0  # Gilbert bursts
    outage: int = 0  # in an outage
    stale: int = 0  # arrived with or after a newer one (jitter): dropped
    held: int = 0  # steps with nothing new: previous state again / last command kept

    def text(self) -> str:
        """One line of the counts."""
        return (
            f"{self.sent} sent, {self.lost} lost, {self.burst} lost in bursts, "
            f"{self.outage} lost in outages, {self.stale} stale, {self.held} steps held"
        )


class Channel(Generic[M]):
    """One direction of the link: loss, bursts and latency of its messages
    (:func:`~fw_offboard.links.faults_core.offer_of` and ``take_of`` on the link's queues),
    with the messages on their way kept by sequence number and what happened counted.

    Parameters
    ----------
    link : FaultyLink
        The link whose queues (``chan``, ``q``) and numbers (``F``) it uses.
    d : int
        Its direction: 0 the states, 1 the setpoints.
    rngs : tuple of 3 numpy Generators
        For the independent loss, the burst chain and the jitter.
    """

    def __init__(self, link: FaultyLink, d: int, rngs: tuple[np.random.Generator, ...]) -> None:
        self.link, self.d = link, d
        self.rng_loss, self.rng_burst, self.rng_jitter = rngs
        self.counts = Counts()
        self._msgs: dict[int, M] = {}  # on their way, by sequence number

    def offer(self, now_us: int, msg: M, outage: bool = False) -> bool:
        """Send ``msg`` at ``now_us``; returns whether it is on its way (not lost)."""
        link, c = self.link, self.counts
        F = link.F
        c.sent += 1
        # the draws of faults_core.draws_of, made here (see faults_core's notes)
        u_loss = self.rng_loss.random() if F[1] > 0.0 else 1.0
        u_burst = self.rng_burst.random() if F[2] > 0.0 else 0.0
        jitter_s = self.rng_jitter.uniform(-F[6], F[6]) if F[6] > 0.0 else 0.0
        if link.chan[self.d, C_N] >= link.q.shape[1] - 1:
            link.grow_queues()
        seq = int(link.chan[self.d, C_SEQ])
        got = offer_of(
            link.chan, link.q, self.d, float(now_us), NO_MSG, outage, F, u_loss, u_burst, jitter_s
        )
        if got == SENT:
            self._msgs[seq] = msg
            return True
        if got == IN_OUTAGE:
            c.outage += 1
        elif got == LOST:
            c.lost += 1
        elif got == BURST:
            c.burst += 1
        return False

    def take(self, now_us: int) -> M | None:
        """The newest message arrived by ``now_us`` and newer than the last taken, or None."""
        link = self.link
        row, stale = take_of(link.chan, link.q, self.d, float(now_us))
        self.counts.stale += stale
        if row < 0:
            return None
        msg = self._msgs[int(link.q[self.d, row, Q_SEQ])]
        last = link.chan[self.d, C_LAST]
        self._msgs = {k: m for k, m in self._msgs.items() if k > last}  # the rest never come
        return msg

    def pass_through(self) -> None:
        """Count a message that gets through at once, whatever the faults (the first state)."""
        self.counts.sent += 1
        pass_through_of(self.link.chan, self.d)

    def dropped(self, n: int) -> None:
        """Count the ``n`` messages an outage took from the queue as it started."""
        self.counts.outage += n
        self._msgs = {}


class FaultyLink:
    """A :class:`~fw_offboard.links.Link` with ``cfg.link``'s faults (module notes).

    Parameters
    ----------
    inner : Link
        The link that carries the messages (embedded plant or MAVLink).
    cfg : Config
        ``cfg.link`` (the faults) and what the events need (:class:`TriggerWatch`).
    """

    def __init__(self, inner: Link, cfg: Config) -> None:
        self.inner = inner
        f = self.faults = cfg.link
        #: The faults' numbers, the two directions' queues and the link's state, as the
        #: kernels of faults_core take them.
        self.F = fault_numbers(cfg)
        self.chan = new_channels()
        self.q = np.zeros((2, QUEUE_ROWS, Q_MSG + len(NO_MSG)))
        self.lk = np.zeros(LK_SIZE)
        rngs = link_generators(cfg)
        self.states: Channel[VehicleState] = Channel(self, 0, rngs[:3])
        self.setpoints: Channel[Command] = Channel(self, 1, rngs[3:])
        self.watch = TriggerWatch(f.outage_at, cfg) if f.outage_s > 0.0 else None
        self.outages = 0
        self.now_us = 0
        self.last: VehicleState | None = None
        self._events: list[EventRecord] = []
        self._outage_counts = (0, 0)
        self._received = False
        self._tally_us: int | None = None
        self._tallied = self.tally_key()  # no tally until something was injected
        self._warm_up()

    def _warm_up(self) -> None:
        """Load the kernels now, on scratch arrays: ``fly`` wraps a real-time link, whose
        first control step must not be the one that loads (or compiles) them."""
        chan, q, lk = new_channels(), np.zeros_like(self.q), np.zeros(LK_SIZE)
        offer_of(chan, q, 0, 0.0, NO_MSG, False, self.F, 1.0, 0.0, 0.0)
        take_of(chan, q, 0, 0.0)
        pass_through_of(chan, 1)
        lk[L_NOW] = float(self.now_us)
        outage_now_of(lk, chan, self.F)
        if self.watch is not None:
            watch_of(lk, (0.0,) * 11, *self.watch.numbers)

    @property
    def outage_start_us(self) -> int | None:
        """When the outage started (link time), None before it."""
        return int(self.lk[L_START]) if self.lk[L_HAS_START] > 0.0 else None

    def grow_queues(self) -> None:
        """Twice the queue rows (a latency of many control periods keeps many on their way)."""
        self.q = np.concatenate([self.q, np.zeros_like(self.q)], axis=1)

    # --- outages --------------------------------------------------------------------------

    def _outage_now(self) -> bool:
        was = self.lk[L_IN_OUTAGE] > 0.0
        pending = (int(self.chan[0, C_N]), int(self.chan[1, C_N]))
        self.lk[L_NOW] = self.now_us
        on = bool(outage_now_of(self.lk, self.chan, self.F))
        if on and not was:
            self._outage_counts = (self.states.counts.outage, self.setpoints.counts.outage)
            self.states.dropped(pending[0])
            self.setpoints.dropped(pending[1])
            self.outages += 1
            at = self.faults.outage_at
            self._event("WARNING", f"link fault: outage of {self.faults.outage_s:g} s at {at}")
        elif was and not on:
            n_st = self.states.counts.outage - self._outage_counts[0]
            n_sp = self.setpoints.counts.outage - self._outage_counts[1]
            self._event("INFO", f"link fault: outage over ({n_st} states, {n_sp} setpoints lost)")
        return on

    def _event(self, level: str, text: str) -> None:
        self._events.append(EventRecord(self.now_us, level, text))

    # --- the Link protocol ----------------------------------------------------------------

    def receive(self) -> VehicleState:
        """The newest state that got through by now; the previous one if none did."""
        st = self.inner.receive()
        self.now_us = st.timestamp_us
        self._received = True
        if self._tally_us is None:
            self._tally_us = self.now_us  # the first tally after TALLY_EVERY_S
        if self.watch is not None and self.watch.update(st) and self.lk[L_HAS_START] == 0.0:
            self.lk[L_HAS_START], self.lk[L_START] = 1.0, st.timestamp_us
        outage = self._outage_now()
        if self.last is None:  # the first state always gets through
            self.states.pass_through()
            self.last = st
            return st
        self.states.offer(self.now_us, st, outage)
        got = self.states.take(self.now_us)
        if got is None:
            self.states.counts.held += 1
            return self.last
        self.last = got
        return got

    def send(self, command: Command) -> None:
        """Send ``command`` through the faults; deliver the newest command arrived by now."""
        self.setpoints.offer(self.now_us, command, self._outage_now())
        got = self.setpoints.take(self.now_us)
        if got is not None:
            self.inner.send(got)
            return
        self.setpoints.counts.held += 1
        if isinstance(self.inner, HoldingLink):
            self.inner.hold()  # the plant keeps the last command; over MAVLink: nothing sent

    def plant_record(self) -> PlantRecord | None:
        """The inner link's plant record."""
        return self.inner.plant_record()

    def drain_contacts(self) -> list[ContactEvent]:
        """The inner link's contact events (truth, not through the faults)."""
        return self.inner.drain_contacts()

    def drain_events(self) -> list[EventRecord]:
        """The inner link's events, the outages, and the tally of injected faults."""
        out = self.inner.drain_events()
        end = not self._received  # no state since the last drain: the run's last drain
        self._received = False
        t = self._tally_us
        due = t is not None and self.now_us - t >= TALLY_EVERY_S * 1e6
        counts = self.tally_key()
        if (due or end) and counts != self._tallied:
            self._tallied, self._tally_us = counts, self.now_us
            self._event("INFO", self.tally())
        out.extend(self._events)
        self._events = []
        return out

    def tally_key(self) -> tuple[int, ...]:
        """All counts but those sent (a tally is logged when one of them changed)."""
        s, p = astuple(self.states.counts)[1:], astuple(self.setpoints.counts)[1:]
        return (*s, *p, self.outages)

    def tally(self) -> str:
        """The tally of what was injected so far, one line."""
        return (
            f"link faults: states {self.states.counts.text()}; "
            f"setpoints {self.setpoints.counts.text()}; {self.outages} outage(s)"
        )

    def close(self) -> None:
        """Close the inner link."""
        self.inner.close()
