"""The README's figures are the ones the benchmark scripts wrote (scripts/update-readme)."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib

from conftest import ROOT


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


def test_readme_documents_every_initial_key_and_its_example_is_read_as_stated():
    """Issue #18: the format of [initial] z was written down only in cfgen/spec.py and layout.py."""
    from cfgen import designs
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
    assert designs.layout(sp).initial(sp) == [0.5, 0, 0, 0, 0, 0, 0, 1, 0.5]  # z, phi (n + 1), theta
