"""The verdict of a run: ``success``, ``aborted``, ``unsafe`` or ``incomplete``, and why.

Pure: it reads the figures of a :class:`~fw_offboard.summary.RunSummary` and the limits in
``cfg.verdict`` / ``cfg.scenario`` (``real-air.md`` section 6), and returns the criteria it
checked, each with its value, limit and status (``pass``, ``fail`` or ``unknown``).

Which criteria apply depends on the scenario: ``takeoff`` checks lift-off within the runway,
take-off re-contacts, stall and tail strike; ``landing`` the touchdown sink, pitch and miss,
bounces, stopped within the runway, stall and tail strike; ``mission`` all of them. Every one
is a safety criterion. A plant-side summary (``fw-sim``) does not know the touchdown point
the controller planned, so it does not judge the miss; its ``takeoff`` start may fly a whole
mission, so it is judged as one.

The rules, in order:

1. ``unsafe`` if any criterion failed (whatever else happened: a flight that failed a safety
   criterion is never a success, nor merely aborted or incomplete);
2. ``aborted`` if the run ended deliberately and safely: its ``end_reason`` starts with
   ``"aborted"`` (the controller's rejected take-off, a go-around that ended in a hold);
3. ``incomplete`` if the scenario did not complete (time limit, interrupted, link lost);
4. ``incomplete`` if it completed but a criterion is ``unknown`` (a figure the run could
   not measure, e.g. the touchdown sink from a telemetry stream too slow to resolve it):
   success needs every applicable criterion known and passed;
5. ``success``.

A criterion is ``unknown`` when its figure is missing (the flight never got there: no landing
touchdown before the time limit) or could not be measured well enough.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

from fw_offboard.config import Config

if TYPE_CHECKING:  # the summary imports this module to judge itself
    from fw_offboard.summary import RunSummary

VerdictName = Literal["success", "aborted", "unsafe", "incomplete"]
Status = Literal["pass", "fail", "unknown"]
VERDICTS: tuple[VerdictName, ...] = ("success", "aborted", "unsafe", "incomplete")

#: The prefix of the ``end_reason`` of a deliberate, safe stop (the controller's hook).
ABORTED_PREFIX = "aborted"

#: Telemetry only: the touchdown sink is the last airborne sample's climb rate, so it says
#: what happened at contact only if that sample is recent. Above this gap between the last
#: airborne and the first on-ground sample (slower than 10 Hz) the sink is ``unknown``: in
#: the flare the sink changes by up to about 1 m/s^2 x 0.1 s = 0.1 m/s within one gap.
MAX_SINK_SAMPLE_GAP_S = 0.1

Limit = float | int | bool | tuple[float, float]
Value = float | int | bool | None


@dataclass(frozen=True, slots=True)
class Criterion:
    """One criterion checked for the verdict.

    Attributes
    ----------
    name : str
        The criterion, named after the summary figure it reads (``touchdown_sink_mps``).
    value : float, int, bool or None
        The figure (None: not known).
    limit : float, int, bool or tuple of float
        The bound it must keep: a maximum, a (min, max) range, or the value a flag must have.
    status : {"pass", "fail", "unknown"}
        Whether it held; ``unknown`` when the figure is missing or not measurable.
    note : str
        Why it is unknown, or what the value means, when that is not obvious ("" otherwise).
    """

    name: str
    value: Value
    limit: Limit
    status: Status
    note: str = ""

    @property
    def passed(self) -> bool | None:
        """True passed, False failed, None unknown."""
        return None if self.status == "unknown" else self.status == "pass"

    def as_dict(self) -> dict[str, object]:
        """The JSON form: ``name``, ``value``, ``limit``, ``passed`` (null: unknown), ``status``."""
        d: dict[str, object] = {
            "name": self.name,
            "value": self.value,
            "limit": list(self.limit) if isinstance(self.limit, tuple) else self.limit,
            "passed": self.passed,
            "status": self.status,
        }
        if self.note:
            d["note"] = self.note
        return d

    def describe(self) -> str:
        """``stall (True, limit False)``: the criterion for a one-line report."""
        value = f"{self.value:.3g}" if isinstance(self.value, float) else str(self.value)
        limit = (
            f"[{self.limit[0]:g}, {self.limit[1]:g}]"
            if isinstance(self.limit, tuple)
            else str(self.limit)
        )
        return f"{self.name} ({value}, limit {limit})"


@dataclass(frozen=True, slots=True)
class Verdict:
    """A run's verdict with the criteria that decided it.

    Attributes
    ----------
    verdict : {"success", "aborted", "unsafe", "incomplete"}
        The outcome (module notes give the rules).
    reason : str
        One line: the failed or unknown criteria, or why the run ended.
    criteria : tuple of Criterion
        Every criterion checked, in a fixed order.
    """

    verdict: VerdictName
    reason: str
    criteria: tuple[Criterion, ...]

    @property
    def failed(self) -> tuple[Criterion, ...]:
        """The criteria that failed."""
        return tuple(c for c in self.criteria if c.status == "fail")

    @property
    def unknown(self) -> tuple[Criterion, ...]:
        """The criteria that could not be judged."""
        return tuple(c for c in self.criteria if c.status == "unknown")


def _status(ok: bool | None) -> Status:
    return "unknown" if ok is None else ("pass" if ok else "fail")


def _at_most(name: str, value: float | int | None, limit: float | int, note: str = "") -> Criterion:
    ok = None if value is None else value <= limit
    return Criterion(name, value, limit, _status(ok), note if value is None else "")


def _flag(name: str, value: bool) -> Criterion:
    return Criterion(name, value, False, _status(not value))


def _takeoff_criteria(s: RunSummary, cfg: Config) -> list[Criterion]:
    runway = cfg.scenario.runway_length_m
    if s.liftoff_distance_m is not None:
        lift = _at_most("liftoff_within_runway_m", s.liftoff_distance_m, runway)
    elif s.final_x_m is not None and s.final_x_m > runway:  # ran off the end on the ground
        lift = Criterion(
            "liftoff_within_runway_m", s.final_x_m, runway, "fail", "no lift-off; x at the end"
        )
    else:
        lift = Criterion("liftoff_within_runway_m", None, runway, "unknown", "no lift-off yet")
    bounces = cfg.verdict.max_bounces
    return [lift, _at_most("takeoff_recontacts", s.takeoff_recontacts or 0, bounces)]


def _landing_criteria(s: RunSummary, cfg: Config) -> list[Criterion]:
    v = cfg.verdict
    none = "no landing touchdown"
    out: list[Criterion] = []
    sink = _at_most("touchdown_sink_mps", s.touchdown_sink_mps, v.max_sink_mps, none)
    gap = s.touchdown_sample_gap_s
    if s.touchdown_sink_mps is not None and gap is not None and gap > MAX_SINK_SAMPLE_GAP_S:
        note = f"telemetry {gap:.3g} s apart at contact (> {MAX_SINK_SAMPLE_GAP_S:g} s)"
        sink = replace(sink, status="unknown", note=note)
    out.append(sink)
    lo, hi = v.min_touchdown_pitch_rad, v.max_touchdown_pitch_rad
    pitch = s.touchdown_pitch_rad
    ok = None if pitch is None else lo <= pitch <= hi
    note = none if pitch is None else ""
    out.append(Criterion("touchdown_pitch_rad", pitch, (lo, hi), _status(ok), note))
    if s.plant is None:  # the plant does not know the planned touchdown point
        miss = s.touchdown_miss_m
        ok = None if miss is None else abs(miss) <= v.max_touchdown_miss_m
        note = "" if miss is not None else none
        out.append(Criterion("touchdown_miss_m", miss, v.max_touchdown_miss_m, _status(ok), note))
    out.append(_at_most("bounces", s.bounces, v.max_bounces, none))
    out.append(_stopped_criterion(s, cfg))
    return out


def _stopped_criterion(s: RunSummary, cfg: Config) -> Criterion:
    # After a go-around the 1-D model flies its circuit as a new approach further along:
    # the runway is re-anchored with that approach's touchdown point.
    runway = cfg.scenario.runway_length_m + s.runway_shift_m
    name = "stopped_within_runway_m"
    if s.touchdown_x_m is None or s.final_x_m is None:
        return Criterion(name, None, runway, "unknown", "no landing touchdown")
    if s.final_x_m > runway:
        return Criterion(name, s.final_x_m, runway, "fail", "past the runway end")
    stopped = s.final_speed_mps is not None and s.final_speed_mps <= cfg.phases.stop_speed_mps
    if not stopped:
        return Criterion(name, s.final_x_m, runway, "unknown", "still rolling at the end")
    return Criterion(name, s.final_x_m, runway, "pass")


def criteria(s: RunSummary, cfg: Config) -> tuple[Criterion, ...]:
    """The criteria that apply to ``s``'s scenario, checked.

    Parameters
    ----------
    s
        The run's figures.
    cfg
        The limits (``cfg.verdict``, ``cfg.scenario.runway_length_m``, the stop speed).
    """
    scenario = s.scenario
    if s.plant is not None and scenario == "takeoff":  # fw-sim's runway start: any flight
        scenario = "mission"
    out: list[Criterion] = []
    if scenario in ("takeoff", "mission"):
        out += _takeoff_criteria(s, cfg)
    if scenario in ("landing", "mission"):
        out += _landing_criteria(s, cfg)
    out += [_flag("stall", s.stall), _flag("tail_strike", s.tail_strike)]
    return tuple(out)


def judge(s: RunSummary, cfg: Config) -> Verdict:
    """The verdict of a run (the module notes give the rules).

    Parameters
    ----------
    s
        The run's figures, with ``completed`` and ``end_reason``.
    cfg
        The limits.
    """
    checked = criteria(s, cfg)
    failed = [c.name for c in checked if c.status == "fail"]
    unknown = [c.name for c in checked if c.status == "unknown"]
    reason = s.end_reason or ""
    if failed:
        return Verdict("unsafe", "failed: " + ", ".join(failed), checked)
    if reason.startswith(ABORTED_PREFIX):
        return Verdict("aborted", reason, checked)
    if not s.completed:
        return Verdict("incomplete", reason or "not completed", checked)
    if unknown:
        return Verdict("incomplete", "unknown: " + ", ".join(unknown), checked)
    return Verdict("success", "every criterion passed", checked)


def judged(s: RunSummary, cfg: Config) -> RunSummary:
    """``s`` with its ``verdict``, ``verdict_reason`` and ``verdict_criteria`` filled in.

    Parameters
    ----------
    s
        The run's figures (any previous verdict is replaced).
    cfg
        The limits.
    """
    v = judge(s, cfg)
    return replace(s, verdict=v.verdict, verdict_reason=v.reason, verdict_criteria=v.criteria)


__all__ = [
    "ABORTED_PREFIX",
    "MAX_SINK_SAMPLE_GAP_S",
    "VERDICTS",
    "Criterion",
    "Status",
    "Verdict",
    "VerdictName",
    "criteria",
    "judge",
    "judged",
]
