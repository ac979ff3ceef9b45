"""The phase machine of take-off and landing: transitions on measured airspeed, altitude
and contact (the paper's section II, with the thresholds of :class:`~fw_offboard.config.Phases`).

Take-off: taxi -> acceleration -> rotation -> climb -> altitude hold.
Landing: approach -> flare -> touchdown -> ground roll -> stopped.
A mission joins them: altitude hold -> approach after the hold time.
"""

from __future__ import annotations

from dataclasses import dataclass

from fw_offboard.records import Phase
from fw_offboard.state import VehicleState


@dataclass(frozen=True, slots=True)
class PhaseLimits:
    """Numbers the transitions compare against, resolved for one airframe and scenario."""

    v1_mps: float
    vr_mps: float
    taxi_exit_frac: float
    target_alt_m: float
    climb_capture_m: float
    hold_time_s: float
    flare_height_m: float
    derotate_pitch_rad: float
    stop_speed_mps: float
    mission: bool


def next_phase(phase: Phase, st: VehicleState, time_in_phase_s: float, lim: PhaseLimits) -> Phase:
    """The phase after ``phase`` given the measured state (the same phase if no change)."""
    P = Phase
    if phase == P.TAXI and st.airspeed_mps >= lim.taxi_exit_frac * lim.v1_mps:
        return P.ACCELERATION
    if phase == P.ACCELERATION and st.airspeed_mps >= lim.vr_mps:
        return P.ROTATION
    if phase == P.ROTATION and not st.on_ground:
        return P.CLIMB
    if phase == P.CLIMB and st.alt_m >= lim.target_alt_m - lim.climb_capture_m:
        return P.ALTITUDE_HOLD
    if phase == P.ALTITUDE_HOLD and lim.mission and time_in_phase_s >= lim.hold_time_s:
        return P.APPROACH
    if phase in (P.APPROACH, P.FLARE) and st.on_ground:
        return P.TOUCHDOWN
    if phase == P.APPROACH and st.alt_m <= lim.flare_height_m:
        return P.FLARE
    if phase == P.TOUCHDOWN and st.pitch_rad <= lim.derotate_pitch_rad:
        return P.GROUND_ROLL
    if phase in (P.TOUCHDOWN, P.GROUND_ROLL) and st.ground_speed_mps <= lim.stop_speed_mps:
        return P.STOPPED
    return phase
