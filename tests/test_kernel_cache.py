"""The compiled kernels' disk cache follows the sources: numba checks a cached kernel against
its own file only, so the cache directory is named for a digest of all of them."""

import io
from pathlib import Path

import numba

from fw_offboard.jit import _package_roots, kernels_cached, sources_digest


def _tree(root: Path, law: str) -> list[Path]:
    (root / "fw_offboard").mkdir(parents=True)
    (root / "sim_plant").mkdir()
    (root / "fw_offboard" / "law.py").write_text(law)
    (root / "sim_plant" / "dryden.py").write_text("X = 1\n")
    return [root / "fw_offboard", root / "sim_plant"]


def test_a_change_to_any_kernel_source_moves_the_cache(tmp_path):
    a = sources_digest(_tree(tmp_path / "a", "K = 10.0\n"))
    b = sources_digest(_tree(tmp_path / "b", "K = 10.0\n"))
    c = sources_digest(_tree(tmp_path / "c", "K = 11.0\n"))
    assert a == b  # same sources, wherever they are checked out
    assert a != c  # a changed constant in a callee: the compiled mission must recompile


def test_this_process_caches_under_the_digest_of_its_sources():
    roots = _package_roots()
    assert [r.name for r in roots] == ["fw_offboard", "sim_plant"]
    assert Path(numba.config.CACHE_DIR).name == f"src-{sources_digest(roots)}"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_is_told_of_the_first_compile_and_a_pipe_is_not():
    from fw_offboard.cli.progress import COMPILE_NOTE, note_compile
    from fw_offboard.controller import warm_up

    warm_up()  # compiled (or loaded) now: in the cache
    assert kernels_cached("controller_core.controller_step_values")
    assert not kernels_cached("controller_core.no_such_kernel")
    term = _Terminal()
    assert note_compile("controller_core.no_such_kernel", term)
    assert term.getvalue() == f"fw-offboard: {COMPILE_NOTE}\n"
    quiet = _Terminal()
    assert not note_compile("controller_core.controller_step_values", quiet)
    assert not quiet.getvalue()
    pipe = io.StringIO()  # not a terminal: logs and pipes stay clean
    assert not note_compile("controller_core.no_such_kernel", pipe) and not pipe.getvalue()


def test_digest_directories_unused_for_a_week_are_removed(tmp_path):
    import os
    import subprocess
    import sys
    import time

    stale, recent = tmp_path / "src-00000000deadbeef", tmp_path / "src-00000000cafef00d"
    for d in (stale, recent):
        d.mkdir()
    week = 7 * 86400
    os.utime(stale, (time.time() - week - 3600,) * 2)
    os.utime(recent, (time.time() - week + 3600,) * 2)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    code = "import numba, fw_offboard.jit; print(numba.config.CACHE_DIR)"
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    here = Path(done.stdout.strip())
    assert here.parent == tmp_path and here.name == f"src-{sources_digest(_package_roots())}"
    assert here.is_dir() and recent.is_dir() and not stale.exists()
