"""The time-series figures (the paper's Figs. 5 and 6, and more): speeds, airspeed against
the stall speed, pitch, alpha against the stall angle, pitch rate, thrust, tau, altitude,
under a phase strip, with the air/ground shading and the contacts marked."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.plots.context import PlotContext
from fw_offboard.plots.draw import (
    contacts,
    figure,
    has,
    mark_contacts,
    phase_strip,
    save,
    shade_ground,
    shading_legend,
    times_s,
)

#: Multiples of V_stall drawn on the airspeed panel.
STALL_MULTIPLES = (1.0, 1.1, 1.3)


def angle(ctx: PlotContext, values: np.ndarray) -> np.ndarray:
    """Radians, or degrees when the context asks for them."""
    return np.degrees(values) if ctx.degrees else values


def angle_unit(ctx: PlotContext, per: str = "") -> str:
    """``deg`` or ``rad`` (with ``/s``-style suffix)."""
    return ("deg" if ctx.degrees else "rad") + per


def thrust_panel(ax: Any, t: np.ndarray, c: dict[str, np.ndarray]) -> None:
    """Applied thrust, with the axis scaled to it; the law's demand clipped to the axis and
    its out-of-range samples marked."""
    applied = c["thrust_n"] if has(c, "thrust_n") else np.array([0.0])
    lo = min(0.0, float(np.nanmin(applied)))
    hi = max(float(np.nanmax(applied)), 0.1)
    pad = 0.12 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    if has(c, "thrust_n"):
        ax.plot(t, c["thrust_n"], lw=1.3, label="T applied", zorder=4)
    if has(c, "thrust_cmd_n"):
        cmd = c["thrust_cmd_n"]
        ax.plot(t, np.clip(cmd, lo, hi), "--", lw=1.0, color="C1", label="T law (clipped)")
        out = (cmd < lo) | (cmd > hi)
        if np.any(out):
            ax.plot(
                t[out],
                np.clip(cmd[out], lo, hi),
                ls="none",
                marker="|",
                ms=5,
                color="C1",
                alpha=0.6,
                label=f"T law off the axis (min {np.nanmin(cmd):.0f} N)",
            )
    ax.set_ylim(lo, hi)


def draw_series(
    cols: dict[str, np.ndarray], ctx: PlotContext, title: str, path: Path, window: Any = None
) -> Path:
    """One time-series figure of `cols`, optionally on a (t0, t1) window in seconds."""
    t_all = times_s(cols)
    sel = np.ones_like(t_all, dtype=bool)
    if window is not None:
        sel = (t_all >= window[0]) & (t_all <= window[1])
    t = t_all[sel]
    c = {k: v[sel] for k, v in cols.items()}
    cs = contacts(c)
    du = angle_unit(ctx)
    panels: list[tuple[str, list[tuple[str, str, str]]]] = [
        ("u [m/s]", [("u_mps", "u", "-"), ("u_d_mps", "u_d", "--")]),
        ("airspeed [m/s]", [("airspeed_mps", "airspeed", "-")]),
        (f"theta [{du}]", [("pitch_rad", "theta", "-"), ("pitch_d_rad", "theta_d", "--")]),
        (f"alpha [{du}]", [("alpha_rad", "alpha", "-")]),
        (f"q [{du}/s]", [("q_radps", "q", "-"), ("q_d_radps", "q_d", "--")]),
        ("T [N]", []),
        (f"tau [{du}/s^2]", [("pitch_accel_radps2", "tau applied", "-")]),
        ("altitude [m]", [("alt_m", "h", "-")]),
    ]
    angular = {"pitch_rad", "pitch_d_rad", "alpha_rad", "q_radps", "q_d_radps"}
    angular.add("pitch_accel_radps2")
    ratios = [0.45] + [1.0] * len(panels)
    fig = figure(9.0, 15.5)
    axes = fig.subplots(
        len(panels) + 1,
        1,
        sharex=True,
        gridspec_kw={"height_ratios": ratios, "hspace": 0.12},
    )
    xlim = (float(t[0]), float(t[-1])) if len(t) > 1 else (0.0, 1.0)
    if has(c, "phase"):
        phase_strip(axes[0], t, c["phase"], xlim)
    else:
        axes[0].set_axis_off()
    for ax, (label, series) in zip(axes[1:], panels, strict=True):
        shade_ground(ax, t, c)
        if label == "T [N]":
            thrust_panel(ax, t, c)
        for key, name, style in series:
            if has(c, key):
                v = angle(ctx, c[key]) if key in angular else c[key]
                ax.plot(t, v, style, lw=1.2, label=name, zorder=4)
        if label.startswith("airspeed") and ctx.v_stall_mps is not None:
            for k, m in enumerate(STALL_MULTIPLES):
                ax.axhline(
                    m * ctx.v_stall_mps,
                    color=("C3", "C1", "C2")[k],
                    lw=0.9,
                    ls=":",
                    label=f"{m:g} V_stall ({m * ctx.v_stall_mps:.2f} m/s)",
                )
        if label.startswith("alpha") and ctx.alpha_stall_rad is not None:
            a = ctx.alpha_stall_rad
            shown = math.degrees(a) if ctx.degrees else a
            ax.axhline(shown, color="C3", lw=0.9, ls=":", label=f"stall angle ({shown:.3g} {du})")
        mark_contacts(ax, t, cs)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    axes[1].set_xlim(*xlim)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=11, y=0.995)
    fig.subplots_adjust(left=0.1, right=0.97, top=0.955, bottom=0.055)
    shading_legend(fig)
    return save(fig, path, ctx.fmt)
