"""Shared fixtures: the paper's spec as a dict, building into a temporary folder, compiling C."""

from __future__ import annotations

import copy
import fcntl
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core import toolchain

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


def shared(tmp_path_factory: pytest.TempPathFactory, key: str, make: Callable[[], Any]) -> Any:
    """make(), computed once per test run by whichever pytest-xdist worker asks first (a file lock
    in the run's temporary folder, which the workers share), pickled there for the others.
    `key` names what make computes (it must not depend on anything else)."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared"
    root.mkdir(exist_ok=True)
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = root / f"{key}.pickle"
        if done.is_file():
            return pickle.loads(done.read_bytes())
        value = make()
        done.with_suffix(".tmp").write_bytes(pickle.dumps(value))
        done.with_suffix(".tmp").replace(done)
        return value


@pytest.fixture(scope="session")
def paper_sampled_20s(tmp_path_factory):
    """The reference's sampled loop of the paper's example over 20 s (dt = 1 ms, RK4 x 10): one
    Python run (~10 s) shared by every test (and xdist worker) that needs it. Treat it as read-only."""
    from cfgen.oracle.simulation import simulate_sampled

    return shared(tmp_path_factory, "paper_sampled_20s",
                  lambda: simulate_sampled(specmod.load(ROOT / "examples" / "paper.toml"), 20.0))


def prefix(run, duration: float):
    """The first `duration` seconds of a sampled run that did not diverge: the same arrays, bit for
    bit, as a run of that duration (the loop is deterministic, and row k depends on rows < k only)."""
    from cfgen.oracle.simulation import Trajectory

    assert not run.diverged
    k = int(round(duration / float(run.t[1] - run.t[0]))) + 1
    assert k <= len(run.t)
    return Trajectory(run.t[:k], run.x[:k], run.state[:k], run.u[:k], run.y_r[:k],
                      status=None if run.status is None else run.status[:k])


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


def pytest_configure(config):
    """benchmarks/suite.py sets CFGEN_SUITE_CPU=DIR to log each test's CPU (benchmarks/suite_cpu.py).

    One cache of compiled libraries for the run (toolchain.compile_shared, named by their content): made by
    the controlling process, inherited by the xdist workers it starts, removed at the end of the run."""
    if os.environ.get("CFGEN_SUITE_CPU"):
        import suite_cpu

        config.pluginmanager.register(suite_cpu, "suite_cpu")
    if not hasattr(config, "workerinput") and toolchain.CACHE_ENV not in os.environ:
        config._cfgen_cache = tempfile.mkdtemp(prefix="cfgen-test-libs-")
        os.environ[toolchain.CACHE_ENV] = config._cfgen_cache


def pytest_unconfigure(config):
    cache = getattr(config, "_cfgen_cache", None)
    if cache is not None:
        shutil.rmtree(cache, ignore_errors=True)
        os.environ.pop(toolchain.CACHE_ENV, None)


def pytest_sessionfinish(session, exitstatus):
    """In CI a skipped test is a failed test: every tool a test needs must be installed."""
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if os.environ.get("CI") and reporter is not None and reporter.stats.get("skipped"):
        session.exitstatus = 1
