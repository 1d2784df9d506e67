"""The house's structure, checked: no import circle, the tick composed in one place, nodes that
only move messages (issue "One tick, built once")."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("sim_core", "msgs_py", "ros_nodes")

BUILT_ONLY_BY_THE_BUILDER = (
    "LoadSourceKernel",
    "ModelKernel",
    "PredictiveModel",
    "SyncWatchdog",
    "FidelityEstimator",
    "SetpointGuard",
    "CommandCompensator",
    "PlatformStage",
    "ModelStage",
    "SetpointStage",
)
"""The tick's stages and the rules stepped with them: constructed in sim_core.hybrid.builder
only (tests and benchmarks may build them alone). The supervisor's state machine is the
supervisor node's own (built with its callbacks)."""

BUILDER = "sim_core/hybrid/builder.py"


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def _imports(path: Path, modules: dict[str, Path]) -> Iterator[str]:
    """Every project module ``path`` imports, at load time or in a function alike."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names if alias.name in modules)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            submodules = [f"{node.module}.{a.name}" for a in node.names]
            found = [name for name in submodules if name in modules]
            yield from found
            # names from the module itself (not only its submodules: ``import a.b`` runs
            # a/__init__ too, and counts as an import of a.b alone)
            if node.module in modules and len(found) < len(submodules):
                yield node.module


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_circle_finder_sees_a_circle() -> None:
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle() -> None:
    """Counting the imports inside functions too (an import moved into a function to dodge a
    circle is still one)."""
    modules = _modules()
    graph = {name: set(_imports(path, modules)) - {name} for name, path in modules.items()}
    assert _circles(graph) == []


def _constructions(path: Path) -> Iterator[tuple[str, int]]:
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            if name in BUILT_ONLY_BY_THE_BUILDER:
                yield name, node.lineno


def test_the_tick_is_built_by_the_builder_alone() -> None:
    """The stages, the synchronisation watchdog and the fidelity estimator are constructed in
    one module: HybridLoop, the nodes and the replay take them from it."""
    elsewhere = [
        f"{path.relative_to(REPO)}:{line} {name}("
        for package in PACKAGES
        for path in (REPO / package).rglob("*.py")
        if path.relative_to(REPO).as_posix() != BUILDER
        for name, line in _constructions(path)
    ]
    assert elsewhere == []
    built = {name for name, _ in _constructions(REPO / BUILDER)}
    assert built == set(BUILT_ONLY_BY_THE_BUILDER), built


def test_the_step_sequences_live_in_one_module_each() -> None:
    """The setpoint sequence (a refused or dropped target, the guard, then the command stage) and
    the model sequence (model, injected heave, watchdog, fidelity, latch) are written once: the
    injected faults they apply are read in those modules and nowhere else."""
    found: dict[str, set[str]] = {"target_dropped": set(), "target_heave": set()}
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                    if node.func.attr in found:
                        found[node.func.attr].add(path.relative_to(REPO).as_posix())
    assert found["target_dropped"] == {"sim_core/hybrid/setpoint_stage.py"}, found
    assert found["target_heave"] == {"sim_core/hybrid/model_stage.py"}, found


def test_nodes_hold_no_stubs() -> None:
    """Nodes are composed, not inheritance pairs with stubs to fill in."""
    stubs = [
        str(path.relative_to(REPO))
        for path in (REPO / "ros_nodes").rglob("*.py")
        if "NotImplementedError" in path.read_text(encoding="utf-8")
    ]
    assert stubs == []


def test_the_stages_have_one_name_for_the_period() -> None:
    """``period_s`` everywhere in the stages and the rules: never ``dt`` or ``period`` alone."""
    offenders = []
    for folder in ("sim_core/loop", "sim_core/run", "sim_core/hybrid"):
        for path in (REPO / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.FunctionDef) and node.name == "__init__":
                    names = {a.arg for a in node.args.args + node.args.kwonlyargs}
                    if names & {"dt", "period", "period_ms"}:
                        offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
                if isinstance(node, ast.Attribute) and node.attr in ("dt", "_dt", "_period_s"):
                    if isinstance(node.value, ast.Name) and node.value.id == "self":
                        offenders.append(f"{path.relative_to(REPO)}:{node.lineno} self.{node.attr}")
    assert offenders == []


def test_every_module_imports() -> None:
    """A module moved or renamed leaves no import behind (mypy skips missing modules)."""
    import importlib

    failed = []
    for name in sorted(_modules()):
        if name.startswith("ros_nodes"):
            continue  # rclpy's bootstrap; the ROS tests import the nodes they start
        try:
            importlib.import_module(name)
        except ImportError as error:
            failed.append(f"{name}: {error}")
    assert failed == []
