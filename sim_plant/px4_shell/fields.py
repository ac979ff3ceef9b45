"""Reading MAVLink message fields as PX4 does: rounding and addressing.

The shell never raises on a field's value: NaN, inf, garbage and out-of-range numbers are
mapped to a default the caller then refuses.
"""

from __future__ import annotations

import math
from typing import Any

from fw_offboard.mavlink.adapter import Message


def px4_round(x: Any, default: int = -1) -> int:
    """PX4's ``(int)roundf(param)``, with NaN/inf/garbage mapped to ``default``.

    Parameters
    ----------
    x : Any
        A field value (normally a float or an int).
    default : int
        What a non-finite or non-numeric value reads as.

    Returns
    -------
    int
        The rounded value.
    """
    try:
        if not math.isfinite(x):
            return default
        return int(round(x))
    except (TypeError, ValueError, OverflowError):
        return default


def addressed_to(msg: Message, system_id: int, component_id: int) -> bool:
    """Whether ``msg`` targets our system and our component (or component 0).

    Parameters
    ----------
    msg : Message
        A message with ``target_system`` and ``target_component`` fields.
    system_id, component_id : int
        Our MAVLink ids.

    Returns
    -------
    bool
        True when the message is for us.
    """
    return msg.get("target_system") == system_id and msg.get("target_component") in (
        0,
        component_id,
    )
