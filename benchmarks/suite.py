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
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BEFORES = [(RESULTS / "suite-before-3.txt", "before (commit 2b71461, xdist on 2 cores)", 425.0),
           (RESULTS / "suite-before-2.txt", "before (commit 2242a35, xdist on 2 cores)", 506.0),
           (RESULTS / "suite-before.txt", "before (commit 509a965, one process)", None)]
LINE = re.compile(r"^\s*([\d.]+)s (setup|call|teardown)\s+(\S+)")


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


def run_suite() -> tuple[str, float]:
    """pytest's output, and the CPU seconds (user + sys) of it and its children."""
    cmd = [sys.executable, "-m", "pytest", "-q", "--durations=60", "-p", "no:cacheprovider"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return res.stdout + res.stderr, cpu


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
    after, cpu = (args.src.read_text(), args.cpu) if args.src else run_suite()
    text = (f"Test suite wall time (`.venv/bin/python -m pytest -q`), made by `benchmarks/suite.py`. Machine: "
            f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
            f"{platform.python_version()}; other jobs may have shared it (wall times vary with load).\n\n"
            + section("after", *parse(after), cpu=cpu))
    for path, title, before_cpu in BEFORES:
        text += "\n" + section(title, *parse(path.read_text()), cpu=before_cpu)
    (RESULTS / "suite.md").write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
