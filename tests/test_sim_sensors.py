"""One observation model: fw-sim's telemetry and the HIL sensors read the plant the same way."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from fw_offboard.config import Config
from hil.sensors import SensorConfig, SensorModel
from sim_plant.constants import EARTH_FIELD_NED_GAUSS, HOME, ISA_EXPONENT
from sim_plant.dynamics import PlantInputs, PlantState, forces
from sim_plant.sensors import (
    GaussianErrors,
    ObservationModel,
    PlantTruth,
    SensorNoise,
    isa_pressure_hpa,
)
from sim_plant.telemetry import TelemetryInput, builders

CFG = Config()
FLYING = PlantState(x_m=80.0, alt_m=15.0, u_mps=6.0, w_mps=0.3, pitch_rad=0.07, on_ground=False)


def _telemetry(state: PlantState, env=CFG.environment, thrust_n: float = 5.0) -> TelemetryInput:
    f = forces(state, PlantInputs(thrust_n, elevator_rad=0.0), CFG.airframe, env)
    return TelemetryInput(
        time_us=40_000,
        plant=state,
        forces=f,
        thrust_n=thrust_n,
        throttle=thrust_n / CFG.airframe.thrust_max_n,
        base_mode=0,
        custom_mode=0,
        system_status=3,
        landed_state=2,
        target=None,
        mass_kg=CFG.airframe.mass_kg,
        environment=env,
    )


def _hil(t: TelemetryInput) -> SensorModel:
    return SensorModel(SensorConfig(), t.environment, t.mass_kg)


def _truth(t: TelemetryInput) -> PlantTruth:
    return PlantTruth(t.time_us, t.plant, t.forces, t.thrust_n)


@pytest.mark.parametrize("state", [PlantState(), FLYING])
def test_highres_imu_and_hil_sensor_are_the_same_reading(state):
    t = _telemetry(state)
    imu = builders(HOME)["HIGHRES_IMU"](t)
    s = _hil(t).hil_sensor(_truth(t)).mavlink_fields()
    for key in ("xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro", "xmag", "ymag", "zmag"):
        assert imu[key] == s[key], key
    for key in ("abs_pressure", "diff_pressure", "pressure_alt", "temperature"):
        assert imu[key] == s[key], key
    if state.pitch_rad == 0.0:  # level, heading north: the body field is the NED field
        assert (imu["xmag"], imu["ymag"], imu["zmag"]) == pytest.approx(EARTH_FIELD_NED_GAUSS)


def test_global_position_and_hil_gps_agree():
    t = _telemetry(FLYING)
    gp = builders(HOME)["GLOBAL_POSITION_INT"](t)
    g = _hil(t).hil_gps(_truth(t)).mavlink_fields()
    assert (gp["lat"], gp["lon"], gp["alt"]) == (g["lat"], g["lon"], g["alt"])
    assert gp["alt"] == round((HOME.alt_amsl_m + 15.0) * 1000.0)
    assert (gp["vx"], gp["vy"], gp["vz"]) == (g["vn"], g["ve"], g["vd"])


def test_diff_pressure_uses_the_plants_density_and_the_air_relative_speed():
    env = replace(CFG.environment, rho_kgpm3=1.0, headwind_mps=3.0)
    t = _telemetry(PlantState(), env, thrust_n=0.0)  # at rest on the runway, 3 m/s headwind
    assert t.forces.airspeed_mps == pytest.approx(3.0)
    imu = builders(HOME)["HIGHRES_IMU"](t)
    assert imu["diff_pressure"] == pytest.approx(0.5 * 1.0 * 3.0**2 / 100.0, rel=1e-12)
    assert builders(HOME)["VFR_HUD"](t)["airspeed"] == pytest.approx(3.0)
    assert builders(HOME)["LOCAL_POSITION_NED"](t)["vx"] == 0.0  # the GPS sees no motion
    r = ObservationModel(env, CFG.airframe.mass_kg).read(_truth(t))
    assert r.air_density_kgpm3 == 1.0
    assert r.indicated_airspeed_mps == r.true_airspeed_mps == t.forces.airspeed_mps


def test_telemetry_defaults_to_the_configs_air_density():
    assert TelemetryInput.__dataclass_fields__["environment"].default == CFG.environment
    assert CFG.environment.rho_kgpm3 == 1.22


def test_isa_constants():
    exponent = ISA_EXPONENT
    assert exponent == pytest.approx(5.2558, abs=1e-4)  # g0 M / (R L)
    assert isa_pressure_hpa(0.0) == 1013.25
    # the textbook form with rounded constants, to 2e-6
    textbook = 1013.25 * (1 - 2.25577e-5 * 488) ** 5.25588
    assert isa_pressure_hpa(488.0) == pytest.approx(textbook, rel=2e-6)


def test_errors_seam_zero_noise_is_the_identity_and_pressure_altitude_follows_the_baro():
    t = _telemetry(FLYING)
    model = ObservationModel(CFG.environment, CFG.airframe.mass_kg)
    clean = model.imu(_truth(t))
    assert GaussianErrors(SensorNoise()).imu(clean) == clean
    gps = model.gps(_truth(t))
    assert GaussianErrors(SensorNoise()).gps(gps) == gps
    biased = GaussianErrors(SensorNoise(baro_bias_hpa=-1.0)).imu(clean)
    assert biased.pressure_alt_m > clean.pressure_alt_m + 8.0  # 1 hPa is about 8 m
    assert clean.pressure_alt_m == pytest.approx(HOME.alt_amsl_m + 15.0, abs=1e-9)
    assert math.isclose(biased.abs_pressure_hpa, clean.abs_pressure_hpa - 1.0)
