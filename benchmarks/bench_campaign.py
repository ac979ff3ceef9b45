"""Throughput of ``fw-offboard campaign`` on dispersed demo missions, against the scalar loop.

A campaign of N demo missions (airframe mismatch, mean wind and Dryden turbulence with a seed
per run) runs on the local process pool; the same missions' first few are flown one by one
in this process (the scalar loop), before the campaign and again after it. Reported: runs/s,
aggregate x real time, peak memory (this process and the worker processes,
``resource.getrusage``), the per-core ratio to the scalar loop (against both samples
together, and against each), and with ``--scaling`` the same for N = 1, 100, 1000.
Last, the campaign's engine alone against the scalar loop, paired (``--paired`` rounds): in
each round this process flies a few missions by the scalar loop, then a batch of the same
and later missions by the engine (``fly_batch``, as a worker does, without the pool, the
parquet parts or the report), so both are timed in the same seconds; the ratio of their
simulated seconds per CPU second, its median over the rounds, is not tilted by a swing of
this machine's speed between the samples and the campaign, as the ratio above can be. (The
ratio itself differs between the machine's fast and slow minutes: the scalar loop's Python
slows more than the engine.)

The campaign flies these missions through the compiled mission
(``fw_offboard.links.embedded_batch``: no sensor errors, no link faults here); the scalar
loop is the single flight, ``runner.run(cfg, EmbeddedLink(cfg))``, whose summary the
compiled mission equals bit for bit.

Run: ``python benchmarks/bench_campaign.py [--n 200] [--workers K] [--scaling] [--paired R]``
(``--scaling``: N = 1, 100, 1000 and 10,000 as well; ``--paired 0``: no paired rounds).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from fw_offboard.campaign.batches import fly_batch
from fw_offboard.campaign.draws import run_config
from fw_offboard.campaign.driver import Execution, run_campaign
from fw_offboard.campaign.executors import default_workers
from fw_offboard.campaign.spec import CampaignSpec, base_config, parse_spec
from fw_offboard.config import Config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.runner import run

SPEC = {
    "campaign": {"name": "bench", "scenario": "mission", "seed": 10},
    "base": {"environment": {"wind_profile": "log", "turbulence": "dryden"}},
    "dispersions": {
        "truth.mass_kg": {"dist": "uniform", "lo": 2.7, "hi": 3.3},
        "truth.cd0": {"dist": "uniform", "lo": 0.035, "hi": 0.05},
        "environment.headwind_mps": {"dist": "uniform", "lo": 0.0, "hi": 2.0},
        "environment.w20_mps": {"dist": "uniform", "lo": 0.0, "hi": 1.0},
        "environment.seed": "seed",
    },
}
TARGET_N, TARGET_S = 10_000, 120.0


def _peak_mb() -> tuple[float, float]:
    """Peak resident memory of this process and of its largest finished child, MB."""
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return me, kids


def campaign(n: int, workers: int, tmp: Path) -> dict[str, float]:
    """One campaign of ``n`` missions; its wall time, rate and aggregate speed-up."""
    spec = parse_spec(SPEC, n=n)
    t0 = time.perf_counter()
    out = run_campaign(spec, tmp / f"n{n}", Execution(workers=workers))
    wall = time.perf_counter() - t0
    sim = sum(float(r["sim_time_s"]) for r in out.rows)
    return {"n": n, "wall_s": wall, "runs_per_s": n / wall, "x_real_time": sim / wall}


def _single_flights(spec: CampaignSpec, base: Config, runs: range) -> float:
    """Fly ``runs`` one by one in this process, by the single flight (the runner loop over
    the embedded link); their simulated seconds."""
    sim = 0.0
    for k in runs:
        cfg, _ = run_config(spec, k, base)
        sim += run(cfg, EmbeddedLink(cfg)).summary.sim_time_s
    return sim


def scalar(n: int) -> dict[str, float]:
    """The first ``n`` of the same missions flown one by one in this process, by the single
    flight (the runner loop over the embedded link)."""
    spec = parse_spec(SPEC, n=n)
    t0 = time.perf_counter()
    sim = _single_flights(spec, base_config(spec), range(n))
    wall = time.perf_counter() - t0
    return {"n": n, "wall_s": wall, "runs_per_s": n / wall, "x_real_time": sim / wall}


def paired(rounds: int, scalar_runs: int = 4, engine_runs: int = 80) -> list[float]:
    """Per round, the engine's simulated seconds per CPU second over the scalar loop's, on
    the same missions (the engine's batch starts where the scalar loop's sample does)."""
    spec = parse_spec(SPEC, n=rounds * engine_runs)
    base = base_config(spec)
    fly_batch(spec, range(1))  # not timed: loads the engine's kernel in this process
    ratios = []
    for r in range(rounds):
        first = r * engine_runs
        t0 = time.process_time()
        sim_s = _single_flights(spec, base, range(first, first + scalar_runs))
        cpu_s = time.process_time() - t0
        t0 = time.process_time()
        rows, _wall = fly_batch(spec, range(first, first + engine_runs))
        cpu_e = time.process_time() - t0
        sim_e = sum(float(row["sim_time_s"]) for row in rows)
        ratios.append((sim_e / cpu_e) / (sim_s / cpu_s))
    return ratios


def _line(label: str, r: dict[str, float]) -> str:
    return (
        f"  {label:<26} N={r['n']:<6.0f} {r['wall_s']:8.2f} s  {r['runs_per_s']:7.2f} runs/s  "
        f"{r['x_real_time']:8.0f}x real time"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="missions in the campaign")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--sample", type=int, default=10, help="missions of the scalar loop")
    ap.add_argument("--scaling", action="store_true", help="also N = 1, 100, 1000, 10000")
    ap.add_argument(
        "--paired", type=int, default=10, help="rounds of the paired engine ratio (0: none)"
    )
    args = ap.parse_args()
    if args.n < 1 or args.sample < 1 or args.workers < 1 or args.paired < 0:
        ap.error("--n, --sample and --workers must be >= 1, --paired >= 0")
    print(f"dispersed demo missions, {args.workers} worker processes")
    # not timed: a first run in a fresh checkout compiles the numba kernels (cached on disk)
    t0 = time.perf_counter()
    scalar(1)
    warm = time.perf_counter() - t0
    print(f"  warm-up (one mission, compiles the kernels if not cached): {warm:.1f} s")
    before = scalar(args.sample)
    print(_line("scalar loop (1 core)", before))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sizes = sorted({1, 100, 1000, 10_000, args.n}) if args.scaling else [args.n]
        results = {n: campaign(n, args.workers, tmp) for n in sizes}
    # the scalar loop again: this machine's speed drifts over the minutes a campaign takes
    after = scalar(args.sample)
    for n in sizes:
        print(_line("campaign", results[n]))
    print(_line("scalar loop again (1 core)", after))
    main_r = results[args.n]
    ref_rate = 2.0 / (1.0 / before["runs_per_s"] + 1.0 / after["runs_per_s"])  # both samples
    per_core = main_r["runs_per_s"] / args.workers / ref_rate
    lo, hi = sorted(main_r["runs_per_s"] / args.workers / r["runs_per_s"] for r in (before, after))
    me, kids = _peak_mb()
    print(
        f"  per core vs the scalar loop: {per_core:.2f}x  ({lo:.2f}x-{hi:.2f}x against the "
        "samples before and after; issue 10 asks >= 50x)"
    )
    print(
        f"  10,000 missions at this rate: {TARGET_N / main_r['runs_per_s']:.0f} s "
        f"(issue 10 asks <= {TARGET_S:.0f} s, >= 8000x real time in aggregate)"
    )
    print(f"  peak memory: this process {me:.0f} MB, largest worker {kids:.0f} MB (<= 2 GB)")
    if args.paired:
        ratios = sorted(paired(args.paired))
        print(
            f"  the engine alone vs the scalar loop, paired, one core each: "
            f"{statistics.median(ratios):.2f}x median of {len(ratios)} rounds "
            f"({ratios[0]:.2f}x-{ratios[-1]:.2f}x)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
