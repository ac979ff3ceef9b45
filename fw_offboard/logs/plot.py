"""``fw-offboard log plot``: the paper-style figures of `fw_offboard.plots` and a summary
page (phases, altitude, airspeed, sink rate at touchdown) from a project ULog."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fw_offboard.logs.atomic import part_path
from fw_offboard.logs.flight_log import LAW_TOPIC, PLANT_TOPIC
from fw_offboard.logs.merge import merge_columns, ulog_columns
from fw_offboard.logs.ulog_read import LogToolError, read_ulog, topic_arrays
from fw_offboard.records import Phase


@dataclass(frozen=True, slots=True)
class TouchdownFacts:
    """The first touchdown of a run (None fields when there is none).

    Attributes
    ----------
    time_s : float or None
        Time since the log start.
    sink_mps : float or None
        Sink rate (positive down) of the last airborne sample, from the body velocities:
        ``-(u sin(theta) - w cos(theta))``.
    """

    time_s: float | None
    sink_mps: float | None


def touchdown(cols: dict[str, np.ndarray]) -> TouchdownFacts:
    """Find the first air-to-ground transition in ``on_ground`` and its sink rate."""
    g = np.nan_to_num(cols["on_ground"])
    t = (cols["timestamp"] - cols["timestamp"][0]) * 1e-6
    down = np.nonzero((g[:-1] < 0.5) & (g[1:] > 0.5))[0]
    if not len(down):
        return TouchdownFacts(None, None)
    i = int(down[0])
    u, w, th = cols["u_mps"][i], cols["w_mps"][i], cols["pitch_rad"][i]
    return TouchdownFacts(float(t[i + 1]), float(-(u * math.sin(th) - w * math.cos(th))))


def plot_summary(cols: dict[str, np.ndarray], path: Path, title: str) -> Path:
    """One page: phases, altitude, airspeed against time, with the touchdown sink rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = (cols["timestamp"] - cols["timestamp"][0]) * 1e-6
    td = touchdown(cols)
    fig, axes = plt.subplots(3, 1, figsize=(8.4, 8.0), sharex=True)
    phase = cols["phase"]
    axes[0].step(t, phase, where="post", lw=1.2)
    axes[0].set_yticks([p.value for p in Phase], [p.name.lower() for p in Phase], fontsize=7)
    axes[0].set_ylabel("phase")
    if np.all(np.isnan(phase)):  # a plant-side log has no law topic
        axes[0].text(
            0.5,
            0.5,
            "no fw_unified_law in this log: `fw-offboard log merge` it with the offboard side",
            transform=axes[0].transAxes,
            ha="center",
            fontsize=8,
            color="0.4",
        )
    axes[1].plot(t, cols["alt_m"], lw=1.2)
    axes[1].set_ylabel("altitude [m]")
    axes[2].plot(t, cols["airspeed_mps"], lw=1.2, label="airspeed")
    axes[2].plot(t, cols["u_d_mps"], "--", lw=1.0, label="u_d")
    axes[2].set_ylabel("airspeed [m/s]")
    axes[2].legend(loc="upper right", fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
        if td.time_s is not None:
            ax.axvline(td.time_s, color="C3", lw=0.8, ls=":")
    if td.time_s is not None and td.sink_mps is not None:
        axes[1].annotate(
            f"touchdown: sink {td.sink_mps:.3f} m/s",
            (td.time_s, 0.0),
            xytext=(-190, 30),
            textcoords="offset points",
            fontsize=8,
            color="C3",
            arrowprops={"arrowstyle": "->", "color": "C3"},
        )
        title += f"  (touchdown sink {td.sink_mps:.3f} m/s)"
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    tmp = part_path(path)
    fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def log_columns(paths: Path | Sequence[Path]) -> tuple[dict[str, np.ndarray], list[Path]]:
    """``flight.csv``-layout columns of one project ULog, or of two (offboard and plant side
    of one flight, in either order) merged on their time base (`merge_columns`)."""
    files = [Path(paths)] if isinstance(paths, str | Path) else [Path(p) for p in paths]
    if not 1 <= len(files) <= 2:
        raise LogToolError(f"log plot takes one or two ULogs, got {len(files)}")
    for f in files:
        if not f.is_file():
            raise LogToolError(f"{f}: no such file")
    if len(files) == 1:
        return ulog_columns(files[0]), files
    law = plant = None
    for f in files:
        ulog = read_ulog(f, [LAW_TOPIC, PLANT_TOPIC])
        law = law if law is not None else topic_arrays(ulog, LAW_TOPIC)
        plant = plant if plant is not None else topic_arrays(ulog, PLANT_TOPIC)
    if law is None or plant is None:
        missing = LAW_TOPIC if law is None else PLANT_TOPIC
        raise LogToolError(f"no {missing} in {files[0]} or {files[1]}")
    return merge_columns(law, plant), files


def plot_log(
    path: Path | Sequence[Path], out_dir: Path, *, degrees: bool = False, fmt: str = "png"
) -> list[Path]:
    """The figures of `fw_offboard.plots` and ``summary.png`` from a project ULog (or the
    offboard-side and plant-side ULogs of one flight, merged).

    ``states`` (whole run), ``takeoff`` / ``landing`` (when there is a lift-off /
    touchdown) and ``summary.png``; returns the paths written. The titles name the scenario
    and the run (the log's folder); ``summary.json`` next to the first log, when present,
    gives the planned touchdown point.
    """
    from fw_offboard.plots import plot_columns
    from fw_offboard.plots.context import context_for, ulog_config

    cols, files = log_columns(path)
    if len(cols["timestamp"]) < 2:
        raise LogToolError(f"{files[0]}: too few samples to plot")
    if np.all(np.isnan(cols["alt_m"])):
        raise LogToolError(
            f"{files[0]}: no {PLANT_TOPIC} data to plot (give the plant-side log too: "
            "log plot OFFBOARD.ulg PLANT.ulg)"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, object] = {}
    side = files[0].parent / "summary.json"
    if side.is_file():
        summary = json.loads(side.read_text(encoding="utf-8"))
    scenario = summary.get("scenario")
    cfg = ulog_config(files[0], scenario if isinstance(scenario, str) else None)
    run = files[0].resolve().parent.name
    ctx = context_for(cfg, summary, run, degrees=degrees, fmt=fmt)
    written = plot_columns(cols, out_dir, ctx=ctx)
    written.append(plot_summary(cols, out_dir / f"summary.{fmt}", ctx.title("Flight summary")))
    return written
