"""The figures of a run (``summary.json``), gathered while the runner steps, and judged.

The landing touchdown. The touchdown figures (sink, pitch, point, bounces, roll-out) are
those of the *landing*, never of a take-off re-contact: a touchdown counts as the landing only
after the aircraft has been airborne in a landing phase (APPROACH or FLARE of the law record).
A summary without law records (``fw-sim``'s plant side, which has no phase) counts the first
touchdown after the aircraft has been airborne above `LANDING_ARM_HEIGHT_M`. Touchdowns after
the lift-off and before that are take-off re-contacts (``takeoff_recontacts``), judged
against the same bounce limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from fw_offboard.airframe import estimate_of, stall_alpha_rad, stall_speed_mps, truth_of
from fw_offboard.config import Airframe, Config
from fw_offboard.records import ContactEvent, LawRecord, PlantRecord
from fw_offboard.state import VehicleState
from fw_offboard.summary_observe import (
    ACC_SIZE,
    Acc,
    observe_of,
)
from fw_offboard.verdict import Criterion, VerdictName, judged


@dataclass(frozen=True, slots=True)
class PlantSideFigures:
    """What ``fw-sim``'s plant side adds to its summary: the shell's and the server's counts.

    Attributes
    ----------
    stopped : bool
        The aircraft stopped on the ground after a touchdown.
    offboard_losses : int
        Times the shell lost the OFFBOARD proof of life.
    setpoints_accepted, setpoints_rejected, setpoints_other_target : int
        SET_ATTITUDE_TARGET messages accepted, refused, and addressed to another system.
    signing_rejected : int
        Unsigned or badly signed frames ignored.
    bad_frames : int
        Frames that did not parse.
    datagrams : int
        UDP datagrams received.
    side : str
        ``"plant"``.
    """

    stopped: bool
    offboard_losses: int
    setpoints_accepted: int
    setpoints_rejected: int
    setpoints_other_target: int
    signing_rejected: int
    bad_frames: int
    datagrams: int
    side: str = "plant"


@dataclass(frozen=True, slots=True)
class LinkFigures:
    """What ``fw-offboard fly`` adds to its summary: the MAVLink link's figures.

    Attributes
    ----------
    link_url : str
        Where the link connected.
    setpoint_mode : str
        ``"rates"`` or ``"attitude"``.
    setpoint_rate_hz : float
        The setpoint rate asked for.
    setpoints_sent : int
        SET_ATTITUDE_TARGET messages sent.
    setpoint_rate_measured_hz : float or None
        The rate achieved on the autopilot clock.
    autopilot_speed_factor : float
        Autopilot time per wall time (1 for real time).
    link_lost_reason : str or None
        Why the link was lost in flight, if it was.
    safe_action : str or None
        What was commanded when it was lost.
    clean_end : str or None
        How the flight was handed back (or why that was refused).
    signed : bool
        MAVLink 2 signing on.
    rejected_unsigned_in : int
        Unsigned or badly signed frames ignored.
    """

    link_url: str
    setpoint_mode: str
    setpoint_rate_hz: float
    setpoints_sent: int
    setpoint_rate_measured_hz: float | None
    autopilot_speed_factor: float
    link_lost_reason: str | None
    safe_action: str | None
    clean_end: str | None
    signed: bool
    rejected_unsigned_in: int


@dataclass(frozen=True, slots=True)
class RunSummary:
    """A run's figures, its end and its verdict: what ``summary.json`` holds (`as_dict`).

    None where a figure does not apply (no lift-off in a landing, no touchdown yet). The
    touchdown figures are the landing's (module notes). `plant` and `link` carry the
    figures only ``fw-sim`` and ``fly`` have; `as_dict` flattens them into the JSON.

    Attributes
    ----------
    scenario, pitch_profile : str
        What was flown, and the pitch reference profile.
    sim_time_s, wall_time_s : float
        Simulated (autopilot) and wall time of the run.
    realtime_factor : float or None
        Sim time per wall time.
    v_stall_mps : float
        The law's model's stall speed.
    liftoff_time_s, liftoff_airspeed_mps, liftoff_distance_m : float or None
        The first lift-off.
    max_pitch_on_ground_rad : float
        Highest pitch on the ground.
    tail_strike, stall : bool
        The tail touched the runway; alpha passed the stall angle in the air.
    alt_hold_error_max_m : float or None
        Worst altitude error in the hold, once it has first come within 5 cm (HOLD_REACHED_M).
    touchdown_time_s, touchdown_sink_mps, touchdown_pitch_rad : float or None
        The landing touchdown: its time, sink rate and pitch.
    touchdown_airspeed_mps, touchdown_x_m : float or None
        The landing touchdown: its airspeed and point.
    planned_touchdown_x_m, touchdown_miss_m : float or None
        Where the glide path aimed, and the landing touchdown's distance from it.
    bounces : int or None
        Lift-offs after the landing touchdown.
    rollout_distance_m, final_x_m, runway_end_x_m : float or None
        Roll-out, final position, and the planned point plus ``runway_after_touchdown_m``.
    stopped_on_runway : bool or None
        Stopped before `runway_end_x_m`.
    final_speed_mps : float or None
        Ground speed at the end.
    thrust_saturated_s : float
        Time the thrust limit acted.
    rms_e1, rms_e2, rms_e3 : float or None
        RMS tracking errors of the law.
    completed : bool
        The scenario ran to its end (the plant side: stopped after a touchdown).
    end_reason : str or None
        Why the run ended.
    takeoff_recontacts : int or None
        Touchdowns after the lift-off and before the landing phase (None: no lift-off).
    touchdown_sample_gap_s : float or None
        Telemetry only: time between the last airborne and the touchdown sample (None: the
        contact is exact, from the plant).
    verdict : {"success", "aborted", "unsafe", "incomplete"}
        The verdict (`fw_offboard.verdict`).
    verdict_reason : str
        The failed or unknown criteria, or why the run ended.
    verdict_criteria : tuple of Criterion
        Every criterion checked.
    plant : PlantSideFigures or None
        ``fw-sim``'s counts.
    link : LinkFigures or None
        ``fly``'s link figures.
    """

    scenario: str
    pitch_profile: str
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float | None
    v_stall_mps: float
    liftoff_time_s: float | None
    liftoff_airspeed_mps: float | None
    liftoff_distance_m: float | None
    max_pitch_on_ground_rad: float
    tail_strike: bool
    stall: bool
    alt_hold_error_max_m: float | None
    touchdown_time_s: float | None
    touchdown_sink_mps: float | None
    touchdown_pitch_rad: float | None
    touchdown_airspeed_mps: float | None
    touchdown_x_m: float | None
    planned_touchdown_x_m: float | None
    touchdown_miss_m: float | None
    bounces: int | None
    rollout_distance_m: float | None
    final_x_m: float | None
    runway_end_x_m: float | None
    stopped_on_runway: bool | None
    final_speed_mps: float | None
    thrust_saturated_s: float
    rms_e1: float | None
    rms_e2: float | None
    rms_e3: float | None
    completed: bool = False
    end_reason: str | None = None
    takeoff_recontacts: int | None = None
    touchdown_sample_gap_s: float | None = None
    verdict: VerdictName = "incomplete"
    verdict_reason: str = "not judged"
    verdict_criteria: tuple[Criterion, ...] = ()
    plant: PlantSideFigures | None = None
    link: LinkFigures | None = None
    #: Go-arounds flown, and how far the runway moved with them: the 1-D model flies the
    #: circuit as a new approach further along, so the runway is re-anchored with it.
    go_arounds: int = 0
    runway_shift_m: float = 0.0

    @property
    def failed_criteria(self) -> tuple[Criterion, ...]:
        """The criteria that failed."""
        return tuple(c for c in self.verdict_criteria if c.status == "fail")

    @property
    def unknown_criteria(self) -> tuple[Criterion, ...]:
        """The criteria that could not be judged."""
        return tuple(c for c in self.verdict_criteria if c.status == "unknown")

    def as_dict(self) -> dict[str, object]:
        """The JSON form of ``summary.json``: every figure, the criteria as a list of dicts,
        the plant-side and link figures flattened in."""
        out: dict[str, object] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "verdict_criteria":
                out[f.name] = [c.as_dict() for c in value]
            elif f.name in ("plant", "link"):
                if value is not None:
                    out.update({g.name: getattr(value, g.name) for g in fields(value)})
            else:
                out[f.name] = value
        return out


class SummaryBuilder:
    """Accumulates a run's figures from each step's records and the contact events.

    Truth (the plant record) is used where the link has it; otherwise the measured state.
    """

    def __init__(self, cfg: Config, truth: Airframe | None = None) -> None:
        """``truth``: the plant's airframe, ``truth_of(cfg.airframe, cfg.truth)``, when the
        caller has it already."""
        self.cfg = cfg
        self.truth = truth if truth is not None else truth_of(cfg.airframe, cfg.truth)
        self._stall_a = stall_alpha_rad(self.truth)
        self._target_alt_m = cfg.scenario.target_alt_m
        #: The running figures (:class:`Acc`), which :func:`observe_of` keeps.
        self.acc = np.zeros(ACC_SIZE)
        self.contacts: list[ContactEvent] = []
        self.last: VehicleState | None = None
        self.planned_touchdown_x_m: float | None = None
        self.first_planned_touchdown_x_m: float | None = None
        self.go_arounds = 0
        self._on_ground: bool | None = None
        self._sample_t: int | None = None
        #: Telemetry: the gap before each sample whose contact flag changed, by timestamp.
        self._transition_gap_us: dict[int, int] = {}

    @property
    def stall(self) -> bool:
        """Alpha went past a stall angle of the truth in the air."""
        return bool(self.acc[Acc.STALL])

    @property
    def landing_armed_us(self) -> int | None:
        """When the aircraft was first airborne in a landing phase (module notes), us."""
        return int(self.acc[Acc.ARMED_T]) if self.acc[Acc.ARMED_HAS] else None

    def observe(self, st: VehicleState, law: LawRecord | None, plant: PlantRecord | None) -> None:
        """Take one control step's records."""
        t = st.timestamp_us
        self.last = st
        if plant is not None:
            on_ground, pitch = bool(plant.on_ground), plant.pitch_rad
            alpha, alt = plant.alpha_rad, plant.alt_m
        else:
            on_ground, pitch, alpha, alt = st.on_ground, st.pitch_rad, st.alpha_rad, st.alt_m
        if law is None:
            has_law, phase, e1, e2, e3, saturated = False, -1, 0.0, 0.0, 0.0, False
        else:
            has_law, phase, e1, e2, e3 = True, law.phase, law.e1, law.e2, law.e3
            saturated = bool(law.thrust_saturated)
        observe_of(
            self.acc,
            float(t),
            on_ground,
            pitch,
            alpha,
            alt,
            has_law,
            phase,
            e1,
            e2,
            e3,
            saturated,
            st.alt_m,
            self._target_alt_m,
            self._stall_a,
        )
        if plant is None:
            self._sample(t, on_ground)

    def _sample(self, t: int, on_ground: bool) -> None:
        # a link may hand the same telemetry sample over again: gaps are between new ones
        if self._sample_t is not None and t == self._sample_t:
            return
        if self._on_ground is not None and on_ground != self._on_ground:
            assert self._sample_t is not None
            self._transition_gap_us[t] = t - self._sample_t
        self._sample_t, self._on_ground = t, on_ground

    def contact(self, e: ContactEvent) -> None:
        """Take a lift-off, touchdown or stop event."""
        self.contacts.append(e)

    def _landing_touchdown(self) -> ContactEvent | None:
        armed = self.landing_armed_us
        if armed is None:
            return None
        return next(
            (e for e in self.contacts if e.kind == "touchdown" and e.timestamp >= armed), None
        )

    def result(
        self,
        wall_time_s: float,
        *,
        completed: bool = False,
        end_reason: str | None = None,
        plant: PlantSideFigures | None = None,
    ) -> RunSummary:
        """The summary, judged (None where a figure does not apply).

        Parameters
        ----------
        wall_time_s
            The run's wall time.
        completed
            The scenario ran to its end.
        end_reason
            Why the run ended.
        plant
            The plant side's own figures (``fw-sim``), if this is its summary.
        """
        cfg = self.cfg
        lift = [e for e in self.contacts if e.kind == "liftoff"]
        first_td = self._landing_touchdown()
        first_lift = lift[0] if lift else None
        bounces = sum(1 for e in lift if first_td and e.timestamp > first_td.timestamp)
        recontacts = None
        if first_lift is not None:
            end = first_td.timestamp if first_td else None
            recontacts = sum(
                1
                for e in self.contacts
                if e.kind == "touchdown"
                and e.timestamp > first_lift.timestamp
                and (end is None or e.timestamp < end)
            )
        acc = self.acc
        last = self.last
        t0 = int(acc[Acc.FIRST_T]) if acc[Acc.HAS_T] else 0
        sim_time = (int(acc[Acc.LAST_T]) - t0) * 1e-6 if acc[Acc.HAS_T] else 0.0
        n = int(acc[Acc.N])
        sq = (float(acc[Acc.SQ1]), float(acc[Acc.SQ2]), float(acc[Acc.SQ3]))
        rms = [math.sqrt(s / n) if n else None for s in sq]
        max_pitch_ground = float(acc[Acc.MAX_PITCH_GROUND])
        hold_err_max = float(acc[Acc.HOLD_MAX]) if acc[Acc.HOLD_HAS] else None
        final_x = last.x_m if last else None
        runway_end = None
        miss = None
        if self.planned_touchdown_x_m is not None:
            runway_end = self.planned_touchdown_x_m + cfg.scenario.runway_after_touchdown_m
            if first_td:
                miss = first_td.x_m - self.planned_touchdown_x_m
        gap_us = self._transition_gap_us.get(first_td.timestamp) if first_td else None
        summary = RunSummary(
            scenario=cfg.scenario.name,
            pitch_profile=cfg.reference.pitch_profile,
            sim_time_s=sim_time,
            wall_time_s=wall_time_s,
            realtime_factor=sim_time / wall_time_s if wall_time_s > 0 else None,
            v_stall_mps=stall_speed_mps(estimate_of(cfg.airframe, cfg.estimate), cfg.environment),
            liftoff_time_s=(first_lift.timestamp - t0) * 1e-6 if first_lift else None,
            liftoff_airspeed_mps=first_lift.airspeed_mps if first_lift else None,
            liftoff_distance_m=first_lift.x_m if first_lift else None,
            max_pitch_on_ground_rad=max_pitch_ground,
            tail_strike=any(e.kind == "tail_strike" for e in self.contacts)
            or max_pitch_ground >= self.truth.tail_strike_pitch_rad,
            stall=self.stall,
            alt_hold_error_max_m=hold_err_max,
            touchdown_time_s=(first_td.timestamp - t0) * 1e-6 if first_td else None,
            touchdown_sink_mps=first_td.sink_mps if first_td else None,
            touchdown_pitch_rad=first_td.pitch_rad if first_td else None,
            touchdown_airspeed_mps=first_td.airspeed_mps if first_td else None,
            touchdown_x_m=first_td.x_m if first_td else None,
            planned_touchdown_x_m=self.planned_touchdown_x_m,
            touchdown_miss_m=miss,
            bounces=bounces if first_td else None,
            rollout_distance_m=(final_x - first_td.x_m) if first_td and final_x else None,
            final_x_m=final_x,
            runway_end_x_m=runway_end,
            stopped_on_runway=(
                bool(last.ground_speed_mps <= cfg.phases.stop_speed_mps and final_x <= runway_end)
                if first_td and last and final_x is not None and runway_end is not None
                else None
            ),
            final_speed_mps=last.ground_speed_mps if last else None,
            thrust_saturated_s=float(acc[Acc.SATURATED_S]),
            rms_e1=rms[0],
            rms_e2=rms[1],
            rms_e3=rms[2],
            completed=completed,
            end_reason=end_reason,
            takeoff_recontacts=recontacts,
            touchdown_sample_gap_s=gap_us * 1e-6 if gap_us is not None else None,
            plant=plant,
            go_arounds=self.go_arounds,
            runway_shift_m=self.runway_shift_m,
        )
        return judged(summary, cfg)

    def plan(self, touchdown_x_m: float) -> None:
        """An approach was planned to touch down at ``touchdown_x_m`` (the last one counts)."""
        if self.first_planned_touchdown_x_m is None:
            self.first_planned_touchdown_x_m = touchdown_x_m
        self.planned_touchdown_x_m = touchdown_x_m

    @property
    def runway_shift_m(self) -> float:
        """How far the runway moved with the go-arounds' new approaches."""
        if self.planned_touchdown_x_m is None or self.first_planned_touchdown_x_m is None:
            return 0.0
        return self.planned_touchdown_x_m - self.first_planned_touchdown_x_m
