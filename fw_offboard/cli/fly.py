"""``fw-offboard fly takeoff|landing|mission --connect URL``: the runner over MAVLink.

The command connects (:meth:`~fw_offboard.links.mavlink.MavlinkLink.connect`), arms and
switches to OFFBOARD (:meth:`~fw_offboard.links.mavlink.MavlinkLink.start`), flies the
scenario with the one runner loop (:func:`fw_offboard.runner.run`), and ends cleanly
(:meth:`~fw_offboard.links.mavlink.MavlinkLink.finish`). With ``--out DIR`` it writes the
offboard-side ``flight.ulg``, ``flight.csv`` and ``summary.json`` (``FlightLogWriter``,
side ``offboard``) and ``flight.tlog`` with every frame sent and received.

The flight is judged as the embedded run is (:mod:`fw_offboard.verdict`), from the
telemetry: the VehicleStates of the link and its contact events (the transitions of the
on-ground flag). What telemetry cannot resolve is ``unknown``, never a pass: the touchdown
sink when the samples around the contact are more than
:data:`~fw_offboard.verdict.MAX_SINK_SAMPLE_GAP_S` apart. A flight with an unknown safety
criterion is ``incomplete``, with the criterion named.

Exit status (`fw_offboard.cli.runs.exit_status`, the README's table): 0 success and ended
cleanly; 1 incomplete (time limit reached, or a safety figure unknown); 2 setup failed (no
heartbeat, not a fixed wing, arming or OFFBOARD refused, bad key, cannot open the link); 4
success but the clean end was refused; 5 link lost (telemetry stale, autopilot left
OFFBOARD: the one-line reason on stderr, the logs finished with ``end_reason``); 6 aborted;
7 unsafe; 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from fw_offboard.cli.options import (
    HelpFormatter,
    UsageError,
    add_connect_option,
    add_scenario_help,
    add_signing_key_option,
    check_url,
    check_writable_dir,
    signing_key_from,
)
from fw_offboard.cli.runs import (
    EXIT_END_REFUSED,
    EXIT_INCOMPLETE,
    EXIT_INTERRUPTED,
    EXIT_LINK_LOST,
    EXIT_OK,
    SCENARIOS,
    add_run_options,
    default_out_dir,
    exit_status,
    summary_table,
)
from fw_offboard.config import Config, as_parameters
from fw_offboard.links import LinkLost
from fw_offboard.links.faults import with_faults
from fw_offboard.links.mavlink import (
    DEFAULT_URL,
    LatencyRecorder,
    LinkOptions,
    MavlinkError,
    MavlinkLink,
    px4_mode_name,
)
from fw_offboard.mavlink.adapter import SigningKeyError
from fw_offboard.state import VehicleState
from fw_offboard.summary import LinkFigures, RunSummary
from fw_offboard.verdict import judged

EXIT_SETUP = 2  # setup failed: nothing flown (as a usage error)
TLOG_NAME = "flight.tlog"
#: Ground speed above which a vehicle on the runway is not "at rest" for a take-off, m/s.
AT_REST_MPS = 0.5


class VehicleMismatch(MavlinkError):
    """The vehicle is not where the scenario starts (checked before arming; nothing flown)."""


def scenario_refusal(scenario: str, st: VehicleState) -> str | None:
    """Why the vehicle in state ``st`` cannot start ``scenario``, or None when it can.

    A ``landing`` needs an airborne vehicle; a ``takeoff`` or ``mission`` one at rest on the
    runway.

    Parameters
    ----------
    scenario
        ``takeoff``, ``landing`` or ``mission``.
    st
        The first telemetry state.
    """
    if scenario == "landing":
        if st.on_ground:
            return (
                f"fly landing: the vehicle is on the ground (alt {st.alt_m:.1f} m); "
                "a landing needs it airborne (fly takeoff or mission from the runway)"
            )
        return None
    if not st.on_ground:
        return (
            f"fly {scenario}: the vehicle is airborne (alt {st.alt_m:.1f} m); "
            "a take-off needs it at rest on the runway (fly landing brings it down)"
        )
    if st.ground_speed_mps > AT_REST_MPS:
        return (
            f"fly {scenario}: the vehicle is rolling at {st.ground_speed_mps:.1f} m/s; "
            "a take-off needs it at rest on the runway"
        )
    return None


__all__ = [
    "EXIT_END_REFUSED",
    "EXIT_INCOMPLETE",
    "EXIT_LINK_LOST",
    "EXIT_OK",
    "EXIT_SETUP",
    "add_arguments",
    "add_parser",
    "run_fly",
]


def add_parser(sub: Any) -> None:
    """Add ``fly`` to the ``fw-offboard`` sub-parsers.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    fly = sub.add_parser(
        "fly",
        help="fly PX4 or fw-sim over MAVLink from this process",
        description="Fly PX4 (SITL, HITL, a vehicle) or fw-sim over MAVLink. "
        "`fly SCENARIO --help` says what SCENARIO flies.",
        formatter_class=HelpFormatter,
        add_help=False,
    )
    add_scenario_help(fly)
    fly.add_argument(
        "scenario",
        choices=SCENARIOS,
        help="takeoff (from rest on the runway), landing (from the air) or mission (both)",
    )
    add_run_options(fly)
    add_arguments(fly)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``fly`` itself (the scenario and `add_run_options` are apart).

    Parameters
    ----------
    parser
        The ``fly`` sub-command parser.
    """
    add_connect_option(parser, default=DEFAULT_URL)
    parser.add_argument(
        "--setpoint",
        choices=("rates", "attitude"),
        default=None,
        help="SET_ATTITUDE_TARGET form: body pitch rate + thrust (default, setpoint.mode) or "
        "attitude + thrust",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help="setpoint and telemetry rate on the autopilot clock (default setpoint.rate_hz, 50)",
    )
    parser.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the autopilot HEARTBEAT (default 10)",
    )
    add_signing_key_option(parser)


def _err(text: str) -> None:
    print(f"fw-offboard fly: {text}", file=sys.stderr, flush=True)


def _effective_config(args: argparse.Namespace, cfg: Config) -> Config:
    sp = cfg.setpoint
    if getattr(args, "setpoint", None):
        sp = replace(sp, mode=args.setpoint)
    if getattr(args, "rate", None) is not None:
        if not args.rate > 0:
            raise ValueError(f"--rate must be > 0, got {args.rate}")
        sp = replace(sp, rate_hz=float(args.rate))
    return replace(cfg, setpoint=sp)


def run_fly(
    args: argparse.Namespace,
    cfg: Config,
    *,
    latency: LatencyRecorder | None = None,
    options: LinkOptions | None = None,
) -> int:
    """Fly ``cfg.scenario`` over MAVLink as the parsed ``args`` say; return the exit status.

    Parameters
    ----------
    args
        ``connect``, ``setpoint``, ``rate``, ``heartbeat_timeout``, ``signing_key`` and
        ``out`` (None: no files).
    cfg
        The loaded configuration with ``scenario.name`` set.
    latency
        Optional telemetry -> setpoint latency recorder (benchmarks).
    options
        Link tunables; ``heartbeat_timeout`` from ``args`` overrides its heartbeat timeout.

    Returns
    -------
    int
        The exit status (module notes).
    """
    from fw_offboard.controller import warm_up
    from fw_offboard.logs.flight_log import FlightLogWriter
    from fw_offboard.logs.tlog import TlogWriter
    from fw_offboard.runner import run

    warm_up()  # before the link: the law's first step must not stall on loading the kernels
    try:
        cfg = _effective_config(args, cfg)
    except ValueError as exc:
        _err(str(exc))
        return EXIT_SETUP
    try:
        key = signing_key_from(args)
    except SigningKeyError as exc:
        _err(str(exc))
        return EXIT_SETUP
    opts = options or LinkOptions()
    opts = replace(opts, heartbeat_timeout_wall_s=float(getattr(args, "heartbeat_timeout", 10.0)))
    url = getattr(args, "connect", DEFAULT_URL) or DEFAULT_URL
    out: Path | None = getattr(args, "out", None)
    if out is None:  # as for the embedded runs: a fresh folder under runs/
        out = default_out_dir(cfg.scenario.name)
    try:  # before anything opens: nothing written for a bad URL or folder
        check_url(url)
        check_writable_dir(out)
    except UsageError as exc:
        _err(str(exc))
        return EXIT_SETUP
    tlog = None
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        tlog = TlogWriter(out / TLOG_NAME, fsync=False)
    except OSError as exc:  # the flight goes on without its logs
        _err(f"warning: logging degraded: {exc}; flying on")
        out = None
    try:
        link = MavlinkLink(cfg, url, options=opts, signing_key=key, tlog=tlog, latency=latency)
    except ConnectionError as exc:
        _err(str(exc))
        _discard(tlog, out, created)
        return EXIT_SETUP
    log = None
    try:
        try:
            info = link.connect()
            _err(
                f"connected to system {info.system_id} on {url} "
                f"(MAV_TYPE {info.mav_type}, autopilot {info.autopilot}, "
                f"{px4_mode_name(info.custom_mode)})"
            )
            link.start(check=_scenario_check(cfg.scenario.name))
        except MavlinkError as exc:
            _err(str(exc))
            # no autopilot ever answered, or the vehicle is refused as it is: leave nothing
            if link.stats.messages_received == 0 or isinstance(exc, VehicleMismatch):
                _discard(tlog, out, created)
                tlog = None
            return EXIT_SETUP
        except LinkLost as exc:
            _err(f"link lost while starting: {exc}")
            return EXIT_LINK_LOST
        # objects made so far (imports, config) never need collecting: keep the GC's
        # pauses short in the flight loop (telemetry -> setpoint latency)
        gc.freeze()
        _err(f"OFFBOARD confirmed; flying {cfg.scenario.name} ({link.mode} at {link.rate_hz:g} Hz)")
        if out is not None:
            try:
                log = FlightLogWriter(
                    out,
                    side="offboard",
                    parameters=as_parameters(cfg),
                    info={"fw_link": url, "fw_setpoint_mode": link.mode},
                    fsync=False,
                    overwrite=True,
                )
            except OSError as exc:  # never stop a flight for its logs
                _err(f"warning: logging degraded: {exc}; flying on")
        result = run(cfg, with_faults(link, cfg), log)
        for e in link.drain_events():
            if log is not None:
                log.event(e)
        clean_end: str | None = None
        end_refused = False
        interrupted = result.reason == "interrupted"
        if link.lost_reason is None and result.completed:
            try:
                clean_end = link.finish()
            except (MavlinkError, LinkLost) as exc:
                clean_end, end_refused = f"failed: {exc}", True
        elif interrupted:
            clean_end = _hand_over(link)
        summary = _summary(result.summary, cfg, link, url, clean_end)
        status = exit_status(
            summary,
            interrupted=interrupted,
            link_lost=link.lost_reason is not None,
            end_refused=end_refused,
        )
        if log is not None:
            for e in link.drain_events():
                log.event(e)
            done = log.finish(summary)
            log = None
            if done.complete and out is not None:  # the figures the embedded run draws
                from fw_offboard.plots import plot_run

                plot_run(out)
        if interrupted:
            _err(f"interrupted: {clean_end}")
        elif link.lost_reason is not None:
            _err(f"link lost: {link.lost_reason} ({link.safe_action})")
        elif end_refused:
            _err(f"clean end refused: {clean_end}")
        _print_result(summary, interrupted=interrupted)
        return status
    except KeyboardInterrupt:
        _err(f"interrupted: {_hand_over(link)}")
        if log is not None:
            log.abort("interrupted")
            log = None
        return EXIT_INTERRUPTED
    finally:
        if log is not None:
            log.abort("run failed")
        link.close()
        if tlog is not None:
            tlog.close()


def _scenario_check(scenario: str) -> Any:
    def check(st: VehicleState) -> None:
        why = scenario_refusal(scenario, st)
        if why is not None:
            raise VehicleMismatch(why)

    return check


def _hand_over(link: MavlinkLink) -> str:
    """After Ctrl-C: PX4's Hold in the air (`MavlinkLink.hand_to_hold`); what was done, in words."""
    if link.info is None:
        return "no autopilot reached yet: nothing commanded"
    try:
        return link.hand_to_hold()
    except (MavlinkError, LinkLost) as exc:
        return f"hand-over to PX4's Hold failed ({exc}); autopilot failsafe in charge"
    except KeyboardInterrupt:  # a second Ctrl-C: give up at once
        return "hand-over abandoned (interrupted again); autopilot failsafe in charge"


def _discard(tlog: Any, out: Path | None, created: bool) -> None:
    """Leave nothing behind for a connection that never reached an autopilot."""
    if tlog is not None:
        tlog.abort()
        tlog.part_path.unlink(missing_ok=True)
    if created and out is not None:
        with contextlib.suppress(OSError):
            out.rmdir()  # only if empty


def _summary(
    base: RunSummary, cfg: Config, link: MavlinkLink, url: str, clean_end: str | None
) -> RunSummary:
    """The runner's summary with the link's figures, judged again (a lost link is the end)."""
    st = link.stats
    span_s = None
    if st.first_setpoint_time_ms is not None and st.last_setpoint_time_ms is not None:
        span_s = (st.last_setpoint_time_ms - st.first_setpoint_time_ms) * 1e-3
    figures = LinkFigures(
        link_url=url,
        setpoint_mode=link.mode,
        setpoint_rate_hz=link.rate_hz,
        setpoints_sent=st.setpoints_sent,
        setpoint_rate_measured_hz=(
            (st.setpoints_sent - 1) / span_s if span_s and st.setpoints_sent > 1 else None
        ),
        autopilot_speed_factor=st.speed_factor,
        link_lost_reason=link.lost_reason,
        safe_action=link.safe_action,
        clean_end=clean_end,
        signed=link.codec.signing,
        rejected_unsigned_in=link.codec.stats.bad_signature,
    )
    end = link.lost_reason if link.lost_reason is not None else base.end_reason
    return judged(replace(base, link=figures, end_reason=end), cfg)


def _print_result(s: RunSummary, *, interrupted: bool = False) -> None:
    print(summary_table(s), flush=True)
    if s.link is not None and s.link.clean_end and not interrupted:  # said once, on stderr
        print(f"  {'clean end':<22} {s.link.clean_end}", flush=True)
