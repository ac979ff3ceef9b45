"""``report.html``: one self-contained page (PNG figures inline as base64; opens offline).

Touchdown points against the runway, the sink histogram with its limits, the success rate
per dispersed variable (binned), and the worst runs with the command that replays each.
"""

from __future__ import annotations

import base64
import html
import io
import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.campaign.spec import CampaignSpec

#: The flare design sink of PX4 and ArduPlane (``real-air.md`` section 6), m/s.
DESIGN_SINK_MPS = 0.25
WORST_RUNS = 10
MAX_BINS = 8
_COLOURS = {"success": "tab:green", "aborted": "tab:orange", "unsafe": "tab:red"}
_RANK = {"unsafe": 0, "incomplete": 1, "aborted": 2, "success": 3}


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _figure(w: float = 7.0, h: float = 3.6) -> Any:
    from matplotlib.figure import Figure  # no pyplot: no backend, no global state

    return Figure(figsize=(w, h))


def _touchdowns(rows: list[dict[str, Any]], max_miss_m: float) -> str:
    fig = _figure()
    ax = fig.add_subplot()
    planned = [r["planned_touchdown_x_m"] for r in rows if r.get("planned_touchdown_x_m")]
    ends = [r["runway_end_x_m"] for r in rows if r.get("runway_end_x_m")]
    if planned:
        x0 = float(np.median(planned))
        ax.axvspan(x0 - max_miss_m, x0 + max_miss_m, color="0.9", label="touchdown zone")
        ax.axvline(x0, color="k", lw=1, label="planned touchdown")
    if ends:
        ax.axvline(float(np.median(ends)), color="k", ls="--", lw=1, label="runway end")
    for verdict in _RANK:
        pts = [
            (r["touchdown_x_m"], r["touchdown_sink_mps"])
            for r in rows
            if r.get("verdict") == verdict and r.get("touchdown_x_m") is not None
        ]
        if pts:
            xs, ys = zip(*pts, strict=True)
            ax.scatter(xs, ys, s=10, color=_COLOURS.get(verdict, "0.4"), label=verdict)
    ax.set_xlabel("touchdown point x (m, along the runway)")
    ax.set_ylabel("touchdown sink (m/s)")
    ax.set_title("Touchdown points against the runway")
    ax.legend(fontsize=7, loc="best")
    return _png(fig)


def _sinks(rows: list[dict[str, Any]], max_sink_mps: float) -> str:
    fig = _figure()
    ax = fig.add_subplot()
    sinks = [r["touchdown_sink_mps"] for r in rows if r.get("touchdown_sink_mps") is not None]
    if sinks:
        ax.hist(sinks, bins=min(40, max(5, int(math.sqrt(len(sinks))))), color="tab:blue")
    ax.axvline(DESIGN_SINK_MPS, color="tab:orange", label=f"design sink {DESIGN_SINK_MPS} m/s")
    ax.axvline(max_sink_mps, color="tab:red", label=f"max_sink {max_sink_mps} m/s")
    ax.set_xlabel("touchdown sink (m/s)")
    ax.set_ylabel("runs")
    ax.set_title(f"Touchdown sink ({len(sinks)} touchdowns)")
    ax.legend(fontsize=7)
    return _png(fig)


def _bins(values: list[Any]) -> tuple[list[str], list[int]]:
    """A label per bin and each value's bin: distinct values, or equal-width bins."""
    distinct = sorted(set(values), key=lambda v: (str(type(v)), v))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    if len(distinct) <= MAX_BINS or not numeric:
        return [f"{v:.4g}" if numeric else str(v) for v in distinct], [
            distinct.index(v) for v in values
        ]
    edges = np.linspace(min(values), max(values), MAX_BINS + 1)
    idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, MAX_BINS - 1)
    labels = [f"{edges[i]:.3g}-{edges[i + 1]:.3g}" for i in range(MAX_BINS)]
    return labels, [int(i) for i in idx]


def _per_variable(rows: list[dict[str, Any]], keys: list[str]) -> str | None:
    if not keys or not rows:
        return None
    fig = _figure(7.0, 2.4 * len(keys))
    for i, key in enumerate(keys):
        ax = fig.add_subplot(len(keys), 1, i + 1)
        labels, idx = _bins([r[key] for r in rows])
        n = np.bincount(idx, minlength=len(labels))
        ok = np.bincount(
            idx, weights=[r.get("verdict") == "success" for r in rows], minlength=len(labels)
        )
        rate = np.divide(ok, n, out=np.full(len(labels), np.nan), where=n > 0)
        ax.bar(range(len(labels)), rate, color="tab:green")
        ax.set_xticks(range(len(labels)), labels, fontsize=7, rotation=20)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("success")
        ax.set_title(f"{key} ({len(rows)} runs)", fontsize=9)
    fig.tight_layout()
    return _png(fig)


def worst_runs(rows: list[dict[str, Any]], count: int = WORST_RUNS) -> list[dict[str, Any]]:
    """The worst runs: unsafe first, then incomplete, aborted, success; then by sink.

    Parameters
    ----------
    rows
        The campaign's rows.
    count
        How many.
    """

    def key(r: dict[str, Any]) -> tuple[int, float, int]:
        sink = r.get("touchdown_sink_mps")
        return (_RANK.get(str(r.get("verdict")), 1), -(sink or 0.0), int(r["run"]))

    return sorted(rows, key=key)[:count]


def replay_command(out: Path, run: int) -> str:
    """The command that replays one run with its full logs.

    Parameters
    ----------
    out
        The campaign folder.
    run
        The run index.
    """
    d = shlex.quote(str(out))
    return f"fw-offboard campaign replay {d} {run} --out {shlex.quote(str(out / f'replay-{run}'))}"


def _table(rows: list[dict[str, Any]], out: Path, keys: list[str]) -> str:
    cols = ["run", "verdict", "touchdown_sink_mps", "touchdown_miss_m", "end_reason", *keys]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in [*cols, "replay"])
    body = []
    for r in worst_runs(rows):
        cells = []
        for c in cols:
            v = r.get(c)
            cells.append(f"<td>{html.escape(f'{v:.4g}' if isinstance(v, float) else str(v))}</td>")
        cmd = html.escape(replay_command(out, int(r["run"])))
        body.append(f"<tr>{''.join(cells)}<td><code>{cmd}</code></td></tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def write_report(
    path: Path, spec: CampaignSpec, rows: list[dict[str, Any]], info: dict[str, Any]
) -> None:
    """Write ``report.html`` next to the results (atomically).

    Parameters
    ----------
    path
        The report file (in the campaign folder).
    spec
        The campaign.
    rows
        The finished runs.
    info
        ``campaign.json``'s content (rates, percentiles, limits).
    """
    from fw_offboard.campaign.spec import base_config

    verdict = base_config(spec).verdict
    keys = [d.key for d in spec.dispersions if d.dist != "seed"]
    stats = info["stats"]
    lo, hi = stats["success_rate_wilson95"]
    rate = stats["success_rate"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(spec.name)}</title><style>body{{font-family:sans-serif;"
        "max-width:1000px;margin:auto}td,th{border:1px solid #ccc;padding:2px 6px;"
        "font-size:12px}table{border-collapse:collapse}</style></head><body>",
        f"<h1>Campaign {html.escape(spec.name)}: {html.escape(spec.scenario)}</h1>",
        f"<p>{stats['runs']} of {info['n']} runs finished; success "
        + (
            f"{100 * rate:.2f} % (Wilson 95 %: {100 * lo:.2f}-{100 * hi:.2f} %)"
            if rate is not None
            else "n/a"
        )
        + f"; verdicts {html.escape(str(stats['verdicts']))}; seed {spec.seed}.</p>",
        f"<img src='data:image/png;base64,{_touchdowns(rows, verdict.max_touchdown_miss_m)}'>",
        f"<img src='data:image/png;base64,{_sinks(rows, verdict.max_sink_mps)}'>",
    ]
    per_var = _per_variable(rows, keys)
    if per_var is not None:
        parts.append("<h2>Success rate per dispersed variable</h2>")
        parts.append(f"<img src='data:image/png;base64,{per_var}'>")
    parts.append("<h2>Worst runs</h2>")
    parts.append(_table(rows, path.parent, keys))
    parts.append("</body></html>")
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text("\n".join(parts), encoding="utf-8")
    tmp.replace(path)
