"""The verdict (fw_offboard/verdict.py): each criterion, each rule, and the landing touchdown
that is never a take-off re-contact. Pure: hand-made summaries, no flight."""

from dataclasses import replace

import pytest

from fw_offboard.config import Config, load_config
from fw_offboard.records import ContactEvent, LawRecord, Phase, PlantRecord
from fw_offboard.state import VehicleState
from fw_offboard.summary import PlantSideFigures, RunSummary, SummaryBuilder
from fw_offboard.verdict import MAX_SINK_SAMPLE_GAP_S, criteria, judge, judged

CFG = Config()  # max sink 0.6, pitch [0, 0.2], miss 15, bounces 1, runway 800 m


def _good(scenario: str = "mission", **kw) -> RunSummary:
    """A clean mission's figures (the demo's, rounded)."""
    s = RunSummary(
        scenario=scenario,
        pitch_profile="schedule",
        sim_time_s=98.4,
        wall_time_s=1.0,
        realtime_factor=98.4,
        v_stall_mps=4.39,
        liftoff_time_s=8.0,
        liftoff_airspeed_mps=5.2,
        liftoff_distance_m=21.3,
        max_pitch_on_ground_rad=0.125,
        tail_strike=False,
        stall=False,
        alt_hold_error_max_m=0.1,
        touchdown_time_s=90.0,
        touchdown_sink_mps=0.13,
        touchdown_pitch_rad=0.1,
        touchdown_airspeed_mps=4.8,
        touchdown_x_m=433.3,
        planned_touchdown_x_m=437.4,
        touchdown_miss_m=-4.1,
        bounces=0,
        rollout_distance_m=32.0,
        final_x_m=465.6,
        runway_end_x_m=587.4,
        stopped_on_runway=True,
        final_speed_mps=0.0,
        thrust_saturated_s=0.0,
        rms_e1=0.1,
        rms_e2=0.1,
        rms_e3=0.1,
        completed=True,
        end_reason="mission complete",
        takeoff_recontacts=0,
    )
    return replace(s, **kw)


def _status(s: RunSummary, name: str, cfg: Config = CFG) -> str:
    return {c.name: c.status for c in criteria(s, cfg)}[name]


def test_a_clean_mission_is_a_success_with_every_criterion_checked():
    v = judge(_good(), CFG)
    assert v.verdict == "success" and not v.failed and not v.unknown
    assert [c.name for c in v.criteria] == [
        "liftoff_within_runway_m",
        "takeoff_recontacts",
        "touchdown_sink_mps",
        "touchdown_pitch_rad",
        "touchdown_miss_m",
        "bounces",
        "stopped_within_runway_m",
        "stall",
        "tail_strike",
    ]


def test_criteria_follow_the_scenario():
    take = {c.name for c in criteria(_good("takeoff"), CFG)}
    land = {c.name for c in criteria(_good("landing"), CFG)}
    assert take == {"liftoff_within_runway_m", "takeoff_recontacts", "stall", "tail_strike"}
    assert "liftoff_within_runway_m" not in land and "touchdown_miss_m" in land


@pytest.mark.parametrize(
    ("figures", "name"),
    [
        ({"touchdown_sink_mps": 0.61}, "touchdown_sink_mps"),
        ({"touchdown_pitch_rad": -0.01}, "touchdown_pitch_rad"),
        ({"touchdown_pitch_rad": 0.21}, "touchdown_pitch_rad"),
        ({"touchdown_miss_m": -15.5}, "touchdown_miss_m"),
        ({"touchdown_miss_m": 15.5}, "touchdown_miss_m"),
        ({"stall": True}, "stall"),
        ({"tail_strike": True}, "tail_strike"),
        ({"bounces": 2}, "bounces"),
        ({"takeoff_recontacts": 2}, "takeoff_recontacts"),
        ({"final_x_m": 800.5}, "stopped_within_runway_m"),
        ({"liftoff_distance_m": 801.0}, "liftoff_within_runway_m"),
    ],
)
def test_each_safety_criterion_fails_the_flight(figures, name):
    s = judged(_good(**figures), CFG)
    assert s.verdict == "unsafe" and [c.name for c in s.failed_criteria] == [name]
    assert name in s.verdict_reason


def test_limits_are_inclusive_and_from_the_config():
    assert judge(_good(touchdown_sink_mps=0.6, bounces=1, touchdown_miss_m=15.0), CFG).verdict == (
        "success"
    )
    tight = load_config(sets=["verdict.max_sink_mps=0.1", "scenario.runway_length_m=400"])
    v = judge(_good(), tight)
    assert {c.name for c in v.failed} == {"touchdown_sink_mps", "stopped_within_runway_m"}


def test_no_liftoff_on_the_runway_is_not_judged_yet_but_running_off_it_is_unsafe():
    rolling = _good("takeoff", liftoff_distance_m=None, final_x_m=120.0, completed=False)
    rolling = replace(rolling, end_reason="time limit reached", takeoff_recontacts=None)
    v = judge(rolling, CFG)
    assert v.verdict == "incomplete" and v.reason == "time limit reached"
    assert _status(rolling, "liftoff_within_runway_m") == "unknown"
    off = replace(rolling, final_x_m=2035.7)
    assert judge(off, CFG).verdict == "unsafe"
    assert _status(off, "liftoff_within_runway_m") == "fail"


def test_unsafe_wins_over_aborted_and_incomplete():
    for end, done in (("aborted: no lift-off by 60 m", False), ("time limit reached", False)):
        s = _good(stall=True, completed=done, end_reason=end)
        assert judge(s, CFG).verdict == "unsafe"


def test_aborted_is_a_safe_deliberate_stop():
    s = _good(
        "takeoff",
        liftoff_distance_m=None,
        final_x_m=150.0,
        completed=False,
        end_reason="aborted: no lift-off by 120 m",
        takeoff_recontacts=None,
    )
    v = judge(s, CFG)
    assert v.verdict == "aborted" and v.reason.startswith("aborted")


@pytest.mark.parametrize("end", ["time limit reached", "interrupted", "telemetry stale (1.2 s)"])
def test_an_unfinished_safe_run_is_incomplete(end):
    s = _good(
        touchdown_sink_mps=None,
        touchdown_pitch_rad=None,
        touchdown_miss_m=None,
        touchdown_x_m=None,
        bounces=None,
        completed=False,
        end_reason=end,
    )
    v = judge(s, CFG)
    assert v.verdict == "incomplete" and v.reason == end
    assert {c.name for c in v.unknown} >= {"touchdown_sink_mps", "stopped_within_runway_m"}


def test_still_rolling_at_the_end_is_unknown_not_a_pass():
    s = _good(final_speed_mps=2.0, completed=False, end_reason="time limit reached")
    assert _status(s, "stopped_within_runway_m") == "unknown"


def test_a_sink_from_a_slow_stream_is_unknown_and_the_flight_incomplete():
    fast = _good(touchdown_sample_gap_s=0.02)
    assert judge(fast, CFG).verdict == "success"
    slow = _good(touchdown_sample_gap_s=MAX_SINK_SAMPLE_GAP_S + 0.1)
    v = judge(slow, CFG)
    assert v.verdict == "incomplete" and v.reason == "unknown: touchdown_sink_mps"
    (c,) = v.unknown
    assert c.passed is None and "telemetry" in c.note
    # unknown never hides a failure
    assert judge(replace(slow, stall=True), CFG).verdict == "unsafe"


def test_plant_side_does_not_judge_the_planned_point():
    plant = PlantSideFigures(True, 0, 100, 0, 0, 0, 0, 100)
    s = _good("takeoff", planned_touchdown_x_m=None, touchdown_miss_m=None, plant=plant)
    names = {c.name for c in criteria(s, CFG)}
    assert "touchdown_miss_m" not in names and "touchdown_sink_mps" in names  # judged as mission
    assert judge(s, CFG).verdict == "success"


def test_json_form_of_the_verdict():
    d = judged(_good(touchdown_sink_mps=0.7), CFG).as_dict()
    assert d["verdict"] == "unsafe"
    sink = next(c for c in d["verdict_criteria"] if c["name"] == "touchdown_sink_mps")
    assert sink == {
        "name": "touchdown_sink_mps",
        "value": 0.7,
        "limit": 0.6,
        "passed": False,
        "status": "fail",
    }
    pitch = next(c for c in d["verdict_criteria"] if c["name"] == "touchdown_pitch_rad")
    assert pitch["limit"] == [0.0, 0.2] and pitch["passed"] is True


# -- the landing touchdown, in the builder ---------------------------------------------------


def _state(t_s: float, x: float, alt: float, on_ground: bool) -> VehicleState:
    return VehicleState(
        timestamp_us=int(t_s * 1e6),
        x_m=x,
        alt_m=alt,
        u_mps=5.0,
        w_mps=0.0,
        pitch_rad=0.1,
        q_radps=0.0,
        climb_rate_mps=-0.2,
        ground_speed_mps=0.0 if x >= 500 else 5.0,
        airspeed_mps=5.0,
        alpha_rad=0.05,
        on_ground=on_ground,
        armed=True,
        offboard=True,
    )


def _law(t_s: float, phase: Phase) -> LawRecord:
    return LawRecord(int(t_s * 1e6), int(phase), 5, 0, 0.1, 0, 0, 0, 0, 0, 5, 0, 0)


def _td(t_s: float, x: float, sink: float) -> ContactEvent:
    return ContactEvent("touchdown", int(t_s * 1e6), x, 5.0, 0.1, sink)


def _lift(t_s: float, x: float) -> ContactEvent:
    return ContactEvent("liftoff", int(t_s * 1e6), x, 5.0, 0.1, 0.0)


def test_a_takeoff_recontact_is_never_the_landing():
    b = SummaryBuilder(CFG)
    b.planned_touchdown_x_m = 437.0
    flight = [  # (t, x, alt, on ground, phase)
        (0.0, 0.0, 0.0, True, Phase.TAXI),
        (5.0, 20.0, 0.1, False, Phase.ROTATION),
        (6.0, 25.0, 0.0, True, Phase.ROTATION),  # the re-contact
        (7.0, 30.0, 0.5, False, Phase.CLIMB),
        (60.0, 300.0, 20.0, False, Phase.APPROACH),
        (80.0, 435.0, 0.0, True, Phase.TOUCHDOWN),
        (90.0, 500.0, 0.0, True, Phase.STOPPED),
    ]
    for t, x, alt, ground, phase in flight:
        b.observe(_state(t, x, alt, ground), _law(t, phase), None)
    for e in (_lift(5.0, 20.0), _td(6.0, 25.0, 0.9), _lift(7.0, 30.0), _td(80.0, 435.0, 0.2)):
        b.contact(e)
    s = b.result(1.0, completed=True, end_reason="mission complete")
    assert s.touchdown_x_m == 435.0 and s.touchdown_sink_mps == 0.2
    assert s.touchdown_miss_m == pytest.approx(-2.0) and s.bounces == 0
    assert s.takeoff_recontacts == 1 and s.liftoff_distance_m == 20.0
    assert s.touchdown_sample_gap_s == pytest.approx(20.0)  # telemetry: no plant record
    assert s.verdict == "incomplete" and "touchdown_sink_mps" in s.verdict_reason  # 20 s gap


def test_without_phases_the_landing_is_armed_by_height():
    b = SummaryBuilder(replace(CFG, scenario=replace(CFG.scenario, name="takeoff")))

    def plant(t, x, alt, ground):
        return PlantRecord(int(t * 1e6), x, alt, 5, 0, 0.1, 0, 5, 0.05, int(ground), 0, 0, 0, 0)

    for t, x, alt, ground in [
        (0.0, 0.0, 0.0, True),
        (5.0, 20.0, 2.9, False),  # below the arming height
        (6.0, 25.0, 0.0, True),
        (7.0, 30.0, 3.0, False),
        (80.0, 435.0, 0.0, True),
    ]:
        b.observe(_state(t, x, alt, ground), None, plant(t, x, alt, ground))
    for e in (_lift(5.0, 20.0), _td(6.0, 25.0, 0.9), _lift(7.0, 30.0), _td(80.0, 435.0, 0.2)):
        b.contact(e)
    s = b.result(1.0)
    assert s.touchdown_x_m == 435.0 and s.takeoff_recontacts == 1
    assert s.touchdown_sample_gap_s is None  # truth: the contact is exact
