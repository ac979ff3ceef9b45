"""Old home of ``fw-offboard fly``, kept so existing imports and ``python -m fw_offboard.fly``
work: the command lives in `fw_offboard.cli.fly`."""

from __future__ import annotations

import sys

from fw_offboard.cli.fly import (
    EXIT_END_REFUSED,
    EXIT_INCOMPLETE,
    EXIT_LINK_LOST,
    EXIT_OK,
    EXIT_SETUP,
    TLOG_NAME,
    add_arguments,
    run_fly,
)

__all__ = [
    "EXIT_END_REFUSED",
    "EXIT_INCOMPLETE",
    "EXIT_LINK_LOST",
    "EXIT_OK",
    "EXIT_SETUP",
    "TLOG_NAME",
    "add_arguments",
    "main",
    "run_fly",
]


def main(argv: list[str] | None = None) -> int:
    """``python -m fw_offboard.fly SCENARIO [options]``: the same as ``fw-offboard fly``.

    Parameters
    ----------
    argv
        The ``fly`` arguments (default: the process's).
    """
    from fw_offboard.cli import main as cli_main

    return cli_main(["fly", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
