"""No import cycles in cfgen: the module import graph of cfgen/**/*.py, read from the source
(every import statement, lazy imports inside functions and TYPE_CHECKING blocks included), is
acyclic. Stronger than importing each module first in a fresh interpreter, which finds only the
cycles that leave a name half-defined at the time it is used."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "cfgen"


def module_sources(root: Path = PACKAGE) -> dict[str, str]:
    """{dotted module name: source} of every .py file of the package."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path.read_text()
    return out


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def import_graph(sources: dict[str, str]) -> dict[str, set[str]]:
    """{module: the package modules it imports}, from every import statement anywhere in its source.

    `from X import y` counts X and, if it is a module, X.y; importing X also imports the packages
    above it, except those above the importing module (they are already being imported)."""
    graph: dict[str, set[str]] = {m: set() for m in sources}
    for mod, src in sources.items():
        is_package = any(other.startswith(mod + ".") for other in sources)
        here = mod if is_package else mod.rpartition(".")[0]
        found: set[str] = set()
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                    base_name = ".".join(base + ([node.module] if node.module else []))
                else:
                    base_name = node.module or ""
                found.add(base_name)
                found.update(f"{base_name}.{a.name}" for a in node.names)
        own = set(_ancestors(mod))
        for name in found:
            if name in sources and name not in own:  # a module's own packages are being imported already
                graph[mod].add(name)
                graph[mod].update(a for a in _ancestors(name) if a in sources and a not in own and a != mod)
        graph[mod].discard(mod)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as a list of modules (first == last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (cycle := visit(n)):
                return cycle
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


def test_the_checker_finds_a_lazy_cycle():
    sources = {"p": "", "p.a": "from . import b\n", "p.b": "def f():\n    from .a import x\n", "p.c": "import p.a\n",
               "p.s": "", "p.s.t": "from ..c import y\n", "p.s.u": "from .t import z\n"}
    graph = import_graph(sources)
    assert graph["p.s.u"] == {"p.s.t"} and graph["p.s.t"] == {"p.c"} and graph["p.c"] == {"p.a"}
    assert find_cycle(graph) == ["p.a", "p.b", "p.a"]
    sources["p.b"] = ""
    assert find_cycle(import_graph(sources)) is None


@pytest.mark.slow
def test_no_import_cycles():
    sources = module_sources()
    graph = import_graph(sources)
    assert {"cfgen.codegen.render", "cfgen.targets", "cfgen.targets.cortex_m4", "cfgen.app.plots"} <= set(graph)
    assert "cfgen.targets.base" in graph["cfgen.codegen.render"]  # the edges are really read
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])
