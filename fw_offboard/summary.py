"""The figures of a run (``summary.json``), gathered while the runner steps."""

from __future__ import annotations

import math

from fw_offboard.airframe import estimate_of, is_stalled, stall_speed_mps, truth_of
from fw_offboard.config import Config
from fw_offboard.records import ContactEvent, LawRecord, Phase, PlantRecord
from fw_offboard.state import VehicleState


class SummaryBuilder:
    """Accumulates a run's figures from each step's records and the contact events.

    Truth (the plant record) is used where the link has it; otherwise the measured state.
    """

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.truth = truth_of(cfg.airframe, cfg.truth)
        self.n = 0
        self.sq = [0.0, 0.0, 0.0]
        self.saturated_s = 0.0
        self.max_pitch_ground = 0.0
        self.stall = False
        self.contacts: list[ContactEvent] = []
        self.last_t: int | None = None
        self.first_t: int | None = None
        self.last: VehicleState | None = None
        self.hold_err_max: float | None = None
        self._hold_armed = False
        self.planned_touchdown_x_m: float | None = None

    def observe(self, st: VehicleState, law: LawRecord | None, plant: PlantRecord | None) -> None:
        """Take one control step's records."""
        t = st.timestamp_us
        if self.first_t is None:
            self.first_t = t
        dt = 0.0 if self.last_t is None else (t - self.last_t) * 1e-6
        self.last_t, self.last = t, st
        on_ground = bool(plant.on_ground) if plant else st.on_ground
        pitch = plant.pitch_rad if plant else st.pitch_rad
        alpha = plant.alpha_rad if plant else st.alpha_rad
        if on_ground:
            self.max_pitch_ground = max(self.max_pitch_ground, pitch)
        elif is_stalled(alpha, self.truth):
            self.stall = True
        if law is not None:
            self.n += 1
            self.sq[0] += law.e1 * law.e1
            self.sq[1] += law.e2 * law.e2
            self.sq[2] += law.e3 * law.e3
            if law.thrust_saturated:
                self.saturated_s += dt
            if law.phase == Phase.ALTITUDE_HOLD:
                err = st.alt_m - self.cfg.scenario.target_alt_m
                self._hold_armed = self._hold_armed or err >= 0.0
                if self._hold_armed:
                    self.hold_err_max = max(self.hold_err_max or 0.0, abs(err))

    def contact(self, e: ContactEvent) -> None:
        """Take a lift-off, touchdown or stop event."""
        self.contacts.append(e)

    def result(self, wall_time_s: float) -> dict[str, object]:
        """The summary as a JSON-ready dict (None where a figure does not apply)."""
        cfg = self.cfg
        lift = [e for e in self.contacts if e.kind == "liftoff"]
        td = [e for e in self.contacts if e.kind == "touchdown"]
        first_td = td[0] if td else None
        first_lift = lift[0] if lift else None
        bounces = sum(1 for e in lift if first_td and e.timestamp > first_td.timestamp)
        last = self.last
        t0 = self.first_t or 0
        sim_time = ((self.last_t or 0) - t0) * 1e-6
        rms = [math.sqrt(s / self.n) if self.n else None for s in self.sq]
        final_x = last.x_m if last else None
        runway_end = None
        miss = None
        if self.planned_touchdown_x_m is not None:
            runway_end = self.planned_touchdown_x_m + cfg.scenario.runway_after_touchdown_m
            if first_td:
                miss = first_td.x_m - self.planned_touchdown_x_m
        return {
            "scenario": cfg.scenario.name,
            "pitch_profile": cfg.reference.pitch_profile,
            "sim_time_s": sim_time,
            "wall_time_s": wall_time_s,
            "realtime_factor": sim_time / wall_time_s if wall_time_s > 0 else None,
            "v_stall_mps": stall_speed_mps(
                estimate_of(cfg.airframe, cfg.estimate), cfg.environment
            ),
            "liftoff_time_s": (first_lift.timestamp - t0) * 1e-6 if first_lift else None,
            "liftoff_airspeed_mps": first_lift.airspeed_mps if first_lift else None,
            "liftoff_distance_m": first_lift.x_m if first_lift else None,
            "max_pitch_on_ground_rad": self.max_pitch_ground,
            "tail_strike": any(e.kind == "tail_strike" for e in self.contacts)
            or self.max_pitch_ground >= self.truth.tail_strike_pitch_rad,
            "stall": self.stall,
            "alt_hold_error_max_m": self.hold_err_max,
            "touchdown_time_s": (first_td.timestamp - t0) * 1e-6 if first_td else None,
            "touchdown_sink_mps": first_td.sink_mps if first_td else None,
            "touchdown_pitch_rad": first_td.pitch_rad if first_td else None,
            "touchdown_airspeed_mps": first_td.airspeed_mps if first_td else None,
            "touchdown_x_m": first_td.x_m if first_td else None,
            "planned_touchdown_x_m": self.planned_touchdown_x_m,
            "touchdown_miss_m": miss,
            "bounces": bounces if first_td else None,
            "rollout_distance_m": (final_x - first_td.x_m) if first_td and final_x else None,
            "final_x_m": final_x,
            "runway_end_x_m": runway_end,
            "stopped_on_runway": (
                bool(last.ground_speed_mps <= cfg.phases.stop_speed_mps and final_x <= runway_end)
                if first_td and last and final_x is not None and runway_end is not None
                else None
            ),
            "final_speed_mps": last.ground_speed_mps if last else None,
            "thrust_saturated_s": self.saturated_s,
            "rms_e1": rms[0],
            "rms_e2": rms[1],
            "rms_e3": rms[2],
        }
