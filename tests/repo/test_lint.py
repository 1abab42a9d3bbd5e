"""Lint and types are part of the test command: ruff over the tree and mypy over cfgen/, both clean.

The configuration is in pyproject.toml ([tool.ruff], [tool.mypy]); both tools come with the
`test` extra, pinned in constraints.txt.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import ROOT


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True)


def test_ruff_is_clean():
    res = run("ruff", "check", "--no-cache", ".")
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.slow
def test_mypy_is_clean():
    res = run("mypy", "--no-incremental", "--cache-dir", "/dev/null")
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.slow
def test_the_checks_can_fail(tmp_path):
    """Both tools report a planted error (so a clean result means something)."""
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\n\ndef f(x: int) -> str:\n    return x\n")
    assert run("ruff", "check", "--no-cache", "--isolated", "--select", "F", str(bad)).returncode != 0
    assert run("mypy", "--no-incremental", "--cache-dir", "/dev/null", str(bad)).returncode != 0
