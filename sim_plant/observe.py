"""What the plant shows the rest of the project: the controller's (perfect) view of a plant
state, its ``fw_plant_state`` log record, and the scenarios' initial states.

Shared by every edge that runs the plant: the embedded link, ``fw-sim`` and ``fw-hil``.
"""

from __future__ import annotations

from fw_offboard.config import Config
from fw_offboard.records import PlantRecord
from fw_offboard.state import VehicleState
from sim_plant.dynamics import CALM, Forces, PlantState, WindSample


def initial_plant_state(cfg: Config) -> PlantState:
    """At rest on the runway, or airborne at the paper's landing condition (Table IV)."""
    sc = cfg.scenario
    if sc.name == "landing":
        return PlantState(0.0, sc.landing_alt_m, sc.landing_u_mps, 0.0, 0.0, 0.0, False)
    return PlantState()


def vehicle_state(
    s: PlantState,
    f: Forces,
    timestamp_us: int,
    armed: bool = True,
    offboard: bool = True,
    px4_mode: int | None = None,
    failsafe: bool = False,
) -> VehicleState:
    """The controller's (perfect) measurement of a plant state (with the PX4 mode and
    failsafe flag where the caller, such as fw-sim's shell, has them)."""
    return VehicleState(
        timestamp_us=timestamp_us,
        x_m=s.x_m,
        alt_m=s.alt_m,
        ground_speed_mps=f.ground_speed_mps,
        climb_rate_mps=f.climb_rate_mps,
        u_mps=s.u_mps,
        w_mps=s.w_mps,
        pitch_rad=s.pitch_rad,
        q_radps=s.q_radps,
        airspeed_mps=f.airspeed_mps,
        alpha_rad=f.alpha_rad,
        on_ground=s.on_ground,
        armed=armed,
        offboard=offboard,
        px4_mode=px4_mode,
        failsafe=failsafe,
    )


def plant_record(
    s: PlantState, f: Forces, thrust_n: float, timestamp_us: int, wind: WindSample = CALM
) -> PlantRecord:
    """The ``fw_plant_state`` record of a plant state, the inputs and the wind applied to it."""
    return PlantRecord(
        timestamp=timestamp_us,
        x_m=s.x_m,
        alt_m=s.alt_m,
        u_mps=s.u_mps,
        w_mps=s.w_mps,
        pitch_rad=s.pitch_rad,
        q_radps=s.q_radps,
        airspeed_mps=f.airspeed_mps,
        alpha_rad=f.alpha_rad,
        on_ground=int(s.on_ground),
        normal_force_n=f.normal_force_n,
        friction_n=f.friction_n,
        thrust_n=thrust_n,
        pitch_accel_radps2=f.pitch_accel_radps2,
        wind_headwind_mps=wind.headwind_mps,
        wind_updraft_mps=wind.updraft_mps,
    )
