"""FlightLogWriter: a run's ULog (PX4 + project topics), CSV and summary, abort, disk full."""

from __future__ import annotations

import csv
import errno
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from fw_offboard.logs import atomic
from fw_offboard.logs.atomic import LogWriteError
from fw_offboard.logs.flight_log import CSV_BLOCK_ROWS, FlightLogWriter
from fw_offboard.logs.px4_topics import pitch_to_quaternion
from fw_offboard.records import EventRecord, LawRecord, Phase, PlantRecord
from fw_offboard.state import Command, VehicleState

T0 = 1_000_000
DT = 20_000


def vehicle(k: int, **kw: object) -> VehicleState:
    args = dict(
        timestamp_us=T0 + DT * k,
        x_m=10.0 + 0.7 * k,
        alt_m=0.1 * k,
        ground_speed_mps=14.0 + 0.1 * k,
        climb_rate_mps=0.5 + 0.01 * k,
        u_mps=14.5,
        w_mps=0.3,
        pitch_rad=0.1 + 0.02 * k,
        q_radps=0.05 * k,
        airspeed_mps=15.0 + 0.1 * k,
        alpha_rad=0.07,
        on_ground=k == 0,
        armed=True,
        offboard=True,
    )
    args.update(kw)
    return VehicleState(**args)  # type: ignore[arg-type]


def command(k: int) -> Command:
    return Command(
        timestamp_us=T0 + DT * k,
        thrust_n=12.0,
        throttle=0.6 + 0.01 * k,
        pitch_accel_radps2=0.2,
        pitch_rate_sp_radps=0.03 * k,
        pitch_sp_rad=0.15 + 0.01 * k,
    )


def plant(k: int) -> PlantRecord:
    return PlantRecord(
        timestamp=T0 + DT * k,
        x_m=10.0 + 0.7 * k,
        alt_m=0.1 * k,
        u_mps=14.5,
        w_mps=0.3,
        pitch_rad=0.1 + 0.02 * k,
        q_radps=0.05 * k,
        airspeed_mps=15.0 + 0.1 * k,
        alpha_rad=0.07,
        on_ground=int(k == 0),
        normal_force_n=20.0 if k == 0 else 0.0,
        friction_n=0.4 if k == 0 else 0.0,
        thrust_n=12.0,
        pitch_accel_radps2=0.2,
    )


def law(k: int) -> LawRecord:
    return LawRecord(
        timestamp=T0 + DT * k,
        phase=Phase.CLIMB if k else Phase.ROTATION,
        u_d_mps=15.0,
        u_d_dot_mps2=0.0,
        pitch_d_rad=0.15,
        q_d_radps=0.01,
        q_d_dot_radps2=0.0,
        e1=-0.5 + 0.1 * k,
        e2=0.02,
        e3=-0.003,
        thrust_cmd_n=13.5,
        pitch_accel_cmd_radps2=0.2,
        thrust_saturated=int(k == 3),
    )


N = 5


def _run(out: Path, side: str = "embedded", **kw: object) -> FlightLogWriter:
    # every step into every topic here; PX4's logger intervals have a test of their own
    kw.setdefault("px4_intervals_us", {})
    log = FlightLogWriter(out, side=side, parameters={"FW_T_MAX": 20.0, "FW_MODE": 2}, **kw)
    for k in range(N):
        log.write_step(vehicle(k), command(k), plant(k), law(k))
        if k == 1:
            log.event(EventRecord(T0 + DT * k, "NOTICE", "lift-off"))
    return log


def _f32(values: object) -> np.ndarray:
    return np.asarray(values, dtype=np.float32)


def test_finished_run_files(tmp_path: Path) -> None:
    out = tmp_path / "runs" / "r1"
    log = _run(out, info={"ver_hw": "LOOPBACK"})
    res = log.finish(
        {
            "landed": True,
            "dispersion_m": np.float64(1.25),
            "t_max": math.inf,
            "bad": [math.nan, 2.0],
            "nested": {"x": -math.inf},
        }
    )
    assert res.complete and res.degraded_reason is None
    assert sorted(p.name for p in out.iterdir()) == ["flight.csv", "flight.ulg", "summary.json"]
    assert set(res.files) == {out / "flight.csv", out / "flight.ulg", out / "summary.json"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary == {
        "landed": True,
        "dispersion_m": 1.25,
        "t_max": None,
        "bad": [None, 2.0],
        "nested": {"x": None},
    }
    with pytest.raises(RuntimeError, match="already closed"):
        log.finish({})


def test_ulog_px4_topics(tmp_path: Path) -> None:
    _run(tmp_path).finish({})
    ulog = ULog(str(tmp_path / "flight.ulg"))
    assert not ulog.file_corruption
    assert ulog.msg_info_dict["fw_side"] == "embedded"
    assert ulog.initial_parameters == {"MAV_TYPE": 1, "FW_T_MAX": 20.0, "FW_MODE": 2}
    assert {d.name for d in ulog.data_list} == {
        "vehicle_gps_position",
        "vehicle_global_position",
        "vehicle_air_data",
        "airspeed",
        "sensor_combined",
        "actuator_motors",
        "vehicle_thrust_setpoint",
        "tecs_status",
        "vehicle_local_position",
        "vehicle_attitude",
        "vehicle_angular_velocity",
        "vehicle_status",
        "airspeed_validated",
        "vehicle_attitude_setpoint",
        "vehicle_rates_setpoint",
        "fw_plant_state",
        "fw_unified_law",
    }
    vs = [vehicle(k) for k in range(N)]
    cs = [command(k) for k in range(N)]
    ts = [v.timestamp_us for v in vs]

    lp = ulog.get_dataset("vehicle_local_position").data
    assert lp["timestamp"].tolist() == ts and lp["timestamp_sample"].tolist() == ts
    np.testing.assert_array_equal(lp["x"], _f32([v.x_m for v in vs]))
    np.testing.assert_array_equal(lp["z"], _f32([-v.alt_m for v in vs]))
    np.testing.assert_array_equal(lp["vx"], _f32([v.ground_speed_mps for v in vs]))
    np.testing.assert_array_equal(lp["vz"], _f32([-v.climb_rate_mps for v in vs]))
    np.testing.assert_array_equal(lp["dist_bottom"], _f32([v.alt_m for v in vs]))
    assert lp["y"].tolist() == [0.0] * N and lp["heading"].tolist() == [0.0] * N
    assert lp["xy_valid"].tolist() == [1] * N and lp["z_valid"].tolist() == [1] * N

    att = ulog.get_dataset("vehicle_attitude").data
    th = vs[2].pitch_rad
    assert [float(att[f"q[{i}]"][2]) for i in range(4)] == pytest.approx(
        [math.cos(th / 2), 0.0, math.sin(th / 2), 0.0], abs=1e-7
    )
    np.testing.assert_array_equal(att["q[2]"], _f32([math.sin(v.pitch_rad / 2) for v in vs]))

    av = ulog.get_dataset("vehicle_angular_velocity").data
    np.testing.assert_array_equal(av["xyz[1]"], _f32([v.q_radps for v in vs]))

    st = ulog.get_dataset("vehicle_status").data
    assert st["nav_state"].tolist() == [14] * N
    assert st["arming_state"].tolist() == [2] * N
    assert st["vehicle_type"].tolist() == [2] * N and st["is_vtol"].tolist() == [0] * N

    asp = ulog.get_dataset("airspeed_validated").data
    np.testing.assert_array_equal(asp["true_airspeed_m_s"], _f32([v.airspeed_mps for v in vs]))
    np.testing.assert_array_equal(asp["indicated_airspeed_m_s"], asp["true_airspeed_m_s"])

    sp = ulog.get_dataset("vehicle_attitude_setpoint").data
    np.testing.assert_array_equal(sp["pitch_body"], _f32([c.pitch_sp_rad for c in cs]))
    np.testing.assert_array_equal(sp["thrust_body[0]"], _f32([c.throttle for c in cs]))
    np.testing.assert_array_equal(sp["q_d[2]"], _f32([math.sin(c.pitch_sp_rad / 2) for c in cs]))
    rs = ulog.get_dataset("vehicle_rates_setpoint").data
    np.testing.assert_array_equal(rs["pitch"], _f32([c.pitch_rate_sp_radps for c in cs]))
    np.testing.assert_array_equal(rs["thrust_body[0]"], _f32([c.throttle for c in cs]))
    assert rs["thrust_body[2]"].tolist() == [0.0] * N

    assert [(m.log_level_str(), m.timestamp, m.message) for m in ulog.logged_messages] == [
        ("NOTICE", T0 + DT, "lift-off")
    ]


def test_ulog_project_topics(tmp_path: Path) -> None:
    _run(tmp_path).finish({})
    ulog = ULog(str(tmp_path / "flight.ulg"))
    ps = ulog.get_dataset("fw_plant_state")
    types = {f.field_name: f.type_str for f in ps.field_data}
    assert types["on_ground"] == "uint8_t" and types["x_m"] == "float"
    assert ps.data["timestamp"].tolist() == [plant(k).timestamp for k in range(N)]
    assert ps.data["on_ground"].tolist() == [1, 0, 0, 0, 0]
    np.testing.assert_array_equal(
        ps.data["friction_n"], _f32([plant(k).friction_n for k in range(N)])
    )
    np.testing.assert_array_equal(
        ps.data["pitch_rad"], _f32([plant(k).pitch_rad for k in range(N)])
    )
    lw = ulog.get_dataset("fw_unified_law")
    types = {f.field_name: f.type_str for f in lw.field_data}
    assert types["phase"] == "uint8_t" and types["thrust_saturated"] == "uint8_t"
    assert lw.data["phase"].tolist() == [2, 3, 3, 3, 3]
    assert lw.data["thrust_saturated"].tolist() == [0, 0, 0, 1, 0]
    np.testing.assert_array_equal(lw.data["e1"], _f32([law(k).e1 for k in range(N)]))


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_csv_columns_and_values(tmp_path: Path) -> None:
    _run(tmp_path).finish({})
    with open(tmp_path / "flight.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header[:3] == ["timestamp", "x_m", "alt_m"]
    assert header.index("pitch_accel_radps2") < header.index("wind_headwind_mps")
    assert header.index("wind_updraft_mps") < header.index("phase")
    assert header[-2:] == ["thrust_saturated", "phase_name"] and "timestamp" not in header[1:]
    assert len(header) == 1 + 15 + 12 + 1
    rows = _csv(tmp_path / "flight.csv")
    assert [int(r["timestamp"]) for r in rows] == [T0 + DT * k for k in range(N)]
    assert [float(r["x_m"]) for r in rows] == [plant(k).x_m for k in range(N)]  # exact
    assert [r["phase"] for r in rows] == ["2", "3", "3", "3", "3"]
    assert [r["phase_name"] for r in rows] == ["ROTATION"] + ["CLIMB"] * 4
    assert float(rows[4]["e1"]) == law(4).e1


def test_csv_blocks_keep_every_row_and_value(tmp_path: Path) -> None:
    """Rows are written in blocks (CSV_BLOCK_ROWS, and at each flush): across block
    boundaries and flushes every row is there once, in order, with every value exact, a
    missing side as empty cells, ints from bools as ints, nan and inf as such."""
    n = 2 * CSV_BLOCK_ROWS + 37
    log = FlightLogWriter(tmp_path, side="embedded", parameters={}, px4_intervals_us={})
    for k in range(n):
        p = replace(plant(k), w_mps=math.nan if k % 7 == 0 else 1.0 / (k + 3), on_ground=k % 2 == 0)
        lw = replace(law(k), e2=math.inf if k == 5 else 0.1 * k, thrust_saturated=k % 3 == 0)
        log.write_step(vehicle(k), None, None if k % 11 == 4 else p, None if k % 13 == 6 else lw)
        if k == 300:
            log.flush()
            assert len(_csv(tmp_path / "flight.csv.part")) == 301  # everything up to the flush
    log.finish({})
    rows = _csv(tmp_path / "flight.csv")
    assert [int(r["timestamp"]) for r in rows] == [T0 + DT * k for k in range(n)]
    for k, r in enumerate(rows):
        if k % 11 == 4:
            assert r["x_m"] == "" and r["on_ground"] == ""
        else:
            w = float(r["w_mps"])
            assert math.isnan(w) if k % 7 == 0 else w == 1.0 / (k + 3)
            assert r["on_ground"] == str(int(k % 2 == 0)) and float(r["x_m"]) == plant(k).x_m
        if k % 13 == 6:
            assert r["e1"] == "" and r["phase"] == "" and r["phase_name"] == ""
        else:
            assert float(r["e2"]) == (math.inf if k == 5 else 0.1 * k)
            assert r["thrust_saturated"] == str(int(k % 3 == 0))
            assert r["phase_name"] == ("ROTATION" if k == 0 else "CLIMB")


def test_offboard_side_without_plant(tmp_path: Path) -> None:
    log = FlightLogWriter(tmp_path, side="offboard", parameters={})
    log.write_step(vehicle(0, offboard=False, armed=False), None, None, law(0))
    log.write_step(vehicle(1), command(1), None, law(1))
    log.finish({})
    rows = _csv(tmp_path / "flight.csv")
    assert rows[0]["x_m"] == "" and rows[1]["friction_n"] == ""
    assert float(rows[1]["e1"]) == law(1).e1  # exact round trip (shortest form)
    ulog = ULog(str(tmp_path / "flight.ulg"))
    assert "fw_plant_state" not in {d.name for d in ulog.data_list}
    st = ulog.get_dataset("vehicle_status").data
    assert st["nav_state"].tolist() == [0, 14] and st["arming_state"].tolist() == [1, 2]
    assert len(ulog.get_dataset("vehicle_rates_setpoint").data["timestamp"]) == 1


def test_nonmonotonic_samples_dropped_from_ulog(tmp_path: Path) -> None:
    log = FlightLogWriter(tmp_path, side="embedded", parameters={}, px4_intervals_us={})
    for k in (0, 2, 1, 3):
        log.write_step(vehicle(k), None, None, None)
    assert log.nonmonotonic_dropped == 10  # ten vehicle topics at the step back in time
    log.finish({})
    lp = ULog(str(tmp_path / "flight.ulg")).get_dataset("vehicle_local_position")
    assert lp.data["timestamp"].tolist() == [T0, T0 + 2 * DT, T0 + 3 * DT]
    assert len(_csv(tmp_path / "flight.csv")) == 4


def test_abort_leaves_nothing_complete(tmp_path: Path) -> None:
    log = _run(tmp_path)
    res = log.abort("operator stop")
    assert not res.complete
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["flight.csv.part", "flight.ulg.part"]
    ulog = ULog(str(tmp_path / "flight.ulg.part"))
    assert ulog.logged_messages[-1].message == "run aborted: operator stop"
    assert len(ulog.get_dataset("fw_unified_law").data["timestamp"]) == N
    assert len(_csv(tmp_path / "flight.csv.part")) == N


def test_exception_in_with_block_aborts(tmp_path: Path) -> None:
    with pytest.raises(KeyError), FlightLogWriter(tmp_path, side="plant", parameters={}) as log:
        log.write_step(vehicle(0), None, plant(0), None)
        raise KeyError("boom")
    assert not (tmp_path / "flight.ulg").exists() and not (tmp_path / "summary.json").exists()
    assert "KeyError" in ULog(str(tmp_path / "flight.ulg.part")).logged_messages[-1].message


def test_folder_errors(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    with pytest.raises(LogWriteError, match="cannot create log folder") as err:
        FlightLogWriter(tmp_path / "afile" / "run", side="embedded", parameters={})
    assert str(tmp_path / "afile" / "run") in str(err.value)
    with pytest.raises(ValueError, match="side"):
        FlightLogWriter(tmp_path / "r", side="ground", parameters={})
    _run(tmp_path / "done").finish({"n": 1})
    with pytest.raises(LogWriteError, match="already holds a run"):
        FlightLogWriter(tmp_path / "done", side="embedded", parameters={})
    FlightLogWriter(tmp_path / "done", side="embedded", parameters={}, overwrite=True).abort("x")
    assert sorted(p.name for p in (tmp_path / "done").iterdir()) == [
        "flight.csv.part",
        "flight.ulg.part",
    ]


def test_disk_full_degrades_without_raising(tmp_path: Path, monkeypatch) -> None:
    log = _run(tmp_path)
    log.flush()  # N steps are durable

    def full(self: atomic.PartFile, data: bytes) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.PartFile, "write", full)
    log.write_step(vehicle(N), command(N), plant(N), law(N))  # must not raise
    assert log.degraded and "No space left" in (log.degraded_reason or "")
    log.write_step(vehicle(N + 1), command(N + 1), plant(N + 1), law(N + 1))
    log.event(EventRecord(T0, "INFO", "ignored"))
    log.flush()
    monkeypatch.undo()
    res = log.finish({"landed": False})
    assert not res.complete and res.degraded_reason == log.degraded_reason
    assert not (tmp_path / "flight.ulg").exists() and not (tmp_path / "flight.csv").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["landed"] is False and "No space left" in summary["log_degraded_reason"]
    ulog = ULog(str(tmp_path / "flight.ulg.part"))
    assert ulog.get_dataset("fw_plant_state").data["timestamp"].tolist() == [
        T0 + DT * k for k in range(N)
    ]


def test_fsync_failure_on_flush_degrades(tmp_path: Path, monkeypatch) -> None:
    log = _run(tmp_path)

    def failing_fsync(fd: int) -> None:
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(atomic.os, "fsync", failing_fsync)
    log.flush()
    assert log.degraded and "Input/output error" in (log.degraded_reason or "")
    assert "flight.ulg.part" in (log.degraded_reason or "")


def test_quaternion_rotates_nose_up() -> None:
    th = 0.3
    w, x, y, z = pitch_to_quaternion(th)
    u = np.array([x, y, z])
    nose = np.array([1.0, 0.0, 0.0])  # FRD body x
    t = 2.0 * np.cross(u, nose)
    ned = nose + w * t + np.cross(u, t)
    np.testing.assert_allclose(ned, [math.cos(th), 0.0, -math.sin(th)], atol=1e-12)
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)


def test_px4_topics_at_px4_logger_intervals(tmp_path: Path) -> None:
    log = FlightLogWriter(tmp_path, side="embedded", parameters={})
    steps = 250  # 5 s at 50 Hz (DT = 20 ms)
    for k in range(steps):
        log.write_step(vehicle(k), command(k), plant(k), law(k))
    log.finish({})
    ulog = ULog(str(tmp_path / "flight.ulg"))

    def count(name: str) -> int:
        return len(ulog.get_dataset(name).data["timestamp"])

    # intervals of PX4's default logger profile, in steps of 20 ms: 100, 50, 20, 200 ms
    assert count("vehicle_local_position") == steps // 5
    assert count("vehicle_attitude") == -(-steps // 3)  # every 60 ms: 50 ms rounds up
    assert count("vehicle_rates_setpoint") == steps
    assert count("airspeed_validated") == steps // 10
    assert count("vehicle_status") == 5  # once a second (no change of state here)
    assert count("fw_plant_state") == count("fw_unified_law") == steps
