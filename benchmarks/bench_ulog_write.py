"""Benchmark: FlightLogWriter.write_step rate (ULog + CSV), and raw ULogWriter.write rate.

Run: ``python benchmarks/bench_ulog_write.py [steps]``. The runner needs at least 10,000
steps/s (a 50 Hz loop at 200x real time).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from fw_offboard.logs.flight_log import FlightLogWriter
from fw_offboard.logs.ulog import ULogWriter
from fw_offboard.records import LawRecord, PlantRecord
from fw_offboard.state import Command, VehicleState


def _values(k: int) -> tuple[VehicleState, Command, PlantRecord, LawRecord]:
    t = 20_000 * k
    v = VehicleState(t, 0.5 * k, 1.0, 15.0, 0.5, 15.0, 0.2, 0.1, 0.01, 15.2, 0.05, False)
    c = Command(t, 10.0, 0.5, 0.1, 0.02, 0.12)
    p = PlantRecord(t, 0.5 * k, 1.0, 15.0, 0.2, 0.1, 0.01, 15.2, 0.05, 0, 0.0, 0.0, 10.0, 0.1)
    law = LawRecord(t, 3, 15.0, 0.0, 0.12, 0.0, 0.0, 0.1, 0.01, 0.001, 10.0, 0.1, 0)
    return v, c, p, law


def bench_write_step(out: Path, steps: int) -> float:
    log = FlightLogWriter(out, side="embedded", parameters={"P": 1}, fsync=False)
    data = [_values(k) for k in range(steps)]
    t0 = time.perf_counter()
    for v, c, p, law in data:
        log.write_step(v, c, p, law)
    log.finish({})
    return steps / (time.perf_counter() - t0)


def bench_ulog_write(path: Path, n: int) -> float:
    w = ULogWriter(path, fsync=False)
    flat = w.add_topic("flat", [("float", f"f{i}") for i in range(12)])
    row = tuple(float(i) for i in range(12))
    t0 = time.perf_counter()
    for k in range(n):
        w.write(flat, k, row)
    w.close()
    return n / (time.perf_counter() - t0)


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20_000
    with tempfile.TemporaryDirectory() as tmp:
        rate = bench_write_step(Path(tmp) / "run", steps)
        print(f"write_step: {rate:,.0f} steps/s ({rate * 9:,.0f} ULog records/s + CSV rows)")
        raw = bench_ulog_write(Path(tmp) / "raw.ulg", 10 * steps)
        print(f"ULogWriter.write (12 floats): {raw:,.0f} records/s")


if __name__ == "__main__":
    main()
