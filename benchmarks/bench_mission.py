"""How much faster than real time the demo mission runs on one core.

Measures (1) the flight itself as ``fw-offboard demo`` runs it: the runner, the embedded
plant and every log write (ULog, CSV) into a temporary folder, repeated and reported as
the median; (2) the whole ``fw-offboard demo`` command once, plots and interpreter start
included. Run: ``python benchmarks/bench_mission.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fw_offboard.config import as_parameters, load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.logs.flight_log import FlightLogWriter
from fw_offboard.runner import run


def one_flight(tmp: Path, i: int) -> tuple[float, float, float]:
    cfg = load_config()
    c0 = time.process_time()
    t0 = time.perf_counter()
    log = FlightLogWriter(
        tmp / f"run{i}", side="embedded", parameters=as_parameters(cfg), fsync=False
    )
    result = run(cfg, EmbeddedLink(cfg), log)
    log.finish(result.summary)
    wall = time.perf_counter() - t0
    return result.summary.sim_time_s, wall, time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        runs = [one_flight(tmp, i) for i in range(args.repeat)]
        sim = runs[0][0]
        walls = [w for _, w, _ in runs]
        cpus = [c for _, _, c in runs]
        med, cmed = statistics.median(walls), statistics.median(cpus)
        print(f"mission: {sim:.1f} s of flight, {args.repeat} runs with logging")
        print(f"  wall time   median {med:.3f} s  (min {min(walls):.3f}, max {max(walls):.3f})")
        print(f"  speed-up    median {sim / med:.0f}x real time  (best {sim / min(walls):.0f}x)")
        print(f"  CPU time    median {cmed:.3f} s  = {sim / cmed:.0f}x real time on one core")
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "fw_offboard.cli", "demo", "--out", str(tmp / "cli")],
            check=True,
            capture_output=True,
        )
        whole = time.perf_counter() - t0
        print(
            f"  whole `fw-offboard demo` command (start-up, flight, logs, 3 PNG plots): "
            f"{whole:.2f} s = {sim / whole:.0f}x real time"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
