"""The compiled kernels' disk cache follows the sources: numba checks a cached kernel against
its own file only, so the cache directory is named for a digest of all of them."""

from pathlib import Path

import numba

from fw_offboard.jit import _package_roots, sources_digest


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
