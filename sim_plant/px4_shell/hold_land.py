"""The shell's own controller: what it flies when not flying an offboard setpoint.

Outputs off when disarmed or terminated (no thrust, elevator neutral: the rate loop to
q = 0); the accepted setpoint in OFFBOARD; the shell's hold (AUTO_LOITER: level at the hold
altitude, at FW_AIRSPD_TRIM) and land (AUTO_LAND: a shallow glide and a flare) otherwise,
both through the pitch loops of :mod:`sim_plant.attitude_loop`. On the runway: throttle
idle, nose down.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from fw_offboard.airframe import lift_drag_n, trim_alpha_rad
from fw_offboard.config import Config
from sim_plant.attitude_loop import (
    AttitudeLoopGains,
    AttitudeTarget,
    pitch_accel_from_attitude,
    pitch_accel_from_rate,
)
from sim_plant.dynamics import Forces, PlantState
from sim_plant.px4_shell.mode_machine import AUTO_LAND, OFFBOARD, Mode


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@dataclass(frozen=True, slots=True)
class Control:
    """What the shell applied in the last physics step (for logs and telemetry)."""

    thrust_n: float = 0.0
    throttle: float = 0.0
    pitch_accel_radps2: float = 0.0
    pitch_rate_sp_radps: float = 0.0
    pitch_sp_rad: float = 0.0


def hold_land_setpoint(
    plant: PlantState,
    forces: Forces,
    cfg: Config,
    params: Mapping[str, float],
    v_stall_mps: float,
    hold_alt_m: float,
    landing: bool,
) -> tuple[float, float]:
    """The shell's own hold (AUTO_LOITER) and land (AUTO_LAND): (pitch_sp, throttle).

    A small TECS stand-in on the plant's model: flight-path setpoint from the altitude
    error (hold) or a fixed glide with a flare (land); pitch = trim alpha + flight path
    (+ a damping term on the flight-path error); thrust = drag + weight component + a
    speed-error term. On the runway: throttle idle, nose down.

    Parameters
    ----------
    plant, forces : PlantState, Forces
        The plant now.
    cfg : Config
        Airframe and environment (the controller's model).
    params : mapping of str to float
        The shell's parameters (FW_AIRSPD_TRIM, SIM_HOLD_KH, SIM_LND_GAMMA).
    v_stall_mps : float
        Stall speed (the reference speeds are multiples of it).
    hold_alt_m : float
        The altitude a hold keeps.
    landing : bool
        Fly AUTO_LAND rather than the hold.

    Returns
    -------
    tuple of float
        Pitch setpoint (rad) and throttle (0..1).
    """
    if plant.on_ground:
        return 0.0, 0.0
    af, env, p = cfg.airframe, cfg.environment, params
    v = max(forces.airspeed_mps, 1.0)
    v_ref = p["FW_AIRSPD_TRIM"] or 1.3 * v_stall_mps
    gamma = forces.climb_rate_mps / v
    if landing:
        # glide, then below 1 m flare to about 0.2 m/s sink
        gamma_sp = p["SIM_LND_GAMMA"] if plant.alt_m > 1.0 else -0.2 / v
        v_ref = 1.15 * v_stall_mps
    else:
        gamma_sp = _clamp(p["SIM_HOLD_KH"] * (hold_alt_m - plant.alt_m), -0.1, 0.1)
    mg = af.mass_kg * env.g_mps2
    alpha_trim = _clamp(trim_alpha_rad(v, mg * math.cos(gamma_sp), af, env), -0.1, 0.16)
    pitch_sp = _clamp(alpha_trim + gamma_sp + 0.5 * (gamma_sp - gamma), -0.3, 0.3)
    _lift, drag = lift_drag_n(v, alpha_trim, af, env)
    thrust = drag + mg * math.sin(gamma_sp) + af.mass_kg * 0.5 * (v_ref - v)
    if landing and plant.alt_m <= 1.0:
        thrust = min(thrust, drag)
    return pitch_sp, _clamp(thrust / af.thrust_max_n, 0.0, 1.0)


def shell_control(
    plant: PlantState,
    forces: Forces,
    *,
    armed: bool,
    terminated: bool,
    mode: Mode,
    setpoint: AttitudeTarget | None,
    gains: AttitudeLoopGains,
    cfg: Config,
    params: Mapping[str, float],
    v_stall_mps: float,
    hold_alt_m: float,
) -> Control:
    """The plant inputs the shell applies this physics step.

    Parameters
    ----------
    plant, forces : PlantState, Forces
        The plant now.
    armed, terminated : bool
        Outputs are off unless armed and not terminated.
    mode : tuple of int
        The current mode.
    setpoint : AttitudeTarget or None
        The last accepted offboard setpoint (flown in OFFBOARD).
    gains : AttitudeLoopGains
        The pitch loops.
    cfg, params, v_stall_mps, hold_alt_m
        As for :func:`hold_land_setpoint`.

    Returns
    -------
    Control
        Thrust, throttle, pitch acceleration and the setpoints behind them.
    """
    g, af = gains, cfg.airframe
    if not armed or terminated:
        # Outputs off: no thrust, elevator neutral (modelled as the rate loop to q = 0).
        tau = pitch_accel_from_rate(0.0, plant.q_radps, g)
        return Control(0.0, 0.0, tau, 0.0, plant.pitch_rad)
    if mode == OFFBOARD and setpoint is not None:
        sp = setpoint
        throttle = _clamp(sp.throttle, 0.0, 1.0)
        if sp.use_attitude:
            pitch_sp = sp.pitch_sp_rad
            tau = pitch_accel_from_attitude(pitch_sp, plant.pitch_rad, plant.q_radps, g)
            q_sp = math.nan
        else:
            q_sp = sp.body_rates_radps[1]
            tau = pitch_accel_from_rate(q_sp, plant.q_radps, g)
            pitch_sp = math.nan
        return Control(throttle * af.thrust_max_n, throttle, tau, q_sp, pitch_sp)
    if mode == OFFBOARD:
        pitch_sp, throttle = plant.pitch_rad, 0.0
    else:
        pitch_sp, throttle = hold_land_setpoint(
            plant, forces, cfg, params, v_stall_mps, hold_alt_m, landing=mode == AUTO_LAND
        )
    tau = pitch_accel_from_attitude(pitch_sp, plant.pitch_rad, plant.q_radps, g)
    return Control(throttle * af.thrust_max_n, throttle, tau, math.nan, pitch_sp)
