"""The package's layers (docs/architecture.md): every import points down, function-level imports included
(import-linter's ``layers`` contract in pyproject.toml), and no two modules import each other in a loop."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "rrc_drake"


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """module → the project's modules it imports anywhere in its file (``from a import b`` counts as an
    import of ``a.b`` where that is a module)."""
    modules = _modules()

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names = [f"{node.module}.{a.name}" for a in node.names]
            else:
                continue
            for name in names:
                target = resolve(name) if name.startswith("rrc_drake") else None
                if target and target != module:
                    graph[module].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_the_cycle_finder_finds_one():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_import_points_down_the_layers():
    lint = Path(sys.executable).with_name("lint-imports")
    done = subprocess.run([str(lint)], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "KEPT" in done.stdout


def test_light_modules_load_no_drake():
    """A sweep's parent process and the YAML checks import no Drake (its libraries cost about 250 MB of
    resident memory): the package faces (rrc_drake.scenario, .checks, .simulation) import lazily."""
    code = (
        "import sys; import rrc_drake.sweep.engine, rrc_drake.sweep.spec, rrc_drake.scenario.strict_yaml, "
        "rrc_drake.metrics, rrc_drake.console; "
        "from rrc_drake.scenario import strict_yaml; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'pydrake'))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout


def test_the_package_faces_hand_out_their_names():
    from rrc_drake.checks import LoadChecked
    from rrc_drake.checks import input as checks_input
    from rrc_drake.scenario import LoadScenario, Scenario, ScenarioError
    from rrc_drake.simulation import simulate_closed_loop

    assert LoadChecked is checks_input.LoadChecked
    assert LoadScenario.__module__ == "rrc_drake.scenario.loading" and Scenario.__name__ == "Scenario"
    assert issubclass(ScenarioError, ValueError) and callable(simulate_closed_loop)
