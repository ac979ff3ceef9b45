"""The landing page: altitude against distance with the planned glide path and touchdown
point (whole approach, and the flare close up), then the last 10 s before touchdown and
the roll-out: altitude, sink rate against the flare target and the 0.25 m/s line, airspeed
against the stall speed, pitch and alpha against the stall angle, and thrust."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.plots.context import SINK_LINE_MPS, PlotContext, planned_path
from fw_offboard.plots.draw import (
    TOUCHDOWN_COLOUR,
    Contacts,
    figure,
    has,
    mark_contacts,
    phase_strip,
    save,
    shade_ground,
    shading_legend,
    sink_rate_mps,
    times_s,
)
from fw_offboard.plots.timeseries import STALL_MULTIPLES, angle, angle_unit, thrust_panel
from fw_offboard.records import Phase

#: Seconds before the touchdown the zoom starts.
ZOOM_BEFORE_S = 10.0


def _profile(ax: Any, c: dict[str, np.ndarray], ctx: PlotContext, td: int, close: bool) -> None:
    """Altitude against distance: flown, planned, the two touchdown points."""
    path = planned_path(c, ctx)
    x, h = c["x_m"], c["alt_m"]
    approach = np.nonzero(c["phase"] == int(Phase.APPROACH))[0] if has(c, "phase") else None
    i0 = int(approach[0]) if approach is not None and len(approach) else 0
    x_td = float(x[td])
    if close:
        x_lo = (path.flare_start_x_m if path else x_td) - 12.0
        x_hi = max(x_td, path.touchdown_x_m if path else x_td) + 8.0
    else:
        x_lo, x_hi = float(x[i0]) - 5.0, float(np.nanmax(x[i0:])) + 5.0
    sel = np.arange(len(x)) >= i0
    ax.plot(x[sel], h[sel], lw=1.6, label="flown", zorder=4)
    if path is not None:
        xs = np.linspace(max(x_lo, path.intercept_x_m - 30.0), path.touchdown_x_m, 600)
        ax.plot(
            xs,
            [path.altitude_m(float(v))[0] for v in xs],
            "--",
            color="0.25",
            lw=1.1,
            label="planned glide path",
        )
        ax.plot(path.touchdown_x_m, 0.0, "v", color="0.15", ms=9, label="planned touchdown")
        ax.axvline(path.flare_start_x_m, color="0.5", lw=0.8, ls=":", label="flare start (plan)")
    elif ctx.planned_touchdown_x_m is not None:
        ax.plot(ctx.planned_touchdown_x_m, 0.0, "v", color="0.15", ms=9, label="planned touchdown")
    ax.plot(x_td, 0.0, "o", color=TOUCHDOWN_COLOUR, ms=8, label=f"touchdown x={x_td:.1f} m")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlim(x_lo, x_hi)
    if close:
        top = ctx.config.reference.flare_height_m * 1.8 if ctx.config else 2.5
        ax.set_ylim(-0.1, top)
        ax.set_title("flare and touchdown (close up)", fontsize=9)
    else:
        ax.set_title("approach: altitude against distance", fontsize=9)
    ax.set_xlabel("x along the runway [m]")
    ax.set_ylabel("altitude [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)


def draw_landing(cols: dict[str, np.ndarray], ctx: PlotContext, td: int, path: Path) -> Path:
    """The landing page of a run whose landing touchdown is sample `td`."""
    t_all = times_s(cols)
    t_td = float(t_all[td])
    sel = t_all >= t_td - ZOOM_BEFORE_S
    t = t_all[sel]
    c = {k: v[sel] for k, v in cols.items()}
    cs = Contacts(None, td - int(np.argmax(sel)))
    fig = figure(10.0, 15.5)
    grid = fig.add_gridspec(
        8,
        2,
        height_ratios=[1.5, 0.2, 0.3, 1, 1, 1, 1, 1],
        hspace=0.3,
        wspace=0.22,
        left=0.09,
        right=0.97,
        top=0.95,
        bottom=0.05,
    )
    _profile(fig.add_subplot(grid[0, 0]), cols, ctx, td, close=False)
    _profile(fig.add_subplot(grid[0, 1]), cols, ctx, td, close=True)
    strip = fig.add_subplot(grid[2, :])
    axes = [fig.add_subplot(grid[r, :], sharex=strip) for r in range(3, 8)]
    xlim = (float(t[0]), float(t[-1]))
    if has(c, "phase"):
        phase_strip(strip, t, c["phase"], xlim)
    else:
        strip.set_axis_off()
    ax_h, ax_s, ax_v, ax_a, ax_t = axes
    for ax in axes:
        shade_ground(ax, t, c)
    ax_h.plot(t, c["alt_m"], lw=1.4, label="h", zorder=4)
    ax_h.set_ylabel("altitude [m]")
    sink = sink_rate_mps(c)
    air = np.nan_to_num(c["on_ground"]) < 0.5 if has(c, "on_ground") else np.ones_like(t, bool)
    ax_s.plot(t, np.where(air, sink, np.nan), lw=1.4, label="sink rate (in the air)", zorder=4)
    if ctx.flare_sink_mps is not None:
        ax_s.axhline(
            ctx.flare_sink_mps,
            color="C2",
            lw=1.0,
            ls="--",
            label=f"flare target {ctx.flare_sink_mps:.2f} m/s",
        )
    ax_s.axhline(SINK_LINE_MPS, color="C3", lw=1.0, ls="--", label=f"{SINK_LINE_MPS} m/s")
    last_air = cs.touchdown - 1 if cs.touchdown else None
    if last_air is not None and last_air >= 0:
        s_td = float(sink[last_air])
        ax_s.plot(t[last_air], s_td, "o", color=TOUCHDOWN_COLOUR, ms=7, zorder=5)
        ax_s.annotate(
            f"touchdown sink {s_td:.3f} m/s",
            (t[last_air], s_td),
            xytext=(12, 18),
            textcoords="offset points",
            fontsize=9,
            color=TOUCHDOWN_COLOUR,
            arrowprops={"arrowstyle": "->", "color": TOUCHDOWN_COLOUR},
        )
    finite = sink[air & np.isfinite(sink)]
    top = max(float(np.max(finite)) if len(finite) else 0.0, SINK_LINE_MPS) * 1.25
    ax_s.set_ylim(min(-0.1, float(np.min(finite)) if len(finite) else 0.0), top)
    ax_s.set_ylabel("sink rate [m/s]")
    ax_v.plot(t, c["airspeed_mps"], lw=1.4, label="airspeed", zorder=4)
    if has(c, "u_d_mps"):
        ax_v.plot(t, c["u_d_mps"], "--", lw=1.0, label="u_d")
    if ctx.v_stall_mps is not None:
        for k, m in enumerate(STALL_MULTIPLES):
            ax_v.axhline(
                m * ctx.v_stall_mps,
                color=("C3", "C1", "C2")[k],
                lw=0.9,
                ls=":",
                label=f"{m:g} V_stall",
            )
    ax_v.set_ylabel("airspeed [m/s]")
    du = angle_unit(ctx)
    ax_a.plot(t, angle(ctx, c["pitch_rad"]), lw=1.4, label="theta", zorder=4)
    if has(c, "pitch_d_rad"):
        ax_a.plot(t, angle(ctx, c["pitch_d_rad"]), "--", lw=1.0, label="theta_d")
    ax_a.plot(t, angle(ctx, c["alpha_rad"]), lw=1.2, label="alpha", zorder=4)
    if ctx.alpha_stall_rad is not None:
        a = math.degrees(ctx.alpha_stall_rad) if ctx.degrees else ctx.alpha_stall_rad
        ax_a.axhline(a, color="C3", lw=0.9, ls=":", label=f"stall angle {a:.3g} {du}")
    ax_a.set_ylabel(f"angle [{du}]")
    thrust_panel(ax_t, t, c)
    ax_t.set_ylabel("T [N]")
    ax_t.set_xlabel("time [s]")
    for ax in axes:
        mark_contacts(ax, t, cs)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85, ncol=2)
        ax.tick_params(axis="x", labelbottom=ax is ax_t)
    strip.set_xlim(*xlim)
    fig.suptitle(ctx.title("Landing"), fontsize=11)
    shading_legend(fig)
    return save(fig, path, ctx.fmt)
