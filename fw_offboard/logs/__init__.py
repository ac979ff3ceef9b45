"""Flight-log writers: ULog, MAVLink .tlog, CSV, and the per-run `FlightLogWriter`.

Every file is written under ``<name>.part`` and renamed to its final name only when the run
finishes, so a file with its final name is always complete.
"""
