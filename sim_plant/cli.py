"""``fw-sim``: the bundled plant behind a PX4-like MAVLink face, on PX4 SITL's API ports.

Example::

    fw-sim --scenario takeoff --speed 10 --out runs/sim
    fw-offboard fly mission --connect udpin:127.0.0.1:14540

Exit status (the README's table): 0 when the run ends normally (SIGTERM, ``--duration``,
``--exit-after-stop``), 2 on bad arguments (nothing written), 3 when ``--max-sim-time`` ends
it, 130 on SIGINT (Ctrl-C; logs closed properly), as ``fw-offboard`` and ``fw-hil``.
"""

from __future__ import annotations

import argparse
import ipaddress
import signal
import socket
import sys
import time
from dataclasses import replace
from pathlib import Path

from fw_offboard.cli.options import (
    EXIT_INTERRUPTED,
    HelpFormatter,
    UsageError,
    add_config_options,
    add_dt_option,
    add_out_option,
    add_scenario_option,
    add_signing_key_option,
    add_speed_option,
    check_writable_dir,
    config_from_args,
    refuse_contradicting_scenario,
    signing_key_from,
    usage_error,
)
from fw_offboard.config import Config, ConfigError
from fw_offboard.mavlink.adapter import SigningKeyError
from sim_plant.px4_shell import PARAMS
from sim_plant.server import ServerOptions, SimServer, serve

PROG = "fw-sim"
_ArgError = UsageError  # the old private name


def parse_hostport(text: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port), with a one-line error for anything else."""
    host, sep, port_s = text.rpartition(":")
    if not sep or not host or not port_s.isdigit() or not 0 < int(port_s) < 65536:
        raise UsageError(f"{text!r}: expected HOST:PORT (e.g. 127.0.0.1:14580)")
    host = host.strip("[]")
    try:
        socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError):
        raise UsageError(f"{text!r}: unknown host {host!r}") from None
    return host, int(port_s)


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or name not in PARAMS:
        raise UsageError(
            f"--param {text!r}: expected NAME=VALUE with a known NAME (e.g. COM_OBL_RC_ACT=4)"
        )
    try:
        v = float(value)
    except ValueError:
        raise UsageError(f"--param {text!r}: value must be a number") from None
    return name, v


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fw-sim``."""
    p = argparse.ArgumentParser(
        prog="fw-sim",
        formatter_class=HelpFormatter,
        description="The bundled fixed-wing plant behind a PX4-like MAVLink face "
        "(PX4 SITL's API link: listens on 14580, sends to 14540).",
    )
    p.add_argument(
        "--listen", default="127.0.0.1:14580", help="HOST:PORT to bind (default %(default)s)"
    )
    p.add_argument(
        "--target", default="127.0.0.1:14540", help="HOST:PORT to send to (default %(default)s)"
    )
    p.add_argument("--gcs", default=None, help="second output HOST:PORT, e.g. 127.0.0.1:14550")
    add_scenario_option(p)
    add_speed_option(p, "sim time per wall time (default 1)")
    add_signing_key_option(p)
    add_out_option(p, "folder for the plant-side logs")
    p.add_argument(
        "--log-dir",
        type=Path,
        default=None,
        help="folder of finished *.ulg served over MAVLink log download "
        "(default: the parent of --out)",
    )
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds of sim time")
    p.add_argument("--max-sim-time", type=float, default=3600.0, help="safety limit, sim seconds")
    p.add_argument(
        "--exit-after-stop",
        action="store_true",
        help="exit once the aircraft has stopped after a touchdown and is disarmed",
    )
    add_dt_option(
        p,
        0.005,
        "physics step in seconds (default 0.005: telemetry streams up to 200 Hz); "
        "the same as --set sim.physics_dt_s=S",
    )
    add_config_options(p)
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="initial PX4 parameter"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``fw-sim``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        listen = parse_hostport(args.listen)
        target = parse_hostport(args.target)
        gcs = parse_hostport(args.gcs) if args.gcs else None
        if not (args.speed > 0 and args.speed < 1e4):
            raise UsageError(f"--speed {args.speed}: must be > 0")
        params = dict(_param(t) for t in args.param)
        key = signing_key_from(args)
        base = Config()
        base = replace(base, scenario=replace(base.scenario, name=args.scenario))
        cfg = config_from_args(args, before=[f"sim.physics_dt_s={args.dt}"], base=base)
        refuse_contradicting_scenario(
            cfg.scenario.name, args.scenario, f"--scenario {args.scenario}"
        )
        if args.out is not None:
            check_writable_dir(args.out)
    except (UsageError, SigningKeyError, ConfigError) as exc:
        return usage_error(PROG, exc)
    for name, addr in (("--listen", listen), ("--target", target), ("--gcs", gcs)):
        if addr is not None and not _is_loopback(addr[0]):
            print(
                f"fw-sim: warning: {name} {addr[0]} is not a loopback address; "
                "the sim is reachable from the network",
                file=sys.stderr,
            )
    options = ServerOptions(
        scenario=args.scenario,
        target=target,
        gcs=gcs,
        speed=args.speed,
        signing_key=key,
        out_dir=args.out,
        log_dir=args.log_dir,
        duration_s=args.duration,
        max_sim_time_s=args.max_sim_time,
        exit_after_stop=args.exit_after_stop,
        params=params,
    )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(listen)
    except OSError as exc:
        sock.close()
        return usage_error(PROG, f"cannot bind {args.listen}: {exc.strerror or exc}")

    def _send(frame: bytes, addr: tuple[str, int]) -> None:
        sock.sendto(frame, addr)

    try:
        server = SimServer(cfg, options, send=_send)
    except Exception as exc:  # e.g. the log folder cannot be created
        sock.close()
        return usage_error(PROG, exc)

    stopping = []

    def _on_signal(signum: int, _frame: object) -> None:
        stopping.append(signum)

    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(
        f"fw-sim: {args.scenario} on {listen[0]}:{listen[1]} -> {target[0]}:{target[1]}"
        + (f" and {gcs[0]}:{gcs[1]}" if gcs else "")
        + f", speed x{args.speed:g}"
        + (", signed" if key else ""),
        flush=True,
    )
    wall0 = time.monotonic()
    reason = "error"
    try:
        reason = serve(server, sock, lambda: bool(stopping))
    finally:
        server.finished_reason = reason
        sock.close()
        files = server.close(time.monotonic() - wall0)
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    c, cs = server.shell.counters, server.codec.stats
    print(
        f"fw-sim: stopped ({reason}) at sim t={server.time_us * 1e-6:.2f} s; "
        f"{server.stats.datagrams} datagrams, {cs.bad_frames} bad frames, "
        f"{cs.bad_signature} unsigned/badly signed ignored, "
        f"{c.setpoints_rejected} setpoints rejected, {c.offboard_losses} offboard losses",
        flush=True,
    )
    if files:
        print(f"fw-sim: logs in {args.out} ({', '.join(p.name for p in files)})", flush=True)
    if reason == "max-sim-time":
        return 3
    return EXIT_INTERRUPTED if signal.SIGINT in stopping else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
