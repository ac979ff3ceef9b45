"""The robustness cases of issue 9, flown many times: success rate with its Wilson 95 %
interval, and touchdown sink and miss at p50/p95/p99.

    python benchmarks/bench_robustness.py mismatch --n 2000
    python benchmarks/bench_robustness.py wind
    python benchmarks/bench_robustness.py turbulence2 --n 2000
    python benchmarks/bench_robustness.py all --n 200

Each run is the single-flight path (``run(cfg, with_faults(EmbeddedLink(cfg), cfg))``) in a pool of
processes; run k of a case draws from ``SeedSequence(seed, spawn_key=(k,))``, so a run's
draws do not depend on N or the pool.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from fw_offboard.airframe import stall_speed_mps, truth_of
from fw_offboard.campaign.stats import wilson_interval
from fw_offboard.config import load_config
from fw_offboard.links.embedded import EmbeddedLink
from fw_offboard.links.faults import with_faults
from fw_offboard.runner import run

Draw = Callable[[np.random.Generator, int], list[str]]


def _mismatch(rng: np.random.Generator, k: int) -> list[str]:
    """Issue 9, case 1: airframes within the issue's bounds of the law's model."""
    u = rng.uniform
    return [
        "scenario.name=mission",
        f"truth.mass_kg={3.0 * u(0.8, 1.2)}",
        f"truth.cl_alpha_per_rad={5.61 * u(0.8, 1.2)}",
        f"truth.cl0={0.23 + u(-0.05, 0.05)}",
        f"truth.cd0={0.043 * u(0.7, 1.3)}",
        f"truth.thrust_max_n={15.0 * u(0.8, 1.0)}",
        f"truth.mu_roll={u(0.02, 0.10)}",
        f"truth.jyy_kgm2={0.35 * u(0.7, 1.3)}",
    ]


def _wind_grid() -> list[list[str]]:
    """Issue 9, case 2: headwind 0-5 (0.5), tailwind 0-1.5 (0.25), take-off and landing."""
    winds = [0.5 * i for i in range(11)] + [-0.25 * i for i in range(1, 7)]
    return [
        [f"scenario.name={sc}", f"environment.headwind_mps={w}"]
        for sc in ("takeoff", "landing")
        for w in winds
    ]


def _turbulence(w20: float) -> Draw:
    def draw(rng: np.random.Generator, k: int) -> list[str]:
        return [
            "scenario.name=landing",
            "environment.turbulence=dryden",
            f"environment.w20_mps={w20}",
            "environment.wind_profile=log",
            f"environment.headwind_mps={w20}",
            f"environment.seed={int(rng.integers(2**31))}",
        ]

    return draw


def _gust_grid() -> list[list[str]]:
    """Issue 9, case 4: +-0.5 and +-1 m/s, 1-3 s, both shapes, three starts."""
    out = []
    for v in (-1.0, -0.5, 0.5, 1.0):
        for d in (1.0, 2.0, 3.0):
            for shape in ("pass", "hold"):
                for at in ("short_final", "flare", "mid_flare"):
                    out.append(
                        [
                            "scenario.name=landing",
                            f"environment.gust_vertical_mps={v}",
                            f"environment.gust_length_s={d}",
                            f"environment.gust_shape={shape}",
                            f"environment.gust_at={at}",
                        ]
                    )
    return out


def _sensors(rng: np.random.Generator, k: int) -> list[str]:
    return [
        "scenario.name=mission",
        "sensors.noise_scale=1",
        "sensors.latency_s=0.04",
        f"sensors.seed={int(rng.integers(2**31))}",
    ]


def _link(kind: str) -> Draw:
    faults = {
        "loss": ["link.loss_prob=0.1"],
        "burst": ["link.burst_loss_prob=0.2"],
        "latency": ["link.latency_s=0.05", "link.jitter_s=0.02"],
        "outage_rotation": ["link.outage_s=0.5", "link.outage_at=rotation"],
        "outage_flare": ["link.outage_s=0.5", "link.outage_at=flare"],
    }[kind]

    def draw(rng: np.random.Generator, k: int) -> list[str]:
        return ["scenario.name=mission", *faults, f"link.seed={int(rng.integers(2**31))}"]

    return draw


RANDOM: dict[str, Draw] = {
    "mismatch": _mismatch,
    "turbulence2": _turbulence(2.0),
    "turbulence4": _turbulence(4.0),
    "sensors": _sensors,
    **{f"link_{k}": _link(k) for k in ("loss", "burst", "latency", "outage_rotation")},
    "link_outage_flare": _link("outage_flare"),
}
FIXED: dict[str, Callable[[], list[list[str]]]] = {
    "wind": _wind_grid,
    "gusts": _gust_grid,
    "thrust_capped": lambda: [["scenario.name=takeoff", "truth.thrust_max_n=3"]],
    "nominal": lambda: [["scenario.name=mission"]],
}


def fly_one(sets: list[str]) -> dict[str, object]:
    """One run: its verdict and figures."""
    cfg = load_config(sets=sets)
    s = run(cfg, with_faults(EmbeddedLink(cfg), cfg)).summary
    d = s.as_dict()
    d["sets"] = " ".join(sets)
    d["true_stall_mps"] = stall_speed_mps(truth_of(cfg.airframe, cfg.truth), cfg.environment)
    return d


def _per_run(rows: list[dict[str, object]]) -> None:
    """One line per run: verdict, touchdown airspeed over the TRUE stall speed, sink."""
    for r in rows:
        v_td, sink, v_s = (
            r.get(k) for k in ("touchdown_airspeed_mps", "touchdown_sink_mps", "true_stall_mps")
        )
        ok = isinstance(v_td, float) and isinstance(v_s, float)
        ratio = f"{v_td / v_s:.3f}" if ok else "-"  # type: ignore[operator]
        sink_s = f"{sink:.3f}" if isinstance(sink, float) else "-"
        print(f"   {r.get('verdict')!s:10} V_td/V_s {ratio:>5}  sink {sink_s:>5}  :: {r['sets']}")


def report(name: str, rows: list[dict[str, object]], wall_s: float) -> None:
    """Print the case's figures (and, for the wind grid, every point's)."""
    n = len(rows)
    verdicts = Counter(str(r.get("verdict")) for r in rows)
    k = verdicts.get("success", 0)
    lo, hi = wilson_interval(k, n)
    print(f"== {name}: n={n}, {wall_s:.0f} s wall")
    rate = 100 * k / max(n, 1)
    print(f"   success {k}/{n} = {rate:.1f} % (Wilson 95 %: {100 * lo:.1f}-{100 * hi:.1f} %)")
    print(f"   verdicts {dict(verdicts)}")
    for key in ("touchdown_sink_mps", "touchdown_miss_m"):
        vals = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
        if key == "touchdown_miss_m":
            vals = np.abs(vals)
        if vals.size:
            p50, p95, p99 = np.percentile(vals, [50, 95, 99])
            print(f"   {key}: p50 {p50:.3f}  p95 {p95:.3f}  p99 {p99:.3f}  max {vals.max():.3f}")
    failed: Counter[str] = Counter()
    for r in rows:
        for c in r.get("verdict_criteria") or []:
            if c.get("passed") is False:
                failed[c["name"]] += 1
    if failed:
        print(f"   failed criteria {dict(failed)}")
    if name == "wind":
        _per_run(rows)
    worst = [r for r in rows if r.get("verdict") != "success"][:5]
    for r in worst:
        print(f"   not success: {r.get('verdict')} {r.get('verdict_reason')} :: {r['sets']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=[*RANDOM, *FIXED, "all"])
    ap.add_argument("--n", type=int, default=200, help="runs per random case (default 200)")
    ap.add_argument("--seed", type=int, default=2026, help="campaign seed (default 2026)")
    ap.add_argument("--workers", type=int, default=mp.cpu_count(), help="processes")
    args = ap.parse_args(argv)
    names = [*RANDOM, *FIXED] if args.case == "all" else [args.case]
    with mp.Pool(args.workers) as pool:
        for name in names:
            if name in RANDOM:
                draw = RANDOM[name]
                jobs = [
                    draw(
                        np.random.default_rng(np.random.SeedSequence(args.seed, spawn_key=(k,))), k
                    )
                    for k in range(args.n)
                ]
            else:
                jobs = FIXED[name]()
            t0 = time.perf_counter()
            rows = pool.map(fly_one, jobs, chunksize=4)
            report(name, rows, time.perf_counter() - t0)
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
