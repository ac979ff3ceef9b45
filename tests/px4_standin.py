"""A PX4 stand-in for the HIL bridge tests, built from what PX4's simulator_mavlink does.

It connects to the simulator as the TCP client (retrying), sends HEARTBEAT and
MAV_CMD_SET_MESSAGE_INTERVAL(HIL_STATE_QUATERNION, 5000 us), waits for the first id-0
HIL_SENSOR and answers every one with a HIL_ACTUATOR_CONTROLS (mode 1|128 armed, flags 1
lockstep) computed by a small fixed-wing pitch/throttle controller, like PX4's runway
take-off: full throttle with the nose held down, rotate at V_r, then a pitch that trades
airspeed for climb. It estimates pitch and pitch rate from HIL_STATE_QUATERNION, airspeed
from the HIL_SENSOR differential pressure and altitude from its pressure altitude.

It checks what it receives: every HIL_SENSOR has the whole groups in ``fields_updated``,
id 0, strictly increasing ``time_usec``; after its first actuator message exactly one
HIL_SENSOR arrives per actuator message (a sensor with no actuator outstanding is an
extra; free-run sensors already in flight when the first actuator was sent are counted
apart as ``startup_extras``), time advances by one fixed step, and at ``quiet_steps`` it
waits before answering to prove no sensor comes unasked.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from dataclasses import dataclass, field

from fw_offboard.mavlink.adapter import MavCodec, enum_value, message_id

SENSOR_GROUPS = (7, 56, 448, 6656, 1024)


@dataclass(frozen=True, slots=True)
class Observation:
    """What the stand-in's controller sees."""

    pitch_rad: float
    q_radps: float
    airspeed_mps: float
    alt_m: float


@dataclass(slots=True)
class PitchThrottleController:
    """A fixed-wing take-off/climb controller producing PX4-convention outputs.

    ``update`` returns (throttle 0..1, elevator -1..1 with +1 = nose-up torque).
    """

    v_rotate_mps: float = 4.9
    v_climb_mps: float = 5.6
    rotate_pitch_rad: float = 0.12
    pitch_max_rad: float = 0.22
    climb_throttle: float = 0.55
    k_throttle: float = 0.3
    target_alt_m: float = 10.0
    kp: float = 4.0
    kd: float = 0.6
    ki: float = 6.0
    k_speed: float = 0.15
    k_alt: float = 0.03
    _integ: float = 0.0
    _airborne: bool = False

    def pitch_setpoint(self, obs: Observation) -> float:
        if not self._airborne and obs.alt_m > 0.3:
            self._airborne = True
        if not self._airborne:
            return self.rotate_pitch_rad if obs.airspeed_mps >= self.v_rotate_mps else -0.05
        sp = self.rotate_pitch_rad + self.k_speed * (obs.airspeed_mps - self.v_climb_mps)
        if obs.alt_m > self.target_alt_m - 3.0:  # level off towards the target altitude
            sp = min(sp, 0.05 + self.k_alt * (self.target_alt_m - obs.alt_m))
        return min(max(sp, -0.1), self.pitch_max_rad)

    def update(self, obs: Observation, dt_s: float) -> tuple[float, float]:
        sp = self.pitch_setpoint(obs)
        err = sp - obs.pitch_rad
        if self._airborne or obs.airspeed_mps >= self.v_rotate_mps:
            self._integ = min(max(self._integ + self.ki * err * dt_s, -0.6), 0.6)
        elev = self.kp * err - self.kd * obs.q_radps + self._integ
        throttle = 1.0
        if self._airborne and obs.alt_m >= 2.0:
            throttle = self.climb_throttle + self.k_throttle * (self.v_climb_mps - obs.airspeed_mps)
        return min(max(throttle, 0.0), 1.0), min(max(elev, -1.0), 1.0)


@dataclass(slots=True)
class StandInReport:
    """What the stand-in saw and did."""

    sensors: int = 0
    actuators_sent: int = 0
    lockstep_violations: int = 0
    startup_extras: int = 0
    quiet_checks: int = 0
    bad_fields_updated: int = 0
    nonmonotonic_time: int = 0
    step_us: set[int] = field(default_factory=set)
    state_quaternions: int = 0
    gps: int = 0
    heartbeats: int = 0
    acks: int = 0
    max_alt_m: float = 0.0
    max_pitch_rad: float = 0.0
    liftoff_time_s: float | None = None
    last_time_usec: int = 0
    errors: list[str] = field(default_factory=list)


class Px4StandIn:
    """Fly the simulator at ``host:port`` like PX4 SITL would (see module docstring).

    Parameters
    ----------
    home_alt_m
        The simulator's home altitude (to turn pressure altitude into height).
    rho_kgpm3
        Air density the stand-in assumes to turn diff pressure into airspeed.
    stop_sim_s
        Stop (close the socket) when sim time since the first sensor exceeds this.
    stop_alt_m
        Stop once this height is reached (None: never).
    nan_at_step
        Send one actuator message with NaN controls at this step (fault test).
    garbage_at_step
        Send garbage bytes before the actuator message at this step (fault test).
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        home_alt_m: float = 488.0,
        rho_kgpm3: float = 1.22,
        stop_sim_s: float = 60.0,
        stop_alt_m: float | None = None,
        nan_at_step: int | None = None,
        garbage_at_step: int | None = None,
        controller: PitchThrottleController | None = None,
        connect_timeout_s: float = 10.0,
        quiet_steps: tuple[int, ...] = (50, 500),
    ) -> None:
        self.host, self.port = host, port
        self.home_alt_m, self.rho = home_alt_m, rho_kgpm3
        self.stop_sim_s, self.stop_alt_m = stop_sim_s, stop_alt_m
        self.nan_at_step, self.garbage_at_step = nan_at_step, garbage_at_step
        self.controller = controller or PitchThrottleController()
        self.connect_timeout_s = connect_timeout_s
        self.quiet_steps = quiet_steps
        self.codec = MavCodec(1, 1)
        self.report = StandInReport()
        self.nan_sent_at_usec: int | None = None
        self._stop = threading.Event()
        self._pitch = 0.0
        self._q = 0.0
        self._outstanding = 0

    def stop(self) -> None:
        self._stop.set()

    def _connect(self) -> socket.socket:
        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            try:
                sock = socket.create_connection((self.host, self.port), timeout=1.0)
            except OSError:
                if time.monotonic() > deadline or self._stop.is_set():
                    raise
                time.sleep(0.02)  # PX4 retries every 500 us; be a little kinder
                continue
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return sock

    def run(self) -> StandInReport:
        """Connect, fly until a stop condition, close; returns the report."""
        sock = self._connect()
        try:
            self._fly(sock)
        finally:
            sock.close()
        return self.report

    def _fly(self, sock: socket.socket) -> None:
        c, rep = self.codec, self.report
        sock.sendall(
            c.encode(
                "HEARTBEAT",
                type=1,
                autopilot=12,
                base_mode=1,
                custom_mode=0,
                system_status=3,
                mavlink_version=3,
            )
        )
        sock.sendall(
            c.encode(
                "COMMAND_LONG",
                target_system=0,
                target_component=0,
                command=enum_value("MAV_CMD_SET_MESSAGE_INTERVAL"),
                confirmation=0,
                param1=float(message_id("HIL_STATE_QUATERNION")),
                param2=5000.0,
                param3=0.0,
                param4=0.0,
                param5=0.0,
                param6=0.0,
                param7=0.0,
            )
        )
        sock.settimeout(5.0)
        first_usec: int | None = None
        steps = 0
        while not self._stop.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                rep.errors.append("no data from the simulator for 5 s")
                return
            if not data:
                rep.errors.append("simulator closed the connection")
                return
            for m in c.decode(data):
                if m.name == "HIL_STATE_QUATERNION":
                    rep.state_quaternions += 1
                    w, x, y, z = m["attitude_quaternion"]
                    self._pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
                    self._q = m["pitchspeed"]
                elif m.name == "HIL_GPS":
                    rep.gps += 1
                elif m.name == "HEARTBEAT":
                    rep.heartbeats += 1
                elif m.name == "COMMAND_ACK":
                    rep.acks += 1
                elif m.name == "HIL_SENSOR":
                    if m["id"] != 0:
                        continue
                    t = m["time_usec"]
                    self._check_sensor(m.fields, t)
                    if first_usec is None:
                        first_usec = t
                    obs = Observation(
                        self._pitch,
                        self._q,
                        math.sqrt(max(2.0 * m["diff_pressure"] * 100.0 / self.rho, 0.0)),
                        m["pressure_alt"] - self.home_alt_m,
                    )
                    self._track(obs, (t - first_usec) * 1e-6)
                    dt = (rep.step_us and min(rep.step_us) or 4000) * 1e-6
                    thr, elev = self.controller.update(obs, dt)
                    steps += 1
                    controls = [0.0] * 16
                    controls[4], controls[7] = thr, elev
                    if steps == self.nan_at_step:
                        controls[4] = controls[7] = float("nan")
                        self.nan_sent_at_usec = t
                    if steps in self.quiet_steps:
                        self._quiet_check(sock)
                    if steps == self.garbage_at_step:
                        sock.sendall(b"\xfd\x09garbage\x00\xfe\xff\x13\x37" * 8)
                    sock.sendall(
                        c.encode(
                            "HIL_ACTUATOR_CONTROLS",
                            time_usec=t,
                            controls=controls,
                            mode=1 | 128,
                            flags=1,
                        )
                    )
                    rep.actuators_sent += 1
                    self._outstanding += 1
                    if (t - first_usec) * 1e-6 >= self.stop_sim_s:
                        return
                    if self.stop_alt_m is not None and obs.alt_m >= self.stop_alt_m:
                        return

    def _check_sensor(self, f: dict, t: int) -> None:
        rep = self.report
        rep.sensors += 1
        if any(f["fields_updated"] & g != g for g in SENSOR_GROUPS):
            rep.bad_fields_updated += 1
        if rep.last_time_usec and t <= rep.last_time_usec:
            rep.nonmonotonic_time += 1
        if rep.actuators_sent:
            if self._outstanding > 0:
                self._outstanding -= 1
            elif rep.actuators_sent <= 3:
                rep.startup_extras += 1
            else:
                rep.lockstep_violations += 1
            if rep.last_time_usec:
                rep.step_us.add(t - rep.last_time_usec)
        rep.last_time_usec = t

    def _quiet_check(self, sock: socket.socket) -> None:
        """Wait 50 ms before answering: the simulator must send no HIL_SENSOR meanwhile."""
        self.report.quiet_checks += 1
        deadline = time.monotonic() + 0.05
        while (left := deadline - time.monotonic()) > 0:
            sock.settimeout(left)
            try:
                data = sock.recv(65536)
            except TimeoutError:
                break
            finally:
                sock.settimeout(5.0)
            if not data:
                return
            for m in self.codec.decode(data):
                if m.name == "HIL_SENSOR":
                    self.report.lockstep_violations += 1

    def _track(self, obs: Observation, t_s: float) -> None:
        rep = self.report
        rep.max_alt_m = max(rep.max_alt_m, obs.alt_m)
        rep.max_pitch_rad = max(rep.max_pitch_rad, obs.pitch_rad)
        if rep.liftoff_time_s is None and obs.alt_m > 0.3:
            rep.liftoff_time_s = t_s
