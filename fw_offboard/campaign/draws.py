"""Each run's seed, dispersed values and config: a function of (spec, campaign seed, k) only.

Run k draws from ``numpy.random.default_rng(SeedSequence(campaign_seed, spawn_key=(k,)))``,
the k-th child :meth:`numpy.random.SeedSequence.spawn` would give, so its values do not
depend on N, the batch size, the number of workers or the order the runs are flown in. The
dispersions draw in spec order from that one generator; grids are not drawn: run k sits on
grid point ``k mod grid_size`` (the first grid key varies slowest).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fw_offboard.campaign.spec import CampaignSpec, Dispersion, base_config, with_values
from fw_offboard.config import Config

#: Seeds handed to the config (``environment.seed`` ...) are below 2**31: any RNG takes them.
SEED_LIMIT = 2**31 - 1
#: A normal draw outside its bounds is redrawn; past this many tries it is clipped.
MAX_REDRAWS = 1000


def run_seed_sequence(campaign_seed: int, k: int) -> np.random.SeedSequence:
    """Run k's seed sequence: ``SeedSequence(campaign_seed).spawn(k + 1)[k]``, built directly.

    Parameters
    ----------
    campaign_seed
        The campaign's seed.
    k
        The run index (0-based).
    """
    return np.random.SeedSequence(campaign_seed, spawn_key=(k,))


def run_seed(campaign_seed: int, k: int) -> int:
    """Run k's own seed (the ``seed`` column): the first 63 bits of its seed sequence.

    Parameters
    ----------
    campaign_seed
        The campaign's seed.
    k
        The run index (0-based).
    """
    words = run_seed_sequence(campaign_seed, k).generate_state(2, dtype=np.uint32)
    return int((int(words[0]) << 31) ^ int(words[1]))


def _draw(d: Dispersion, rng: np.random.Generator) -> Any:
    if d.dist == "uniform":
        assert d.lo is not None and d.hi is not None
        return float(rng.uniform(d.lo, d.hi))
    if d.dist == "normal":
        assert d.mean is not None and d.sigma is not None
        lo = -np.inf if d.lo is None else d.lo
        hi = np.inf if d.hi is None else d.hi
        for _ in range(MAX_REDRAWS):
            value = float(rng.normal(d.mean, d.sigma))
            if lo <= value <= hi:
                return value
        return float(np.clip(value, lo, hi))
    if d.dist == "choice":
        return d.values[int(rng.integers(len(d.values)))]
    if d.dist == "seed":
        return int(rng.integers(SEED_LIMIT))
    raise AssertionError(d.dist)  # grids are not drawn


def _grid_point(spec: CampaignSpec, k: int) -> dict[str, Any]:
    index = k % spec.grid_size
    out: dict[str, Any] = {}
    for d in reversed(spec.grid):  # the last grid key varies fastest
        index, i = divmod(index, len(d.values))
        out[d.key] = d.values[i]
    return out


def run_values(spec: CampaignSpec, k: int) -> dict[str, Any]:
    """Run k's dispersed values, dotted key -> value, in spec order.

    Parameters
    ----------
    spec
        The campaign (its ``seed`` is the campaign seed).
    k
        The run index (0-based).
    """
    rng = np.random.default_rng(run_seed_sequence(spec.seed, k))
    grid = _grid_point(spec, k) if spec.grid else {}
    out: dict[str, Any] = {}
    for d in spec.dispersions:
        out[d.key] = grid[d.key] if d.dist == "grid" else _draw(d, rng)
    return out


def run_config(
    spec: CampaignSpec, k: int, base: Config | None = None
) -> tuple[Config, dict[str, Any]]:
    """Run k's config and its dispersed values (what ``replay`` rebuilds too).

    Parameters
    ----------
    spec
        The campaign (its ``seed`` is the campaign seed).
    k
        The run index (0-based).
    base
        The campaign's base config, when already built (:func:`base_config`).
    """
    values = run_values(spec, k)
    return with_values(base if base is not None else base_config(spec), values), values
