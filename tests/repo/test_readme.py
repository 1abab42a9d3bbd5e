"""The README's figures are the ones the benchmark scripts wrote (scripts/update-readme)."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib

import pytest
from conftest import ROOT

from cfgen.plan import plan


def test_readme_tables_match_benchmark_results():
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "update-readme"), "--check"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_readme_starts_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    cmds = re.findall(r"^    (scripts/setup && .+)$", text, re.M)
    assert cmds[:2] == [
        "scripts/setup && .venv/bin/cfgen build --order 3 --target cortex-m4 "
        "&& .venv/bin/cfgen verify generated/order3",
        "scripts/setup && .venv/bin/python -m pytest -q",
    ]
    assert ".venv/bin/python -m pytest -q" in (ROOT / ".ci" / "run").read_text()


def test_readme_lists_the_packages_scripts_setup_installs():
    """Issue #18: the README's list omitted clang, cppcheck and valgrind."""
    setup = (ROOT / "scripts" / "setup").read_text()
    array = re.search(r"^packages=\(([^)]*)\)$", setup, re.M)
    assert array, "scripts/setup has no packages=(...) line"
    readme = " ".join((ROOT / "README.md").read_text().split())
    listed = re.search(r"`scripts/setup` installs what is missing \(Debian packages: ([^;]*);", readme)
    assert listed, "the README no longer says what scripts/setup installs"
    assert listed.group(1).split(", ") == array.group(1).split()
    header = setup.split("set -euo pipefail", 1)[0]  # the comment that says what it installs
    assert [p for p in array.group(1).split() if not re.search(rf"[ (]{re.escape(p)}\b", header)] == []


def test_readme_documents_every_initial_key_and_its_example_is_read_as_stated():
    """Issue #18: the format of [initial] z was written down only in cfgen/spec/schema.py and layout.py."""
    from cfgen import spec as specmod

    text = (ROOT / "README.md").read_text()
    table = re.findall(r"^\| `(\w+)` \| ", text.split("`[initial]` gives", 1)[-1].split("<!--", 1)[0], re.M)
    assert table == list(specmod.keys(specmod.Initial))
    block = re.search(r"<!-- initial-example -->\n```toml\n(.*?)```", text, re.S)
    assert block, "the README's [initial] example is gone"
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    d.update(tomllib.loads(block.group(1)))
    sp = specmod.from_dict(d)
    assert sp.initial.x == (0.5, 0.0) and sp.initial.z == ((0.5, 0.0), (0.0, 0.0))
    assert plan.layout_of(sp).initial(sp) == [0.5, 0, 0, 0, 0, 0, 0, 1, 0.5]  # z, phi (n + 1), theta


# -- The C API section: both forms of NAME_step (issue #18: a tuned spec's reference = "exact") ---

STUBS = """#include "paper.h"
void SysTick_Handler(void);
static void read_sensors(paper_real x[PAPER_N]) { int i; for (i = 0; i < PAPER_N; i++) { x[i] = 0; } }
static void write_actuator(paper_real u) { (void)u; }
static void count_refused_sample(void) { }
"""
REFERENCE = {"filter": "static paper_real reference(paper_real t) { return t; }\n",
             "exact": "static void reference(paper_real t, paper_real r[PAPER_NR]) { r[0] = t; r[1] = 1; }\n"}


def readme_interrupt_examples() -> dict[str, str]:
    """The README's timer-interrupt examples by the form of NAME_step they call (PAPER_NR: "exact")."""
    blocks = re.findall(r"```c\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    found = [b for b in blocks if "void SysTick_Handler(void)" in b]
    return {("exact" if "PAPER_NR" in b else "filter"): b for b in found} if len(found) == 2 else {}


def paper_folder(tmp_path, reference: str):
    from cfgen import generate
    from cfgen import spec as specmod

    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["design"] = {"reference": reference}
    out = tmp_path / reference
    generate.build(specmod.from_dict(d), out)
    return out


@pytest.mark.parametrize("reference", ["filter", "exact"])
def test_readme_interrupt_example_compiles_for_both_forms_of_step(tmp_path, reference):
    from conftest import STRICT, compile_c

    examples = readme_interrupt_examples()
    assert sorted(examples) == ["exact", "filter"], "the README must show the interrupt for both forms"
    folder = paper_folder(tmp_path, reference)
    body = examples[reference].replace('#include "paper.h"\n', "")
    (tmp_path / "isr.c").write_text(STUBS + REFERENCE[reference] + body)
    compile_c([*STRICT, f"-I{folder}", "-c", "isr.c"], cwd=tmp_path)


@pytest.mark.parametrize("reference", ["filter", "exact"])
def test_readme_api_prototypes_are_the_header_s(tmp_path, reference):
    text = (ROOT / "README.md").read_text()
    api = re.search(r"## The C API\n.*?```c\n(.*?)```", text, re.S)
    assert api
    header = " ".join((paper_folder(tmp_path, reference) / "paper.h").read_text().split())
    wanted = "const NAME_real r[NAME_NR]" if reference == "exact" else "NAME_real y_r,"
    protos = [p for p in re.findall(r"^NAME_status NAME_(?:output|step)\(.*?;", api.group(1), re.M) if wanted in p]
    assert len(protos) == 2, protos
    for p in protos:
        assert p.replace("NAME_N", "PAPER_N").replace("NAME", "paper") in header
