"""SIGINTs in the first milliseconds of `cfgen build --order 1`: how each one ends.

A SIGINT is sent to a fresh `cfgen` (the console command beside this Python) at evenly spread
delays; each run ends as `interrupted` (one line, `cfgen: interrupted`, status 130, the wanted
end), `traceback` (Python's KeyboardInterrupt before cfgen's handler), `signal` (killed by it)
or anything else. With --blocked the command is started as `env --block-signal=INT cfgen ...`
(docs/output.md) and the delay counts from the moment /proc shows SIGINT blocked.

    .venv/bin/python benchmarks/sigint_start.py                    # 40 SIGINTs over 0-100 ms
    .venv/bin/python benchmarks/sigint_start.py --blocked
    .venv/bin/python benchmarks/sigint_start.py --runs 10 --span 0.2
"""

from __future__ import annotations

import argparse
import collections
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def sigint_blocked(pid: int) -> bool:
    """/proc shows SIGINT blocked in the process `pid`."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next((int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigBlk:")), 0)
    return bool(mask & (1 << (signal.SIGINT - 1)))


def outcome(returncode: int, err: str) -> str:
    if returncode == 130 and err.startswith("cfgen: interrupted") and err.count("\n") == 1:
        return "interrupted"
    if "Traceback" in err:
        return "traceback"
    return "signal" if returncode < 0 else f"status {returncode}"


def one(command: list[str], out: Path, delay: float, blocked: bool) -> str:
    p = subprocess.Popen([*command, "build", "--order", "1", "--out", str(out)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    while blocked and p.poll() is None and not sigint_blocked(p.pid):
        time.sleep(0.0002)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate()
    return outcome(p.returncode, err)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--span", type=float, default=0.1, help="the last delay, seconds (default 0.1)")
    ap.add_argument("--blocked", action="store_true", help="start it under env --block-signal=INT")
    args = ap.parse_args()
    signal.signal(signal.SIGINT, signal.default_int_handler)  # children start with SIGINT deliverable
    console = Path(sys.executable).parent / "cfgen"
    command = [str(console)] if console.exists() else [sys.executable, "-m", "cfgen"]
    if args.blocked:
        command = ["env", "--block-signal=INT", *command]
    tally: collections.Counter[str] = collections.Counter()
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.runs):
            delay = args.span * i / max(args.runs - 1, 1)
            tally[one(command, Path(d) / f"o{i}", delay, args.blocked)] += 1
    since = "env blocked SIGINT" if args.blocked else "the start"
    print(f"{' '.join(Path(c).name for c in command)}: {args.runs} SIGINTs over 0-{args.span * 1000:g} ms after "
          f"{since}: " + ", ".join(f"{k} {v}" for k, v in sorted(tally.items())))


if __name__ == "__main__":
    main()
