"""pytest plugin of benchmarks/suite.py: the CPU seconds each test costs, in whichever worker runs it.

    CFGEN_SUITE_CPU=DIR .venv/bin/python -m pytest -q      # tests/conftest.py registers it then

For each test (setup, call and teardown) it appends one JSON line to DIR/PID.jsonl: the worker's
own CPU (every thread of it: time.process_time) and the CPU of the child processes the test
started and waited for (compilers, emulators, cppcheck, Python subprocesses: RUSAGE_CHILDREN).
A module or session fixture counts in the first test that builds it. Only benchmarks/suite.py
sets CFGEN_SUITE_CPU; the suite itself never needs the plugin.
"""

from __future__ import annotations

import json
import os
import resource
import time
from pathlib import Path

import pytest

ENV = "CFGEN_SUITE_CPU"


def _children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    own, children = time.process_time(), _children()
    yield
    row = {"test": item.nodeid, "own": time.process_time() - own, "children": _children() - children}
    with open(Path(os.environ[ENV]) / f"{os.getpid()}.jsonl", "a", encoding="utf-8") as fh:
        fh.write(json.dumps(row) + "\n")
