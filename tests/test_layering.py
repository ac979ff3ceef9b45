"""What each part may import (README, "Layout"), checked on the source: pure cores, thin
edges, pymavlink behind its adapter, the command line on top, no import cycle."""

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
    allowed = {
        "fw_offboard/links/embedded.py",
        "fw_offboard/links/embedded_batch.py",
        "fw_offboard/links/embedded_core.py",
    }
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
    )
    assert not _offenders(
        lambda f, m: (
            f.startswith(pkg + "/")
            and m not in SHARED_CLI
            and any(m == b or m.startswith(b + ".") for b in banned)
        )
    )
    if pkg == "sim_plant":
        assert not _offenders(lambda f, m: f.startswith("sim_plant/") and m.startswith("hil"))


#: The one module of the command-line package that fw-sim and fw-hil share.
SHARED_CLI = {"fw_offboard.cli.options"}


def test_the_core_does_not_import_the_command_line():
    assert not _offenders(
        lambda f, m: (
            f.startswith("fw_offboard/")
            and not f.startswith("fw_offboard/cli/")
            and (m == "fw_offboard.cli" or m.startswith("fw_offboard.cli."))
        )
    )


def test_the_shared_cli_options_import_only_the_shared_kernel():
    allowed = {"fw_offboard.config", "fw_offboard.config_sections", "fw_offboard.mavlink.adapter"}
    project = {m for m in SOURCES["fw_offboard/cli/options.py"] if m.split(".")[0] in PACKAGES}
    assert project <= allowed


PURE = [
    "fw_offboard/px4.py",
    "fw_offboard/airframe.py",
    "fw_offboard/law.py",
    "fw_offboard/reference.py",
    "fw_offboard/guidance.py",
    "fw_offboard/phases.py",
    "fw_offboard/controller.py",
    "fw_offboard/summary.py",
    "fw_offboard/verdict.py",
    "sim_plant/dynamics.py",
    "sim_plant/observe.py",
    "sim_plant/attitude_loop.py",
    "sim_plant/plant.py",
    "sim_plant/sensors.py",
    "sim_plant/constants.py",
    "fw_offboard/px4_setpoint.py",
    "fw_offboard/config_sections.py",
    "fw_offboard/decisions.py",
    "sim_plant/wind.py",
    "sim_plant/px4_shell/setpoint_filter.py",
    "hil/sensors.py",
    "hil/bridge.py",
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


# -- the module graph ------------------------------------------------------------------------


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _project_module(name: str) -> str | None:
    """The project module an import name loads (the longest prefix that is one)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _import_nodes(tree: ast.Module, module_level: bool):
    """Import statements, without those under ``if TYPE_CHECKING:`` (never run); with
    `module_level`, also without those inside functions (run only when called)."""
    stack: list[ast.AST] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)
            continue
        if module_level and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _graph(module_level: bool) -> dict[str, set[str]]:
    """Project module -> the project modules it imports (``from a import b``: ``a.b`` when
    that is a module, else ``a``)."""
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        out: set[str] = set()
        for node in _import_nodes(ast.parse(path.read_text(encoding="utf-8")), module_level):
            if isinstance(node, ast.Import):
                targets = [_project_module(a.name) for a in node.names]
            else:
                base = node.module or ""
                if node.level:
                    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
                    for _ in range(node.level - 1):
                        pkg = pkg.rpartition(".")[0]
                    base = f"{pkg}.{base}" if base else pkg
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else _project_module(base)
                    for a in node.names
                ]
            out.update(t for t in targets if t is not None and t != name)
        graph[name] = out
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_detection_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    """No module depends on itself, even through an import inside a function."""
    assert _cycles(_graph(module_level=False)) == []


def _loaded_by(name: str, graph: dict[str, set[str]]) -> set[str]:
    """What importing `name` runs: its module-level imports and their packages, transitively."""
    seen: set[str] = set()
    todo = [name]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(graph[m])
        parent = m.rpartition(".")[0]
        if parent in MODULES:
            todo.append(parent)
    return seen


@pytest.mark.parametrize("pkg", ["sim_plant", "hil"])
def test_loading_the_plant_or_the_bridge_never_loads_the_controller(pkg):
    """Through the shared CLI options too: their package's ``__init__`` imports nothing."""
    banned = ("fw_offboard.links", "fw_offboard.law", "fw_offboard.controller")
    banned += ("fw_offboard.runner", "fw_offboard.cli.app", "fw_offboard.cli.fly")
    graph = _graph(module_level=True)
    loaded = {m for name in MODULES if name.split(".")[0] == pkg for m in _loaded_by(name, graph)}
    assert not sorted(m for m in loaded if any(m == b or m.startswith(b + ".") for b in banned))
