"""The statistics of ``campaign.json``: success rate with its Wilson interval, percentiles."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: Figures whose p50/p95/p99 are reported: label -> (column, take the absolute value).
PERCENTILE_FIGURES: dict[str, tuple[str, bool]] = {
    "touchdown_sink_mps": ("touchdown_sink_mps", False),
    "touchdown_miss_m": ("touchdown_miss_m", False),
    "touchdown_miss_abs_m": ("touchdown_miss_m", True),
    "liftoff_distance_m": ("liftoff_distance_m", False),
    "liftoff_airspeed_mps": ("liftoff_airspeed_mps", False),
}


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate (``real-air.md`` section 6).

    Parameters
    ----------
    successes
        Runs that succeeded.
    n
        Runs (0 gives the whole of [0, 1]).
    z
        The normal quantile (1.96 for 95 %).
    """
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)  # exact ends, not 1 - 1e-16
    return lo, hi


def percentiles(values: list[Any]) -> dict[str, float | int | None]:
    """p50, p95, p99 (numpy's linear interpolation) of the non-empty values, and their count.

    Parameters
    ----------
    values
        One figure over the runs (None where it does not apply).
    """
    xs = np.array([float(v) for v in values if v is not None and math.isfinite(float(v))])
    if xs.size == 0:
        return {"count": 0, "p50": None, "p95": None, "p99": None}
    p50, p95, p99 = np.percentile(xs, [50, 95, 99])
    return {"count": int(xs.size), "p50": float(p50), "p95": float(p95), "p99": float(p99)}


def campaign_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate (with its Wilson 95 % interval), verdict counts, figure percentiles.

    Parameters
    ----------
    rows
        The campaign's rows (finished runs).
    """
    n = len(rows)
    counts = Counter(str(r.get("verdict")) for r in rows)
    ok = counts.get("success", 0)
    lo, hi = wilson_interval(ok, n)
    out: dict[str, Any] = {
        "runs": n,
        "verdicts": dict(sorted(counts.items())),
        "success_rate": ok / n if n else None,
        "success_rate_wilson95": [lo, hi],
    }
    for label, (column, absolute) in PERCENTILE_FIGURES.items():
        vals = [r.get(column) for r in rows]
        if absolute:
            vals = [abs(v) if v is not None else None for v in vals]
        out[label] = percentiles(vals)
    return out
