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
"""

from __future__ import annotations

from dataclasses import astuple, dataclass
from typing import Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

from fw_offboard.airframe import estimate_of, stall_speed_mps
from fw_offboard.config import TRIGGER_EVENTS, Config, LinkFaults, trigger_time_s
from fw_offboard.links import Link
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState

#: How often (link time) the tally of injected faults is logged while it changes.
TALLY_EVERY_S = 5.0
#: "short_final" is descending through this height.
SHORT_FINAL_M = 5.0

M = TypeVar("M")


@runtime_checkable
class HoldingLink(Protocol):
    """A link whose plant can fly one control period on the inputs in force."""

    def hold(self) -> None: ...


def faults_on(f: LinkFaults) -> bool:
    """Whether ``f`` injects anything."""
    outage = f.outage_s > 0.0 and f.outage_at != ""
    return f.loss_prob > 0 or f.burst_loss_prob > 0 or f.latency_s > 0 or f.jitter_s > 0 or outage


def with_faults(link: Link, cfg: Config) -> Link:
    """``link`` behind ``cfg.link``'s faults, or ``link`` itself when there are none."""
    return FaultyLink(link, cfg) if faults_on(cfg.link) else link


class TriggerWatch:
    """When a :data:`~fw_offboard.config.Trigger` happens, seen in successive states.

    Events (``fw_offboard.config.TRIGGER_EVENTS``): "rotation", on the ground at an
    airspeed >= ``reference.vr_frac`` x the law's stall speed; "short_final", "flare" and
    "mid_flare", descending (climb rate < 0) through :data:`SHORT_FINAL_M`,
    ``reference.flare_height_m`` and half of it. A time counts from the first state.
    Each trigger fires once.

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
        at_s = trigger_time_s(key, trigger)
        self.at_us = None if at_s is None else round(at_s * 1e6)
        self.event = trigger if trigger in TRIGGER_EVENTS else None
        af = estimate_of(cfg.airframe, cfg.estimate)
        self.vr_mps = cfg.reference.vr_frac * stall_speed_mps(af, cfg.environment)
        flare = cfg.reference.flare_height_m
        self.height_m = {"short_final": SHORT_FINAL_M, "flare": flare, "mid_flare": flare / 2}
        self.t0_us: int | None = None
        self.prev: VehicleState | None = None
        self.fired_us: int | None = None

    def update(self, st: VehicleState) -> bool:
        """Take the next state; True at the one where the trigger happens (once)."""
        prev, self.prev = self.prev, st
        if self.t0_us is None:
            self.t0_us = st.timestamp_us
        if self.fired_us is not None:
            return False
        if self.at_us is not None:
            hit = st.timestamp_us - self.t0_us >= self.at_us
        elif self.event == "rotation":
            hit = st.on_ground and st.airspeed_mps >= self.vr_mps
        elif self.event is not None:
            h = self.height_m[self.event]
            hit = prev is not None and prev.alt_m > h >= st.alt_m and st.climb_rate_mps < 0.0
        else:
            hit = False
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
    """One direction of the link: loss, bursts and latency of its messages.

    Parameters
    ----------
    faults : LinkFaults
        Probabilities, burst length, latency and jitter.
    rngs : tuple of 3 numpy Generators
        For the independent loss, the burst chain and the jitter.
    """

    def __init__(self, faults: LinkFaults, rngs: tuple[np.random.Generator, ...]) -> None:
        self.f = faults
        self.rng_loss, self.rng_burst, self.rng_jitter = rngs
        pi, r = faults.burst_loss_prob, 1.0 / faults.burst_length_mean
        self.p_bad = r * pi / (1.0 - pi)
        self.p_good = r
        self.bad = False
        self.counts = Counts()
        self._queue: list[tuple[int, int, M]] = []  # (arrival us, seq, message)
        self._seq = 0
        self._last_seq = -1

    def offer(self, now_us: int, msg: M, outage: bool = False) -> bool:
        """Send ``msg`` at ``now_us``; returns whether it is on its way (not lost)."""
        f, c = self.f, self.counts
        c.sent += 1
        lost = f.loss_prob > 0.0 and self.rng_loss.random() < f.loss_prob
        if f.burst_loss_prob > 0.0:
            u = self.rng_burst.random()
            self.bad = u >= self.p_good if self.bad else u < self.p_bad
        delay_s = f.latency_s
        if f.jitter_s > 0.0:
            delay_s += self.rng_jitter.uniform(-f.jitter_s, f.jitter_s)
        if outage:
            c.outage += 1
        elif lost:
            c.lost += 1
        elif self.bad:
            c.burst += 1
        else:
            arrival = now_us + max(round(delay_s * 1e6), 0)
            self._queue.append((arrival, self._seq, msg))
            self._seq += 1
            return True
        self._seq += 1
        return False

    def take(self, now_us: int) -> M | None:
        """The newest message arrived by ``now_us`` and newer than the last taken, or None."""
        arrived = [m for m in self._queue if m[0] <= now_us]
        if not arrived:
            return None
        self._queue = [m for m in self._queue if m[0] > now_us]
        newest = max(arrived, key=lambda m: m[1])
        fresh = newest[1] > self._last_seq
        self.counts.stale += len(arrived) - (1 if fresh else 0)
        if not fresh:
            return None
        self._last_seq = newest[1]
        return newest[2]

    def pass_through(self) -> None:
        """Count a message that gets through at once, whatever the faults (the first state)."""
        self.counts.sent += 1
        self._last_seq = self._seq
        self._seq += 1

    def drop_pending(self) -> int:
        """Lose what is still on its way (an outage); returns how many."""
        n, self._queue = len(self._queue), []
        self.counts.outage += n
        return n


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
        seeds = np.random.SeedSequence(f.seed).spawn(6)
        rngs = tuple(np.random.default_rng(s) for s in seeds)
        self.states: Channel[VehicleState] = Channel(f, rngs[:3])
        self.setpoints: Channel[Command] = Channel(f, rngs[3:])
        self.watch = TriggerWatch(f.outage_at, cfg) if f.outage_s > 0.0 else None
        self.outage_us = round(f.outage_s * 1e6)
        self.outage_start_us: int | None = None
        self.outages = 0
        self.now_us = 0
        self.last: VehicleState | None = None
        self._events: list[EventRecord] = []
        self._in_outage = False
        self._outage_counts = (0, 0)
        self._received = False
        self._tally_us: int | None = None
        self._tallied = self.tally_key()  # no tally until something was injected

    # --- outages --------------------------------------------------------------------------

    def _outage_now(self) -> bool:
        start = self.outage_start_us
        on = start is not None and start <= self.now_us < start + self.outage_us
        if on and not self._in_outage:
            self._outage_counts = (self.states.counts.outage, self.setpoints.counts.outage)
            self.states.drop_pending()
            self.setpoints.drop_pending()
            self.outages += 1
            at = self.faults.outage_at
            self._event("WARNING", f"link fault: outage of {self.faults.outage_s:g} s at {at}")
        elif self._in_outage and not on:
            n_st = self.states.counts.outage - self._outage_counts[0]
            n_sp = self.setpoints.counts.outage - self._outage_counts[1]
            self._event("INFO", f"link fault: outage over ({n_st} states, {n_sp} setpoints lost)")
        self._in_outage = on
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
        if self.watch is not None and self.watch.update(st) and self.outage_start_us is None:
            self.outage_start_us = st.timestamp_us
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
