"""Wall time of the test suite (the README's test command) and its slowest tests, before and after.

    .venv/bin/python benchmarks/suite.py                  # runs the suite, writes benchmarks/results/suite.md
    .venv/bin/python benchmarks/suite.py --from OUT.txt   # the same from a saved `pytest --durations=60` output

The "before" column is benchmarks/results/suite-before.txt: the saved output of
`pytest -q -p no:xdist --durations=80` on the suite as it was before the speed-up (commit 509a965).
Per-test times are setup + call + teardown as pytest reports them (--durations); with pytest-xdist
they are each worker's own times, so their sum exceeds the wall time.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BEFORE = RESULTS / "suite-before.txt"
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


def run_suite() -> str:
    cmd = [sys.executable, "-m", "pytest", "-q", "--durations=60", "-p", "no:cacheprovider"]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    return res.stdout + res.stderr


def section(title: str, wall: float, counts: dict[str, int], per: dict[str, float], top: int = 15) -> str:
    rows = sorted(per.items(), key=lambda kv: -kv[1])[:top]
    out = [f"### {title}", "", f"wall: **{wall:.1f} s**; " + ", ".join(f"{v} {k}" for k, v in counts.items()), "",
           "| test | s |", "|---|---|"]
    out += [f"| `{k}` | {v:.1f} |" for k, v in rows]
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="src", type=Path, help="a saved pytest -q --durations output")
    args = ap.parse_args()
    after = args.src.read_text() if args.src else run_suite()
    b, a = parse(BEFORE.read_text()), parse(after)
    text = (f"Test suite wall time (`.venv/bin/python -m pytest -q`), made by `benchmarks/suite.py`. Machine: "
            f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
            f"{platform.python_version()}; other jobs may have shared it (wall times vary with load).\n\n"
            + section("after", *a) + "\n" + section("before (commit 509a965, one process)", *b))
    (RESULTS / "suite.md").write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
