"""What each part may import (README, "Layout"), checked on the source: pure cores, thin
edges, pymavlink behind its adapter."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fw_offboard", "sim_plant", "hil")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def _sources():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield path.relative_to(ROOT).as_posix(), _imports(path)


SOURCES = dict(_sources())


def _offenders(rule) -> list[str]:
    return [f"{f}: {m}" for f, mods in SOURCES.items() for m in sorted(mods) if rule(f, m)]


def test_pymavlink_only_in_the_adapter():
    assert not _offenders(
        lambda f, m: m.split(".")[0] == "pymavlink" and f != "fw_offboard/mavlink/adapter.py"
    )


def test_the_product_does_not_import_the_plant_except_its_embedded_link():
    allowed = {"fw_offboard/links/embedded.py"}
    assert not _offenders(
        lambda f, m: (
            f.startswith("fw_offboard/")
            and m.split(".")[0] in ("sim_plant", "hil")
            and f not in allowed
        )
    )


@pytest.mark.parametrize("pkg", ["sim_plant", "hil"])
def test_plant_and_bridge_do_not_import_the_controller(pkg):
    banned = (
        "fw_offboard.links",
        "fw_offboard.law",
        "fw_offboard.controller",
        "fw_offboard.runner",
        "fw_offboard.guidance",
        "fw_offboard.phases",
        "fw_offboard.reference",
        "fw_offboard.cli",
        "fw_offboard.fly",
    )
    assert not _offenders(
        lambda f, m: (
            f.startswith(pkg + "/") and any(m == b or m.startswith(b + ".") for b in banned)
        )
    )
    if pkg == "sim_plant":
        assert not _offenders(lambda f, m: f.startswith("sim_plant/") and m.startswith("hil"))


PURE = [
    "fw_offboard/px4.py",
    "fw_offboard/airframe.py",
    "fw_offboard/law.py",
    "fw_offboard/reference.py",
    "fw_offboard/guidance.py",
    "fw_offboard/phases.py",
    "fw_offboard/controller.py",
    "fw_offboard/summary.py",
    "sim_plant/dynamics.py",
    "sim_plant/observe.py",
    "sim_plant/attitude_loop.py",
    "hil/sensors.py",
]
EDGES = {
    "socket",
    "select",
    "time",
    "os",
    "subprocess",
    "threading",
    "asyncio",
    "serial",
    "signal",
    "shutil",
    "tempfile",
    "pathlib",
    "io",
}


@pytest.mark.parametrize("path", PURE)
def test_pure_cores_do_no_io(path):
    bad = sorted(m for m in SOURCES[path] if m.split(".")[0] in EDGES)
    bad += sorted(m for m in SOURCES[path] if m.startswith("fw_offboard.logs"))
    assert not bad, f"{path} imports {bad}"
