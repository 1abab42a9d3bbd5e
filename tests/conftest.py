"""Shared fixtures: the paper's spec as a dict, building into a temporary folder, compiling C."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from cfgen import generate, toolchain
from cfgen import spec as specmod

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))  # the benchmark scripts double as test helpers
STRICT = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wshadow", "-Wstrict-prototypes",
          "-Wmissing-prototypes", "-Wcast-qual", "-Wundef"]
STRICT_FLOAT = STRICT + ["-Wdouble-promotion", "-Wconversion", "-Wfloat-conversion"]


@pytest.fixture
def paper_dict():
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        return copy.deepcopy(tomllib.load(fh))


@pytest.fixture
def paper_spec():
    return specmod.load(ROOT / "examples" / "paper.toml")


@pytest.fixture(scope="session")
def paper_sampled_20s():
    """The reference's sampled loop of the paper's example over 20 s (dt = 1 ms, RK4 x 10): one
    Python run (~10 s) shared by every test that needs it. Treat it as read-only."""
    from cfgen.simulation import simulate_sampled

    return simulate_sampled(specmod.load(ROOT / "examples" / "paper.toml"), 20.0)


def cc() -> str:
    """The host C compiler, by cfgen's one policy (toolchain.host_cc: $CC, else cc, else gcc)."""
    return toolchain.host_cc()


def compile_c(args: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    res = subprocess.run([cc(), *args], capture_output=True, text=True, cwd=cwd)
    assert res.returncode == 0, f"{' '.join(args)}\n{res.stdout}\n{res.stderr}"
    return res


def build(spec, tmp_path: Path) -> Path:
    out = tmp_path / spec.name
    generate.build(spec, out)
    return out


def pytest_sessionfinish(session, exitstatus):
    """In CI a skipped test is a failed test: every tool a test needs must be installed."""
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if os.environ.get("CI") and reporter is not None and reporter.stats.get("skipped"):
        session.exitstatus = 1
