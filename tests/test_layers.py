"""Every import in ``src/fieldplan`` runs one way: no module imports itself through others, and
no import climbs the layer order the README's Layout section gives.

The graph is read from the source (``ast``), so an import inside a function or under
``if TYPE_CHECKING:`` counts as much as one at the top: laziness may save time, never hide a
circle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "fieldplan"
README = REPO / "README.md"
#: The compiled core has no source here; it imports nothing of fieldplan.
EXTENSIONS = ("fieldplan._core",)


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The fieldplan modules ``name`` (at ``path``) imports, wherever the import statement is."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "fieldplan")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "fieldplan":
                continue
            for alias in node.names:  # `from . import plots` imports a module, `from .x import f` one name
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in known else target)
    return out


def import_graph() -> dict[str, set[str]]:
    found = modules()
    known = set(found) | set(EXTENSIONS)
    graph = {name: imports(name, path, known) - {name} for name, path in found.items()}
    for ext in EXTENSIONS:
        graph[ext] = set()
    unknown = {(a, b) for a, targets in graph.items() for b in targets if b not in known}
    assert not unknown, f"imports of modules that do not exist: {sorted(unknown)}"
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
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


def documented_layers() -> list[set[str]]:
    """The layer order of the README's Layout section, lowest first: the one line of the form
    ``app -> ... -> errors | _core`` (``|`` joins layers that do not import each other)."""
    layout = README.read_text(encoding="utf-8").split("## Layout", 1)[1]
    lines = [ln.strip() for ln in layout.splitlines() if re.fullmatch(r"\s*[\w|]+( -> [\w| ]+)+", ln)]
    assert len(lines) == 1, f"the Layout section should give the layer order in one line, found {lines}"
    return [{u.strip() for u in layer.split("|")} for layer in reversed(lines[0].split(" -> "))]


def unit(module: str) -> str:
    """The layer unit of a module: its sub-package or top-level module; ``fieldplan`` for the
    package's own ``__init__`` (the public surface)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def test_no_module_imports_itself_through_others():
    assert cycles(import_graph()) == []


def test_every_import_goes_down_the_documented_layers():
    layers = documented_layers()
    rank = {u: i for i, layer in enumerate(layers) for u in layer}
    graph = import_graph()
    missing = sorted({unit(m) for m in graph} - set(rank))
    assert not missing, f"sub-packages or modules the README's layer order leaves out: {missing}"
    upward = sorted(
        f"{a} -> {b}"
        for a, targets in graph.items()
        for b in targets
        if unit(a) != unit(b) and rank[unit(b)] >= rank[unit(a)]
    )
    assert upward == [], f"imports against the layer order (or between layers of one level): {upward}"


def test_the_reader_sees_lazy_and_typing_imports(tmp_path):
    """Imports in functions and under TYPE_CHECKING count, relative and absolute, and a circle
    of three modules is one component."""
    source = tmp_path / "model.py"
    source.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from .kinematics import Kinematics\n"
        "def f():\n    from .. import errors\n    import fieldplan.geometry.scene\n"
    )
    known = {"fieldplan.robot.kinematics", "fieldplan.errors", "fieldplan.geometry.scene"}
    assert imports("fieldplan.robot.model", source, known) == known
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
