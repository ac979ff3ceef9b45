"""The one typed configuration: loading, overriding and checking it (its sections, with the
paper's tables as defaults, are in :mod:`fw_offboard.config_sections`).

Defaults are the paper's Tables I to IV and the project's documented assumptions (GUIDE
section 3, ``docs/model.md``). A config is loaded from TOML (``--config FILE``) and
overridden per key (``--set law.k_T=8``); every value is checked, and a bad one raises
:class:`ConfigError` with a one-line message naming the key.
"""

from __future__ import annotations

import difflib
import functools
import math
import operator
import tomllib
import types
import typing
from collections.abc import Collection
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal

from fw_offboard.config_sections import (  # the sections, re-exported
    ATTITUDE_TIME_CONSTANT_S,
    RATE_TIME_CONSTANT_S,
    TRIGGER_EVENTS,
    Airframe,
    Config,
    Environment,
    Estimate,
    LawGains,
    LinkFaults,
    Phases,
    Reference,
    Scenario,
    ScenarioName,
    Sensors,
    Setpoint,
    Sim,
    Trigger,
    Truth,
    VerdictCriteria,
    paper_config,
)

if typing.TYPE_CHECKING:
    from _typeshed import DataclassInstance
_Section = typing.TypeVar("_Section", bound="DataclassInstance")


class ConfigError(ValueError):
    """A configuration value or key that cannot be used; the message names the key."""


# --- validation -------------------------------------------------------------------------

_POSITIVE = {
    "airframe": (
        "mass_kg wing_area_m2 cl_max cl_alpha_per_rad oswald_e span_m thrust_max_n "
        "tail_strike_pitch_rad jyy_kgm2 elevator_limit_rad"
    ),
    "environment": "rho_kgpm3 g_mps2 gust_length_s",
    "law": "sat_L sat_M k_T k_theta k_q",
    "estimate": "mass_scale",
    "reference": (
        "v1_frac vr_frac vlof_frac v2_frac vref_frac vtd_frac speed_tau_s accel_max_mps2 "
        "decel_max_mps2 rollout_decel_mps2 pitch_filter_omega_radps pitch_filter_zeta "
        "alpha_max_rad climb_rate_mps sink_rate_max_mps alt_gain_per_s glide_angle_rad "
        "flare_height_m flare_sink_mps takeoff_d landing_d derotate_omega_radps "
        "flare_pitch_omega_radps flare_pitch_max_rad flare_decel_mps2 lift_scale_max"
    ),
    "phases": (
        "taxi_exit_frac climb_capture_m stop_speed_mps decision_filter_s rotation_speed_max_frac "
        "max_takeoff_roll_s go_around_gate_m path_tolerance_m min_airspeed_frac no_headway_s "
        "takeoff_power_lift_frac liftoff_confirm_height_m balloon_m touchdown_zone_m "
        "gust_mean_tau_s gust_var_tau_s hold_speed_max_frac"
    ),
    "scenario": (
        "target_alt_m landing_alt_m landing_u_mps runway_after_touchdown_m runway_length_m "
        "max_time_s"
    ),
    "truth": "mass_kg wing_area_m2 cl_max thrust_max_n jyy_kgm2 span_m oswald_e",
    "sim": "physics_dt_s control_dt_s",
    "setpoint": "rate_time_constant_s attitude_time_constant_s rate_hz",
}
_NON_NEGATIVE = {
    "airframe": "mu_roll cd0 post_stall_slope_per_rad",
    "estimate": "cd0_scale mu_scale",
    "reference": (
        "climb_rate_gain_radpmps climb_rate_integral_gain_radpm trim_integral_limit_rad "
        "flare_energy_gain_s stall_alpha_margin_rad lift_estimate_tau_s "
        "derotate_pitch_accel_max_radps2 rollout_rate_sp_max_radps"
    ),
    "scenario": "hold_time_s glide_intercept_m",
    "environment": "w20_mps updraft_fade_m",
    "truth": "mu_roll cd0 post_stall_slope_per_rad",
    "sensors": (
        "noise_scale alt_sigma_m speed_sigma_mps airspeed_sigma_mps pitch_sigma_rad "
        "q_sigma_radps climb_rate_sigma_mps latency_s"
    ),
    "link": "loss_prob burst_loss_prob latency_s jitter_s outage_s",
    "verdict": "max_sink_mps max_touchdown_miss_m max_bounces",
    "phases": (
        "rotation_speed_ramp_mps2 abort_margin_m sink_excess_mps max_go_arounds "
        "takeoff_thrust_frac gust_settle_s gust_sigma_factor hold_gust_sigma_factor "
        "rotation_pitch_accel_max_radps2"
    ),
}
_PROBABILITIES = {"link": "loss_prob burst_loss_prob"}


#: Each config section's field names and a getter of all its values, by class.
_SECTION_FIELDS: dict[type, tuple[tuple[str, ...], Any]] = {}


def _named_values(section: Any) -> zip[tuple[str, Any]]:
    """A config section's (name, value) pairs, in field order (the names looked up once per
    class: a campaign validates a config a run)."""
    cls = type(section)
    known = _SECTION_FIELDS.get(cls)
    if known is None:
        names = tuple(f.name for f in fields(section))
        known = _SECTION_FIELDS[cls] = (names, operator.attrgetter(*names))
    names, getter = known
    values = getter(section) if len(names) > 1 else (getter(section),)
    return zip(names, values, strict=True)


#: The ranged keys of the tables above, split once: (section, name, rule, check).
_RANGED = tuple(
    (section, name, rule, ok)
    for table, rule, ok in (
        (_POSITIVE, "must be > 0", lambda v: v > 0),
        (_NON_NEGATIVE, "must be >= 0", lambda v: v >= 0),
        (_PROBABILITIES, "must be in [0, 1)", lambda v: v < 1.0),
    )
    for section, names in table.items()
    for name in names.split()
)


def validate(cfg: Config, sections: Collection[str] | None = None) -> Config:
    """Check every value of ``cfg``; return it unchanged or raise :class:`ConfigError`.

    Parameters
    ----------
    cfg
        The config.
    sections
        Only these sections' own values are checked (finite, in range), for a config made
        from a checked one by changing these sections (a campaign's run); the checks across
        sections are always made. ``None``: every section.
    """
    for section_name, sub in _named_values(cfg):
        if sections is not None and section_name not in sections:
            continue
        for name, value in _named_values(sub):
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{section_name}.{name}: must be finite, got {value}")
    for section_name, name, rule, ok in _RANGED:
        if sections is not None and section_name not in sections:
            continue
        value = getattr(getattr(cfg, section_name), name)
        if value is not None and not ok(value):
            raise ConfigError(f"{section_name}.{name}: {rule}, got {value}")
    if cfg.link.burst_length_mean < 1.0:
        raise ConfigError(
            f"link.burst_length_mean: must be >= 1 message, got {cfg.link.burst_length_mean}"
        )
    for key, trig in (
        ("environment.gust_at", cfg.environment.gust_at),
        ("link.outage_at", cfg.link.outage_at),
    ):
        trigger_time_s(key, trig)
    v = cfg.verdict
    if v.min_touchdown_pitch_rad > v.max_touchdown_pitch_rad:
        raise ConfigError(
            "verdict.min_touchdown_pitch_rad: must be <= verdict.max_touchdown_pitch_rad "
            f"({v.max_touchdown_pitch_rad}), got {v.min_touchdown_pitch_rad}"
        )
    law = cfg.law
    if law.sat_M <= law.sat_L:
        raise ConfigError(f"law.sat_M: must be > law.sat_L ({law.sat_L}), got {law.sat_M}")
    af = cfg.airframe
    if af.cl0 >= af.cl_max:
        raise ConfigError(f"airframe.cl0: must be < airframe.cl_max ({af.cl_max}), got {af.cl0}")
    if not 0 < cfg.phases.taxi_exit_frac <= 1:
        raise ConfigError(
            f"phases.taxi_exit_frac: must be in (0, 1], got {cfg.phases.taxi_exit_frac}"
        )
    if cfg.sim.physics_dt_s > cfg.sim.control_dt_s:
        raise ConfigError(
            f"sim.physics_dt_s: must be <= sim.control_dt_s ({cfg.sim.control_dt_s}), "
            f"got {cfg.sim.physics_dt_s}"
        )
    n_sub = cfg.sim.control_dt_s / cfg.sim.physics_dt_s
    if abs(n_sub - round(n_sub)) > 1e-6 * n_sub:
        raise ConfigError(
            f"sim.physics_dt_s: must divide sim.control_dt_s ({cfg.sim.control_dt_s}) into "
            f"whole steps, got {cfg.sim.physics_dt_s}"
        )
    ref = cfg.reference
    speeds = (ref.v1_frac, ref.vr_frac, ref.vlof_frac, ref.v2_frac)
    if list(speeds) != sorted(speeds):
        raise ConfigError("reference.v1_frac..v2_frac: take-off speeds must not decrease")
    if ref.vtd_frac > ref.vref_frac:
        raise ConfigError(
            f"reference.vtd_frac: must be <= reference.vref_frac ({ref.vref_frac}), "
            f"got {ref.vtd_frac}"
        )
    return cfg


# --- loading ----------------------------------------------------------------------------


def trigger_time_s(key: str, trigger: str) -> float | None:
    """The time of a :data:`Trigger` in seconds, None for an event or for never.

    Raises :class:`ConfigError` naming ``key`` for anything else.
    """
    if trigger == "" or trigger in TRIGGER_EVENTS:
        return None
    try:
        t = float(trigger)
    except ValueError:
        t = math.nan
    if not (math.isfinite(t) and t >= 0.0):
        raise ConfigError(
            f"{key}: must be a time in s >= 0 or one of {', '.join(TRIGGER_EVENTS)}, "
            f"got {trigger!r}"
        )
    return t


#: The "short_final" event is descending through this height, m.
SHORT_FINAL_M = 5.0


def trigger_height_m(cfg: Config, event: str) -> float:
    """The height a :data:`Trigger` event is descending through ("short_final": 5 m,
    "flare": ``reference.flare_height_m``, "mid_flare": half of it); 0 for the others.

    Parameters
    ----------
    cfg
        The run's configuration (the flare height).
    event
        The event's name.
    """
    flare = cfg.reference.flare_height_m
    heights = {"short_final": SHORT_FINAL_M, "flare": flare, "mid_flare": 0.5 * flare}
    return heights.get(event, 0.0)


def _coerce(key: str, annotation: Any, value: Any) -> Any:
    """Return ``value`` as the field's type, or raise ConfigError naming ``key``."""
    if annotation is Trigger:  # a time (a TOML number) or an event name
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ConfigError(f"{key}: must be a time in s or an event name, got {value!r}")
        return Trigger(str(value))
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _coerce(key, inner[0], value)
    if typing.get_origin(annotation) is Literal:
        choices = typing.get_args(annotation)
        if value not in choices:
            raise ConfigError(
                f"{key}: must be one of {', '.join(map(str, choices))}, got {value!r}"
            )
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: must be a number, got {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: must be an integer, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: must be a string, got {value!r}")
        return value
    raise ConfigError(f"{key}: unsupported field type")  # pragma: no cover


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """A config section's field types (evaluated once per class: each evaluation compiles
    the string annotations again, about 1 ms a config in a campaign)."""
    return typing.get_type_hints(cls)


def apply_overrides(cfg: _Section, values: dict[str, Any], prefix: str = "") -> _Section:
    """Return ``cfg`` with nested ``values`` (as from TOML) applied (types checked).

    Cross-field checks wait for :func:`validate`, so overrides may be given in any order.
    """
    hints = _hints(type(cfg))
    changes: dict[str, Any] = {}
    for key, value in values.items():
        dotted = f"{prefix}{key}"
        if key not in hints:
            close = difflib.get_close_matches(key, list(hints), n=1)
            hint = f"; did you mean {prefix}{close[0]}?" if close else ""
            raise ConfigError(f"{dotted}: unknown key{hint}")
        current = getattr(cfg, key)
        if is_dataclass(current) and not isinstance(current, type):
            if not isinstance(value, dict):
                raise ConfigError(f"{dotted}: must be a table of keys")
            changes[key] = apply_overrides(current, value, f"{dotted}.")
        else:
            changes[key] = _coerce(dotted, hints[key], value)
    return replace(cfg, **changes)


def parse_set(item: str) -> dict[str, Any]:
    """Parse one ``--set section.key=value`` into a nested dict (value read as TOML)."""
    if "=" not in item:
        raise ConfigError(f"--set {item}: expected KEY=VALUE")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {item}: expected KEY=VALUE")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word such as a scenario name
    nested: dict[str, Any] = value
    for part in reversed(key.split(".")):
        nested = {part: nested}
    return nested


def load_config(
    path: Path | None = None, sets: list[str] | tuple[str, ...] = (), base: Config | None = None
) -> Config:
    """Build a config from defaults (or ``base``), an optional TOML file and ``--set`` items."""
    cfg = base or Config()
    if path is not None:
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        cfg = apply_overrides(cfg, data)
    for item in sets:
        cfg = apply_overrides(cfg, parse_set(item))
    return validate(cfg)


def as_parameters(cfg: Config) -> dict[str, float | int]:
    """Flatten the numeric config into ``section_key`` parameters (for ULog 'P' messages)."""
    out: dict[str, float | int] = {}
    for section in fields(cfg):
        sub = getattr(cfg, section.name)
        for f in fields(sub):
            value = getattr(sub, f.name)
            if isinstance(value, bool):
                out[f"{section.name}_{f.name}"] = int(value)
            elif isinstance(value, int | float):
                out[f"{section.name}_{f.name}"] = value
    return out


__all__ = [
    "ATTITUDE_TIME_CONSTANT_S",
    "Airframe",
    "Config",
    "Environment",
    "Estimate",
    "LawGains",
    "LinkFaults",
    "Phases",
    "RATE_TIME_CONSTANT_S",
    "Reference",
    "Scenario",
    "ScenarioName",
    "Sensors",
    "Setpoint",
    "Sim",
    "SHORT_FINAL_M",
    "TRIGGER_EVENTS",
    "Trigger",
    "Truth",
    "VerdictCriteria",
    "paper_config",
    "ConfigError",
    "apply_overrides",
    "as_parameters",
    "load_config",
    "parse_set",
    "trigger_height_m",
    "trigger_time_s",
    "validate",
]
