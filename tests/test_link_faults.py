"""Link faults between the controller and the plant (``link.*``): loss, bursts, latency with
jitter, outages at a time or an event; the embedded run and ``fly`` against fw-sim on the
harness. Exact, sim time only."""

import argparse
import itertools
import json
from collections.abc import Callable

import numpy as np
import pytest

from fw_offboard.airframe import estimate_of, stall_speed_mps
from fw_offboard.config import load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.links.faults import FaultyLink, TriggerWatch, faults_on, with_faults
from fw_offboard.logs.ulog_read import read_ulog
from fw_offboard.records import EventRecord
from fw_offboard.runner import run
from fw_offboard.state import Command, VehicleState
from sim_plant.server import ServerOptions
from tests.harness import LINK_ADDR, Harness
from tests.harness import fly as fly_on_harness

PERIOD_US = 20_000


def _state(t_us: int, alt: float = 10.0, climb: float = 0.0, v: float = 5.7, ground=False):
    return VehicleState(t_us, 0.0, alt, v, climb, v, 0.0, 0.0, 0.0, v, 0.0, ground)


class FakeLink:
    """A vehicle stepped one control period per ``send`` or ``hold``: ``profile(k)`` is the
    k-th state's (alt, climb, airspeed, on_ground)."""

    def __init__(self, profile: Callable[[int], tuple] | None = None) -> None:
        self.k = 0
        self.profile = profile or (lambda k: (10.0, 0.0, 5.7, False))
        self.sent: list[tuple[int, Command]] = []  # (time applied, command)
        self.holds: list[int] = []

    def receive(self) -> VehicleState:
        alt, climb, v, ground = self.profile(self.k)
        return _state(self.k * PERIOD_US, alt, climb, v, ground)

    def send(self, command: Command) -> None:
        self.sent.append((self.k * PERIOD_US, command))
        self.k += 1

    def hold(self) -> None:
        self.holds.append(self.k * PERIOD_US)
        self.k += 1

    def plant_record(self):
        return None

    def drain_contacts(self):
        return []

    def drain_events(self) -> list[EventRecord]:
        return []

    def close(self) -> None:
        pass


class NoHoldLink(FakeLink):
    """As a MAVLink link: no ``hold``; a step without a send still passes."""

    hold = None  # type: ignore[assignment]

    def receive(self) -> VehicleState:
        st = super().receive()
        self.k += 1
        return st

    def send(self, command: Command) -> None:
        self.sent.append(((self.k - 1) * PERIOD_US, command))  # at the last state's time


def _fly(link: FaultyLink, n: int) -> list[VehicleState]:
    """The runner's loop without a controller: a command stamped with each state seen."""
    seen = []
    for i in range(n):
        st = link.receive()
        seen.append(st)
        link.send(Command(st.timestamp_us, float(i), 0.0, 0.0, 0.0, 0.0))
    return seen


def _faulty(*sets: str, inner=None) -> tuple[FaultyLink, FakeLink]:
    cfg = load_config(sets=list(sets))
    inner = inner or FakeLink()
    link = with_faults(inner, cfg)
    assert isinstance(link, FaultyLink)
    return link, inner


def test_no_fault_no_wrapper():
    cfg = load_config()
    inner = EmbeddedLink(cfg)
    assert not faults_on(cfg.link) and with_faults(inner, cfg) is inner
    assert not faults_on(load_config(sets=["link.seed=4", "link.outage_s=2"]).link)


def test_independent_loss_share_and_seed():
    link, inner = _faulty("link.loss_prob=0.1", "link.seed=1")
    seen = _fly(link, 5001)
    s, p = link.states.counts, link.setpoints.counts
    assert s.sent == p.sent == 5001
    assert 0.085 <= s.lost / 5000 <= 0.115 and 0.085 <= p.lost / 5001 <= 0.115
    # a lost state: the controller gets the previous one again (same timestamp)
    ts = [st.timestamp_us for st in seen]
    assert all(b >= a for a, b in itertools.pairwise(ts))
    assert sum(b == a for a, b in itertools.pairwise(ts)) == s.held == s.lost
    # a lost setpoint: the plant holds the last command for that period
    assert len(inner.holds) == p.held == p.lost and len(inner.sent) == 5001 - p.lost
    # the same draws as an independent computation from the seed's stream
    rng = np.random.default_rng(np.random.SeedSequence(1).spawn(6)[0])
    lost = rng.random(5000) < 0.1
    assert int(lost.sum()) == s.lost
    again, _ = _faulty("link.loss_prob=0.1", "link.seed=1")
    assert _fly(again, 5001) == seen
    other, _ = _faulty("link.loss_prob=0.1", "link.seed=2")
    assert _fly(other, 5001) != seen


def _runs(lost: list[bool]) -> list[int]:
    out, n = [], 0
    for x in lost:
        if x:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


def test_gilbert_burst_loss_share_and_mean_length():
    link, inner = _faulty("link.burst_loss_prob=0.2", "link.burst_length_mean=5", "link.seed=3")
    seen = _fly(link, 40001)
    s = link.states.counts
    assert 0.18 <= s.burst / 40000 <= 0.22
    ts = [st.timestamp_us for st in seen]
    lost = [b == a for a, b in itertools.pairwise(ts)]
    assert sum(lost) == s.burst
    runs = _runs(lost)
    assert np.mean(runs) == pytest.approx(5.0, rel=0.1)
    assert 0.18 <= link.setpoints.counts.burst / 40001 <= 0.22


def test_latency_with_jitter_states_and_setpoints():
    link, inner = _faulty("link.latency_s=0.05", "link.jitter_s=0.02", "link.seed=4")
    seen = _fly(link, 3000)
    now = [k * PERIOD_US for k in range(3000)]
    ages = [t - st.timestamp_us for t, st in zip(now, seen, strict=True)][10:]
    assert min(ages) >= 30_000 and max(ages) <= 70_000 + PERIOD_US
    ts = [st.timestamp_us for st in seen]
    assert all(b >= a for a, b in itertools.pairwise(ts))  # never backwards: the law's dt >= 0
    assert link.states.counts.stale > 0  # jitter reorders: the older arrivals are dropped
    # a setpoint reaches the plant 30-70 ms (to the control step) after it was sent
    delays = [t_applied - cmd.timestamp_us for t_applied, cmd in inner.sent[5:]]
    # the command's stamp is that of the state it answered, itself 30-70 ms old
    assert min(delays) >= 60_000 and max(delays) <= 2 * (70_000 + PERIOD_US)
    assert link.states.counts.lost == link.setpoints.counts.lost == 0


def test_a_latency_of_many_periods_grows_the_queues_and_delivers_in_order():
    # 1 s at 50 Hz keeps ~50 messages on their way, past the queues' first QUEUE_ROWS (16)
    from fw_offboard.links.faults import QUEUE_ROWS
    from fw_offboard.links.faults_core import C_N

    link, inner = _faulty("link.latency_s=1.0", "link.jitter_s=0.01", "link.seed=6")
    seen = _fly(link, 400)
    assert link.q.shape[1] > QUEUE_ROWS
    now = [k * PERIOD_US for k in range(400)]
    ages = [t - st.timestamp_us for t, st in zip(now, seen, strict=True)][60:]
    assert min(ages) >= 990_000 and max(ages) <= 1_010_000 + PERIOD_US
    ts = [st.timestamp_us for st in seen]
    assert all(b >= a for a, b in itertools.pairwise(ts))
    # every state offered is taken once, dropped as stale, or still on its way
    c = link.states.counts
    on_its_way = int(link.chan[0, C_N])
    assert c.lost == c.burst == c.outage == 0 and c.stale > 0
    assert (len(set(ts)) - 1) + c.stale + on_its_way == c.sent - 1  # the first passes through
    assert on_its_way >= 45  # a second's worth, in the grown queue


def test_latency_delivery_is_exact_without_jitter():
    link, inner = _faulty("link.latency_s=0.05")
    seen = _fly(link, 200)
    for k, st in enumerate(seen):
        assert st.timestamp_us == (0 if k < 3 else (k - 3) * PERIOD_US)  # 50 ms -> 3 periods
    # commands: the first one applied 3 periods after it was sent; held until then
    assert inner.holds == [0, PERIOD_US, 2 * PERIOD_US]
    assert [c.thrust_n for _, c in inner.sent[:3]] == [0.0, 1.0, 2.0]


def _descent(k: int) -> tuple:
    alt = max(10.0 - 0.02 * k, 0.0)  # 1 m/s down at 50 Hz
    return alt, -1.0 if alt > 0 else 0.0, 5.0, alt <= 0.0


@pytest.mark.parametrize("event, height", [("flare", 1.2), ("mid_flare", 0.6), ("short_final", 5)])
def test_outage_at_an_event(event, height):
    link, inner = _faulty("link.outage_s=0.5", f"link.outage_at={event}", inner=FakeLink(_descent))
    seen = _fly(link, 600)
    k_event = next(k for k in range(600) if _descent(k)[0] <= height)
    t_event = k_event * PERIOD_US
    assert link.watch is not None and link.watch.fired_us == t_event
    assert link.outage_start_us == t_event
    during = [st for k, st in enumerate(seen) if t_event <= k * PERIOD_US < t_event + 500_000]
    assert len(during) == 25
    assert all(st == seen[k_event - 1] for st in during)  # no state reaches the controller
    assert seen[k_event + 25].timestamp_us == t_event + 500_000
    assert inner.holds == [t_event + i * PERIOD_US for i in range(25)]  # nor a setpoint
    assert link.states.counts.outage == link.setpoints.counts.outage == 25
    events = link.drain_events()
    texts = [(e.timestamp, e.text) for e in events]
    assert (t_event, f"link fault: outage of 0.5 s at {event}") in texts
    assert (t_event + 500_000, "link fault: outage over (25 states, 25 setpoints lost)") in texts


def test_rotation_and_time_triggers():
    cfg = load_config()
    vr = cfg.reference.vr_frac * stall_speed_mps(
        estimate_of(cfg.airframe, cfg.estimate), cfg.environment
    )
    w = TriggerWatch("rotation", cfg)
    speeds = [0.05 * k for k in range(200)]
    hits = [w.update(_state(k * PERIOD_US, 0.0, 0.0, v, True)) for k, v in enumerate(speeds)]
    assert hits.count(True) == 1 and speeds[hits.index(True)] >= vr > speeds[hits.index(True) - 1]
    w = TriggerWatch("2.5", cfg)
    hits = [w.update(_state(1_000_000 + k * PERIOD_US)) for k in range(300)]
    assert hits.index(True) == 125 and hits.count(True) == 1


def test_outage_at_a_time_over_mavlink_sends_nothing():
    link, inner = _faulty("link.outage_s=1.0", "link.outage_at=2", inner=NoHoldLink())
    _fly(link, 300)
    times = [t for t, _ in inner.sent]
    assert not [t for t in times if 2_000_000 <= t < 3_000_000]
    assert len(times) == 300 - 50


class EventLog:
    def __init__(self) -> None:
        self.events: list[EventRecord] = []

    def write_step(self, *a) -> None:
        pass

    def event(self, e: EventRecord) -> None:
        self.events.append(e)

    def flush(self) -> None:
        pass


def test_embedded_run_logs_the_faults():
    cfg = load_config(
        sets=["scenario.name=takeoff", "scenario.hold_time_s=2", "link.loss_prob=0.1",
              "link.outage_s=0.5", "link.outage_at=rotation", "link.seed=9"]
    )  # fmt: skip
    link = with_faults(EmbeddedLink(cfg), cfg)
    log = EventLog()
    result = run(cfg, link, log)
    assert result.completed
    texts = [e.text for e in log.events]
    assert any(t.startswith("link fault: outage of 0.5 s at rotation") for t in texts)
    tallies = [t for t in texts if t.startswith("link faults: ")]
    assert tallies and tallies[-1] == link.tally()  # the last one is the run's total
    s = link.states.counts
    assert f"states {s.sent} sent, {s.lost} lost" in tallies[-1]
    assert s.lost > 0 and s.outage == 25


def _fly_args(out) -> argparse.Namespace:
    return argparse.Namespace(
        connect="udpin:127.0.0.1:14540", setpoint=None, rate=None, heartbeat_timeout=10.0,
        signing_key=None, out=out,
    )  # fmt: skip


def test_fly_outage_longer_than_com_of_loss_t_gives_fw_sims_failsafe(tmp_path, capsys):
    sets = ["scenario.name=takeoff", "scenario.hold_time_s=60", "link.outage_s=2",
            "link.outage_at=12"]  # fmt: skip
    cfg = load_config(sets=sets)
    h = Harness(cfg, ServerOptions(target=LINK_ADDR, params={"COM_OF_LOSS_T": 1.0}))
    rc = fly_on_harness(_fly_args(tmp_path / "f"), cfg, h)
    shell = h.server.shell
    assert rc != 0
    assert shell.failsafe is not None and not shell.offboard
    assert shell.counters.offboard_losses == 1
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["link_lost_reason"].startswith("autopilot left OFFBOARD")
    assert "failsafe in charge" in summary["safe_action"]
    assert not summary["completed"]
    err = capsys.readouterr().err
    assert "link lost: autopilot left OFFBOARD" in err
    # the last setpoint reached fw-sim just before the outage, none during it, and PX4's
    # failsafe came COM_OF_LOSS_T after that last setpoint (to the physics step, plus the
    # STATUSTEXT's trip to the link)
    logged = {
        m.message: m.timestamp for m in read_ulog(tmp_path / "f" / "flight.ulg").logged_messages
    }
    t_out = logged["link fault: outage of 2 s at 12"]
    t_fs = next(
        t for text, t in logged.items() if text.startswith("autopilot: Failsafe: offboard lost")
    )
    last_sp = shell.last_setpoint_us
    assert last_sp is not None and t_out - 20_000 <= last_sp < t_out
    assert 1_000_000 < t_fs - last_sp <= 1_000_000 + 40_000
    assert any(text.startswith("link faults: states") for text in logged)


def test_fly_short_outage_is_flown_through(tmp_path):
    sets = ["scenario.name=takeoff", "scenario.hold_time_s=5", "link.outage_s=0.5",
            "link.outage_at=12"]  # fmt: skip
    cfg = load_config(sets=sets)
    h = Harness(cfg, ServerOptions(target=LINK_ADDR, params={"COM_OF_LOSS_T": 1.0}))
    assert fly_on_harness(_fly_args(tmp_path / "g"), cfg, h) == 0
    assert h.server.shell.counters.offboard_losses == 0


def _command(t_us: int, q_radps: float, tau: float, cfg) -> Command:
    q_sp = q_radps + cfg.setpoint.rate_time_constant_s * tau
    return Command(t_us, 0.0, 0.0, tau, q_sp, 0.0)


def test_embedded_hold_flies_the_kept_rate_setpoint_like_px4():
    # PX4 keeps a setpoint, never a raw pitch acceleration: held, the rate loop brings q to
    # q_sp (tau = (q_sp - q) / T) instead of accelerating the nose for ever
    cfg = load_config(sets=["scenario.name=landing"])
    link = EmbeddedLink(cfg)
    st = link.receive()
    link.send(_command(st.timestamp_us, st.q_radps, 3.0, cfg))  # fresh: tau as given
    q1 = link.state.q_radps
    assert q1 == pytest.approx(st.q_radps + 3.0 * cfg.sim.control_dt_s, rel=1e-9)
    q_sp = st.q_radps + cfg.setpoint.rate_time_constant_s * 3.0
    for _ in range(50):  # 1 s with nothing arriving
        link.hold()
    assert link.state.q_radps == pytest.approx(q_sp, abs=1e-3)  # not q0 + 3 rad/s
    # the step's tau gives the rate loop's exact end rate: q_sp + (q - q_sp) e^(-dt/T)
    q_now = link.state.q_radps
    link.hold()
    k = np.exp(-cfg.sim.control_dt_s / cfg.setpoint.rate_time_constant_s)
    assert link.state.q_radps == pytest.approx(q_sp + (q_now - q_sp) * k, rel=1e-9)


def test_embedded_command_on_an_old_state_goes_through_the_rate_loop():
    cfg = load_config(sets=["scenario.name=landing"])
    fresh, late = EmbeddedLink(cfg), EmbeddedLink(cfg)
    st = fresh.receive()
    for link in (fresh, late):
        link.send(_command(st.timestamp_us, st.q_radps, 3.0, cfg))
    q = fresh.state.q_radps
    # the next command is built on the first state again (the new one was lost)
    fresh.send(_command(fresh.receive().timestamp_us, q, 3.0, cfg))
    late.send(_command(st.timestamp_us, st.q_radps, 3.0, cfg))
    assert fresh.state.q_radps == pytest.approx(q + 3.0 * cfg.sim.control_dt_s, rel=1e-9)
    assert late.state.q_radps < fresh.state.q_radps  # q_sp of the old state, approached
