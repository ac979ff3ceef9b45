"""``fw-offboard campaign``: determinism, bad specs, Ctrl-C and --resume, replay, statistics.

Small campaigns (6-12 runs) of a landing from 5 m, about 0.1 s of CPU per run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from fw_offboard.campaign.batches import figures, fly_batch, summary_row, verdict_of
from fw_offboard.campaign.draws import run_seed_sequence, run_values
from fw_offboard.campaign.executors import run_local
from fw_offboard.campaign.spec import parse_spec
from fw_offboard.campaign.stats import wilson_interval
from fw_offboard.cli.app import main

ROOT = Path(__file__).resolve().parents[1]

SPEC = """
[campaign]
scenario = "landing"
n = 8
seed = 7
[base]
scenario.landing_alt_m = 5
[dispersions]
"truth.mass_kg" = { dist = "uniform", lo = 2.7, hi = 3.3 }
"environment.w20_mps" = { dist = "normal", mean = 1.0, sigma = 0.5, lo = 0.0, hi = 2.0 }
"reference.vtd_frac" = { dist = "choice", values = [1.1, 1.2] }
"environment.turbulence" = { dist = "choice", values = ["none", "dryden"] }
"environment.seed" = "seed"
"sensors.seed" = "seed"
"""


def _spec_file(tmp_path: Path, text: str = SPEC, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _campaign(spec: Path, out: Path, *extra: str) -> int:
    return main(["campaign", "run", str(spec), "--out", str(out), *extra])


def _table(out: Path):
    return pq.read_table(out / "results.parquet")


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The campaign flown by one worker, one run per batch."""
    tmp = tmp_path_factory.mktemp("campaign")
    out = tmp / "one"
    assert _campaign(_spec_file(tmp), out, "--workers", "1", "--batch-size", "1") == 0
    return out


def test_outputs(reference):
    t = _table(reference)
    assert t.column("run").to_pylist() == list(range(8))
    for col in ("seed", "truth.mass_kg", "environment.seed", "verdict", "touchdown_sink_mps"):
        assert col in t.column_names
    assert "wall_time_s" not in t.column_names  # the wall clock is not a result
    info = json.loads((reference / "campaign.json").read_text())
    assert info["status"] == "complete" and info["n"] == 8 and info["seed"] == 7
    stats = info["stats"]
    lo, hi = stats["success_rate_wilson95"]
    assert lo <= stats["success_rate"] <= hi
    assert set(stats["touchdown_sink_mps"]) == {"count", "p50", "p95", "p99"}
    assert info["versions"]["numpy"] == np.__version__
    page = (reference / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 3 and "src='http" not in page
    assert f"fw-offboard campaign replay {reference} 0 --out" in page


@pytest.mark.parametrize("extra", [("--workers", "2", "--batch-size", "3"), ("--workers", "2")])
def test_same_rows_for_any_workers_and_batch_size(reference, tmp_path, extra):
    out = tmp_path / "other"
    assert _campaign(_spec_file(tmp_path), out, *extra) == 0
    assert _table(out).equals(_table(reference))


def test_run_k_does_not_depend_on_n(reference, tmp_path):
    out = tmp_path / "four"
    assert _campaign(_spec_file(tmp_path), out, "--n", "4") == 0
    assert _table(out).to_pylist() == _table(reference).to_pylist()[:4]


def test_seed_sequence_is_the_spawned_child():
    for k in (0, 5, 99):
        child = np.random.SeedSequence(11).spawn(k + 1)[k]
        assert np.array_equal(run_seed_sequence(11, k).generate_state(4), child.generate_state(4))


def test_grid_covers_every_point_repeats_times():
    spec = parse_spec(
        {
            "campaign": {"scenario": "takeoff", "repeats": 2},
            "dispersions": {
                "environment.headwind_mps": {"dist": "grid", "values": [0.0, 1.0, 2.0]},
                "law.k_T": {"dist": "grid", "values": [8.0, 10.0]},
            },
        }
    )
    assert spec.n == 12
    points = Counter(tuple(run_values(spec, k).values()) for k in range(spec.n))
    assert len(points) == 6 and set(points.values()) == {2}


def test_replay_equals_the_row(reference, tmp_path, capsys):
    row = _table(reference).to_pylist()[3]
    out = tmp_path / "replay"
    assert main(["campaign", "replay", str(reference), "3", "--out", str(out)]) == 0
    assert "identical" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    fig = figures(summary)
    mine = summary_row(fig)
    assert mine == {k: row[k] for k in mine}
    assert verdict_of(fig) == row["verdict"]
    for name in ("flight.ulg", "flight.csv"):
        assert (out / name).stat().st_size > 0
    assert list(out.glob("*.png"))


BAD = {
    "unknown dispersion key": (
        SPEC + '"truth.nope" = { dist = "uniform", lo = 0, hi = 1 }\n',
        (),
        "truth.nope: unknown key",
    ),
    "unknown base key": (
        SPEC.replace("scenario.landing_alt_m = 5", "scenario.nope = 5"),
        (),
        "scenario.nope: unknown key",
    ),
    "unknown distribution": (
        SPEC + '"law.k_T" = { dist = "cauchy", lo = 0, hi = 1 }\n',
        (),
        "unknown distribution",
    ),
    "uniform lo >= hi": (
        SPEC + '"law.k_T" = { dist = "uniform", lo = 9, hi = 8 }\n',
        (),
        "lo < hi",
    ),
    "normal sigma <= 0": (
        SPEC + '"law.k_T" = { dist = "normal", mean = 9, sigma = 0 }\n',
        (),
        "sigma must be > 0",
    ),
    "value out of range": (
        SPEC + '"truth.jyy_kgm2" = { dist = "uniform", lo = -1, hi = 1 }\n',
        (),
        "truth.jyy_kgm2: must be > 0",
    ),
    "n = 0": (SPEC, ("--n", "0"), "--n: must be"),
    "n < 0 in the spec": (SPEC.replace("n = 8", "n = -3"), (), "n: must be"),
    "unreachable scheduler": (
        SPEC,
        ("--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "0.5"),
        "cannot reach the scheduler",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_is_one_line_exit_2_nothing_written(tmp_path, capsys, case):
    text, extra, message = BAD[case]
    out = tmp_path / "out"
    assert _campaign(_spec_file(tmp_path, text), out, *extra) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_refuses_a_folder_holding_a_campaign(reference, tmp_path, capsys):
    assert _campaign(_spec_file(tmp_path), reference) == 2
    assert "--resume" in capsys.readouterr().err


def test_resume_refuses_another_spec(reference, tmp_path, capsys):
    other = _spec_file(tmp_path, SPEC.replace("seed = 7", "seed = 8"))
    assert _campaign(other, reference, "--resume") == 2
    assert "another spec or seed" in capsys.readouterr().err


_real_fly_batch = fly_batch


def _dies_once(spec, runs):
    """A batch whose first attempt kills its worker process (a marker file says it did)."""
    marker = Path(os.environ["FW_CAMPAIGN_TEST_MARKER"])
    if 2 in runs and not marker.exists():
        marker.write_text("died")
        os._exit(1)
    return _real_fly_batch(spec, runs)


def test_a_dead_worker_loses_only_its_batch(tmp_path, monkeypatch):
    monkeypatch.setenv("FW_CAMPAIGN_TEST_MARKER", str(tmp_path / "died"))
    monkeypatch.setattr("fw_offboard.campaign.executors.fly_batch", _dies_once)
    spec = parse_spec(
        {"campaign": {"scenario": "takeoff", "n": 6}, "base": ["scenario.max_time_s=3"]}
    )
    got: list[int] = []
    run_local(
        spec, [[0, 1], [2, 3], [4, 5]], 2, lambda rows, _w: got.extend(r["run"] for r in rows)
    )
    assert (tmp_path / "died").exists()
    assert sorted(got) == list(range(6))  # each run once: none lost, none doubled


def test_ctrl_c_keeps_the_finished_runs_and_resume_completes_them(reference, tmp_path):
    # enough short runs that the campaign is still flying when the Ctrl-C comes (24 of
    # them once finished within the test's 50 ms polling, before the interrupt)
    n = 400
    spec = _spec_file(tmp_path, SPEC.replace("n = 8", f"n = {n}"))
    out = tmp_path / "big"
    cmd = [sys.executable, "-m", "fw_offboard.cli", "campaign", "run", str(spec), "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [*cmd, "--workers", "1", "--batch-size", "2"], env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120  # a busy laptop: waiting, not timing
        while len(list((out / "parts").glob("runs-*.parquet"))) < 2:
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    partial = _table(out)
    done = partial.num_rows
    assert 2 * 2 <= done < n
    assert partial.column("run").to_pylist() == sorted(partial.column("run").to_pylist())
    info = json.loads((out / "campaign.json").read_text())
    assert info["status"] == "interrupted" and info["finished"] == done
    first_parts = {p.name: p.stat().st_mtime_ns for p in (out / "parts").glob("runs-*")}

    resumed = subprocess.run(
        [*cmd, "--resume", "--workers", "2"], env=env, capture_output=True, text=True, timeout=120
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"{n} ({n - done} flown now)" in resumed.stdout
    full = _table(out)
    assert full.column("run").to_pylist() == list(range(n))
    for name, mtime in first_parts.items():  # the finished runs were not flown again
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    # the same rows as an uninterrupted campaign (run k does not depend on n)
    assert full.to_pylist()[:8] == _table(reference).to_pylist()


def test_a_ctrl_c_while_the_results_are_written_still_leaves_them_whole(tmp_path, monkeypatch):
    from fw_offboard.campaign.driver import Execution, run_campaign
    from fw_offboard.campaign.spec import read_spec
    from fw_offboard.campaign.store import PartStore

    merge = PartStore.merge

    def interrupted_merge(self, n=None):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C as the merge starts
        time.sleep(0.05)  # delivered (to the handler in force) before the merge goes on
        return merge(self, n)

    monkeypatch.setattr(PartStore, "merge", interrupted_merge)
    spec = read_spec(_spec_file(tmp_path, SPEC.replace("n = 8", "n = 4")))
    out = tmp_path / "c"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, out, Execution(workers=1))
    assert _table(out).column("run").to_pylist() == [0, 1, 2, 3]
    info = json.loads((out / "campaign.json").read_text())
    assert info["finished"] == 4 and info["results"] == "results.parquet"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_wilson_interval():
    lo, hi = wilson_interval(1980, 2000)  # 99 % of 2000: about +-0.45 %
    assert lo == pytest.approx(0.98457, abs=1e-4) and hi == pytest.approx(0.99358, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(10, 10)[1] == 1.0


@pytest.mark.parametrize(
    "path", sorted((ROOT / "examples" / "campaigns").glob("*.toml")), ids=lambda p: p.stem
)
def test_shipped_specs_are_valid(path):
    from fw_offboard.campaign.spec import read_spec

    spec = read_spec(path)
    assert spec.n >= 1 and spec.name == path.stem


@pytest.mark.parametrize(
    "modname",
    [
        f"fw_offboard.campaign.{m}"
        for m in ("spec", "draws", "batches", "executors", "store", "stats", "report", "driver")
    ]
    + ["fw_offboard.cli.campaign"],
)
def test_campaign_api_is_documented(modname):
    from tests import test_docstrings

    test_docstrings.test_public_api_is_documented(modname)
