"""What the figures need besides the time series: the run's name, its scenario, and the
limits and plans to draw against (stall speed and angle, flare sink, the glide path)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.airframe import estimate_of, stall_alphas, stall_speed_mps, truth_of
from fw_offboard.config import Airframe, Config
from fw_offboard.guidance import GlidePath, plan_glide_path
from fw_offboard.records import Phase

#: The sink rate the verdict's gentle touchdown is judged against in the figures (m/s).
SINK_LINE_MPS = 0.25


@dataclass(frozen=True, slots=True)
class PlotContext:
    """The run-level facts a figure is drawn against.

    Attributes
    ----------
    run : str
        The run's name (its folder), shown in every title.
    scenario : str
        The scenario flown (``takeoff``, ``landing``, ``mission``), shown in every title.
    v_stall_mps : float or None
        The law's model's stall speed (airspeed lines at 1.0, 1.1 and 1.3 of it).
    alpha_stall_rad : float or None
        The plant's positive stall angle (``cl_max``).
    flare_sink_mps : float or None
        The flare's target sink rate (``reference.flare_sink_mps``).
    planned_touchdown_x_m : float or None
        Where the glide path aimed.
    config : Config or None
        The run's configuration, for the planned glide path.
    degrees : bool
        Angles in degrees instead of radians.
    fmt : {"png", "svg"}
        The file format.
    """

    run: str = "flight"
    scenario: str = ""
    v_stall_mps: float | None = None
    alpha_stall_rad: float | None = None
    flare_sink_mps: float | None = None
    planned_touchdown_x_m: float | None = None
    config: Config | None = None
    degrees: bool = False
    fmt: str = "png"

    def title(self, what: str) -> str:
        """``what - <scenario>, run <run>``."""
        scen = f"{self.scenario}, " if self.scenario else ""
        return f"{what} - {scen}run {self.run}"

    def with_options(self, *, degrees: bool | None = None, fmt: str | None = None) -> PlotContext:
        """The same context with other drawing options (None: unchanged)."""
        if fmt is not None and fmt not in ("png", "svg"):
            raise ValueError(f"figure format must be png or svg, got {fmt!r}")
        return replace(
            self,
            degrees=self.degrees if degrees is None else degrees,
            fmt=self.fmt if fmt is None else fmt,
        )


def context_for(
    cfg: Config | None, summary: Any = None, run: str = "flight", **options: Any
) -> PlotContext:
    """A context from a config and a summary (a RunSummary or the ``summary.json`` dict).

    Parameters
    ----------
    cfg
        The run's configuration (None: only what the summary says).
    summary
        A :class:`~fw_offboard.summary.RunSummary`, its ``as_dict()`` or None.
    run
        The run's name.
    **options
        ``degrees`` and ``fmt`` (see `PlotContext`).
    """
    s = summary.as_dict() if hasattr(summary, "as_dict") else dict(summary or {})
    v_stall = s.get("v_stall_mps")
    alpha = flare = None
    scenario = str(s.get("scenario") or "")
    if cfg is not None:
        alpha = _stall_alpha_rad(truth_of(cfg.airframe, cfg.truth))
        flare = cfg.reference.flare_sink_mps
        if v_stall is None:
            v_stall = stall_speed_mps(estimate_of(cfg.airframe, cfg.estimate), cfg.environment)
        scenario = scenario or cfg.scenario.name
    return PlotContext(
        run=run,
        scenario=scenario,
        v_stall_mps=v_stall,
        alpha_stall_rad=alpha,
        flare_sink_mps=flare,
        planned_touchdown_x_m=s.get("planned_touchdown_x_m"),
        config=cfg,
        **options,
    )


def _stall_alpha_rad(af: Airframe) -> float:
    """The positive stall angle (`~fw_offboard.airframe.stall_alpha_rad`), from the Python
    original of its compiled kernel: for one call, loading the compiled one from numba's
    cache costs most of a second in a fresh process."""
    stall = getattr(stall_alphas, "py_func", stall_alphas)  # no py_func: NUMBA_DISABLE_JIT
    return float(stall(af.cl0, af.cl_alpha_per_rad, af.cl_max)[1])


def config_from_parameters(params: dict[str, Any], scenario: str | None = None) -> Config:
    """The numeric config a ULog's parameters hold (``section_key``, `as_parameters`), on
    the defaults; `scenario` sets ``scenario.name``."""
    cfg = Config()
    sections: dict[str, Any] = {}
    for section in fields(cfg):
        sub = getattr(cfg, section.name)
        changes: dict[str, Any] = {}
        for f in fields(sub):
            key = f"{section.name}_{f.name}"
            old = getattr(sub, f.name)
            if key in params and isinstance(old, int | float):
                new = params[key]
                changes[f.name] = bool(new) if isinstance(old, bool) else type(old)(new)
        if section.name == "scenario" and scenario:
            changes["name"] = scenario
        sections[section.name] = replace(sub, **changes) if changes else sub
    return replace(cfg, **sections)


def run_context(out_dir: Path, **options: Any) -> PlotContext:
    """The context of a run folder: ``summary.json`` and the ULog's parameters."""
    out_dir = Path(out_dir)
    summary: dict[str, Any] = {}
    if (out_dir / "summary.json").is_file():
        summary = json.loads((out_dir / "summary.json").read_text(encoding="utf-8"))
    cfg = None
    ulg = out_dir / "flight.ulg"
    if ulg.is_file():
        cfg = ulog_config(ulg, summary.get("scenario"))
    return context_for(cfg, summary, out_dir.resolve().name, **options)


def ulog_config(path: Path, scenario: str | None = None) -> Config | None:
    """The config of a project ULog (its parameters; ``fw_scenario`` info), None if unreadable."""
    from fw_offboard.logs.ulog_read import LogToolError, read_ulog

    try:
        # the header only: the project's ULog writer puts the info and the initial
        # parameters there, and the data section is nearly all of the file
        ulog = read_ulog(path, header_only=True)
    except LogToolError:
        return None
    name = scenario or ulog.msg_info_dict.get("fw_scenario")
    try:
        return config_from_parameters(ulog.initial_parameters, name)
    except (TypeError, ValueError):
        return None


def planned_path(cols: dict[str, np.ndarray], ctx: PlotContext) -> GlidePath | None:
    """The glide path the controller planned, from where the approach began.

    Re-planned with `plan_glide_path` from the first approach sample, then shifted to the
    summary's ``planned_touchdown_x_m`` (the controller planned from its measured x).
    """
    cfg = ctx.config
    phase = cols.get("phase")
    if cfg is None or phase is None or ctx.v_stall_mps is None:
        return None
    idx = np.nonzero(phase == int(Phase.APPROACH))[0]
    if not len(idx):
        return None
    i = int(idx[0])
    x0, alt = float(cols["x_m"][i]), float(cols["alt_m"][i])
    if not (math.isfinite(x0) and math.isfinite(alt)):
        return None
    alt0 = alt if cfg.scenario.name == "landing" else cfg.scenario.target_alt_m
    vtd = cfg.reference.vtd_frac * ctx.v_stall_mps
    path = plan_glide_path(x0, alt0, vtd, cfg.reference, cfg.scenario.glide_intercept_m)
    if ctx.planned_touchdown_x_m is not None:
        dx = ctx.planned_touchdown_x_m - path.touchdown_x_m
        path = replace(
            path,
            intercept_x_m=path.intercept_x_m + dx,
            flare_start_x_m=path.flare_start_x_m + dx,
            touchdown_x_m=path.touchdown_x_m + dx,
        )
    return path
