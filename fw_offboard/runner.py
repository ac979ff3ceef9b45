"""The one runner loop, for every mode:

    link.receive() -> controller.step() -> link.send() -> log records

The embedded run, a MAVLink flight against ``fw-sim`` and a flight against PX4 differ only
in the link. Every run ends judged (:mod:`fw_offboard.verdict`).

Abort hook. A controller that stops deliberately and safely (a rejected take-off) sets
``done`` and a non-empty ``abort_reason`` string: the run then ends with ``end_reason``
``"aborted: <abort_reason>"``, not completed, and its verdict is ``aborted`` unless a safety
criterion failed. A scenario flown to its end whose verdict is not ``success`` ends with
``"<scenario> ended: <verdict>"``, never ``"<scenario> complete"``.

Time is the link's (the autopilot's clock, in the state timestamps); the wall
clock is injected and used only to report speed and drive the progress bar.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

from fw_offboard.config import Config
from fw_offboard.controller import UnifiedController
from fw_offboard.links import Link, LinkLost
from fw_offboard.records import EventRecord, LawRecord, Phase, PlantRecord
from fw_offboard.state import Command, VehicleState
from fw_offboard.summary import RunSummary, SummaryBuilder
from fw_offboard.verdict import ABORTED_PREFIX

#: How often the log is flushed to the OS (250 steps = 5 s of flight at 50 Hz).
FLUSH_EVERY_STEPS = 250


class LogSink(Protocol):
    """Where the runner writes a flight (:class:`~fw_offboard.logs.flight_log.FlightLogWriter`)."""

    def write_step(
        self,
        st: VehicleState,
        cmd: Command,
        plant: PlantRecord | None,
        law: LawRecord | None,
        /,
    ) -> None:
        """One control step's records."""
        ...

    def event(self, e: EventRecord) -> None:
        """One logged event."""
        ...

    def flush(self) -> None:
        """Make what is written so far durable."""
        ...


@dataclass(frozen=True, slots=True)
class RunResult:
    """A finished run: its summary figures and verdict, and why it ended.

    Attributes
    ----------
    summary : RunSummary
        The figures and the verdict.
    steps : int
        Control steps flown.
    completed : bool
        The scenario ran to its end.
    reason : str
        Why it ended (``summary.end_reason``).
    """

    summary: RunSummary
    steps: int
    completed: bool
    reason: str


def run(
    cfg: Config,
    link: Link,
    log: LogSink | None = None,
    *,
    clock: Callable[[], float] = time.perf_counter,
    progress: Callable[[float, float, str], None] | None = None,
) -> RunResult:
    """Fly ``cfg.scenario`` over ``link`` until it is done, the time runs out, or the link is lost.

    Parameters
    ----------
    cfg
        The run's configuration.
    link
        Where states come from and commands go (:class:`~fw_offboard.links.Link`).
    log
        A flight-log writer with ``write_step``, ``event`` and ``flush`` (or None for no
        files). A SIGINT (KeyboardInterrupt) ends the run like the others, so the caller
        can close the log properly.
    clock
        Wall clock in seconds, for the reported wall time only.
    progress
        Called now and then with (sim time, max time, phase name).
    """
    wall0 = clock()
    first = link.receive()
    controller = UnifiedController(cfg, first)
    summary = SummaryBuilder(cfg)
    if controller.path is not None:
        summary.plan(controller.path.touchdown_x_m)
    t0 = first.timestamp_us
    max_us = cfg.scenario.max_time_s * 1e6
    st = first
    steps, reason, completed = 0, "time limit reached", False
    try:
        while True:
            step = controller.step(st)
            link.send(step.command)
            plant = link.plant_record()
            summary.observe(st, step.law, plant)
            if log is not None:
                log.write_step(st, step.command, plant, step.law)
                if step.phase_changed:
                    log.event(EventRecord(st.timestamp_us, "INFO", f"phase {step.phase.name}"))
            if step.phase == Phase.APPROACH and step.phase_changed:  # a new approach: its plan
                assert controller.path is not None
                summary.plan(controller.path.touchdown_x_m)
                summary.go_arounds = len(controller.go_arounds)
            steps += 1
            if log is not None and steps % FLUSH_EVERY_STEPS == 0:
                log.flush()  # a killed process keeps everything up to here
            if controller.done:
                aborted = getattr(controller, "abort_reason", None)  # the abort hook
                if aborted:
                    reason = f"{ABORTED_PREFIX}: {aborted}"
                else:
                    reason, completed = f"{cfg.scenario.name} complete", True
                break
            if st.timestamp_us - t0 >= max_us:
                break
            if progress is not None and steps % 500 == 0:
                progress((st.timestamp_us - t0) * 1e-6, cfg.scenario.max_time_s, step.phase.name)
            st = link.receive()
            for c in link.drain_contacts():
                summary.contact(c)
            for e in link.drain_events():
                if log is not None:
                    log.event(e)
    except LinkLost as exc:
        reason = str(exc)
    except KeyboardInterrupt:  # SIGINT, or SIGTERM turned into it by the CLI
        reason = "interrupted"
    finally:
        for c in link.drain_contacts():
            summary.contact(c)
        for e in link.drain_events():  # those of the last step (and a fault tally)
            if log is not None:
                log.event(e)
    summary.go_arounds = len(controller.go_arounds)
    return judged_run(summary, cfg, clock() - wall0, steps, completed, reason)


def judged_run(
    summary: SummaryBuilder, cfg: Config, wall_s: float, steps: int, completed: bool, reason: str
) -> RunResult:
    """The finished run: ``summary``'s figures judged, and why it ended.

    A scenario flown to its end whose verdict is not ``success`` ends with
    ``"<scenario> ended: <verdict>"`` (module notes).
    """
    result = summary.result(wall_s, completed=completed, end_reason=reason)
    if completed and result.verdict != "success":  # "complete" would read as a success
        why = f"{cfg.scenario.name} ended: {result.verdict}"  # the verdict line says why
        result = replace(result, end_reason=why)
    return RunResult(result, steps, completed, result.end_reason or reason)
