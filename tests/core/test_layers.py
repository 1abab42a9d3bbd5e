"""The stages of cfgen, read from the source: every module of cfgen/STAGE/ imports only its own stage
and the stages below it (docs/architecture.md draws them), the oracle and the design stage never
import each other (their agreement is what the tests prove), and the import graph stays shallow.
Every import statement counts, lazy imports inside functions and TYPE_CHECKING blocks included."""

from __future__ import annotations

import functools

from test_imports import import_graph, module_sources

# low -> high; a stage may import its own modules and those of the stages before it
STAGES = ("core", "numerics", "spec", "plan", "targets", "design", "oracle", "family", "codegen", "verify", "campaign",
          "tune", "generate", "app", "__main__")
APART = {("oracle", "design"), ("design", "oracle")}  # (importer, imported): never, whatever the order
# the longest import chain, in modules (a package's __init__ counts as one); issue #19 asked for 10:
# docs/architecture.md says why 13 is what the stages allow while cfgen.spec re-exports its reader
MAX_LEVELS = 13


def stage_of(module: str) -> str:
    """cfgen.spec.expr -> "spec"; cfgen.generate -> "generate"; the root package "cfgen" -> "" (below all)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def rank(stage: str) -> int:
    return -1 if stage == "" else STAGES.index(stage)


def violations(graph: dict[str, set[str]]) -> list[str]:
    out = []
    for mod, deps in sorted(graph.items()):
        s = stage_of(mod)
        for dep in sorted(deps):
            d = stage_of(dep)
            if rank(d) > rank(s):
                out.append(f"{mod} ({s}) imports {dep} ({d}), a higher stage")
            elif (s, d) in APART:
                out.append(f"{mod} ({s}) imports {dep} ({d}): the {s} stage is written apart from the {d} stage")
    return out


def levels(graph: dict[str, set[str]]) -> dict[str, int]:
    """Each module's level: 1 + the highest level among what it imports (1: imports nothing of cfgen)."""
    @functools.cache
    def level(m: str) -> int:
        return 1 + max((level(n) for n in graph[m]), default=0)
    return {m: level(m) for m in graph}


def test_every_module_is_in_a_stage():
    sources = module_sources()
    unknown = sorted(m for m in sources if stage_of(m) not in STAGES and stage_of(m) != "")
    assert not unknown, f"modules outside the stages of docs/architecture.md: {unknown}"


def test_no_stage_imports_a_higher_one_and_oracle_and_design_stay_apart():
    bad = violations(import_graph(module_sources()))
    assert not bad, "\n".join(bad)


def test_the_layer_rule_catches_an_upward_import():
    """The check itself: a spec module importing the design stage, and the oracle importing design, fail."""
    graph = {"cfgen.spec.x": {"cfgen.design.y"}, "cfgen.oracle.z": {"cfgen.design.y"}, "cfgen.design.y": set(),
             "cfgen.app.w": {"cfgen.core.v"}, "cfgen.core.v": set()}
    assert violations(graph) == [
        "cfgen.oracle.z (oracle) imports cfgen.design.y (design): the oracle stage is written apart from the design "
        "stage",
        "cfgen.spec.x (spec) imports cfgen.design.y (design), a higher stage"]


def test_the_import_graph_is_shallow():
    lv = levels(import_graph(module_sources()))
    deepest = max(lv.values())
    chain = sorted(m for m in lv if lv[m] == deepest)
    assert deepest <= MAX_LEVELS, f"{deepest} import levels (at most {MAX_LEVELS}): {chain}"


def test_every_package_is_in_the_wheel():
    """pyproject's package list names every package of cfgen (a new stage left out installs without it)."""
    import tomllib

    from test_imports import ROOT

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    packages = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "cfgen").rglob("__init__.py")}
    assert packages <= listed, f"not in pyproject.toml's packages: {sorted(packages - listed)}"
