"""The phase machine of take-off and landing: transitions on measured airspeed, altitude
and contact (the paper's section II, with the thresholds of :class:`~fw_offboard.config.Phases`).

Take-off: taxi -> acceleration -> rotation -> climb -> altitude hold.
Landing: approach -> flare -> touchdown -> ground roll -> stopped.
A mission joins them: altitude hold -> approach after the hold time.
"""

from __future__ import annotations

from dataclasses import dataclass

from fw_offboard.jit import kernel, kernel_values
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

    def values(self) -> tuple[float, ...]:
        """The numbers as :func:`next_phase_of` takes them (``mission`` apart)."""
        return kernel_values(self)


def next_phase(phase: Phase, st: VehicleState, time_in_phase_s: float, lim: PhaseLimits) -> Phase:
    """The phase after ``phase`` given the measured state (the same phase if no change)."""
    return Phase(
        next_phase_of(
            int(phase),
            st.airspeed_mps,
            st.alt_m,
            st.ground_speed_mps,
            st.pitch_rad,
            st.on_ground,
            time_in_phase_s,
            lim.values(),
            lim.mission,
        )
    )


@kernel
def next_phase_of(phase, airspeed, alt, ground_speed, pitch, on_ground, time_in_phase, L, mission):
    """:func:`next_phase` over scalars and :meth:`PhaseLimits.values` (a kernel)."""
    P = Phase
    if phase == P.TAXI and airspeed >= L[2] * L[0]:
        return P.ACCELERATION
    if phase == P.ACCELERATION and airspeed >= L[1]:
        return P.ROTATION
    if phase == P.ROTATION and not on_ground:
        return P.CLIMB
    if phase == P.CLIMB and alt >= L[3] - L[4]:
        return P.ALTITUDE_HOLD
    if phase == P.ALTITUDE_HOLD and mission and time_in_phase >= L[5]:
        return P.APPROACH
    if (phase == P.APPROACH or phase == P.FLARE) and on_ground:
        return P.TOUCHDOWN
    if phase == P.APPROACH and alt <= L[6]:
        return P.FLARE
    if phase == P.TOUCHDOWN and pitch <= L[7]:
        return P.GROUND_ROLL
    if (phase == P.TOUCHDOWN or phase == P.GROUND_ROLL) and ground_speed <= L[8]:
        return P.STOPPED
    return phase
