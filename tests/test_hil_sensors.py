"""Sensor models of the HIL bridge agree with the plant state."""

from __future__ import annotations

import math

import pytest

from fw_offboard.config import Config
from fw_offboard.mavlink.adapter import MavCodec
from hil.sensors import (
    ALL_SENSOR_BITS,
    PlantTruth,
    SensorConfig,
    SensorModel,
    attitude_quaternion,
    isa_pressure_hpa,
    pressure_altitude_m,
    specific_force_frd,
)
from sim_plant.dynamics import PlantInputs, PlantState, advance, forces

CFG = Config()
SEA_LEVEL = SensorConfig(home_alt_m=0.0)


def _truth(state: PlantState, inp: PlantInputs, t_us: int = 4000) -> PlantTruth:
    f = forces(state, inp, CFG.airframe, CFG.environment)
    thrust = min(max(inp.thrust_n, 0.0), CFG.airframe.thrust_max_n)
    return PlantTruth(t_us, state, f, thrust)


def _model(cfg: SensorConfig = SEA_LEVEL) -> SensorModel:
    return SensorModel(cfg, CFG.environment, CFG.airframe.mass_kg)


def test_at_rest_on_the_runway_at_sea_level():
    truth = _truth(PlantState(), PlantInputs(0.0, elevator_rad=0.0))
    s = _model().hil_sensor(truth)
    assert s.accel_frd_mps2 == pytest.approx((0.0, 0.0, -9.81), abs=1e-12)
    assert s.gyro_frd_radps == (0.0, 0.0, 0.0)
    assert s.abs_pressure_hpa == pytest.approx(1013.25, abs=1e-9)
    assert s.temperature_degc == pytest.approx(15.0, abs=1e-9)
    assert s.pressure_alt_m == pytest.approx(0.0, abs=1e-6)
    assert s.diff_pressure_hpa == 0.0
    assert s.fields_updated == ALL_SENSOR_BITS
    for group in (7, 56, 448, 6656, 1024):
        assert s.fields_updated & group == group
    assert s.sensor_id == 0
    # level, heading north: the body field is the NED field
    assert s.mag_frd_gauss == pytest.approx((0.2148, 0.0098, 0.4292))
    g = _model().hil_gps(truth)
    assert (g.lat_deg, g.lon_deg, g.alt_msl_m) == (47.397742, 8.545594, 0.0)
    assert g.vel_ned_mps == (0.0, 0.0, -0.0)
    assert g.fix_type == 3 and g.mavlink_fields()["cog"] == 65535


def test_at_rest_with_thrust_static_friction_holds_and_accel_stays_1g():
    # thrust below the static friction limit: the aircraft does not move, feels only 1 g
    truth = _truth(PlantState(), PlantInputs(0.5, elevator_rad=0.0))
    assert specific_force_frd(truth, CFG.airframe.mass_kg) == pytest.approx(
        (0.0, 0.0, -9.81), abs=1e-12
    )


def test_baro_at_home_elevation_follows_isa():
    s = _model(SensorConfig(home_alt_m=488.0)).hil_sensor(
        _truth(
            PlantState(alt_m=12.0, u_mps=6.0, on_ground=False), PlantInputs(5.0, elevator_rad=0.0)
        )
    )
    assert s.abs_pressure_hpa == pytest.approx(isa_pressure_hpa(500.0))
    assert 954.0 < s.abs_pressure_hpa < 955.0  # ISA at 500 m: 954.6 hPa
    assert s.pressure_alt_m == pytest.approx(500.0, abs=1e-6)
    assert s.temperature_degc == pytest.approx(15.0 - 6.5 * 0.5)
    assert pressure_altitude_m(1013.25) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 237.0])
def test_steady_flight_diff_pressure_and_gps_velocity(heading_deg):
    state = PlantState(x_m=100.0, alt_m=20.0, u_mps=6.0, w_mps=0.4, pitch_rad=0.1, on_ground=False)
    inp = PlantInputs(6.0, elevator_rad=-0.1)
    truth = _truth(state, inp)
    cfg = SensorConfig(home_alt_m=0.0, runway_heading_deg=heading_deg)
    model = _model(cfg)
    s = model.hil_sensor(truth)
    v = math.hypot(6.0, 0.4)
    assert s.diff_pressure_hpa == pytest.approx(0.5 * 1.22 * v * v / 100.0, rel=1e-12)
    g = model.hil_gps(truth)
    vx = 6.0 * math.cos(0.1) + 0.4 * math.sin(0.1)  # ground speed along the runway
    climb = 6.0 * math.sin(0.1) - 0.4 * math.cos(0.1)
    psi = math.radians(heading_deg)
    assert g.vel_ned_mps == pytest.approx((vx * math.cos(psi), vx * math.sin(psi), -climb))
    assert g.alt_msl_m == pytest.approx(20.0)
    north = 100.0 * math.cos(psi)
    assert (g.lat_deg - 47.397742) * math.pi / 180 * 6_371_000 == pytest.approx(north, abs=1e-6)
    if vx > 0.1:
        assert g.cog_deg == pytest.approx(heading_deg % 360.0)
    sq = model.hil_state_quaternion(truth)
    assert sq.quaternion_wxyz == pytest.approx(attitude_quaternion(0.1, psi))
    assert sq.rates_frd_radps == (0.0, 0.0, 0.0)
    assert sq.airspeed_mps == pytest.approx(v)


def test_mag_magnitude_is_preserved_and_pitch_rotates_it():
    model = _model(SensorConfig(runway_heading_deg=45.0))
    state = PlantState(alt_m=5.0, u_mps=6.0, pitch_rad=0.3, on_ground=False)
    m = model.hil_sensor(_truth(state, PlantInputs(0.0, elevator_rad=0.0))).mag_frd_gauss
    assert math.hypot(*m) == pytest.approx(math.hypot(0.2148, 0.0098, 0.4292))
    assert m != pytest.approx((0.2148, 0.0098, 0.4292))


@pytest.mark.parametrize(
    "state",
    [
        PlantState(alt_m=20.0, u_mps=6.0, w_mps=0.5, pitch_rad=0.08, q_radps=0.05, on_ground=False),
        PlantState(3.0, 0.0, 3.0 * math.cos(0.05), 3.0 * math.sin(0.05), 0.05, 0.0, True),
    ],
)
def test_accelerometer_is_the_specific_force_of_the_plant_motion(state):
    """Finite-difference the plant's inertial velocity: f = a - g, rotated into the body."""
    inp = PlantInputs(10.0, elevator_rad=0.0)
    af, env = CFG.airframe, CFG.environment
    truth = _truth(state, inp)
    h = 1e-5

    def v_inertial(s: PlantState) -> tuple[float, float]:  # (horizontal, up)
        ct, st = math.cos(s.pitch_rad), math.sin(s.pitch_rad)
        return s.u_mps * ct + s.w_mps * st, s.u_mps * st - s.w_mps * ct

    nxt = advance(state, inp, af, env, h).state
    ax = (v_inertial(nxt)[0] - v_inertial(state)[0]) / h
    az_up = (v_inertial(nxt)[1] - v_inertial(state)[1]) / h
    # specific force in the runway frame (x forward, up), then into body FRD
    fx_w, fup_w = ax, az_up + env.g_mps2
    th = state.pitch_rad
    expect = (
        fx_w * math.cos(th) + fup_w * math.sin(th),
        fx_w * math.sin(th) - fup_w * math.cos(th),
    )
    got = specific_force_frd(truth, af.mass_kg)
    assert (got[0], got[2]) == pytest.approx(expect, abs=2e-3)


def test_noise_is_seeded_and_bias_is_added():
    truth = _truth(PlantState(), PlantInputs(0.0, elevator_rad=0.0))
    noisy = SensorConfig(home_alt_m=0.0, accel_noise_mps2=0.1, baro_noise_hpa=0.05, seed=7)
    a = [_model(noisy).hil_sensor(truth) for _ in range(2)]
    assert a[0] == a[1]  # same seed, same first sample
    assert a[0].accel_frd_mps2 != (0.0, 0.0, -9.81)
    m = _model(noisy)
    samples = [m.hil_sensor(truth).accel_frd_mps2[2] for _ in range(2000)]
    mean = sum(samples) / len(samples)
    sd = math.sqrt(sum((x - mean) ** 2 for x in samples) / len(samples))
    assert mean == pytest.approx(-9.81, abs=0.01) and sd == pytest.approx(0.1, rel=0.1)
    biased = _model(SensorConfig(home_alt_m=0.0, gyro_bias_y_radps=0.01, baro_bias_hpa=1.0))
    b = biased.hil_sensor(truth)
    assert b.gyro_frd_radps[1] == 0.01 and b.abs_pressure_hpa == pytest.approx(1014.25)


def test_messages_encode_in_mavlink_units():
    state = PlantState(x_m=50.0, alt_m=10.0, u_mps=6.0, pitch_rad=0.05, on_ground=False)
    truth = _truth(state, PlantInputs(5.0, elevator_rad=0.0))
    model = _model(SensorConfig(home_alt_m=100.0))
    codec = MavCodec(1, 51)
    frames = (
        codec.encode("HIL_SENSOR", **model.hil_sensor(truth).mavlink_fields())
        + codec.encode("HIL_GPS", **model.hil_gps(truth).mavlink_fields())
        + codec.encode("HIL_STATE_QUATERNION", **model.hil_state_quaternion(truth).mavlink_fields())
    )
    msgs = {m.name: m for m in MavCodec(2, 2).decode(frames)}
    assert frames[0] == 0xFD  # MAVLink 2
    s, g, q = msgs["HIL_SENSOR"], msgs["HIL_GPS"], msgs["HIL_STATE_QUATERNION"]
    assert s["fields_updated"] == ALL_SENSOR_BITS and s["id"] == 0
    assert s["abs_pressure"] == pytest.approx(isa_pressure_hpa(110.0), rel=1e-6)
    assert g["alt"] == 110_000 and g["fix_type"] == 3 and g["satellites_visible"] == 10
    assert g["vn"] == pytest.approx(600 * math.cos(0.05), abs=1) and g["eph"] == 30
    assert q["alt"] == 110_000 and q["true_airspeed"] == 600
