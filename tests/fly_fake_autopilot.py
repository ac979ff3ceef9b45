"""An in-process fake PX4 peer for the ``fw-offboard fly`` tests (not a product: see fw-sim).

It follows PX4's documented wire behaviour (``px4-facts.md`` sections 1-3) closely enough to
exercise the offboard link: HEARTBEAT at 1 Hz of sim time (type, autopilot 12, base_mode,
custom_mode), COMMAND_LONG with COMMAND_ACK (arm/disarm, DO_SET_MODE with PX4's custom-mode
semantics, SET_MESSAGE_INTERVAL), SET_ATTITUDE_TARGET checked with PX4's rules and taken
only in OFFBOARD, the offboard proof of life (COM_OF_LOSS_T = 1 s, then a failsafe to
POSCTL), and ATTITUDE / LOCAL_POSITION_NED / VFR_HUD / EXTENDED_SYS_STATE at the requested
intervals, stamped with sim time running ``speed`` times faster than the wall clock.

The plant is ``sim_plant.dynamics``; the shell's rate loop gives tau = (q_sp - q) / 0.1 s
(and an attitude loop q_sp = (theta_sp - theta) / 0.4 s), the inverse of the controller's
documented mapping, so a flight through it matches the embedded flight closely.

Run as a process: ``python tests/fly_fake_autopilot.py --listen 127.0.0.1:P --target
127.0.0.1:Q --speed 10 --scenario takeoff``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import socket
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from fw_offboard.airframe import lift_drag_n  # noqa: E402
from fw_offboard.config import Config  # noqa: E402
from fw_offboard.links.mavlink import px4_check_attitude_target  # noqa: E402
from fw_offboard.mavlink.adapter import MavCodec, message_id  # noqa: E402
from sim_plant.dynamics import PlantInputs, PlantState  # noqa: E402
from sim_plant.observe import initial_plant_state  # noqa: E402
from sim_plant.plant import Plant  # noqa: E402

OFFBOARD = 6 << 16
POSCTL = 3 << 16
MANUAL = 1 << 16
LOITER = (4 << 16) | (3 << 24)


@dataclass
class FakeOptions:
    """Knobs of the fake autopilot."""

    scenario: str = "takeoff"
    speed: float = 10.0
    mav_type: int = 1
    signing_key: bytes | None = None
    of_loss_t_s: float = 1.0
    refuse_offboard: bool = False
    leave_offboard_at_s: float | None = None  # "pilot" switches to MANUAL at this sim time
    mute_after_s: float | None = None  # stop all telemetry at this sim time
    physics_dt_s: float = 0.005
    # Lockstep (as PX4 SITL with a lockstep simulator): in OFFBOARD, sim time runs at most this
    # far past the last setpoint, so a stalled test process slows the flight instead of
    # flying it without commands. None: free-running at ``speed`` (the link-loss tests).
    lockstep_s: float | None = None
    default_interval_s: dict[int, float] = field(
        default_factory=lambda: {
            message_id("ATTITUDE"): 0.01,
            message_id("LOCAL_POSITION_NED"): 1 / 30,
            message_id("VFR_HUD"): 0.1,
            message_id("EXTENDED_SYS_STATE"): 0.2,
        }
    )


class FakeAutopilot:
    """A PX4-like autopilot on UDP, stepped in a background thread."""

    def __init__(self, target: tuple[str, int], opts: FakeOptions, cfg: Config | None = None):
        self.opts = opts
        self.cfg = cfg or Config()
        self.cfg = replace(self.cfg, scenario=replace(self.cfg.scenario, name=opts.scenario))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.target = target
        self.codec = MavCodec(1, 1, opts.signing_key)
        self.plant = Plant.for_config(
            self.cfg,
            opts.physics_dt_s,
            initial_plant_state(self.cfg),
        )
        self.inputs = PlantInputs()
        self.armed = opts.scenario == "landing"
        self.mode = POSCTL if self.armed else MANUAL
        self.t_s = 0.0
        self.intervals = dict(opts.default_interval_s)
        self.next_due: dict[int, float] = {k: 0.0 for k in self.intervals}
        self.next_hb = 0.0
        self.last_sp_t: float | None = None
        self.sp: tuple[int, tuple, float, float] | None = None  # mask, q, q_rate, thrust
        self.log: list[tuple[float, str, object]] = []  # (sim t, kind, detail)
        self.rejected_setpoints = 0
        self.setpoints = 0
        self.offboard_left_at: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.sent_heartbeats: list[tuple[float, int]] = []

    # --- lifecycle
    def start(self) -> FakeAutopilot:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()

    def __enter__(self) -> FakeAutopilot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- wire
    def _send(self, name: str, **values: object) -> None:
        with contextlib.suppress(OSError):
            self.sock.sendto(self.codec.encode(name, **values), self.target)

    def _ack(self, command: int, result: int) -> None:
        self._send("COMMAND_ACK", command=command, result=result)

    def _heartbeat(self) -> None:
        base = 1 | (128 if self.armed else 0) | (16 if self.mode == OFFBOARD else 0)
        self._send(
            "HEARTBEAT",
            type=self.opts.mav_type,
            autopilot=12,
            base_mode=base,
            custom_mode=self.mode,
            system_status=4 if self.armed else 3,
            mavlink_version=3,
        )
        self.sent_heartbeats.append((self.t_s, self.mode))

    def _telemetry(self, mid: int) -> None:
        s, t_ms = self.state, int(round(self.t_s * 1000))
        f = self.plant.forces_under(self.inputs)
        if mid == message_id("ATTITUDE"):
            self._send(
                "ATTITUDE",
                time_boot_ms=t_ms,
                roll=0.0,
                pitch=s.pitch_rad,
                yaw=0.0,
                rollspeed=0.0,
                pitchspeed=s.q_radps,
                yawspeed=0.0,
            )
        elif mid == message_id("LOCAL_POSITION_NED"):
            self._send(
                "LOCAL_POSITION_NED",
                time_boot_ms=t_ms,
                x=s.x_m,
                y=0.0,
                z=-s.alt_m,
                vx=f.ground_speed_mps,
                vy=0.0,
                vz=-f.climb_rate_mps,
            )
        elif mid == message_id("VFR_HUD"):
            self._send(
                "VFR_HUD",
                airspeed=f.airspeed_mps,
                groundspeed=abs(f.ground_speed_mps),
                heading=0,
                throttle=int(100 * self.inputs.thrust_n / 15),
                alt=s.alt_m,
                climb=f.climb_rate_mps,
            )
        elif mid == message_id("EXTENDED_SYS_STATE"):
            self._send("EXTENDED_SYS_STATE", vtol_state=0, landed_state=1 if s.on_ground else 2)

    def _handle(self, m) -> None:
        if m.name == "COMMAND_LONG":
            if m["target_system"] != 1 or m["target_component"] not in (0, 1):
                self._ack(m["command"], 4)
                return
            cmd = m["command"]
            if cmd == 511:
                mid, interval = int(m["param1"]), m["param2"]
                if interval > 0:
                    self.intervals[mid] = interval * 1e-6
                    self.next_due[mid] = self.t_s
                elif interval < 0:
                    self.intervals.pop(mid, None)
                self._ack(cmd, 0)
            elif cmd == 400:
                arm = round(m["param1"]) == 1
                if not arm and not self.state.on_ground and round(m["param2"]) != 21196:
                    self._ack(cmd, 1)
                    return
                self.armed = arm
                self.log.append((self.t_s, "armed" if arm else "disarmed", None))
                self._ack(cmd, 0)
            elif cmd == 176:
                base, main, sub = int(m["param1"]), int(m["param2"]), int(m["param3"])
                if not base & 1:
                    self._ack(cmd, 1)
                    return
                want = (main << 16) | (sub << 24)
                if want == OFFBOARD:
                    fresh = self.last_sp_t is not None and (
                        self.t_s - self.last_sp_t <= self.opts.of_loss_t_s
                    )
                    if not fresh or self.opts.refuse_offboard:
                        self._ack(cmd, 1)
                        return
                self.mode = want
                self.log.append((self.t_s, "mode", want))
                self._ack(cmd, 0)
            else:
                self._ack(cmd, 3)
        elif m.name == "SET_ATTITUDE_TARGET":
            if m["target_system"] not in (0, 1):
                return
            rates = (m["body_roll_rate"], m["body_pitch_rate"], m["body_yaw_rate"])
            if px4_check_attitude_target(m["type_mask"], m["q"], rates, m["thrust"]) is not None:
                self.rejected_setpoints += 1
                return
            self.setpoints += 1
            self.last_sp_t = self.t_s
            self.sp = (m["type_mask"], tuple(m["q"]), m["body_pitch_rate"], m["thrust"])

    @property
    def state(self) -> PlantState:
        """The plant's truth state now."""
        return self.plant.state

    # --- shell
    def _inputs(self) -> PlantInputs:
        s, af, sp = self.state, self.cfg.airframe, self.cfg.setpoint
        if not self.armed:
            return PlantInputs(0.0, 0.0)
        if self.mode == OFFBOARD and self.sp is not None:
            mask, q, rate, thrust = self.sp
            if not mask & 128:
                theta_sp = 2 * math.atan2(q[2], q[0])
                rate = (theta_sp - s.pitch_rad) / sp.attitude_time_constant_s
            return PlantInputs(
                thrust * af.thrust_max_n, (rate - s.q_radps) / sp.rate_time_constant_s
            )
        if s.on_ground:
            return PlantInputs(0.0, 0.0)
        # failsafe / hold: level-ish climb at 0.05 rad with trim thrust + margin
        f = self.plant.forces_under(self.inputs)
        _, drag = lift_drag_n(f.airspeed_mps, f.alpha_rad, af, self.cfg.environment)
        rate = (0.05 - s.pitch_rad) / sp.attitude_time_constant_s
        tau = (rate - s.q_radps) / sp.rate_time_constant_s
        return PlantInputs(min(drag + 2.0, af.thrust_max_n), tau)

    def _tick(self) -> None:
        o = self.opts
        if self.mode == OFFBOARD:
            lost = self.last_sp_t is None or self.t_s - self.last_sp_t > o.of_loss_t_s
            if lost:
                self.mode = POSCTL
                self.offboard_left_at = self.t_s
                self.log.append((self.t_s, "failsafe", self.last_sp_t))
                self._send("STATUSTEXT", severity=4, text=b"Failsafe: offboard lost, Position")
            elif o.leave_offboard_at_s is not None and self.t_s >= o.leave_offboard_at_s:
                self.mode = MANUAL
                self.offboard_left_at = self.t_s
        self.inputs = self._inputs()
        self.plant.step(self.inputs)
        self.t_s += o.physics_dt_s
        if o.mute_after_s is not None and self.t_s >= o.mute_after_s:
            return
        if self.t_s + 1e-9 >= self.next_hb:
            self._heartbeat()
            self.next_hb += 1.0
        for mid, iv in self.intervals.items():
            if self.t_s + 1e-9 >= self.next_due.get(mid, 0.0):
                self._telemetry(mid)
                self.next_due[mid] = self.next_due.get(mid, 0.0) + iv
                if self.next_due[mid] < self.t_s:
                    self.next_due[mid] = self.t_s + iv

    def _poll(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, OSError):
                return
            for m in self.codec.decode(data):
                self._handle(m)

    def _run(self) -> None:
        wall0 = time.monotonic()
        while not self._stop.is_set():
            self._poll()
            now = time.monotonic()
            target = (now - wall0) * self.opts.speed
            lock, last = self.opts.lockstep_s, self.last_sp_t
            if lock is not None and self.mode == OFFBOARD and last is not None:
                held = min(target, last + lock)
                if held < target:
                    # the clock restarts from here rather than catching up later
                    target, wall0 = held, now - held / self.opts.speed
            n = 0
            while self.t_s < target and n < 50:
                self._tick()
                n += 1
                self._poll()
            time.sleep(0.0002)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--target", required=True)
    p.add_argument("--speed", type=float, default=10.0)
    p.add_argument("--scenario", default="takeoff")
    p.add_argument("--physics-dt", type=float, default=0.005)
    p.add_argument("--port-file", type=Path)
    a = p.parse_args(argv)
    host, port = a.target.split(":")
    opts = FakeOptions(scenario=a.scenario, speed=a.speed, physics_dt_s=a.physics_dt)
    fake = FakeAutopilot((host, int(port)), opts)
    if a.port_file:
        a.port_file.write_text(str(fake.port))
    with fake:
        while True:
            time.sleep(1)


if __name__ == "__main__":
    sys.exit(main())
