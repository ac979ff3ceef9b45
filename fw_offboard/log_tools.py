"""Old home of the log tools, kept so existing imports work: the logic is in
`fw_offboard.logs` (`export`, `merge`, `plot`, `ulog_read`), the command in
`fw_offboard.cli.log`."""

from __future__ import annotations

from fw_offboard.cli.log import EXIT_INCOMPLETE, EXIT_OK, add_subparser, run
from fw_offboard.cli.options import EXIT_USAGE
from fw_offboard.logs.export import (
    Table,
    export_log,
    is_tlog,
    tlog_frames,
    tlog_tables,
    ulog_tables,
    write_table,
)
from fw_offboard.logs.merge import (
    asof_join,
    merge_columns,
    merge_logs,
    ulog_columns,
    write_columns_csv,
)
from fw_offboard.logs.plot import TouchdownFacts, plot_log, plot_summary, touchdown
from fw_offboard.logs.ulog_read import LogToolError

__all__ = [
    "EXIT_INCOMPLETE",
    "EXIT_OK",
    "EXIT_USAGE",
    "LogToolError",
    "Table",
    "TouchdownFacts",
    "add_subparser",
    "asof_join",
    "export_log",
    "is_tlog",
    "merge_columns",
    "merge_logs",
    "plot_log",
    "plot_summary",
    "run",
    "tlog_frames",
    "tlog_tables",
    "touchdown",
    "ulog_columns",
    "ulog_tables",
    "write_columns_csv",
    "write_table",
]
