"""The ``fw-offboard`` command line, one module per command group.

- `fw_offboard.cli.app`: the parser and the dispatch
- `fw_offboard.cli.embedded`: ``demo`` and ``sim`` (the in-process plant)
- `fw_offboard.cli.fly`: ``fly`` (PX4 or ``fw-sim`` over MAVLink)
- `fw_offboard.cli.log`: ``log list|download|export|merge|plot``
- `fw_offboard.cli.runs`: what the flying commands share (config, output folder, summary)
- `fw_offboard.cli.options`: the options ``fw-offboard``, ``fw-sim`` and ``fw-hil`` share
- `fw_offboard.cli.progress`: the progress bar on a terminal

This ``__init__`` imports nothing: ``fw-sim`` and ``fw-hil`` use `fw_offboard.cli.options`
without loading the product (its links, law and runner).
"""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``fw-offboard`` (`fw_offboard.cli.app.main`); returns the exit status.

    Parameters
    ----------
    argv
        The arguments (default: the process's).
    """
    from fw_offboard.cli.app import main as app_main  # here: see the module notes

    return app_main(argv)
