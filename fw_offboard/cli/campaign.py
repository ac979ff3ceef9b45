"""``fw-offboard campaign run SPEC.toml --out DIR`` and ``fw-offboard campaign replay DIR RUN``.

``run`` flies many dispersed runs (``docs/campaigns.md``); exit status 0 when every run is
finished, 1 when a run failed, 2 for a bad spec or option (nothing written), 130 on Ctrl-C
(the finished runs kept in ``results.parquet``; ``--resume`` completes them). ``replay``
flies one run alone with its full logs, like ``fw-offboard sim``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from fw_offboard.cli.options import UsageError
from fw_offboard.cli.progress import ProgressBar, note_compile

EXIT_FAILED = 1
EXIT_INTERRUPTED = 130


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def add_parser(sub: Any) -> None:
    """Add ``campaign run`` and ``campaign replay`` to the ``fw-offboard`` sub-parsers.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    camp = sub.add_parser("campaign", help="many dispersed runs, with statistics and a report")
    csub = camp.add_subparsers(dest="campaign_command", required=True)
    run = csub.add_parser("run", help="fly a campaign spec (or complete one with --resume)")
    run.add_argument("spec", type=Path, metavar="SPEC.toml", help="the campaign spec (TOML)")
    run.add_argument("--out", type=Path, required=True, metavar="DIR", help="campaign folder")
    run.add_argument("--n", type=_whole, default=None, metavar="N", help="runs (spec's n)")
    run.add_argument("--seed", type=_whole, default=None, metavar="S", help="campaign seed")
    run.add_argument(
        "--workers", type=_positive, default=None, metavar="K", help="local processes (cores)"
    )
    run.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler, tcp://HOST:8786"
    )
    run.add_argument(
        "--batch-size", type=_positive, default=None, metavar="B", help="runs per task"
    )
    run.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to reach --scheduler (default 10)",
    )
    run.add_argument("--resume", action="store_true", help="complete the campaign in --out")
    rep = csub.add_parser("replay", help="fly one run of a campaign alone, with full logs")
    rep.add_argument("dir", type=Path, metavar="DIR", help="the campaign's folder")
    rep.add_argument("run", type=_whole, metavar="RUN", help="the run's index (its row)")
    rep.add_argument("--out", type=Path, required=True, metavar="D", help="output folder")
    rep.add_argument("--no-plots", action="store_true", help="skip the PNG figures")


class _RunsBar:
    """``[###   ]  120 / 2000 runs  14.2 runs/s  132 s left`` (the rate of this call's runs)."""

    def __init__(self) -> None:
        self.start = time.monotonic()
        self.first: int | None = None  # a resume starts with some runs done
        self.bar = ProgressBar(amount=self._amount, delay_s=0.5)

    def _amount(self, done: float, total: float) -> str:
        elapsed = time.monotonic() - self.start
        rate = (done - (self.first or 0)) / elapsed if elapsed > 0 else 0.0
        left = f"{(total - done) / rate:5.0f} s left" if rate > 0 else "    ? s left"
        return f"{done:6.0f} / {total:.0f} runs  {rate:6.1f} runs/s  {left}"

    def update(self, done: int, total: int) -> None:
        if self.first is None:
            self.first = done
        self.bar(done, total, "")

    def close(self) -> None:
        self.bar.close()


def _run(args: argparse.Namespace) -> int:
    from fw_offboard.campaign.driver import CAMPAIGN_JSON, Execution, check_resume, run_campaign
    from fw_offboard.campaign.executors import CampaignError
    from fw_offboard.campaign.spec import read_spec

    if args.n is not None and args.n <= 0:
        raise UsageError(f"--n: must be a whole number of runs > 0, got {args.n}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {args.seed}")
    spec = read_spec(args.spec, n=args.n, seed=args.seed)
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if args.resume:
        spec = check_resume(spec, out, n_given=args.n is not None)
    elif (out / CAMPAIGN_JSON).exists():
        raise UsageError(f"--out {out}: already holds a campaign; --resume completes it")
    execution = Execution(args.workers, args.scheduler, args.batch_size, args.connect_timeout)
    if args.scheduler is None:  # local workers share this machine's cache
        note_compile("embedded_batch.mission_kernel")
    bar = _RunsBar()
    try:
        outcome = run_campaign(spec, out, execution, progress=bar.update)
    except CampaignError as exc:
        bar.close()
        if not out.exists():  # the scheduler could not be reached: nothing was written
            raise UsageError(str(exc)) from None
        print(f"fw-offboard: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        bar.close()
        print(
            f"fw-offboard: interrupted; finished runs kept in {out / 'results.parquet'}; "
            "--resume completes them",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    bar.close()
    _print_outcome(out, outcome)
    return 0


def _print_outcome(out: Path, outcome: Any) -> None:
    from fw_offboard.campaign.driver import read_campaign

    stats = read_campaign(out)["stats"]
    lo, hi = stats["success_rate_wilson95"]
    rate = stats["success_rate"]
    print(f"  {'runs':<22} {outcome.finished} ({outcome.flown_now} flown now)")
    print(f"  {'wall time':<22} {outcome.wall_time_s:.1f} s")
    print(f"  {'verdicts':<22} {stats['verdicts']}")
    print(f"  {'success':<22} {100 * rate:.2f} % (Wilson 95 % {100 * lo:.2f}-{100 * hi:.2f} %)")
    sink = stats["touchdown_sink_mps"]
    if sink["count"]:
        print(
            f"  {'sink p50/p95/p99':<22} "
            f"{sink['p50']:.3f} / {sink['p95']:.3f} / {sink['p99']:.3f} m/s"
        )
    print(f"  {'output':<22} {out}")


def _campaign_row(out: Path, run: int) -> dict[str, Any] | None:
    path = out / "results.parquet"
    if not path.exists():
        return None
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    rows = table.filter(pc.equal(table["run"], run)).to_pylist()
    return rows[0] if rows else None


def _replay(args: argparse.Namespace) -> int:
    from fw_offboard.campaign.batches import figures, summary_row
    from fw_offboard.campaign.driver import replay_config
    from fw_offboard.cli.embedded import EXIT_DEGRADED, fly_embedded
    from fw_offboard.cli.runs import check_out_dir, summary_table

    cfg, values = replay_config(args.dir, args.run)
    check_out_dir(args.out)
    summary, degraded = fly_embedded(cfg, args.out, plots=not args.no_plots)
    fig = figures(summary)
    print(summary_table(summary))
    print(f"  {'output':<22} {args.out}")
    row = _campaign_row(args.dir, args.run)
    if row is not None:
        mine = summary_row(fig)
        differ = sorted(k for k, v in mine.items() if k in row and row[k] != v)
        if differ:
            print(
                f"fw-offboard: warning: differs from the campaign's row: {differ}", file=sys.stderr
            )
        else:
            print(f"  {'campaign row':<22} identical ({len(mine)} figures)")
    if fig.get("end_reason") == "interrupted":
        return EXIT_INTERRUPTED
    if degraded is not None:
        print(f"fw-offboard: warning: logging degraded: {degraded}", file=sys.stderr)
        return EXIT_DEGRADED
    return 0


def run(args: argparse.Namespace) -> int:
    """Run ``campaign run`` or ``campaign replay`` as parsed; returns the exit status.

    Parameters
    ----------
    args
        The parsed ``campaign`` arguments.

    Raises
    ------
    UsageError, ConfigError, OSError
        Bad input (the caller prints the one line and exits 2, nothing written).
    """
    from fw_offboard.campaign.spec import SpecError

    try:
        if args.campaign_command == "run":
            return _run(args)
        return _replay(args)
    except SpecError as exc:
        raise UsageError(str(exc)) from None
