"""Figures like the paper's Figs. 5 and 6, drawn from a run's ``flight.csv``.

u and u_d, theta and theta_d, q and q_d, T, tau and altitude against time, with the air
(light red) and ground (light blue) parts of the run shaded, as in the paper, and the
phase changes marked.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from fw_offboard.records import Phase


def read_columns(csv_path: Path) -> dict[str, np.ndarray]:
    """All numeric columns of a flight CSV as float arrays (empty cells as NaN)."""
    with open(csv_path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = [[float(v) if v != "" else np.nan for v in row] for row in reader]
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def _spans(t: np.ndarray, flag: np.ndarray):
    """(start, end, value) runs of a 0/1 signal."""
    if len(t) == 0:
        return
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or flag[i] != flag[start]:
            yield t[start], t[min(i, len(t) - 1)], flag[start]
            start = i


def _draw(cols: dict[str, np.ndarray], title: str, path: Path, window=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = (cols["timestamp"] - cols["timestamp"][0]) * 1e-6
    sel = np.ones_like(t, dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
    t = t[sel]
    c = {k: v[sel] for k, v in cols.items()}
    panels = [
        ("u [m/s]", [("u_mps", "u"), ("u_d_mps", "u_d")]),
        ("theta [rad]", [("pitch_rad", "theta"), ("pitch_d_rad", "theta_d")]),
        ("q [rad/s]", [("q_radps", "q"), ("q_d_radps", "q_d")]),
        ("T [N]", [("thrust_n", "T applied"), ("thrust_cmd_n", "T law")]),
        ("tau [rad/s^2]", [("pitch_accel_radps2", "tau applied")]),
        ("altitude [m]", [("alt_m", "h")]),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.4, 11), sharex=True)
    ground = c.get("on_ground")
    phase = c.get("phase")
    for ax, (label, series) in zip(axes, panels, strict=True):
        if ground is not None and not np.all(np.isnan(ground)):
            for a, b, v in _spans(t, np.nan_to_num(ground)):
                ax.axvspan(a, b, color="#cfe2ff" if v > 0.5 else "#ffd6d6", lw=0)
        for key, name in series:
            if key in c and not np.all(np.isnan(c[key])):
                style = "--" if name.endswith("_d") or name == "T law" else "-"
                ax.plot(t, c[key], style, lw=1.2, label=name)
        if phase is not None and not np.all(np.isnan(phase)):
            changes = np.nonzero(np.diff(phase))[0] + 1
            for i in changes:
                ax.axvline(t[i], color="0.5", lw=0.6, ls=":")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    if phase is not None and not np.all(np.isnan(phase)):
        ymax = axes[0].get_ylim()[1]
        starts = [0, *(int(i) for i in np.nonzero(np.diff(phase))[0] + 1)]
        for start in starts:
            axes[0].text(
                t[start],
                ymax,
                Phase(int(phase[start])).name.lower(),
                fontsize=6,
                rotation=90,
                va="top",
                ha="left",
                color="0.3",
            )
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    os.replace(tmp, path)


def plot_columns(
    cols: dict[str, np.ndarray], out_dir: Path, title: str = "States and control inputs"
) -> list[Path]:
    """Draw the paper-style figures of a run's columns into ``out_dir``.

    ``states.png`` covers the whole run; for runs with a touchdown, ``landing.png`` zooms on
    the last 40 s before touchdown to the end, and for runs with a lift-off ``takeoff.png``
    on the first 20 s after it. Returns the PNG paths written.

    Parameters
    ----------
    cols
        Columns as in ``flight.csv`` (``timestamp`` in microseconds, the ``fw_plant_state``
        and ``fw_unified_law`` fields), e.g. from :func:`read_columns`.
    out_dir
        Folder to write into.
    title
        Title of the whole-run figure.
    """
    out_dir = Path(out_dir)
    written = [out_dir / "states.png"]
    _draw(cols, title, written[0])
    t = (cols["timestamp"] - cols["timestamp"][0]) * 1e-6
    ground = cols.get("on_ground")
    if ground is not None and len(t) > 1 and not np.all(np.isnan(ground)):
        g = np.nan_to_num(ground)
        up = np.nonzero((g[:-1] > 0.5) & (g[1:] < 0.5))[0]
        down = np.nonzero((g[:-1] < 0.5) & (g[1:] > 0.5))[0]
        if len(up):
            written.append(out_dir / "takeoff.png")
            _draw(cols, "Take-off", written[-1], (0.0, t[up[0]] + 20.0))
        if len(down):
            written.append(out_dir / "landing.png")
            _draw(cols, "Landing", written[-1], (t[down[0]] - 40.0, t[-1]))
    return written


def plot_run(out_dir: Path) -> list[Path]:
    """Draw the figures of the run in ``out_dir`` from its ``flight.csv`` (see
    :func:`plot_columns`); returns the PNG paths written."""
    return plot_columns(read_columns(Path(out_dir) / "flight.csv"), Path(out_dir))
