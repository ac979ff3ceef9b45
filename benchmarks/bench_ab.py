"""Paired speed of two checkouts of this project on the campaign's compiled missions.

On a shared machine the speed drifts by tens of percent from one minute to the next (this
project's 2-core test machine: the same code at 3.4 ms or 5.4 ms a run), so two versions
timed one after the other compare the minutes more than the code. This keeps one worker
process per checkout, each with its own kernels, warmed up, and has them fly the same block
of ``bench_campaign.py``'s dispersed demo missions in turn, never at once, swapping who
goes first each round. Each round's ratio B/A is then taken within a few seconds.

Reported: each side's median CPU time per simulated physics step (the batch's
``fly_batch``, its Python included, over the steps it flew), and the ratio B/A: its median,
and its mean with a 95 % interval (1.96 standard errors over the rounds). Below 1, B is
faster.

Run: ``python benchmarks/bench_ab.py A_DIR B_DIR [--rounds 20] [--runs 100]``, each DIR a
checkout of this project (e.g. ``git worktree add /tmp/old COMMIT`` for an older commit);
the first flight in a checkout compiles its kernels (numba caches them).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def serve(tree: Path) -> int:
    """Worker: fly the next N missions of the checkout ``tree`` for each line ``N`` read;
    answer with the CPU seconds and the physics steps flown."""
    sys.path[:0] = [str(tree), str(tree / "benchmarks")]
    from bench_campaign import SPEC  # the checkout's own benchmark missions

    from fw_offboard.campaign.batches import fly_batch
    from fw_offboard.campaign.spec import base_config, parse_spec

    spec = parse_spec(SPEC, n=10**7)
    dt_s = base_config(spec).sim.physics_dt_s  # the missions' physics step
    fly_batch(spec, range(2))  # compiles, or loads from numba's cache
    print("ready", flush=True)
    k = 0
    for line in sys.stdin:
        n = int(line)
        t0 = time.process_time()
        rows, _wall = fly_batch(spec, range(k, k + n))
        cpu = time.process_time() - t0
        k += n
        steps = sum(float(r["sim_time_s"]) for r in rows) / dt_s
        print(f"{cpu} {steps}", flush=True)
    return 0


class _Side:
    """One checkout's worker process."""

    def __init__(self, tree: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(tree))
        self.tree = tree
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--serve", str(tree)],
            cwd=tree,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        self._expect_line("ready")

    def _expect_line(self, what: str) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"{self.tree}: its worker ended before '{what}' (see above)")
        return line.strip()

    def fly(self, runs: int) -> float:
        """CPU nanoseconds per physics step of the next ``runs`` missions."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(f"{runs}\n")
        self.proc.stdin.flush()
        cpu, steps = (float(v) for v in self._expect_line("a result").split())
        return cpu / steps * 1e9

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _checkout(path: str) -> Path:
    tree = Path(path).resolve()
    if not (tree / "fw_offboard").is_dir() or not (tree / "benchmarks").is_dir():
        raise SystemExit(f"bench_ab: {path}: not a checkout of fw-offboard (no fw_offboard/)")
    return tree


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "--serve":
        return serve(Path(sys.argv[2]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="checkout A (the reference)")
    ap.add_argument("b", help="checkout B")
    ap.add_argument("--rounds", type=int, default=20, help="alternations (default 20)")
    ap.add_argument("--runs", type=int, default=100, help="missions per turn (default 100)")
    args = ap.parse_args()
    if args.rounds < 2 or args.runs < 1:
        ap.error("--rounds must be >= 2 and --runs >= 1")
    a_tree, b_tree = _checkout(args.a), _checkout(args.b)
    sides: list[_Side] = []
    try:
        sides = [_Side(a_tree), _Side(b_tree)]
        a_ns: list[float] = []
        b_ns: list[float] = []
        for r in range(args.rounds):
            if r % 2 == 0:
                a_ns.append(sides[0].fly(args.runs))
                b_ns.append(sides[1].fly(args.runs))
            else:
                b_ns.append(sides[1].fly(args.runs))
                a_ns.append(sides[0].fly(args.runs))
            print(f"  round {r + 1:>3}: A {a_ns[-1]:6.0f}  B {b_ns[-1]:6.0f} ns/step", flush=True)
    finally:
        for s in sides:
            s.close()
    ratios = [b / a for a, b in zip(a_ns, b_ns, strict=True)]
    mean = statistics.fmean(ratios)
    half = 1.96 * statistics.stdev(ratios) / math.sqrt(len(ratios))
    print(f"A {a_tree}: median {statistics.median(a_ns):.0f} ns a physics step")
    print(f"B {b_tree}: median {statistics.median(b_ns):.0f} ns a physics step")
    print(
        f"B/A: median {statistics.median(ratios):.4f}, mean {mean:.4f} "
        f"({mean - half:.4f}-{mean + half:.4f}, 95 %; {args.rounds} rounds of {args.runs} "
        "missions each)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
