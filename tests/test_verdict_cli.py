"""The verdict at the command line (issue 9, points 7, 8, 10): the exit status says it, the
summary names the failed criteria, and a crashed take-off can no longer read "complete"."""

import json

import pytest

from fw_offboard.cli import main
from fw_offboard.cli.runs import EXIT_INCOMPLETE, EXIT_OK, EXIT_UNSAFE


def _sim(tmp_path, capsys, *args: str) -> tuple[int, str, dict]:
    out = tmp_path / "run"
    rc = main(["sim", *args, "--no-plots", "--out", str(out)])
    stdout = capsys.readouterr().out
    return rc, stdout, json.loads((out / "summary.json").read_text())


def _failed(summary: dict) -> set[str]:
    return {c["name"] for c in summary["verdict_criteria"] if c["passed"] is False}


def test_the_papers_mission_stalls_and_is_unsafe(tmp_path, capsys):
    rc, stdout, s = _sim(tmp_path, capsys, "mission", "--paper")
    assert rc == EXIT_UNSAFE and s["verdict"] == "unsafe"
    assert "stall" in _failed(s) and s["stall"] is True
    assert "unsafe" in stdout and "failed                 stall (True" in stdout
    assert "mission complete" not in stdout and s["end_reason"] != "mission complete"


@pytest.mark.parametrize(
    ("setting", "criterion"),
    [
        ("truth.tail_strike_pitch_rad=0.10", "tail_strike"),  # the tail touches at rotation
        # the law believes 1.25: it climbs past the stall (0.85 now takes off safely on the
        # take-off power near the lift-off)
        ("truth.cl_max=0.8", "stall"),
    ],
)
def test_a_crashed_takeoff_is_unsafe_not_complete(tmp_path, capsys, setting, criterion):
    rc, stdout, s = _sim(tmp_path, capsys, "takeoff", "--set", setting)
    assert rc == EXIT_UNSAFE and s["verdict"] == "unsafe" and criterion in _failed(s)
    assert s["completed"]  # the controller flew its take-off to the end, all the same
    assert "takeoff complete" not in stdout and "takeoff complete" not in s["end_reason"]
    assert f"failed                 {criterion}" in stdout


def test_the_nominal_mission_is_a_success(tmp_path, capsys):
    rc, stdout, s = _sim(tmp_path, capsys, "mission")
    assert rc == EXIT_OK and s["verdict"] == "success" and not _failed(s)
    assert s["touchdown_sink_mps"] <= 0.15 and abs(s["touchdown_miss_m"]) <= 5.0
    assert s["takeoff_recontacts"] == 0 and s["end_reason"] == "mission complete"
    assert all(c["passed"] is True for c in s["verdict_criteria"])
    assert "verdict                success" in stdout


def test_no_liftoff_is_incomplete_until_the_controller_aborts(tmp_path, capsys):
    # 3 N of thrust: a hop off the runway (a take-off re-contact, never a landing), then the
    # slow roll of a take-off that cannot climb; the time limit ends it, nothing unsafe yet
    rc, _, s = _sim(
        tmp_path, capsys, "takeoff", "--set", "truth.thrust_max_n=3", "--set",
        "scenario.max_time_s=30",
    )  # fmt: skip
    assert rc == EXIT_INCOMPLETE and s["verdict"] == "incomplete"
    assert s["end_reason"] == "time limit reached" and not _failed(s)
    assert s["touchdown_x_m"] is None and s["touchdown_miss_m"] is None
