"""What the flying commands (``demo``, ``sim``, ``fly``) share: their options, the
configuration (with ``--paper``), the output folder, the summary table and the exit status.

Exit status (the README's table): the verdict first, then what refines it.

- 0 ``success``; 3 ``success`` but logging degraded; 4 (``fly``) ``success`` but the clean
  end was refused;
- 1 ``incomplete`` (time limit, or a safety figure that could not be known); 5 (``fly``)
  ``incomplete`` because the link was lost; 130 ``incomplete``: interrupted (logs closed);
- 6 ``aborted``: a deliberate, safe stop (a rejected take-off);
- 7 ``unsafe``: a safety criterion failed; whatever else happened, such a flight never
  exits 0 nor any of the codes above;
- 2 bad input or setup failed: nothing flown (`fw_offboard.cli.options.EXIT_USAGE`).
"""

from __future__ import annotations

import argparse
import datetime as _dt
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from fw_offboard.cli.options import (
    UsageError,
    add_config_options,
    add_out_option,
    check_writable_dir,
    config_from_args,
    refuse_contradicting_scenario,
)
from fw_offboard.config import Config, paper_config

if TYPE_CHECKING:  # the summary loads the product; the parsers need none of it
    from fw_offboard.summary import RunSummary

EXIT_OK = 0  # success
EXIT_INCOMPLETE = 1  # time limit, or a safety figure unknown
EXIT_DEGRADED = 3  # success, but logging degraded (unwritable folder, full disk)
EXIT_END_REFUSED = 4  # fly: success, but the clean end was refused
EXIT_LINK_LOST = 5  # fly: incomplete, the link was lost in flight
EXIT_ABORTED = 6  # a deliberate, safe stop
EXIT_UNSAFE = 7  # a safety criterion failed
EXIT_INTERRUPTED = 130  # SIGINT or SIGTERM: logs closed properly

Scenario = Literal["takeoff", "landing", "mission"]
SCENARIOS: tuple[Scenario, ...] = ("takeoff", "landing", "mission")


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config``, ``--set``, ``--out`` and ``--paper`` to a flying command.

    Parameters
    ----------
    parser
        The ``demo``, ``sim`` or ``fly`` parser.
    """
    add_config_options(parser)
    add_out_option(parser, "output folder (default: runs/<time>-<scenario>)")
    parser.add_argument(
        "--paper", action="store_true", help="the paper's own setup (Tables I-IV, its Gaussian)"
    )


def resolve_config(args: argparse.Namespace, scenario: Scenario) -> Config:
    """Defaults (or the paper's), then --config, then --set, with the scenario chosen.

    Parameters
    ----------
    args
        Parsed arguments with ``paper``, ``config`` and ``set``.
    scenario
        The scenario flown: a config file or ``--set`` naming another is refused.

    Raises
    ------
    ConfigError, UsageError
        A bad file, key or value; a ``scenario.name`` that contradicts `scenario`; a key
        the command would ignore (`IGNORED_KEYS`).
    """
    base = paper_config(scenario) if args.paper else Config()
    base = replace(base, scenario=replace(base.scenario, name=scenario))
    cfg = config_from_args(args, base=base)
    command = getattr(args, "command", "sim")
    where = "demo (the mission)" if command == "demo" else f"{command} {scenario}"
    refuse_contradicting_scenario(cfg.scenario.name, scenario, where)
    refuse_ignored_keys(args, command)
    return cfg


#: The ``--set`` keys (or sections, ending in ``.``) a command would ignore: over MAVLink
#: the autopilot's plant has its own step and its own sensors.
IGNORED_KEYS: dict[str, tuple[str, ...]] = {
    "fly": ("sim.physics_dt_s", "sensors."),
}


def refuse_ignored_keys(args: argparse.Namespace, command: str) -> None:
    """Refuse a ``--set`` key that `command` would silently ignore (:data:`IGNORED_KEYS`).

    Parameters
    ----------
    args
        Parsed arguments with ``set``.
    command
        The command (``demo``, ``sim``, ``fly``).

    Raises
    ------
    UsageError
        The one-line reason, naming the key.
    """
    ignored = IGNORED_KEYS.get(command, ())
    for item in getattr(args, "set", None) or []:
        key = item.partition("=")[0].strip()
        if any(key == k or (k.endswith(".") and key.startswith(k)) for k in ignored):
            raise UsageError(
                f"--set {key}: `{command}` ignores it (the autopilot's plant has its own); "
                "drop it or give it to fw-sim"
            )


def default_out_dir(scenario: str) -> Path:
    """A fresh timestamped folder under ``runs/``.

    Parameters
    ----------
    scenario
        The scenario, the folder name's suffix.
    """
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{scenario}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def check_out_dir(out: Path) -> None:
    """Refuse a path that is a file or cannot be written, or a folder holding a previous run
    (nothing written).

    Parameters
    ----------
    out
        The ``--out`` folder.

    Raises
    ------
    UsageError
        The one-line reason.
    """
    check_writable_dir(out)
    if out.is_dir() and any(
        (out / n).exists() for n in ("flight.ulg", "flight.csv", "summary.json")
    ):
        raise UsageError(f"--out {out}: already holds a run (flight files); choose another folder")


def exit_status(
    s: RunSummary,
    *,
    interrupted: bool = False,
    link_lost: bool = False,
    degraded: bool = False,
    end_refused: bool = False,
) -> int:
    """The exit status of a flown run (module notes): the verdict, then what refines it.

    Parameters
    ----------
    s
        The judged summary.
    interrupted, link_lost
        Why an ``incomplete`` run ended (interrupted wins).
    degraded, end_refused
        What went wrong around a ``success`` (the refused end wins).
    """
    if s.verdict == "unsafe":
        return EXIT_UNSAFE
    if s.verdict == "aborted":
        return EXIT_ABORTED
    if s.verdict == "incomplete":
        if interrupted:
            return EXIT_INTERRUPTED
        return EXIT_LINK_LOST if link_lost else EXIT_INCOMPLETE
    if end_refused:
        return EXIT_END_REFUSED
    return EXIT_DEGRADED if degraded else EXIT_OK


_TABLE: tuple[tuple[str, str, str], ...] = (
    ("scenario", "scenario", "{}"),
    ("sim time", "sim_time_s", "{:.1f} s"),
    ("speed-up", "realtime_factor", "{:.0f}x real time"),
    ("lift-off airspeed", "liftoff_airspeed_mps", "{:.2f} m/s"),
    ("lift-off distance", "liftoff_distance_m", "{:.1f} m"),
    ("max pitch on ground", "max_pitch_on_ground_rad", "{:.3f} rad"),
    ("take-off re-contacts", "takeoff_recontacts", "{}"),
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
    ("rms e1 / e2 / e3", "", ""),  # the three rms errors on one line
    ("ended", "end_reason", "{}"),
)


def summary_table(s: RunSummary) -> str:
    """The short summary table printed after a run: the figures, then the verdict with the
    criteria that failed or could not be judged.

    Parameters
    ----------
    s
        The run's summary (None figures are left out).
    """
    lines = []
    for label, key, fmt in _TABLE:
        if not key:
            vals = [s.rms_e1, s.rms_e2, s.rms_e3]
            if vals[0] is not None and vals[1] is not None and vals[2] is not None:
                lines.append(f"  {label:<22} {vals[0]:.3g} / {vals[1]:.3g} / {vals[2]:.3g}")
            continue
        value = getattr(s, key)
        if value is None:
            continue
        if key == "end_reason" and value in (s.verdict_reason or ""):
            continue  # the verdict line says it (a lost link's reason is said once)
        lines.append(f"  {label:<22} {fmt.format(value)}")
    lines.append(f"  {'verdict':<22} {s.verdict}: {s.verdict_reason}")
    for label, crits in (("failed", s.failed_criteria), ("unknown", s.unknown_criteria)):
        for c in crits:
            note = f": {c.note}" if c.note else ""
            lines.append(f"  {label:<22} {c.describe()}{note}")
    return "\n".join(lines)
