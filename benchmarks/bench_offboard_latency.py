"""Offboard loop benchmark: setpoint rate sustained and telemetry -> setpoint latency.

Starts a peer on loopback (``fw-sim`` when it runs, else the fake PX4 peer of the tests, in
its own process), then for each nominal rate (autopilot clock, peer at --speed, 1 by
default) connects a :class:`~fw_offboard.links.mavlink.MavlinkLink`, arms, switches to
OFFBOARD and flies the take-off with the one runner for --duration autopilot seconds:

- rate: setpoints sent by the runner / autopilot time spanned (and per wall second);
  "sustained" when >= 95 % of nominal;
- latency: wall time from decoding the telemetry message that completed a state to having
  written the SET_ATTITUDE_TARGET computed from it (p50 / p99 / max, ms).

    python benchmarks/bench_offboard_latency.py [--rates 50 100 200 400] [--duration 8] [--pin]

``--pin`` puts the peer on a CPU of its own (see :func:`pin_apart`).
"""

from __future__ import annotations

import argparse
import gc
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fw_offboard.config import load_config  # noqa: E402
from fw_offboard.controller import warm_up  # noqa: E402
from fw_offboard.links import LinkLost  # noqa: E402
from fw_offboard.links.mavlink import LatencyRecorder, LinkOptions, MavlinkLink  # noqa: E402
from fw_offboard.runner import run  # noqa: E402


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass(frozen=True, slots=True)
class BenchRow:
    peer: str
    nominal_hz: float
    measured_hz: float
    wall_hz: float
    p50_ms: float
    p99_ms: float
    max_ms: float
    samples: int
    note: str


def start_peer(
    kind: str, port: int, speed: float, physics_dt_s: float = 0.005
) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if kind in ("auto", "fw-sim"):
        listen = free_udp_port()
        cmd = [
            sys.executable,
            "-m",
            "sim_plant.cli",
            "--listen",
            f"127.0.0.1:{listen}",
            "--target",
            f"127.0.0.1:{port}",
            "--scenario",
            "takeoff",
            "--speed",
            str(speed),
            "--set",
            f"sim.physics_dt_s={physics_dt_s}",
        ]
        p = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        time.sleep(0.8)
        if p.poll() is None:
            return p, "fw-sim"
        err = p.stderr.read().decode(errors="replace").strip() if p.stderr else ""
        if kind == "fw-sim":
            raise SystemExit(f"fw-sim did not start: {err}")
        print(
            f"(fw-sim not usable: {err.splitlines()[-1] if err else 'exited'}; "
            "using the fake peer)",
            file=sys.stderr,
        )
    cmd = [
        sys.executable,
        str(ROOT / "tests" / "fly_fake_autopilot.py"),
        "--target",
        f"127.0.0.1:{port}",
        "--speed",
        str(speed),
        "--scenario",
        "takeoff",
        "--physics-dt",
        str(physics_dt_s),
    ]
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL), "fake"


def pin_apart(peer_pid: int) -> str:
    """The peer on the last CPU, this process on the others (``--pin``); what was done.

    On a machine with few cores both processes otherwise share them, and the scheduler may
    run the peer's reply to a setpoint inside this process's ``sendto`` (wake-up
    preemption), so the peer's own computing time is counted as this loop's latency.
    """
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return "one CPU: not pinned"
    os.sched_setaffinity(peer_pid, {cpus[-1]})
    os.sched_setaffinity(0, set(cpus[:-1]))
    return f"peer on CPU {cpus[-1]}, loop on {cpus[:-1]}"


def bench_one(
    kind: str, rate_hz: float, speed: float, duration_s: float, pin: bool = False
) -> BenchRow:
    port = free_udp_port()
    peer, name = start_peer(kind, port, speed, min(0.005, 0.5 / rate_hz))
    cpus = os.sched_getaffinity(0)
    if pin:
        print(f"  {pin_apart(peer.pid)}", file=sys.stderr)
    try:
        cfg = load_config(sets=["scenario.name=takeoff"])
        cfg = replace(
            cfg,
            scenario=replace(cfg.scenario, max_time_s=duration_s),
            setpoint=replace(cfg.setpoint, rate_hz=rate_hz),
        )
        warm_up()  # as fw-offboard fly does before it opens the link
        link = MavlinkLink(cfg, f"udpin:127.0.0.1:{port}", options=LinkOptions())
        try:
            link.connect()
            link.start()
            gc.freeze()  # as fw-offboard fly does
            rec = LatencyRecorder()
            link.latency = rec
            n0 = link.stats.setpoints_sent
            t0_ms = link._ap_now_ms
            w0 = time.perf_counter()
            note = ""
            try:
                r = run(cfg, link)
                note = "" if r.reason == "time limit reached" else r.reason
            except LinkLost as exc:  # pragma: no cover - reported
                note = str(exc)
            wall = time.perf_counter() - w0
            n = link.stats.setpoints_sent - n0
            span_s = ((link.stats.last_setpoint_time_ms or t0_ms) - t0_ms) * 1e-3
            measured = n / span_s if span_s > 0 else float("nan")
            if link.lost_reason:
                note = link.lost_reason
            return BenchRow(
                name,
                rate_hz,
                measured,
                n / wall,
                rec.percentile_ms(50),
                rec.percentile_ms(99),
                rec.percentile_ms(100),
                len(rec.samples_ns),
                note,
            )
        finally:
            link.close()
    finally:
        os.sched_setaffinity(0, cpus)
        peer.kill()
        peer.wait(timeout=5)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+", default=[50, 100, 200, 400])
    ap.add_argument("--duration", type=float, default=8.0, help="autopilot seconds per rate")
    ap.add_argument("--speed", type=float, default=1.0, help="peer speed factor")
    ap.add_argument("--peer", choices=("auto", "fw-sim", "fake"), default="auto")
    ap.add_argument(
        "--pin", action="store_true", help="the peer on its own CPU, apart from this loop (Linux)"
    )
    a = ap.parse_args(argv)
    rows = [bench_one(a.peer, r, a.speed, a.duration, a.pin) for r in a.rates]
    pinned = ", peer pinned apart" if a.pin else ""
    print(f"offboard loop on loopback, peer speed {a.speed:g}x, {a.duration:g} s per rate{pinned}")
    print(
        f"{'peer':<7} {'nominal':>8} {'measured':>9} {'per wall':>9} {'sustained':>9} "
        f"{'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'n':>6}  note"
    )
    best = None
    for r in rows:
        ok = r.measured_hz >= 0.95 * r.nominal_hz and not r.note
        best = r.nominal_hz if ok else best
        print(
            f"{r.peer:<7} {r.nominal_hz:>8.0f} {r.measured_hz:>9.1f} {r.wall_hz:>9.1f} "
            f"{'yes' if ok else 'no':>9} {r.p50_ms:>7.3f} {r.p99_ms:>7.3f} {r.max_ms:>7.3f} "
            f"{r.samples:>6}  {r.note}"
        )
    print(f"highest sustained rate: {best:g} Hz" if best else "no rate sustained")
    return 0


if __name__ == "__main__":
    sys.exit(main())
