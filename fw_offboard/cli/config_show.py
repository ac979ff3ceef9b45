"""``fw-offboard config show [--config FILE] [--set KEY=VALUE] [--paper]``: the effective config.

Printed as TOML that ``--config`` reads back to the same run: every key with its value, its
unit (from the field name's suffix: ``_m``, ``_mps``, ``_rad``, ...) and its documentation
(the ``#:`` comment above the field in :mod:`fw_offboard.config`, and the section's
docstring). ``scenario.name`` is shown commented out: the command's SCENARIO chooses it.
"""

from __future__ import annotations

import argparse
import inspect
import re
import textwrap
import typing
from dataclasses import fields
from typing import Any

from fw_offboard import config as config_module
from fw_offboard.cli.options import HelpFormatter, add_config_options
from fw_offboard.config import Config, paper_config

#: Units from the field names' suffixes, longest first (the house style puts units there).
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_radpmps", "rad/(m/s)"),
    ("_per_rad", "1/rad"),
    ("_radps", "rad/s"),
    ("_kgpm3", "kg/m^3"),
    ("_kgm2", "kg m^2"),
    ("_mps2", "m/s^2"),
    ("_per_s", "1/s"),
    ("_mps", "m/s"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_m2", "m^2"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
)
#: Keys a config file does not set: the command line does.
FROM_COMMAND_LINE = {"scenario.name": "chosen by the command (sim/fly SCENARIO, --scenario)"}


def unit_of(name: str) -> str | None:
    """The unit a field name's suffix states (``headwind_mps`` -> ``m/s``), or None.

    Parameters
    ----------
    name
        The field name.
    """
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return None


def field_docs(cls: type) -> dict[str, str]:
    """The ``#:`` comments above each field of a config section class, joined into one line.

    Parameters
    ----------
    cls
        A section dataclass of :mod:`fw_offboard.config`.
    """
    docs: dict[str, str] = {}
    pending: list[str] = []
    for line in inspect.getsource(cls).splitlines():
        text = line.strip()
        if text.startswith("#:"):
            pending.append(text[2:].strip())
            continue
        m = re.match(r"([a-zA-Z_][a-zA-Z0-9_]*)\s*:", text)
        if m and pending:
            docs[m.group(1)] = " ".join(pending)
        pending = []
    return docs


def _kind(annotation: Any) -> str | None:
    """What a string key takes: its choices, or a trigger's form."""
    if annotation is config_module.Trigger:
        return f'a time in s, or one of {", ".join(config_module.TRIGGER_EVENTS)}; "" never'
    if typing.get_origin(annotation) is typing.Literal:
        return "one of " + ", ".join(map(str, typing.get_args(annotation)))
    return None


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def show_toml(cfg: Config) -> str:
    """``cfg`` as commented TOML that :func:`fw_offboard.config.load_config` reads back.

    Parameters
    ----------
    cfg
        The effective configuration.
    """
    lines = [
        "# fw-offboard configuration: the defaults, then --config, then --set (effective).",
        "# Read back with --config FILE; units are the key names' suffixes (_m, _mps, _rad, ...).",
    ]
    for section in fields(cfg):
        sub = getattr(cfg, section.name)
        doc = (inspect.getdoc(type(sub)) or "").split("\n\n")[0].replace("\n", " ")
        lines += ["", f"[{section.name}]"]
        if doc:
            lines.append(f"# {doc}")
        docs = field_docs(type(sub))
        hints = typing.get_type_hints(type(sub))
        for f in fields(sub):
            value = getattr(sub, f.name)
            key = f"{section.name}.{f.name}"
            if f.name in docs:
                lines += [f"# {t}" for t in textwrap.wrap(docs[f.name], 94)]
            notes = [n for n in (unit_of(f.name), _kind(hints[f.name])) if n]
            note = f"  # {'; '.join(notes)}" if notes else ""
            if key in FROM_COMMAND_LINE:
                lines.append(f"# {f.name} = {_toml_value(value)}  # {FROM_COMMAND_LINE[key]}")
            elif value is None:  # TOML has no null: an unset key takes its fallback
                unit = f"; {'; '.join(notes)}" if notes else ""
                lines.append(f"# {f.name} =  # unset (the section says what then){unit}")
            else:
                lines.append(f"{f.name} = {_toml_value(value)}{note}")
    return "\n".join(lines) + "\n"


def add_subparser(sub: Any) -> None:
    """Add ``config show`` to the ``fw-offboard`` sub-parsers.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    cfg = sub.add_parser(
        "config",
        help="show the effective configuration (every key, its unit and documentation)",
        formatter_class=HelpFormatter,
    )
    cmds = cfg.add_subparsers(dest="config_command", required=True)
    show = cmds.add_parser(
        "show",
        help="print the effective config as commented TOML (read back with --config)",
        description="Print the effective configuration (defaults, --config, --set) as TOML, "
        "each key with its unit and documentation; --config reads it back to the same run.",
        formatter_class=HelpFormatter,
    )
    add_config_options(show)
    show.add_argument(
        "--paper", action="store_true", help="start from the paper's own setup (as sim --paper)"
    )


def run(args: argparse.Namespace) -> int:
    """Run ``fw-offboard config show``; returns the exit status (0).

    Parameters
    ----------
    args
        The parsed ``config show`` arguments.

    Raises
    ------
    ConfigError
        A bad file, key or value (the caller prints the one line and exits 2).
    """
    base = paper_config() if args.paper else Config()
    cfg = config_module.load_config(args.config, args.set, base=base)
    print(show_toml(cfg), end="")
    return 0
