"""Public API is documented: every public function, class and method of the core modules
has a docstring, and a numpydoc ``Parameters`` section, where there is one, names every
argument (in the manner of python-control's docstring test)."""

import importlib
import inspect
import re

import pytest

CORE = [
    "fw_offboard.config",
    "fw_offboard.config_sections",
    "fw_offboard.decisions",
    "fw_offboard.guidance",
    "sim_plant.wind",
    "fw_offboard.airframe",
    "fw_offboard.law",
    "fw_offboard.reference",
    "fw_offboard.guidance",
    "fw_offboard.phases",
    "fw_offboard.controller",
    "fw_offboard.runner",
    "fw_offboard.summary",
    "fw_offboard.verdict",
    "fw_offboard.records",
    "fw_offboard.state",
    "fw_offboard.links.embedded",
    "fw_offboard.mavlink.adapter",
    "fw_offboard.px4",
    "sim_plant.dynamics",
    "sim_plant.observe",
    "sim_plant.plant",
    "sim_plant.sensors",
    "sim_plant.constants",
    "fw_offboard.px4_setpoint",
    "fw_offboard.links.setpoint",
    "fw_offboard.links.telemetry",
]


def _public(module):
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj
            if inspect.isclass(obj):
                for mname, m in vars(obj).items():
                    if not mname.startswith("_") and inspect.isfunction(m):
                        yield f"{name}.{mname}", m


def _documented_params(doc: str) -> set[str] | None:
    m = re.search(r"Parameters\n\s*-+\n(.*?)(?:\n\s*\n\s*[A-Z][a-z]+\n\s*-+|\Z)", doc, re.S)
    if not m:
        return None
    names = set()
    for line in m.group(1).splitlines():
        hit = re.match(r"\s{0,8}([A-Za-z_][\w, ]*?)\s*(?::.*)?$", line)
        if hit and not line.startswith(" " * 9):
            names.update(n.strip() for n in hit.group(1).split(","))
    return names


@pytest.mark.parametrize("modname", CORE)
def test_public_api_is_documented(modname):
    module = importlib.import_module(modname)
    assert module.__doc__, f"{modname} has no module docstring"
    missing, incomplete = [], []
    for name, obj in _public(module):
        doc = inspect.getdoc(obj)
        if not doc:
            missing.append(name)
            continue
        documented = _documented_params(doc)
        if documented is not None and inspect.isfunction(obj):
            args = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
            absent = [a for a in args if a not in documented]
            if absent:
                incomplete.append(f"{name}: {absent}")
    assert not missing, f"undocumented in {modname}: {missing}"
    assert not incomplete, f"Parameters sections missing arguments in {modname}: {incomplete}"
