"""A campaign spec (``SPEC.toml``): the scenario, a base config and the dispersions.

::

    [campaign]
    scenario = "landing"       # scenario.name of every run
    n = 2000                   # runs (default: grid size x repeats, or 100)
    seed = 1                   # campaign seed (--seed overrides)
    repeats = 1                # with grids: runs per grid point

    [base]                     # any --set key, as a table ...
    scenario.landing_alt_m = 10
    # base = ["scenario.landing_alt_m=10"]   # ... or as a list of "key=value"

    [dispersions]
    "truth.mass_kg" = { dist = "uniform", lo = 2.4, hi = 3.6 }
    "environment.w20_mps" = { dist = "normal", mean = 2.0, sigma = 0.5, lo = 0.0, hi = 4.0 }
    "reference.vtd_frac" = { dist = "choice", values = [1.1, 1.25] }
    "environment.headwind_mps" = { dist = "grid", values = [0.0, 2.5, 5.0] }
    "environment.seed" = "seed"          # a fresh seed per run

Every bad spec raises :class:`SpecError` with a one-line message, before anything runs.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal, cast

from fw_offboard.config import (
    Config,
    ConfigError,
    ScenarioName,
    apply_overrides,
    load_config,
    validate,
)

Dist = Literal["uniform", "normal", "choice", "grid", "seed"]
DISTS: tuple[Dist, ...] = ("uniform", "normal", "choice", "grid", "seed")
#: Runs of a campaign without grid nor ``n``.
DEFAULT_N = 100
_SECTIONS = {"campaign", "base", "dispersions"}
_CAMPAIGN_KEYS = {"scenario", "n", "seed", "repeats", "name"}
_DIST_KEYS: dict[str, set[str]] = {
    "uniform": {"lo", "hi"},
    "normal": {"mean", "sigma", "lo", "hi"},
    "choice": {"values"},
    "grid": {"values"},
    "seed": set(),
}


class SpecError(ValueError):
    """A campaign spec that cannot run; the message is the one-line reason."""


@dataclass(frozen=True, slots=True)
class Dispersion:
    """How one config key varies over the runs.

    ``uniform`` draws in [lo, hi); ``normal`` draws N(mean, sigma) redrawn until within
    [lo, hi] (each bound optional); ``choice`` picks one of ``values`` with equal odds;
    ``grid`` walks ``values`` (all grids form one product); ``seed`` is a fresh integer
    seed per run.
    """

    key: str
    dist: Dist
    lo: float | None = None
    hi: float | None = None
    mean: float | None = None
    sigma: float | None = None
    values: tuple[Any, ...] = ()


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """A parsed, checked campaign spec (see the module notes for the TOML form)."""

    name: str
    scenario: ScenarioName
    base: dict[str, Any]
    base_sets: tuple[str, ...]
    dispersions: tuple[Dispersion, ...]
    n: int
    seed: int
    repeats: int
    #: The spec as read (TOML as a dict), kept in ``campaign.json`` for replay.
    raw: dict[str, Any]

    @property
    def grid(self) -> tuple[Dispersion, ...]:
        """The grid dispersions, in spec order."""
        return tuple(d for d in self.dispersions if d.dist == "grid")

    @property
    def grid_size(self) -> int:
        """Points of the grid product (1 without grids)."""
        return math.prod(len(d.values) for d in self.grid)


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SpecError(f"{where}: must be a finite number, got {value!r}")
    return float(value)


def _dispersion(key: str, body: Any) -> Dispersion:
    where = f"dispersions.{key}"
    if body == "seed":
        body = {"dist": "seed"}
    if not isinstance(body, dict) or "dist" not in body:
        raise SpecError(f'{where}: expected a table with dist = "{" | ".join(DISTS)}" or "seed"')
    dist = body["dist"]
    if dist not in DISTS:
        raise SpecError(f"{where}: unknown distribution {dist!r} (one of {', '.join(DISTS)})")
    extra = set(body) - _DIST_KEYS[dist] - {"dist"}
    if extra:
        raise SpecError(f"{where}: {dist} takes no {', '.join(sorted(extra))}")
    if dist == "uniform":
        if "lo" not in body or "hi" not in body:
            raise SpecError(f"{where}: uniform needs lo and hi")
        lo, hi = _number(f"{where}.lo", body["lo"]), _number(f"{where}.hi", body["hi"])
        if not lo < hi:
            raise SpecError(f"{where}: uniform needs lo < hi, got {lo} and {hi}")
        return Dispersion(key, dist, lo=lo, hi=hi)
    if dist == "normal":
        if "mean" not in body or "sigma" not in body:
            raise SpecError(f"{where}: normal needs mean and sigma")
        mean, sigma = (
            _number(f"{where}.mean", body["mean"]),
            _number(f"{where}.sigma", body["sigma"]),
        )
        if sigma <= 0:
            raise SpecError(f"{where}: sigma must be > 0, got {sigma}")
        nlo = _number(f"{where}.lo", body["lo"]) if "lo" in body else None
        nhi = _number(f"{where}.hi", body["hi"]) if "hi" in body else None
        if nlo is not None and nhi is not None and not nlo < nhi:
            raise SpecError(f"{where}: normal needs lo < hi, got {nlo} and {nhi}")
        if (nlo is not None and mean < nlo) or (nhi is not None and mean > nhi):
            raise SpecError(f"{where}: the mean {mean} is outside its bounds")
        return Dispersion(key, dist, lo=nlo, hi=nhi, mean=mean, sigma=sigma)
    if dist in ("choice", "grid"):
        values = body.get("values")
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}: {dist} needs a non-empty list of values")
        if len({type(v) for v in values} - {int, float}) > 1 or (
            any(isinstance(v, str | bool) for v in values) and len({type(v) for v in values}) > 1
        ):
            raise SpecError(f"{where}: {dist} values must all be of one type")
        return Dispersion(key, dist, values=tuple(values))
    return Dispersion(key, dist)


def _int(where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SpecError(f"{where}: must be an integer >= {minimum}, got {value!r}")
    return value


def parse_spec(
    data: dict[str, Any], *, n: int | None = None, seed: int | None = None
) -> CampaignSpec:
    """Check a spec (as read from TOML) and build one config per dispersion extreme.

    Parameters
    ----------
    data
        The spec's tables: ``campaign``, ``base``, ``dispersions``.
    n
        Runs, overriding the spec's (``--n``).
    seed
        Campaign seed, overriding the spec's (``--seed``).

    Raises
    ------
    SpecError
        The one-line reason (unknown section or key, bad distribution, bad value, N <= 0).
    """
    unknown = set(data) - _SECTIONS
    if unknown:
        raise SpecError(
            f"{sorted(unknown)[0]}: unknown section (one of {', '.join(sorted(_SECTIONS))})"
        )
    camp = data.get("campaign", {})
    if not isinstance(camp, dict):
        raise SpecError("campaign: must be a table")
    bad = set(camp) - _CAMPAIGN_KEYS
    if bad:
        raise SpecError(f"campaign.{sorted(bad)[0]}: unknown key")
    scenario = camp.get("scenario", "mission")
    if scenario not in ("takeoff", "landing", "mission"):
        raise SpecError(f"campaign.scenario: must be takeoff, landing or mission, got {scenario!r}")
    base_raw = data.get("base", {})
    base: dict[str, Any] = {}
    sets: tuple[str, ...] = ()
    if isinstance(base_raw, list):
        if not all(isinstance(s, str) for s in base_raw):
            raise SpecError('base: a list must hold "key=value" strings')
        sets = tuple(base_raw)
    elif isinstance(base_raw, dict):
        base = base_raw
    else:
        raise SpecError('base: must be a table of keys or a list of "key=value"')
    disp_raw = data.get("dispersions", {})
    if not isinstance(disp_raw, dict):
        raise SpecError("dispersions: must be a table")
    dispersions = tuple(_dispersion(k, v) for k, v in disp_raw.items())
    repeats = _int("campaign.repeats", camp.get("repeats", 1), 1)
    grid_size = math.prod(len(d.values) for d in dispersions if d.dist == "grid")
    has_grid = any(d.dist == "grid" for d in dispersions)
    runs = n if n is not None else camp.get("n", grid_size * repeats if has_grid else DEFAULT_N)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs <= 0:
        raise SpecError(f"n: must be a whole number of runs > 0, got {runs!r}")
    cseed = seed if seed is not None else camp.get("seed", 0)
    _int("campaign.seed", cseed, 0)
    name = camp.get("name", "campaign")
    if not isinstance(name, str):
        raise SpecError(f"campaign.name: must be a string, got {name!r}")
    spec = CampaignSpec(
        name=name,
        scenario=cast(ScenarioName, scenario),
        base=base,
        base_sets=sets,
        dispersions=dispersions,
        n=runs,
        seed=cseed,
        repeats=repeats,
        raw=data,
    )
    _check_configs(spec)
    return spec


def read_spec(path: Path, *, n: int | None = None, seed: int | None = None) -> CampaignSpec:
    """Read and check ``SPEC.toml`` (see :func:`parse_spec`).

    Parameters
    ----------
    path
        The spec file.
    n
        Runs, overriding the spec's.
    seed
        Campaign seed, overriding the spec's.
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(f"{path}: cannot read spec ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML ({exc})") from None
    return parse_spec(data, n=n, seed=seed)


def base_config(spec: CampaignSpec) -> Config:
    """The config every run starts from: defaults, the base keys, the scenario.

    Parameters
    ----------
    spec
        The campaign.
    """
    cfg = apply_overrides(Config(), spec.base) if spec.base else Config()
    cfg = load_config(sets=spec.base_sets, base=cfg)
    return validate(replace(cfg, scenario=replace(cfg.scenario, name=spec.scenario)))


def with_values(base: Config, values: dict[str, Any]) -> Config:
    """``base`` with the dotted keys of ``values`` set (types and ranges checked).

    Parameters
    ----------
    base
        The campaign's base config (checked: only the sections ``values`` changes are
        checked again, with the checks across sections).
    values
        Dotted config key -> value, e.g. ``{"truth.mass_kg": 2.7}``.
    """
    nested: dict[str, Any] = {}
    for key, value in values.items():
        node = nested
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return validate(apply_overrides(base, nested), sections=nested.keys())  # base: checked


def _check_configs(spec: CampaignSpec) -> None:
    """Build the configs at each dispersion's extremes: unknown keys and bad values show."""
    try:
        base = base_config(spec)
    except ConfigError as exc:
        raise SpecError(f"base: {exc}") from None
    for d in spec.dispersions:
        if d.dist == "seed":
            probes: tuple[Any, ...] = (0,)
        elif d.dist in ("choice", "grid"):
            probes = d.values
        else:
            probes = tuple(v for v in (d.lo, d.hi, d.mean) if v is not None)
        for value in probes:
            try:
                with_values(base, {d.key: value})
            except ConfigError as exc:
                raise SpecError(f"dispersions: {exc}") from None
