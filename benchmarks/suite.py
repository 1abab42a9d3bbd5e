"""Wall time of the test suite (the README's test command) and its slowest tests, before and after.

    .venv/bin/python benchmarks/suite.py                  # runs the suite, writes benchmarks/results/suite.md
    .venv/bin/python benchmarks/suite.py --from OUT.txt   # the same from a saved `pytest --durations=60` output

The "before" sections are saved outputs: benchmarks/results/suite-before.txt, `pytest -q -p no:xdist
--durations=80` before the first speed-up (commit 509a965); suite-before-2.txt, the README's command
with --durations=80 before the second (commit 2242a35: 885 tests, 408 s wall and 506 s CPU while
other jobs shared the 2 cores); suite-before-3.txt, the same with --durations=0 before the third
(commit 2b71461: 926 tests, 215 s wall, 425 s CPU). Per-test times are setup + call + teardown as
pytest reports them (--durations); with pytest-xdist they are each worker's own times, so their sum exceeds the
wall time. CPU is user + sys of pytest and everything it started (workers, compilers, emulators):
less sensitive than wall time to other jobs on the machine.

A run (not --from) also measures each test's CPU (benchmarks/suite_cpu.py, a pytest plugin: the
worker's own CPU and its children's) and sums it by check: the checks that issues put in the
README's test command (REQUIRED, with the issue that asks for each) against all the other tests.
Their sum over the cores is the least wall time those checks alone can take. Each test's CPU
goes to benchmarks/results/suite-cpu.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BEFORE_4 = RESULTS / "suite-before-4.md"  # before issue #19's test tiers (its section as this script wrote it)
BEFORES = [(RESULTS / "suite-before-3.txt", "before (commit 2b71461, xdist on 2 cores)", 425.0),
           (RESULTS / "suite-before-2.txt", "before (commit 2242a35, xdist on 2 cores)", 506.0),
           (RESULTS / "suite-before.txt", "before (commit 509a965, one process)", None)]
TARGET = 150.0  # s of wall time: issue #19's bound on the complete suite (it replaced the 60 s of an earlier issue)
LINE = re.compile(r"^\s*([\d.]+)s (setup|call|teardown)\s+(\S+)")
# checks that issues put in the README's test command, by test id prefix, with the words
REQUIRED = [
    ("ruff and mypy (#10: 'inside the README's test command')", ("tests/repo/test_lint.py::",)),
    ("hypothesis fuzz of specs, expressions and text, 2,000 cases (#7; #10: 'in CI')", ("tests/spec/test_fuzz.py::",)),
    ("ASan+UBSan, valgrind, cppcheck, clang -Weverything over the 8 shipped folders (#7; #10: "
     "'gated in the tests')", ("tests/verify/test_sanitizers.py::",)),
    ("cppcheck's MISRA addon over every shipped folder (#9: 'runs in the tests')",
     ("tests/verify/test_misra.py::test_misra_gate_",)),
    ("the benchmarks' quick modes (#9: 'run in CI in a quick mode')",
     ("tests/targets/test_perf.py::", "tests/verify/test_faults.py::test_robustness_benchmark_quick_mode",
      "tests/codegen/test_scaling.py::test_scaling_quick", "tests/codegen/test_scaling.py::test_zoh_order_quick",
      "tests/codegen/test_scaling.py::test_classical_grows_faster_than_command_filtering")),
    ("zoh builds under five OpenBLAS core types (#7)",
     ("tests/codegen/test_repro.py::test_zoh_builds_are_identical_across_blas_core_types",)),
    ("the wheel built, installed and run outside the checkout (#7)", ("tests/repo/test_install.py::",)),
]


def parse(text: str) -> tuple[float, dict[str, int], dict[str, float]]:
    """Wall seconds, outcome counts and seconds per test id from pytest's -q --durations output."""
    per: dict[str, float] = defaultdict(float)
    for line in text.splitlines():
        m = LINE.match(line)
        if m:
            per[m.group(3)] += float(m.group(1))
    wall, counts = float("nan"), {}
    for line in reversed(text.splitlines()):
        if " passed" in line and " in " in line:
            wall = float(re.search(r" in ([\d.]+)s", line).group(1))  # type: ignore[union-attr]
            counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|failed|skipped|error|errors)", line)}
            break
    return wall, counts, dict(per)


def run_suite() -> tuple[str, float, dict[str, float]]:
    """pytest's output, the CPU seconds (user + sys) of it and its children, and each test's CPU."""
    cmd = [sys.executable, "-m", "pytest", "-q", "--durations=60", "-p", "no:cacheprovider"]
    with tempfile.TemporaryDirectory(prefix="cfgen-suite-") as log:
        env = {**os.environ, "CFGEN_SUITE_CPU": log}  # tests/conftest.py then loads benchmarks/suite_cpu.py
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        per: dict[str, float] = defaultdict(float)
        for f in Path(log).glob("*.jsonl"):
            for line in f.read_text().splitlines():
                row = json.loads(line)
                per[row["test"]] += row["own"] + row["children"]
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    for line in (res.stdout + res.stderr).splitlines():  # pytest's short summary: what failed, and why
        if line.startswith(("FAILED ", "ERROR ")):
            print(line, file=sys.stderr)
    return res.stdout + res.stderr, cpu, dict(per)


def by_check(per: dict[str, float], cpu: float) -> str:
    """CPU seconds by required check, the rest, and the least wall time the required checks take."""
    cores = os.cpu_count() or 1
    out = ["### CPU by check (this run)", "",
           "| check that an issue puts in the README's test command | tests | CPU s |", "|---|---|---|"]
    left, required = dict(per), 0.0
    for title, prefixes in REQUIRED:
        mine = {k: v for k, v in left.items() if k.startswith(prefixes)}
        for k in mine:
            del left[k]
        required += sum(mine.values())
        out.append(f"| {title} | {len(mine)} | {sum(mine.values()):.1f} |")
    rest = sum(left.values())
    pytest_own = cpu - required - rest
    out += [f"| **all of these** | {len(per) - len(left)} | **{required:.1f}** |",
            f"| every other test | {len(left)} | {rest:.1f} |",
            f"| pytest itself (start, collection, workers), not in a test | | {pytest_own:.1f} |", "",
            f"The required checks are {required / cpu:.0%} of this run's CPU: on {cores} cores they alone take "
            f"at least {required / cores:.0f} s of wall time. "
            f"A {TARGET:g} s suite (issue #19's target) leaves "
            f"{max(0.0, TARGET * cores - required - pytest_own):.0f} s of CPU for the other {len(left)} tests, "
            f"which take {rest:.0f} s now."]
    return "\n".join(out) + "\n"


def section(title: str, wall: float, counts: dict[str, int], per: dict[str, float], cpu: float | None = None,
            top: int = 15) -> str:
    rows = sorted(per.items(), key=lambda kv: -kv[1])[:top]
    cpu_text = "" if cpu is None else f", CPU {cpu:.0f} s"
    out = [f"### {title}", "", f"wall: **{wall:.1f} s**{cpu_text}; " + ", ".join(f"{v} {k}" for k, v in counts.items()),
           "", "| test | s |", "|---|---|"]
    out += [f"| `{k}` | {v:.1f} |" for k, v in rows]
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="src", type=Path, help="a saved pytest -q --durations output")
    ap.add_argument("--cpu", type=float, help="with --from: the CPU seconds (user + sys) of that run")
    args = ap.parse_args()
    after, cpu, per = (args.src.read_text(), args.cpu, {}) if args.src else run_suite()
    text = (f"Test suite wall time (`.venv/bin/python -m pytest -q`), made by `benchmarks/suite.py`. Machine: "
            f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
            f"{platform.python_version()}; other jobs may have shared it (wall times vary with load).\n\n"
            + section("after", *parse(after), cpu=cpu))
    if per and cpu is not None:
        text += "\n" + by_check(per, cpu)
        (RESULTS / "suite-cpu.json").write_text(json.dumps(
            {"cpu": round(cpu, 1), "tests": {k: round(v, 3) for k, v in sorted(per.items(), key=lambda kv: -kv[1])}},
            indent=0) + "\n")
    text += "\n" + BEFORE_4.read_text()  # a run of this script, its after section kept as it was
    for path, title, before_cpu in BEFORES:
        text += "\n" + section(title, *parse(path.read_text()), cpu=before_cpu)
    (RESULTS / "suite.md").write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
