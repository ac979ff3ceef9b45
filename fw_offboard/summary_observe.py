"""A run summary's running figures (:class:`Acc`), and their one per-step update
(:func:`observe_of`): the kernel that :class:`~fw_offboard.summary.SummaryBuilder` and the
compiled mission (:mod:`fw_offboard.links.embedded_batch`) both call.
"""

from __future__ import annotations

from enum import IntEnum

from fw_offboard.airframe import stalled_of
from fw_offboard.jit import inlined_kernel, py_max
from fw_offboard.records import Phase

#: Without phases (plant side): airborne above this height arms the landing touchdown, m.
#: A take-off re-contact happens within a few metres of the runway; a pattern or a landing
#: scenario's start is far above (the take-off climbs to ``scenario.target_alt_m``, 20 m).
LANDING_ARM_HEIGHT_M = 3.0

#: The altitude counts as reached (the hold error is measured from then on) within this, m.
HOLD_REACHED_M = 0.05


class Acc(IntEnum):
    """Indices of a summary's running figures (:attr:`SummaryBuilder.acc`)."""

    N = 0  # law records taken
    SQ1 = 1  # sums of e1^2, e2^2, e3^2
    SQ2 = 2
    SQ3 = 3
    SATURATED_S = 4
    MAX_PITCH_GROUND = 5
    STALL = 6
    HAS_T = 7  # a record was taken: FIRST_T and LAST_T hold
    FIRST_T = 8
    LAST_T = 9
    HOLD_ARMED = 10
    HOLD_HAS = 11  # HOLD_MAX holds
    HOLD_MAX = 12
    ARMED_HAS = 13  # the landing touchdown is armed since ARMED_T
    ARMED_T = 14


ACC_SIZE = 15


@inlined_kernel
def observe_of(
    acc,
    t_us,
    on_ground,
    pitch,
    alpha,
    alt,
    has_law,
    phase,
    e1,
    e2,
    e3,
    saturated,
    measured_alt,
    target_alt,
    stall_a,
):
    """:meth:`SummaryBuilder.observe` on its running figures ``acc`` (:class:`Acc`): one
    step's truth (``on_ground``, ``pitch``, ``alpha``, ``alt``: the plant record's, or the
    measured state's), its law record (``has_law``; ``phase`` ... ``saturated``), the
    measured altitude and the stall angles of the truth (a kernel)."""
    dt = (t_us - acc[Acc.LAST_T]) * 1e-6 if acc[Acc.HAS_T] > 0.0 else 0.0
    if acc[Acc.HAS_T] == 0.0:
        acc[Acc.HAS_T], acc[Acc.FIRST_T] = 1.0, t_us
    acc[Acc.LAST_T] = t_us
    if on_ground:
        acc[Acc.MAX_PITCH_GROUND] = py_max(acc[Acc.MAX_PITCH_GROUND], pitch)
    elif stalled_of(alpha, stall_a):
        acc[Acc.STALL] = 1.0
    if acc[Acc.ARMED_HAS] == 0.0 and not on_ground:
        # in the landing phases (approach, flare); without a phase (the plant side), the
        # height says it
        landing = (
            phase == Phase.APPROACH or phase == Phase.FLARE
            if has_law
            else alt >= LANDING_ARM_HEIGHT_M
        )
        if landing:
            acc[Acc.ARMED_HAS], acc[Acc.ARMED_T] = 1.0, t_us
    if has_law:
        acc[Acc.N] += 1.0
        acc[Acc.SQ1] += e1 * e1
        acc[Acc.SQ2] += e2 * e2
        acc[Acc.SQ3] += e3 * e3
        if saturated:
            acc[Acc.SATURATED_S] += dt
        if phase == Phase.ALTITUDE_HOLD:
            err = measured_alt - target_alt
            if err >= -HOLD_REACHED_M:
                acc[Acc.HOLD_ARMED] = 1.0
            if acc[Acc.HOLD_ARMED] > 0.0:
                acc[Acc.HOLD_MAX] = py_max(acc[Acc.HOLD_MAX], abs(err))
                acc[Acc.HOLD_HAS] = 1.0
