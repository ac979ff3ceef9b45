"""The PX4 topics Flight Review's fixed-wing page reads: each written with the field names
and types of PX4's msg/*.msg (the subset the project can fill truthfully), MAV_TYPE = 1,
ver_sw a commit hash or absent, ver_hw, sys_uuid, and the phase names in the info."""

import re
import subprocess
import sys

import pytest
from pyulog import ULog

from fw_offboard.records import Phase

#: topic -> {field: ULog type} as in PX4-Autopilot msg/*.msg (SensorGps, VehicleGlobalPosition,
#: VehicleAirData, Airspeed, AirspeedValidated, ActuatorMotors, VehicleThrustSetpoint,
#: TecsStatus, VehicleAttitudeSetpoint, VehicleStatus, SensorCombined, VehicleLocalPosition).
EXPECTED = {
    "vehicle_gps_position": {
        "latitude_deg": "double",
        "longitude_deg": "double",
        "altitude_msl_m": "double",
        "fix_type": "uint8_t",
        "eph": "float",
        "epv": "float",
        "vel_m_s": "float",
        "satellites_used": "uint8_t",
    },
    "vehicle_global_position": {"lat": "double", "lon": "double", "alt": "float"},
    "vehicle_air_data": {"baro_alt_meter": "float", "baro_temp_celcius": "float", "rho": "float"},
    "airspeed": {
        "indicated_airspeed_m_s": "float",
        "true_airspeed_m_s": "float",
        "air_temperature_celsius": "float",
        "confidence": "float",
    },
    "airspeed_validated": {
        "true_airspeed_m_s": "float",
        "airspeed_sensor_measurement_valid": "bool",
    },
    "actuator_motors": {"timestamp_sample": "uint64_t", "control": "float[12]"},
    "vehicle_thrust_setpoint": {"xyz": "float[3]"},
    "tecs_status": {
        "height_rate": "float",
        "height_rate_setpoint": "float",
        "true_airspeed_sp": "float",
    },
    "vehicle_attitude_setpoint": {"yaw_sp_move_rate": "float", "q_d": "float[4]"},
    "vehicle_status": {"failsafe_and_user_took_over": "bool", "nav_state": "uint8_t"},
    "sensor_combined": {"gyro_rad": "float[3]", "accelerometer_m_s2": "float[3]"},
    "vehicle_local_position": {"ref_lat": "double", "ref_lon": "double"},
}


@pytest.fixture(scope="module")
def demo_ulog(tmp_path_factory):
    out = tmp_path_factory.mktemp("fr") / "run"
    subprocess.run(
        [sys.executable, "-m", "fw_offboard.cli", "sim", "landing", "--out", str(out)]
        + ["--no-plots"],
        check=True,
        capture_output=True,
    )
    return ULog(str(out / "flight.ulg"))


@pytest.mark.parametrize("topic", sorted(EXPECTED))
def test_topic_fields_and_types(demo_ulog, topic):
    assert topic in demo_ulog.message_formats, topic
    types = {}
    for t, n, name in demo_ulog.message_formats[topic].fields:
        types[name] = f"{t}[{n}]" if n > 1 else t
    for name, want in EXPECTED[topic].items():
        assert types.get(name) == want, (topic, name, types.get(name))
    data = demo_ulog.get_dataset(topic).data
    assert len(data["timestamp"]) > 10


def test_flight_review_values_are_truthful(demo_ulog):
    gps = demo_ulog.get_dataset("vehicle_gps_position").data
    lp = demo_ulog.get_dataset("vehicle_local_position").data
    assert gps["latitude_deg"].min() > 47.39 and lp["ref_lat"][0] > 47.39
    # no receiver simulated: accuracies unknown, not invented
    assert all(v != v for v in gps["eph"])
    motors = demo_ulog.get_dataset("actuator_motors").data
    assert 0.0 <= motors["control[0]"].max() <= 1.0


def test_identity_and_phase_info(demo_ulog):
    info = demo_ulog.msg_info_dict
    assert demo_ulog.initial_parameters["MAV_TYPE"] == 1
    assert "ver_sw" not in info or re.fullmatch(r"[0-9a-f]{40}", info["ver_sw"])
    assert info["ver_hw"] and re.fullmatch(r"[0-9a-f]{32}", info["sys_uuid"])
    assert info["ver_data_format"] == 2
    for p in Phase:
        assert info[f"fw_phase_{p.value}"] == p.name


def test_rates(demo_ulog):
    """Every control step: 50 Hz in the embedded run (its 20 ms step); fw-sim writes at its
    5 ms physics step (200 Hz, not checked here)."""
    for topic in ("vehicle_angular_velocity", "sensor_combined"):
        ts = demo_ulog.get_dataset(topic).data["timestamp"]
        rate = (len(ts) - 1) / ((ts[-1] - ts[0]) * 1e-6)
        assert rate == pytest.approx(50.0, rel=0.01)
