"""What the flying commands (``demo``, ``sim``, ``fly``) share: their options, the
configuration (with ``--paper``), the output folder and the summary table."""

from __future__ import annotations

import argparse
import datetime as _dt
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

from fw_offboard.cli.options import UsageError, add_config_options, add_out_option, config_from_args
from fw_offboard.config import Config, paper_config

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
        The scenario flown (a config file or ``--set`` cannot change it).
    """
    base = paper_config(scenario) if args.paper else Config()
    base = replace(base, scenario=replace(base.scenario, name=scenario))
    cfg = config_from_args(args, base=base)
    if cfg.scenario.name != scenario:
        cfg = replace(cfg, scenario=replace(cfg.scenario, name=scenario))
    return cfg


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
    """Refuse a path that is a file, or a folder holding a previous run (nothing written).

    Parameters
    ----------
    out
        The ``--out`` folder.

    Raises
    ------
    UsageError
        The one-line reason.
    """
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(
        (out / n).exists() for n in ("flight.ulg", "flight.csv", "summary.json")
    ):
        raise UsageError(f"--out {out}: already holds a run (flight files); choose another folder")


_TABLE: tuple[tuple[str, str, str], ...] = (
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
    ("rms e1 / e2 / e3", "", ""),  # the three rms errors on one line
    ("ended", "end_reason", "{}"),
)


def summary_table(s: dict[str, Any]) -> str:
    """The short summary table printed after a run.

    Parameters
    ----------
    s
        The run's summary (absent or None figures are left out).
    """
    lines = []
    for label, key, fmt in _TABLE:
        if not key:
            vals = [s.get(k) for k in ("rms_e1", "rms_e2", "rms_e3")]
            if all(v is not None for v in vals):
                lines.append(f"  {label:<22} {vals[0]:.3g} / {vals[1]:.3g} / {vals[2]:.3g}")
            continue
        value = s.get(key)
        if value is None:
            continue
        lines.append(f"  {label:<22} {fmt.format(value)}")
    return "\n".join(lines)
