"""Throughput of `cfgen robust`: closed loops per second per core, against the bound of the C alone.

For the paper example and order3 (20 s at 1 ms: 20,001 samples, the plant by RK4 with 4 sub-steps):
  - instructions per loop: callgrind on a driver built from the same campaign C (its `main` under
    -DCFGEN_CAMPAIGN_MAIN runs nominal plants), one loop less none; and the share of NAME_step with
    its callees in it (callgrind --toggle-collect; the plant's function is inlined into the RK4);
  - the core's instruction rate on that code: the same driver run natively, K loops, in this run;
  - the bound: that rate over the instructions per loop (loops/s/core with nothing but the C);
  - achieved: loops/s of the campaign's own path (cfgen.campaign.worker.run_rows through ctypes, in
    batches) on 1 thread and on 2 threads (per core), on the same nominal rows.
Wall times on a shared 2-core machine are noisy: the ratio achieved / bound is measured in one run.

    .venv/bin/python benchmarks/campaign.py            # writes benchmarks/results/campaign.md / .json
    .venv/bin/python benchmarks/campaign.py --quick --out DIR
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np

from cfgen.campaign import loop, worker
from cfgen.core import toolchain
from cfgen.spec import uncertainty
from cfgen.spec.folder import load_spec

FOLDERS = ("paper", "order3")


def driver(folder: Path, work: Path) -> Path:
    spec = load_spec(folder)
    src = work / f"{spec.name}_campaign.c"
    src.write_text(loop.source(spec))
    exe = work / f"{spec.name}_campaign_driver"
    toolchain.run([toolchain.host_cc(), "-std=c99", "-O2", "-ffp-contract=off", "-DCFGEN_CAMPAIGN_MAIN",
                   f"-I{folder}", str(src), str(folder / f"{spec.name}.c"), "-lm", "-o", str(exe)])
    return exe


def callgrind(exe: Path, count: int, steps: int, work: Path, collect: str | None = None) -> int:
    out = work / "cg.out"
    cmd = [toolchain.tool("valgrind"), "--tool=callgrind", f"--callgrind-out-file={out}"]
    if collect:
        cmd += [f"--toggle-collect={collect}"]
    subprocess.run([*cmd, str(exe), str(count), str(steps)], capture_output=True, check=False, timeout=1200)
    m = re.search(r"^summary:\s+(\d+)", out.read_text(), re.M)
    assert m, "callgrind wrote no summary"
    return int(m.group(1))


def native_seconds(exe: Path, count: int, steps: int) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(exe), str(count), str(steps)], check=False, timeout=1200)
    return time.perf_counter() - t0


def achieved(lib: Path, rows: np.ndarray, steps: int, threads: int) -> float:
    """Loops per second of worker.run_rows over `rows`, in `threads` threads (batches of 8)."""
    parts = [rows[i:i + 8] for i in range(0, len(rows), 8)]
    worker.run_rows(str(lib), rows[:1], 11, 5)  # load the library outside the timing
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(lambda r: worker.run_rows(str(lib), r, steps, steps // 2), parts))
    return len(rows) / (time.perf_counter() - t0)


def measure(name: str, work: Path, steps: int, loops: int) -> dict:
    folder = ROOT / "generated" / name
    spec = load_spec(folder)
    exe = driver(folder, work)
    per_loop = callgrind(exe, 1, steps, work) - callgrind(exe, 0, steps, work)
    step_share = callgrind(exe, 1, steps, work, f"{spec.name}_step") / per_loop  # with its callees
    seconds = native_seconds(exe, loops, steps) - native_seconds(exe, 0, steps)
    rate = loops * per_loop / seconds
    bound = rate / per_loop
    lib = loop.build(folder, work)
    rows = np.array([loop.row(spec, uncertainty.Scenario("nominal"))] * loops)
    one = achieved(lib.path, rows, steps, 1)
    two = achieved(lib.path, rows, steps, 2) / 2
    return {"folder": name, "steps": steps, "instructions_per_loop": per_loop,
            "instructions_per_step": per_loop / steps, "step_share": step_share,
            "instruction_rate": rate, "bound_loops_per_s": bound, "loops_per_s_1_thread": one,
            "loops_per_s_per_core_2_threads": two, "ratio_1_thread": one / bound, "ratio_2_threads": two / bound}


def markdown(rs: list[dict], command: str) -> str:
    lines = [
        f"Throughput of `cfgen robust`: closed loops per second per core. Made by `{command}`.",
        "",
        "| folder | samples per loop | instructions per loop (callgrind) | in NAME_step | in the rest (plant RK4, "
        "reference, noise) | "
        "instruction rate (native, this run) | bound (loops/s/core) | achieved, 1 thread | achieved, 2 threads "
        "(per core) | achieved / bound |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rs:
        lines.append(
            f"| {r['folder']} | {r['steps']:,} | {r['instructions_per_loop']:,} | {100 * r['step_share']:.0f}% | "
            f"{100 * (1 - r['step_share']):.0f}% | {r['instruction_rate'] / 1e9:.2f} G/s | "
            f"{r['bound_loops_per_s']:.1f} | "
            f"{r['loops_per_s_1_thread']:.1f} | {r['loops_per_s_per_core_2_threads']:.1f} | "
            f"{r['ratio_1_thread']:.2f} (1), {r['ratio_2_threads']:.2f} (2) |")
    lines += ["", "The bound is the C alone: the instructions of one loop at the rate the same code runs natively. "
              "The campaign's path adds a ctypes call per batch of plants and nothing per sample; the rest of a "
              "loop is the controller's step and the plant's RK4 (4 sub-steps, 16 plant evaluations per sample). "
              "With 2 threads on 2 cores shared with other work, the per-core figure falls with the machine's load."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2,001 samples, a few loops (for the tests)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    steps, loops = (2001, 16) if args.quick else (20001, 64)
    with tempfile.TemporaryDirectory(prefix="cfgen-campaign-bench-") as tmp:
        rs = [measure(name, Path(tmp), steps, loops) for name in FOLDERS]
    args.out.mkdir(parents=True, exist_ok=True)
    command = "benchmarks/campaign.py" + (" --quick" if args.quick else "")
    (args.out / "campaign.json").write_text(json.dumps(rs, indent=2) + "\n")
    (args.out / "campaign.md").write_text(markdown(rs, command))
    print(markdown(rs, command), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
