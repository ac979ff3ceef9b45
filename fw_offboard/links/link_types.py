"""The value types of the MAVLink link: its options, counters, latency samples, the
autopilot found, its error, and the .tlog sink it writes to."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Protocol


class MavlinkError(RuntimeError):
    """Setting up or ending a flight failed (no heartbeat, not a fixed wing, a refused command).

    The message is a one-line reason naming what was tried.
    """


@dataclass(frozen=True, slots=True)
class AutopilotInfo:
    """The autopilot found by :meth:`MavlinkLink.connect` (from its HEARTBEAT)."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int


@dataclass(frozen=True, slots=True)
class LinkOptions:
    """Tunables of :class:`MavlinkLink`; times are autopilot seconds unless named ``wall``.

    Attributes
    ----------
    setpoint_mode : {"rates", "attitude"}
        SET_ATTITUDE_TARGET form (None: ``cfg.setpoint.mode``).
    rate_hz : float or None
        Control and telemetry rate on the autopilot clock (None: ``cfg.setpoint.rate_hz``).
    heartbeat_timeout_wall_s : float
        How long :meth:`MavlinkLink.connect` waits for an autopilot HEARTBEAT.
    telemetry_timeout_s : float
        No new state for this long -> LinkLost("telemetry stale ..."); converted to wall time
        with the measured speed factor, never below ``min_wall_timeout_s``.
    stream_before_switch_s : float
        Setpoints streamed before DO_SET_MODE OFFBOARD.
    confirm_timeout_s : float
        Wait for OFFBOARD (or the end mode / disarmed) to show in a HEARTBEAT.
    ack_timeout_s, ack_retries
        COMMAND_ACK wait per try, and tries.
    ground_alt_threshold_m : float
        ``on_ground`` threshold on altitude.
    sensor_rate_hz : float
        EXTENDED_SYS_STATE rate.
    system_id, component_id : int
        This side's ids (an onboard computer: 245/191 by default).
    """

    setpoint_mode: Literal["rates", "attitude"] | None = None
    rate_hz: float | None = None
    heartbeat_timeout_wall_s: float = 10.0
    telemetry_timeout_s: float = 0.5
    min_wall_timeout_s: float = 0.5
    stream_before_switch_s: float = 1.0
    confirm_timeout_s: float = 3.0
    ack_timeout_s: float = 1.0
    ack_retries: int = 3
    ground_alt_threshold_m: float = 0.02
    sensor_rate_hz: float = 10.0
    system_id: int = 245
    component_id: int = 191


@dataclass(slots=True)
class LinkStats:
    """Counters of one link (mutable, read after a run)."""

    states: int = 0
    setpoints_sent: int = 0
    first_setpoint_time_ms: int | None = None
    last_setpoint_time_ms: int | None = None
    last_setpoint_wall_s: float | None = None
    messages_received: int = 0
    speed_factor: float = 1.0
    setpoints_not_sent: int = 0  # refused by the PX4 pre-check (never, for the law's)


@dataclass
class LatencyRecorder:
    """Telemetry -> setpoint latency samples (ns), off unless given to the link.

    A sample is the time on the link's clock from decoding the telemetry message that
    completed a state to having written the SET_ATTITUDE_TARGET computed from it.
    """

    samples_ns: list[int] = field(default_factory=list)

    def add(self, ns: int) -> None:
        """Record one sample."""
        self.samples_ns.append(ns)

    def percentile_ms(self, p: float) -> float:
        """The ``p``-th percentile (0..100) in milliseconds (nearest rank); NaN if empty."""
        if not self.samples_ns:
            return math.nan
        s = sorted(self.samples_ns)
        k = min(len(s) - 1, max(0, math.ceil(p / 100 * len(s)) - 1))
        return s[k] * 1e-6


class TlogSink(Protocol):
    """Where every frame sent and received goes (a :class:`~fw_offboard.logs.tlog.TlogWriter`)."""

    def write(self, raw_frame: bytes, time_us: int) -> None: ...


__all__ = [
    "AutopilotInfo",
    "LatencyRecorder",
    "LinkOptions",
    "LinkStats",
    "MavlinkError",
    "TlogSink",
]
