"""A real install: the wheel carries the templates, and cfgen works from it outside the checkout.

scripts/check-install builds the wheel from a copy of the sources, checks that it holds every
file of templates/ (as cfgen/templates/), installs it non-editable into a fresh venv and runs
`cfgen build --order 3 --target cortex-m4`, `cfgen verify` and a Cortex-M image link from a
scratch folder. Here the venv borrows this venv's dependencies (offline, seconds); .ci/run
also runs it with the dependencies installed from the package index.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import ROOT


@pytest.mark.slow
def test_the_wheel_installs_and_works_outside_the_checkout(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "check-install"), "--reuse-deps"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "the wheel carries templates/ as cfgen/templates/" in res.stdout
    assert "verdict: PASS" in res.stdout and "linked " in res.stdout and "check-install: OK" in res.stdout
