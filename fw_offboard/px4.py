"""PX4's conventions, written once: the HEARTBEAT custom_mode word and its mode names, and
the body FRD -> NED attitude quaternion of a longitudinal (roll-free) attitude.

Used by the offboard link, ``fw-sim``'s shell, the log writers and the HIL bridge. Sources:
``src/modules/commander/px4_custom_mode.h`` (``custom_mode = main << 16 | sub << 24``) and
PX4's offboard docs (quaternion w, x, y, z; Hamilton; body FRD to NED); see px4-facts.md.
"""

from __future__ import annotations

import math

MAIN_MANUAL = 1
MAIN_ALTCTL = 2
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_ACRO = 5
MAIN_OFFBOARD = 6
MAIN_STABILIZED = 7
SUB_AUTO_TAKEOFF, SUB_AUTO_LOITER, SUB_AUTO_MISSION, SUB_AUTO_RTL, SUB_AUTO_LAND = 2, 3, 4, 5, 6

_MAIN_MODES = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    8: "RATTITUDE",
    9: "SIMPLE",
    10: "TERMINATION",
    11: "ALTITUDE_CRUISE",
}
_AUTO_SUB_MODES = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
    10: "VTOL_TAKEOFF",
}
_POSCTL_SUB_MODES = {1: "ORBIT", 2: "SLOW"}


def custom_mode(main: int, sub: int = 0) -> int:
    """PX4's packed HEARTBEAT ``custom_mode``: ``main << 16 | sub << 24``."""
    return ((main & 0xFF) << 16) | ((sub & 0xFF) << 24)


def unpack_custom_mode(value: int) -> tuple[int, int]:
    """(main, sub) of a packed ``custom_mode``."""
    return (value >> 16) & 0xFF, (value >> 24) & 0xFF


#: OFFBOARD's custom_mode word (393216).
OFFBOARD_CUSTOM_MODE = custom_mode(MAIN_OFFBOARD)


def mode_name(value: int) -> str:
    """A readable PX4 mode name of a custom_mode, e.g. ``"OFFBOARD"``, ``"AUTO_LOITER"``."""
    main, sub = unpack_custom_mode(value)
    if main == MAIN_AUTO:
        return f"AUTO_{_AUTO_SUB_MODES.get(sub, str(sub))}"
    if main == MAIN_POSCTL and sub in _POSCTL_SUB_MODES:
        return f"POSCTL_{_POSCTL_SUB_MODES[sub]}"
    return _MAIN_MODES.get(main, f"MODE_{main}")


def quaternion_from_pitch(
    pitch_rad: float, heading_rad: float = 0.0
) -> tuple[float, float, float, float]:
    """Body FRD -> NED quaternion (w, x, y, z) of a pitch, zero roll, and a heading (yaw
    first, then pitch); heading 0 is north, the runway direction of the longitudinal model."""
    cz, sz = math.cos(0.5 * heading_rad), math.sin(0.5 * heading_rad)
    cy, sy = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    return (cz * cy, -sz * sy, cz * sy, sz * cy)


def pitch_from_quaternion(w: float, x: float, y: float, z: float) -> float:
    """Pitch (rad) of a body FRD -> NED quaternion: asin(2 (w y - z x)), clamped to +-pi/2."""
    return math.asin(min(max(2.0 * (w * y - z * x), -1.0), 1.0))


_NAV_MAIN = {
    MAIN_MANUAL: 0,
    MAIN_ALTCTL: 1,
    MAIN_POSCTL: 2,
    MAIN_ACRO: 10,
    MAIN_OFFBOARD: 14,
    MAIN_STABILIZED: 15,
    10: 13,
}
_NAV_AUTO = {
    SUB_AUTO_TAKEOFF: 17,
    SUB_AUTO_LOITER: 4,
    SUB_AUTO_MISSION: 3,
    SUB_AUTO_RTL: 5,
    SUB_AUTO_LAND: 18,
    8: 19,
    9: 20,
    10: 22,
}


def nav_state(value: int) -> int:
    """``vehicle_status.nav_state`` of a custom_mode (PX4's ``msg/VehicleStatus.msg``
    NAVIGATION_STATE_*: MANUAL 0, ..., AUTO_LOITER 4, OFFBOARD 14, AUTO_LAND 18); 0 if unknown."""
    main, sub = unpack_custom_mode(value)
    if main == MAIN_AUTO:
        return _NAV_AUTO.get(sub, 4)
    if main == MAIN_POSCTL and sub == 1:
        return 21  # ORBIT
    return _NAV_MAIN.get(main, 0)
