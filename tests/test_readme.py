"""The README's figures are the ones the benchmark scripts wrote (scripts/update-readme)."""

from __future__ import annotations

import re
import subprocess
import sys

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
