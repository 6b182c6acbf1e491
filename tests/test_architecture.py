"""The package's shape: no import circle, the simulator knows nothing of the learner, the core names
no simulator, and no module grows past the size of one concept."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The layers above the core that may use the simulator: the command line (``qreason sim``,
#: ``qreason bound``, ``qreason induce --collect cartpole``) and the DDPG baseline on its environment.
MAY_USE_SIM = ("qreason.cli", "qreason.baselines", "qreason.plots")
MAX_LINES = 450


def _modules() -> dict[str, Path]:
    out = {}
    for package in ("qreason", "sim"):
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = path
    return out


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """Every module of ours that ``path`` imports, at the top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and not node.level:
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                found.add(full if full in modules else node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m in modules}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(path, modules) - {name} for name, path in modules.items()}


def test_the_import_graph_has_no_circle():
    graph = _graph()
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            assert state.get(nxt) != 1, f"import circle: {' -> '.join([*path, node, nxt])}"
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])


def test_the_simulator_imports_nothing_of_the_learner():
    graph = _graph()
    reaching = {m: sorted(d for d in deps if d.split(".")[0] == "qreason")
                for m, deps in graph.items() if m.split(".")[0] == "sim"}
    assert all(not deps for deps in reaching.values()), reaching


def test_the_core_names_no_simulator():
    graph = _graph()
    core = {m: sorted(d for d in deps if d.split(".")[0] == "sim") for m, deps in graph.items()
            if m.split(".")[0] == "qreason" and not m.startswith(MAY_USE_SIM)}
    assert all(not deps for deps in core.values()), {m: d for m, d in core.items() if d}


def test_no_module_is_two_concepts_long():
    long = {name: n for name, path in _modules().items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_the_graph_sees_an_import_made_inside_a_function(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from qreason.learner import Learner\n", encoding="utf-8")
    assert _imports(module, _modules()) == {"qreason.learner"}
