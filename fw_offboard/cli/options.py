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
import os
import socket
import sys
from collections.abc import Sequence
from pathlib import Path

from fw_offboard.config import Config, load_config
from fw_offboard.mavlink.adapter import load_signing_key

EXIT_USAGE = 2  # bad input: nothing written
EXIT_INTERRUPTED = 130  # SIGINT or SIGTERM, the same for fw-offboard, fw-sim and fw-hil
#: The scenarios a plant can start in (``fw-sim``, ``fw-hil``).
PLANT_SCENARIOS = ("takeoff", "landing")
#: The schemes of a ``--connect`` URL (pymavlink's names).
NET_SCHEMES = ("udpin", "udpout", "udp", "tcp", "tcpin")
URL_SCHEMES = (*NET_SCHEMES, "serial")
#: The baud of a serial URL without one (PX4's USB and TELEM ports take it).
DEFAULT_BAUD = 921600
#: How long a ``tcp:`` URL's probe waits for the peer to accept, s.
TCP_PROBE_TIMEOUT_S = 2.0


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
    parser.add_argument(
        "--scenario",
        choices=PLANT_SCENARIOS,
        default="takeoff",
        help="where the plant starts: takeoff (at rest on the runway, disarmed) or landing "
        "(in level flight, armed, AUTO_LOITER)",
    )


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


# --- checks before anything opens ---------------------------------------------------------


def _port(flag: str, text: str, port_s: str) -> int:
    if not port_s.isdigit():
        raise UsageError(f"{flag} {text}: port {port_s!r} is not a number (expected HOST:PORT)")
    port = int(port_s)
    if not 1 <= port <= 65535:
        raise UsageError(f"{flag} {text}: port {port} out of range 1-65535")
    return port


def check_serial_device(flag: str, text: str, device: str, baud: int) -> None:
    """Refuse a serial device that does not exist or a baud that is not a positive number.

    Parameters
    ----------
    flag
        The option named in the message (``--connect``, ``--serial``).
    text
        The option's value, as given.
    device
        The device path.
    baud
        The baud rate.

    Raises
    ------
    UsageError
        The one-line reason.
    """
    if not device:
        raise UsageError(f"{flag} {text}: no serial device (expected DEVICE:BAUD)")
    if not Path(device).exists():
        raise UsageError(f"{flag} {text}: no such serial device {device}")
    if not 0 < baud <= 20_000_000:
        raise UsageError(f"{flag} {text}: baud {baud} must be a positive number (e.g. 921600)")


def check_url(url: str, *, flag: str = "--connect", probe: bool = True) -> str:
    """Check a MAVLink connection string before anything opens; return its canonical form.

    ``udpin://HOST:PORT`` (MAVSDK style) becomes ``udpin:HOST:PORT``. Checked: the scheme
    (:data:`URL_SCHEMES`), a host that resolves, a port in 1-65535; a serial device that
    exists and its baud. With `probe`, a ``tcp:`` peer must accept a connection (so a
    refused one is one line, not pymavlink's retries).

    Parameters
    ----------
    url
        The connection string.
    flag
        The option named in the message.
    probe
        Whether to try a ``tcp:`` connection.

    Raises
    ------
    UsageError
        The one-line reason.
    """
    scheme, sep, rest = url.partition(":")
    if rest.startswith("//"):
        rest = rest[2:]
    if not sep or scheme not in URL_SCHEMES:
        raise UsageError(
            f"{flag} {url}: unknown scheme {scheme!r}; expected one of {', '.join(URL_SCHEMES)} "
            "(e.g. udpin:127.0.0.1:14540)"
        )
    if scheme == "serial":
        device, sep, baud_s = rest.rpartition(":")
        if not sep:
            device, baud_s = rest, str(DEFAULT_BAUD)
        if not baud_s.isdigit():
            raise UsageError(f"{flag} {url}: baud {baud_s!r} is not a number")
        check_serial_device(flag, url, device, int(baud_s))
        return f"serial:{device}:{baud_s}"
    host, sep, port_s = rest.rpartition(":")
    if not sep or not host:
        raise UsageError(f"{flag} {url}: expected {scheme}:HOST:PORT")
    port = _port(flag, url, port_s)
    try:
        socket.getaddrinfo(host, port, socket.AF_INET)
    except (socket.gaierror, UnicodeError):
        raise UsageError(f"{flag} {url}: unknown host {host!r}") from None
    if probe and scheme == "tcp":
        try:
            socket.create_connection((host, port), timeout=TCP_PROBE_TIMEOUT_S).close()
        except ConnectionRefusedError:
            raise UsageError(f"{flag} {url}: connection refused (nothing listens there)") from None
        except OSError as exc:
            raise UsageError(f"{flag} {url}: cannot connect ({exc.strerror or exc})") from None
    return f"{scheme}:{host}:{port}"


def check_writable_dir(out: Path, flag: str = "--out") -> None:
    """Refuse an output folder that cannot be created or written (nothing is created).

    Parameters
    ----------
    out
        The folder.
    flag
        The option named in the message.

    Raises
    ------
    UsageError
        The one-line reason.
    """
    if out.exists() and not out.is_dir():
        raise UsageError(f"{flag} {out}: exists and is not a folder")
    here = out
    while not here.exists():  # the first ancestor that exists must be a writable folder
        if here.parent == here:
            break
        here = here.parent
    if here.exists() and not here.is_dir():
        raise UsageError(f"{flag} {out}: {here} is a file, not a folder")
    if here.exists() and not os.access(here, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {out}: {here} is not writable")


def refuse_contradicting_scenario(name: str, given: str, where: str) -> None:
    """Refuse ``scenario.name`` in ``--set`` or ``--config`` that contradicts the command's.

    Parameters
    ----------
    name
        The ``scenario.name`` the configuration ended with.
    given
        The scenario the command line chose (a positional or ``--scenario``).
    where
        How the command line chose it, for the message (e.g. ``sim takeoff``).

    Raises
    ------
    UsageError
        The one-line reason.
    """
    if name != given:
        raise UsageError(
            f"--set/--config scenario.name={name} contradicts {where}; "
            "the command line chooses the scenario (drop scenario.name)"
        )


# --- help -----------------------------------------------------------------------------------


class HelpFormatter(argparse.HelpFormatter):
    """Shows every option's default (where its help does not already say it)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and "default" not in text
            and default not in (None, False, [], argparse.SUPPRESS)
        ):
            text += " (default %(default)s)"
        return text


#: What each scenario flies, for ``sim SCENARIO --help`` and ``fly SCENARIO --help``.
SCENARIO_HELP = {
    "takeoff": "From rest on the runway: ground roll, rotation, lift-off, climb to "
    "scenario.target_alt_m and hold it for scenario.hold_time_s.",
    "landing": "From level flight at scenario.landing_alt_m and scenario.landing_u_mps: "
    "approach on the glide path (reference.glide_angle_rad), flare at "
    "reference.flare_height_m, touchdown, roll-out to a stop on the runway.",
    "mission": "The take-off, then the landing: from rest on the runway back to a stop.",
}


class _ScenarioHelp(argparse.Action):
    """``-h``: the help of the command, headed by what its SCENARIO (if given) flies."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kw: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=kw["help"])  # type: ignore[arg-type]

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        scenario = getattr(namespace, "scenario", None)
        if scenario in SCENARIO_HELP:  # positionals before -h are parsed already
            parser.prog = f"{parser.prog} {scenario}"
            parser.description = f"{scenario}: {SCENARIO_HELP[scenario]}"
        parser.print_help()
        parser.exit()


def add_scenario_help(parser: argparse.ArgumentParser) -> None:
    """Add ``-h/--help`` that, after a scenario (``sim takeoff --help``), says what it flies.

    The parser must be made with ``add_help=False``.

    Parameters
    ----------
    parser
        The ``sim`` or ``fly`` parser.
    """
    parser.add_argument(
        "-h", "--help", action=_ScenarioHelp, help="show this help (after SCENARIO: its own)"
    )
