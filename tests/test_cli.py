"""`fw-offboard demo` / `sim`: every file written is read back; bad input writes nothing."""

import csv
import json
import subprocess
import sys

import matplotlib.image
import pytest
from pyulog import ULog

from fw_offboard.cli import main
from fw_offboard.records import LawRecord, Phase, PlantRecord, field_names


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "run"
    assert main(["demo", "--out", str(out)]) == 0
    return out


def test_demo_writes_and_reads_back(demo_dir):
    names = sorted(p.name for p in demo_dir.iterdir())
    assert names == [
        "flight.csv",
        "flight.ulg",
        "landing.png",
        "states.png",
        "summary.json",
        "takeoff.png",
    ]
    for png in demo_dir.glob("*.png"):  # real images, of the figure's size
        image = matplotlib.image.imread(png)
        assert image.ndim == 3 and image.shape[0] > 800 and image.shape[1] > 600
    summary = json.loads((demo_dir / "summary.json").read_text())
    for key in [
        "scenario",
        "sim_time_s",
        "wall_time_s",
        "liftoff_time_s",
        "liftoff_airspeed_mps",
        "liftoff_distance_m",
        "max_pitch_on_ground_rad",
        "tail_strike",
        "stall",
        "touchdown_time_s",
        "touchdown_sink_mps",
        "touchdown_pitch_rad",
        "touchdown_x_m",
        "touchdown_miss_m",
        "rollout_distance_m",
        "final_speed_mps",
        "thrust_saturated_s",
        "rms_e1",
        "rms_e2",
        "rms_e3",
    ]:
        assert key in summary, key
    assert summary["scenario"] == "mission" and summary["completed"]

    with open(demo_dir / "flight.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    expected = ["timestamp", *field_names(PlantRecord)[1:], *field_names(LawRecord)[1:]]
    assert list(rows[0].keys()) == [*expected, "phase_name"]
    nominal = {p.name for p in Phase if p <= Phase.STOPPED}  # no go-around, no rejection
    assert {r["phase_name"] for r in rows} == nominal
    assert len(rows) > 1000
    assert {int(r["phase"]) for r in rows} == set(range(10))

    ulog = ULog(str(demo_dir / "flight.ulg"))
    topics = {d.name: d for d in ulog.data_list}
    for t in [
        "vehicle_local_position",
        "vehicle_attitude",
        "vehicle_attitude_setpoint",
        "vehicle_rates_setpoint",
        "vehicle_status",
        "airspeed_validated",
        "fw_plant_state",
        "fw_unified_law",
    ]:
        assert t in topics, t
    law = topics["fw_unified_law"].data
    assert set(field_names(LawRecord)) <= set(law)
    assert len(law["timestamp"]) == len(rows)
    plant = topics["fw_plant_state"].data
    # the same numbers in ULog (float32) and CSV
    i = len(rows) // 2
    assert plant["alt_m"][i] == pytest.approx(float(rows[i]["alt_m"]), rel=1e-6, abs=1e-6)
    lpos = topics["vehicle_local_position"].data
    j = list(plant["timestamp"]).index(lpos["timestamp"][len(lpos["timestamp"]) // 2])
    assert lpos["z"][len(lpos["timestamp"]) // 2] == pytest.approx(-plant["alt_m"][j], abs=1e-5)
    # PX4's logger rates: local position at 10 Hz, rate setpoints at 50 Hz
    duration_s = (law["timestamp"][-1] - law["timestamp"][0]) * 1e-6
    assert len(lpos["timestamp"]) == pytest.approx(10 * duration_s, rel=0.02)
    n_rates = len(topics["vehicle_rates_setpoint"].data["timestamp"])
    assert n_rates == pytest.approx(50 * duration_s, rel=0.02)
    assert ulog.msg_info_dict["sys_name"] == "fw-offboard"
    assert "law_k_T" in ulog.initial_parameters
    texts = [m.message for m in ulog.logged_messages]
    assert any("touchdown" in t for t in texts) and any("lift-off" in t for t in texts)


def test_bad_config_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["sim", "landing", "--set", "airframe.mass_kg=-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "airframe.mass_kg" in err[0]
    assert not out.exists()


def test_reusing_a_run_folder_is_refused(demo_dir, capsys):
    before = (demo_dir / "flight.ulg").stat().st_mtime_ns
    assert main(["sim", "takeoff", "--out", str(demo_dir)]) == 2
    assert "flight" in capsys.readouterr().err
    assert (demo_dir / "flight.ulg").stat().st_mtime_ns == before


def test_console_script_help():
    r = subprocess.run(
        [sys.executable, "-m", "fw_offboard.cli", "sim", "--help"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "takeoff" in r.stdout and "--set" in r.stdout


def test_sim_landing_no_plots(tmp_path):
    out = tmp_path / "land"
    assert main(["sim", "landing", "--no-plots", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"] == "landing" and s["touchdown_sink_mps"] <= 0.25
    assert not list(out.glob("*.png")) and not list(out.glob("*.part"))
