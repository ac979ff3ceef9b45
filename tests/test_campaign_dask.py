"""A campaign on a real Dask cluster: ``dask scheduler`` and two ``dask worker`` processes on
loopback (free ports), giving the same ``results.parquet`` as the local process pool."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.ports import free_tcp_port

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
SPEC = """
[campaign]
scenario = "landing"
n = 10
seed = 21
[base]
scenario.landing_alt_m = 5
[dispersions]
"truth.mass_kg" = { dist = "uniform", lo = 2.7, hi = 3.3 }
"environment.headwind_mps" = { dist = "grid", values = [0.0, 1.0] }
"environment.turbulence" = { dist = "choice", values = ["none", "dryden"] }
"environment.w20_mps" = { dist = "normal", mean = 1.0, sigma = 0.5, lo = 0.0, hi = 2.0 }
"environment.seed" = "seed"
"""


def _dask() -> list[str]:
    exe = shutil.which("dask")
    return [exe] if exe else [sys.executable, "-m", "distributed.cli.dask_spec"]


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers; every process ended afterwards."""
    from distributed import Client

    port = free_tcp_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs: list[subprocess.Popen] = []
    logs = [open(tmp_path / f"dask-{i}.log", "w") for i in range(3)]  # noqa: SIM115
    try:
        procs.append(
            subprocess.Popen(
                [*_dask(), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                 "--no-dashboard"],
                env=env, stdout=logs[0], stderr=subprocess.STDOUT,
            )
        )  # fmt: skip
        for i in (1, 2):
            procs.append(
                subprocess.Popen(
                    [*_dask(), "worker", address, "--host", "127.0.0.1", "--nworkers", "1",
                     "--nthreads", "1", "--no-nanny", "--no-dashboard", "--local-directory",
                     str(tmp_path / f"w{i}")],
                    env=env, stdout=logs[i], stderr=subprocess.STDOUT,
                )
            )  # fmt: skip
        deadline = time.monotonic() + 30
        while True:
            try:
                with Client(address, timeout="2s") as client:
                    client.wait_for_workers(2, timeout=30)
                break
            except (OSError, TimeoutError):
                assert time.monotonic() < deadline, "the Dask cluster did not start"
                time.sleep(0.3)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in logs:
            f.close()


def test_dask_cluster_gives_the_local_results(cluster, tmp_path):
    from fw_offboard.cli.app import main

    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC, encoding="utf-8")
    local, remote = tmp_path / "local", tmp_path / "dask"
    assert main(["campaign", "run", str(spec), "--out", str(local), "--workers", "2"]) == 0
    args = ["campaign", "run", str(spec), "--out", str(remote), "--scheduler", cluster]
    assert main([*args, "--batch-size", "3"]) == 0
    a, b = pq.read_table(local / "results.parquet"), pq.read_table(remote / "results.parquet")
    assert a.num_rows == 10 and a.equals(b)
