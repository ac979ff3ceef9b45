"""Command-line options shared by ``fw-offboard``, ``fw-sim`` and ``fw-hil``, declared once.

Each ``add_*`` function declares one option (name, type, metavar, default) the same way in
every command; where the option means something different per command (``--out``,
``--speed``), the caller gives the help text. The parsing helpers turn the parsed values
into what the commands need, raising `UsageError` or `ConfigError`; `usage_error` prints the
one-line message and gives exit status 2.

Layering: ``sim_plant`` and ``hil`` import this module, so it imports only the shared kernel
(config, the MAVLink adapter), never the product's links, law or runner.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from fw_offboard.config import Config, load_config
from fw_offboard.mavlink.adapter import load_signing_key

EXIT_USAGE = 2  # bad input: nothing written
#: The scenarios a plant can start in (``fw-sim``, ``fw-hil``).
PLANT_SCENARIOS = ("takeoff", "landing")


class UsageError(ValueError):
    """A bad command-line value; the message is the one-line error (exit status 2)."""


def usage_error(prog: str, exc: BaseException | str) -> int:
    """Print ``PROG: error: MESSAGE`` on stderr and return the usage exit status (2).

    Parameters
    ----------
    prog
        The command's name (``fw-offboard``, ``fw-sim``, ``fw-hil``).
    exc
        The error (its text is the message) or the message.
    """
    print(f"{prog}: error: {exc}", file=sys.stderr)
    return EXIT_USAGE


def _file_option(parser: argparse.ArgumentParser, flag: str, help: str) -> None:
    parser.add_argument(flag, type=Path, default=None, metavar="FILE", help=help)


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config FILE`` and the repeatable ``--set KEY=VALUE`` (see `config_from_args`).

    Parameters
    ----------
    parser
        The command's parser.
    """
    _file_option(parser, "--config", "TOML configuration file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key, e.g. --set law.k_T=8 (repeatable)",
    )


def config_from_args(
    args: argparse.Namespace,
    *,
    before: Sequence[str] = (),
    after: Sequence[str] = (),
    base: Config | None = None,
) -> Config:
    """The configuration: defaults (or `base`), ``--config``, then the ``--set`` items.

    Parameters
    ----------
    args
        Parsed arguments with ``config`` and ``set``.
    before
        ``KEY=VALUE`` items applied before the user's ``--set`` (which may override them).
    after
        Items applied after them (which they cannot override).
    base
        The starting configuration (default: `Config()`).

    Raises
    ------
    ConfigError
        A bad file, key or value (the one-line message).
    """
    return load_config(args.config, [*before, *args.set, *after], base=base)


def add_out_option(parser: argparse.ArgumentParser, help: str, *, required: bool = False) -> None:
    """Add ``--out DIR``, the folder a command writes to.

    Parameters
    ----------
    parser
        The command's parser.
    help
        What goes there, for this command.
    required
        Whether the command needs it.
    """
    parser.add_argument(
        "--out", type=Path, default=None, required=required, metavar="DIR", help=help
    )


def add_connect_option(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """Add ``--connect URL``, the MAVLink connection string.

    Parameters
    ----------
    parser
        The command's parser.
    default
        The default URL; None makes the option required.
    """
    schemes = (
        "MAVLink connection: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, serial:DEV:BAUD"
    )
    parser.add_argument(
        "--connect",
        default=default,
        required=default is None,
        metavar="URL",
        help=f"{schemes} (udpin://HOST:PORT accepted)"
        if default is None
        else f"{schemes} (default {default}, where PX4 SITL and fw-sim send)",
    )


def add_signing_key_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--signing-key FILE`` (see `signing_key_from`).

    Parameters
    ----------
    parser
        The command's parser.
    """
    _file_option(
        parser,
        "--signing-key",
        "MAVLink 2 signing secret (64 hex characters): sign everything sent, "
        "accept only signed messages",
    )


def signing_key_from(args: argparse.Namespace) -> bytes | None:
    """The ``--signing-key`` secret, or None without the option.

    Parameters
    ----------
    args
        Parsed arguments with ``signing_key``.

    Raises
    ------
    SigningKeyError
        An unreadable file or not 64 hex characters (the one-line message).
    """
    path = getattr(args, "signing_key", None)
    return load_signing_key(path) if path is not None else None


def add_speed_option(parser: argparse.ArgumentParser, help: str) -> None:
    """Add ``--speed N``, sim time per wall time (default 1).

    Parameters
    ----------
    parser
        The command's parser.
    help
        What the speed means for this command (its bounds are the command's).
    """
    parser.add_argument("--speed", type=float, default=1.0, metavar="N", help=help)


def add_scenario_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--scenario takeoff|landing``, where a plant starts (default takeoff).

    Parameters
    ----------
    parser
        The command's parser.
    """
    parser.add_argument("--scenario", choices=PLANT_SCENARIOS, default="takeoff")


def add_dt_option(parser: argparse.ArgumentParser, default: float, help: str) -> None:
    """Add ``--dt S``, the plant's physics step in seconds.

    Parameters
    ----------
    parser
        The command's parser.
    default
        The command's default step.
    help
        What the step drives, for this command.
    """
    parser.add_argument("--dt", type=float, default=default, metavar="S", help=help)
