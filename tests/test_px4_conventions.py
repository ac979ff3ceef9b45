"""PX4's conventions in fw_offboard.px4, against the numbers in PX4's headers and messages."""

import math

import pytest

from fw_offboard import px4
from fw_offboard.logs.px4_topics import vehicle_status_row
from fw_offboard.state import VehicleState


def test_custom_mode_words_of_px4_custom_mode_h():
    assert px4.custom_mode(6) == 393216 == px4.OFFBOARD_CUSTOM_MODE
    assert px4.custom_mode(4, 6) == 100925440  # AUTO_LAND
    assert px4.custom_mode(4, 2) == 33816576  # AUTO_TAKEOFF
    assert px4.unpack_custom_mode(0x03040000) == (4, 3)
    assert px4.mode_name(0x03040000) == "AUTO_LOITER" and px4.mode_name(0x70000) == "STABILIZED"


@pytest.mark.parametrize(
    ("main", "sub", "nav"),
    [
        (1, 0, 0),
        (2, 0, 1),
        (3, 0, 2),
        (4, 4, 3),
        (4, 3, 4),
        (4, 5, 5),
        (5, 0, 10),
        (6, 0, 14),
        (7, 0, 15),
        (4, 2, 17),
        (4, 6, 18),
        (3, 1, 21),
    ],
)
def test_nav_state_of_vehicle_status_msg(main, sub, nav):
    assert px4.nav_state(px4.custom_mode(main, sub)) == nav


def test_quaternion_round_trip_and_heading():
    for pitch in (-0.3, 0.0, 0.12, 0.5):
        q = px4.quaternion_from_pitch(pitch)
        assert math.isclose(sum(c * c for c in q), 1.0)
        assert px4.pitch_from_quaternion(*q) == pytest.approx(pitch)
        assert px4.pitch_from_quaternion(*px4.quaternion_from_pitch(pitch, 1.0)) == pytest.approx(
            pitch
        )


def _state(**kw) -> VehicleState:
    base = dict(
        timestamp_us=0,
        x_m=0.0,
        alt_m=10.0,
        ground_speed_mps=5.0,
        climb_rate_mps=0.0,
        u_mps=5.0,
        w_mps=0.5,
        pitch_rad=0.1,
        q_radps=0.0,
        airspeed_mps=5.0,
        alpha_rad=0.1,
        on_ground=False,
    )
    return VehicleState(**{**base, **kw})


def test_vehicle_status_carries_the_px4_mode_and_failsafe():
    # fields: arming_state, nav_state, vehicle_type, failsafe, is_vtol, system_type
    assert vehicle_status_row(_state())[:5] == (2, 14, 2, False, False)
    loiter = _state(offboard=False, px4_mode=px4.custom_mode(4, 3), failsafe=True)
    assert vehicle_status_row(loiter)[:5] == (2, 4, 2, True, False)
    assert vehicle_status_row(_state(armed=False, offboard=False))[:2] == (1, 0)
