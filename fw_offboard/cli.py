"""The ``fw-offboard`` command: demo, sim, fly (and log tools).

Thin edge: argument parsing, files and messages live here; the work is the runner's.
Every bad input is a one-line error on stderr and a non-zero exit, with nothing written.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import signal
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from fw_offboard import __version__
from fw_offboard.config import Config, ConfigError, as_parameters, load_config, paper_config

EXIT_USAGE = 2  # bad input: nothing written
EXIT_DEGRADED = 3  # flown, but logging degraded (unwritable folder, full disk)
EXIT_INTERRUPTED = 130  # SIGINT or SIGTERM: logs closed properly


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, metavar="FILE", help="TOML configuration file")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key, e.g. --set law.k_T=8 (repeatable)",
    )
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="output folder (default: runs/<time>-<scenario>)"
    )
    p.add_argument(
        "--paper", action="store_true", help="the paper's own setup (Tables I-IV, its Gaussian)"
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fw-offboard``."""
    parser = argparse.ArgumentParser(
        prog="fw-offboard",
        description="Runway take-off and landing with the unified controller.",
    )
    parser.add_argument("--version", action="version", version=f"fw-offboard {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="fly the whole mission in-process and write everything")
    _common(demo)
    demo.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    sim = sub.add_parser("sim", help="fly one scenario in-process (embedded plant)")
    sim.add_argument("scenario", choices=("takeoff", "landing", "mission"))
    _common(sim)
    sim.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    fly = sub.add_parser("fly", help="fly PX4 or fw-sim over MAVLink from this process")
    fly.add_argument("scenario", choices=("takeoff", "landing", "mission"))
    _common(fly)
    try:
        from fw_offboard import fly as fly_mod
    except ImportError:  # pragma: no cover - the MAVLink side not installed
        fly_mod = None
    if fly_mod is not None:
        fly_mod.add_arguments(fly)
    try:
        from fw_offboard import log_tools
    except ImportError:
        log_tools = None
    if log_tools is not None:
        log_tools.add_subparser(sub)
    return parser


def resolve_config(args: argparse.Namespace, scenario: str) -> Config:
    """Defaults (or the paper's), then --config, then --set, with the scenario chosen."""
    base = paper_config(scenario) if args.paper else Config()
    base = replace(base, scenario=replace(base.scenario, name=scenario))
    cfg = load_config(args.config, args.set, base=base)
    if cfg.scenario.name != scenario:
        cfg = replace(cfg, scenario=replace(cfg.scenario, name=scenario))
    return cfg


def default_out_dir(scenario: str) -> Path:
    """A fresh timestamped folder under ``runs/``."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{scenario}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def check_out_dir(out: Path) -> None:
    """Refuse a path that is a file, or a folder holding a previous run (nothing written)."""
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(
        (out / n).exists() for n in ("flight.ulg", "flight.csv", "summary.json")
    ):
        raise CliError(f"--out {out}: already holds a run (flight files); choose another folder")


def fly_embedded(cfg: Config, out: Path, plots: bool) -> tuple[dict[str, Any], str | None]:
    """One embedded run with logs, summary and plots in ``out``.

    Returns the summary and, if logging degraded (unwritable folder, full disk), why: the
    flight itself goes on without its logs.
    """
    from fw_offboard.links.embedded import EmbeddedLink
    from fw_offboard.logs.atomic import LogWriteError
    from fw_offboard.logs.flight_log import FlightLogWriter
    from fw_offboard.progress import ProgressBar
    from fw_offboard.runner import run

    degraded: str | None = None
    try:
        # flushes reach the OS (enough for a killed process); fsync when files are closed
        log = FlightLogWriter(out, side="embedded", parameters=as_parameters(cfg), fsync=False)
    except LogWriteError as exc:
        log, degraded = None, str(exc)
        print(f"fw-offboard: warning: logging degraded: {exc}; flying on", file=sys.stderr)
    bar = ProgressBar()
    try:
        result = run(cfg, EmbeddedLink(cfg), log, progress=bar)
    except BaseException:
        if log is not None:
            log.abort("run failed")
        raise
    finally:
        bar.close()
    if log is not None:
        if log.degraded:
            degraded = log.degraded_reason
        log.finish(result.summary)
    if plots and degraded is None:
        from fw_offboard.plots import plot_run

        plot_run(out)
    return result.summary, degraded


def _sigterm_as_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


_TABLE = (
    ("scenario", "scenario", "{}"),
    ("sim time", "sim_time_s", "{:.1f} s"),
    ("speed-up", "realtime_factor", "{:.0f}x real time"),
    ("lift-off airspeed", "liftoff_airspeed_mps", "{:.2f} m/s"),
    ("lift-off distance", "liftoff_distance_m", "{:.1f} m"),
    ("max pitch on ground", "max_pitch_on_ground_rad", "{:.3f} rad"),
    ("altitude hold error", "alt_hold_error_max_m", "{:.3f} m"),
    ("touchdown sink", "touchdown_sink_mps", "{:.3f} m/s"),
    ("touchdown pitch", "touchdown_pitch_rad", "{:.3f} rad"),
    ("touchdown miss", "touchdown_miss_m", "{:+.2f} m"),
    ("bounces", "bounces", "{}"),
    ("rollout", "rollout_distance_m", "{:.1f} m"),
    ("stopped on runway", "stopped_on_runway", "{}"),
    ("tail strike", "tail_strike", "{}"),
    ("stall", "stall", "{}"),
    ("thrust saturated", "thrust_saturated_s", "{:.1f} s"),
    ("rms e1 / e2 / e3", None, None),
    ("ended", "end_reason", "{}"),
)


def summary_table(s: dict[str, Any]) -> str:
    """The short summary table printed after a run."""
    lines = []
    for label, key, fmt in _TABLE:
        if key is None:
            vals = [s.get(k) for k in ("rms_e1", "rms_e2", "rms_e3")]
            if all(v is not None for v in vals):
                lines.append(f"  {label:<22} {vals[0]:.3g} / {vals[1]:.3g} / {vals[2]:.3g}")
            continue
        value = s.get(key)
        if value is None:
            continue
        lines.append(f"  {label:<22} {fmt.format(value)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``fw-offboard``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        return _dispatch(parser, args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _dispatch(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    try:
        if args.command in ("demo", "sim"):
            scenario = "mission" if args.command == "demo" else args.scenario
            cfg = resolve_config(args, scenario)
            out = args.out or default_out_dir(scenario)
            check_out_dir(out)
            summary, degraded = fly_embedded(cfg, out, plots=not args.no_plots)
            print(summary_table(summary))
            print(f"  {'output':<22} {out}")
            if summary.get("end_reason") == "interrupted":
                print("fw-offboard: interrupted; logs closed", file=sys.stderr)
                return EXIT_INTERRUPTED
            if degraded is not None:
                print(f"fw-offboard: warning: logging degraded: {degraded}", file=sys.stderr)
                return EXIT_DEGRADED
            return 0 if summary.get("completed") else 1
        if args.command == "fly":
            from fw_offboard import fly as fly_mod

            cfg = resolve_config(args, args.scenario)
            return fly_mod.run_fly(args, cfg)
        if args.command == "log":
            from fw_offboard import log_tools

            return log_tools.run(args)
    except (ConfigError, CliError) as exc:
        print(f"fw-offboard: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"fw-offboard: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fw-offboard: interrupted", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command}")  # pragma: no cover
    return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
