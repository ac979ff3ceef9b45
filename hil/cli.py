"""``fw-hil``: serve the plant to PX4 as its simulator (SITL over TCP, HITL over serial).

Examples::

    fw-hil                                   # SITL: listen on 127.0.0.1:4560, lockstep
    fw-hil --px4 tcpin:0.0.0.0:4560 --speed 2 --out runs/hil1
    fw-hil --serial /dev/ttyACM0:921600      # HITL on a Pixhawk, real time
    fw-hil --scenario landing --hil-set runway_heading_deg=90 --hil-set elevator_sign=1

Bad input is a one-line ``fw-hil: error: ...`` on stderr and exit status 2 (a serial device
that does not exist or cannot be opened too: checked once, before serving). The run ends on
SIGTERM or after ``--max-time`` seconds of sim time (status 0), or on Ctrl-C (SIGINT, status
130 as for ``fw-offboard`` and ``fw-sim``); the logs are closed properly either way.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
import threading
import time
import typing
from dataclasses import asdict, fields, replace
from pathlib import Path
from typing import Any

from fw_offboard.cli.options import (
    EXIT_INTERRUPTED,
    HelpFormatter,
    UsageError,
    add_config_options,
    add_dt_option,
    add_out_option,
    add_scenario_option,
    add_speed_option,
    check_serial_device,
    check_writable_dir,
    config_from_args,
    refuse_contradicting_scenario,
    usage_error,
)
from fw_offboard.config import Config, ConfigError, as_parameters
from fw_offboard.records import EventRecord
from hil.bridge import HIL_PHYSICS_DT_S, ChannelMap, LockstepBridge, StepOutput
from hil.sensors import SensorConfig
from hil.transport import (
    EndpointError,
    SerialLink,
    SimulatorSession,
    TcpServer,
    parse_serial,
    parse_tcpin,
)
from sim_plant.observe import vehicle_state

EXIT_OK = 0
EXIT_SETUP = 2
TLOG_NAME = "hil.tlog"


PROG = "fw-hil"
CliError = UsageError  # the old name: a bad command-line value, the one-line error


def build_parser() -> argparse.ArgumentParser:
    """The ``fw-hil`` argument parser."""
    p = argparse.ArgumentParser(
        prog="fw-hil",
        formatter_class=HelpFormatter,
        description="Serve the bundled plant to PX4 over its simulator MAVLink API.",
    )
    link = p.add_mutually_exclusive_group()
    link.add_argument(
        "--px4",
        default="tcpin:127.0.0.1:4560",
        metavar="tcpin:HOST:PORT",
        help="SITL: where to listen for PX4's simulator_mavlink (default tcpin:127.0.0.1:4560)",
    )
    link.add_argument(
        "--serial",
        metavar="DEVICE:BAUD",
        help="HITL: a Pixhawk's serial/USB port (baud 921600 if omitted); real time",
    )
    add_speed_option(
        p, "SITL sim seconds per wall second (match PX4_SIM_SPEED_FACTOR; 0 = unpaced)"
    )
    add_scenario_option(p)
    add_out_option(p, "write flight.ulg and hil.tlog here")
    add_config_options(p)
    p.add_argument(
        "--hil-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a sensor or channel-map value, e.g. home_alt_m=0, elevator_sign=1",
    )
    add_dt_option(
        p, HIL_PHYSICS_DT_S, f"physics (lockstep) step in seconds (default {HIL_PHYSICS_DT_S})"
    )
    p.add_argument("--max-time", type=float, metavar="S", help="stop after S sim seconds")
    p.add_argument(
        "-v", "--verbose", action="store_true", help="also show other modules' INFO logs"
    )
    return p


def _hil_overrides(items: list[str]) -> tuple[SensorConfig, ChannelMap]:
    """Apply ``--hil-set`` items to the sensor config and channel map."""
    sensor_cfg, channels = SensorConfig(), ChannelMap()
    targets: dict[str, Any] = {f.name: "sensor" for f in fields(SensorConfig)}
    targets.update({f.name: "channels" for f in fields(ChannelMap)})
    changes: dict[str, dict[str, Any]] = {"sensor": {}, "channels": {}}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--hil-set {item}: expected KEY=VALUE")
        if key not in targets:
            raise UsageError(f"--hil-set {key}: unknown key")
        owner = SensorConfig if targets[key] == "sensor" else ChannelMap
        kind = typing.get_type_hints(owner)[key]
        try:
            value: Any = int(raw) if kind is int else float(raw)
        except ValueError:
            raise UsageError(f"--hil-set {key}: must be {kind.__name__}, got {raw!r}") from None
        if kind is float and value != value or value in (float("inf"), float("-inf")):
            raise UsageError(f"--hil-set {key}: must be finite, got {raw!r}")
        changes[targets[key]][key] = value
    sensor_cfg = replace(sensor_cfg, **changes["sensor"])
    try:
        channels = replace(channels, **changes["channels"])
    except ValueError as exc:
        raise UsageError(f"--hil-set: {exc}") from None
    if sensor_cfg.gps_rate_hz < 0 or not -90 <= sensor_cfg.home_lat_deg <= 90:
        raise UsageError("--hil-set: gps_rate_hz must be >= 0 and home_lat_deg in -90..90")
    return sensor_cfg, channels


class RunLog:
    """The ``--out`` folder: plant-side ULog (``fw_plant_state`` + ground truth) and .tlog."""

    def __init__(self, out: Path, cfg: Config, info: dict[str, str | int]) -> None:
        from fw_offboard.logs.flight_log import FlightLogWriter
        from fw_offboard.logs.tlog import TlogWriter

        out.mkdir(parents=True, exist_ok=True)
        self.tlog = TlogWriter(out / TLOG_NAME, fsync=False)
        self.log = FlightLogWriter(
            out,
            side="plant",
            parameters=as_parameters(cfg),
            info=info,
            fsync=False,
            overwrite=True,
        )
        self.armed = False
        self.max_alt_m = 0.0
        self.events: list[str] = []

    def step(self, out: StepOutput) -> None:
        t = out.truth
        v = vehicle_state(t.state, t.forces, t.time_usec, armed=self.armed, offboard=False)
        self.log.write_step(v, None, out.record, None)
        self.max_alt_m = max(self.max_alt_m, t.state.alt_m)

    def event(self, e: EventRecord) -> None:
        self.log.event(e)
        if e.text == "PX4 armed":
            self.armed = True
        elif e.text.startswith("PX4 disarmed"):
            self.armed = False

    def frame(self, raw: bytes) -> None:
        with contextlib.suppress(ValueError):  # not a MAVLink frame: nothing to log
            self.tlog.write(raw, int(time.time() * 1e6))

    def finish(self, summary: dict[str, object]) -> None:
        self.tlog.close()
        self.log.finish(summary)


def _summary(bridge: LockstepBridge, log: RunLog | None) -> dict[str, object]:
    st = asdict(bridge.stats)
    s = bridge.state
    return {
        "side": "plant",
        "sim_time_s": bridge.time_us * 1e-6,
        "final_x_m": s.x_m,
        "final_alt_m": s.alt_m,
        "max_alt_m": log.max_alt_m if log is not None else None,
        **{f"hil_{k}": v for k, v in st.items()},
    }


def main(argv: list[str] | None = None) -> int:
    """Run ``fw-hil``; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="fw-hil: %(message)s",
        stream=sys.stderr,
    )
    logging.getLogger("fw_hil").setLevel(logging.INFO)
    try:
        if args.speed < 0 or args.speed != args.speed:
            raise UsageError(f"--speed: must be >= 0, got {args.speed}")
        if not 0 < args.dt <= 0.1:
            raise UsageError(f"--dt: must be in (0, 0.1] s, got {args.dt}")
        if args.max_time is not None and not args.max_time > 0:
            raise UsageError(f"--max-time: must be > 0, got {args.max_time}")
        base = Config()
        base = replace(base, scenario=replace(base.scenario, name=args.scenario))
        cfg = config_from_args(args, base=base)
        refuse_contradicting_scenario(
            cfg.scenario.name, args.scenario, f"--scenario {args.scenario}"
        )
        sensor_cfg, channels = _hil_overrides(args.hil_set)
        serial_ep = parse_serial(args.serial) if args.serial else None
        tcp_ep = None if serial_ep else parse_tcpin(args.px4)
        if serial_ep is not None:
            check_serial_device("--serial", args.serial, serial_ep.device, serial_ep.baud)
        if args.out is not None:
            check_writable_dir(args.out)
    except (ConfigError, UsageError, EndpointError) as exc:
        return usage_error(PROG, exc)
    first_serial: list[SerialLink] = []
    if serial_ep is not None:  # opened once here: a port that cannot open is one line, exit 2
        try:
            first_serial.append(SerialLink(serial_ep))
        except EndpointError as exc:
            return usage_error(PROG, exc)

    bridge = LockstepBridge(
        cfg, sensor_cfg, channels, lockstep=serial_ep is None, physics_dt_s=args.dt
    )
    server = None
    if tcp_ep is not None:
        try:
            server = TcpServer(tcp_ep)
        except EndpointError as exc:
            return usage_error(PROG, exc)
    link_name = (
        f"tcpin:{tcp_ep.host}:{server.port}"
        if server is not None and tcp_ep is not None
        else f"serial:{args.serial}"
    )
    log = None
    if args.out is not None:
        try:
            log = RunLog(args.out, cfg, {"fw_hil_link": link_name, "fw_scenario": args.scenario})
        except OSError as exc:
            if server is not None:
                server.close()
            return usage_error(PROG, exc)
    session = SimulatorSession(
        bridge,
        speed=args.speed if serial_ep is None else 1.0,
        on_step=log.step if log else None,
        on_event=log.event if log else None,
        on_frame=log.frame if log else None,
        max_sim_s=args.max_time,
    )
    mode = "HITL real time" if serial_ep else f"SITL lockstep, speed {args.speed:g}"
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: session.stop())  # end cleanly, keep logs
    status = EXIT_OK
    try:  # from the "serving" line on, Ctrl-C is an interrupt with its logs kept
        print(
            f"fw-hil: serving the {args.scenario} plant on {link_name} ({mode}, "
            f"step {bridge.dt_us} us)",
            file=sys.stderr,
            flush=True,
        )
        if server is not None:
            session.serve_tcp(server)
        else:
            assert serial_ep is not None
            # the port opened above first, then reopened if it goes away (a board reset)
            session.serve_serial(
                lambda: first_serial.pop() if first_serial else SerialLink(serial_ep)
            )
    except KeyboardInterrupt:
        print("fw-hil: interrupted", file=sys.stderr)
        status = EXIT_INTERRUPTED
    finally:
        if server is not None:
            server.close()
        st = bridge.stats
        print(
            f"fw-hil: {st.lockstep_steps} lockstep steps, {st.sensors_sent} HIL_SENSOR, "
            f"{st.rejected_actuators} rejected actuator messages, "
            f"{st.connections} connection(s), sim time {bridge.time_us * 1e-6:.2f} s",
            file=sys.stderr,
        )
        if log is not None:
            log.finish(_summary(bridge, log))
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
