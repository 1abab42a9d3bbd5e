"""Calibration of the generation budget: real builds of the order-n family, timed and sized.

For a few (order, nodes, integrator), each in a fresh process: the estimate of
`limits.operations_estimate`, the seconds and peak memory of `generate.generate`, the
size of the generated .c, and the seconds of `cc -O2 -c` on it. Writes a Markdown table
to benchmarks/results/budget.md (figures depend on the machine; the estimate does not).

    .venv/bin/python benchmarks/budget.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cfgen.core import toolchain

ROOT = Path(__file__).resolve().parent.parent
CASES = ((2, 30, "euler"), (8, 100, "euler"), (8, 100, "rk4"), (8, 100, "zoh-euler"),
         (8, 100, "zoh-rk4"), (16, 200, "euler"), (16, 200, "rk4"), (16, 200, "zoh-rk4"), (16, 300, "euler"))

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
from cfgen import generate, spec as S
from cfgen.core import output
from cfgen import family
from cfgen.spec.limits import operations_estimate
n, nodes, integ, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], Path(sys.argv[4])
d = family.spec(n).to_dict()
d["rbf"]["nodes"] = nodes
d["codegen"].update(integrator=integ, allow_unstable_dt=True, max_operations=10**9)
sp = S.from_dict(d)
t = time.perf_counter()
gen = generate.generate(sp)
seconds = time.perf_counter() - t
output.write_folder(gen.rendered.files, out)
print(json.dumps({"estimate": operations_estimate(n, nodes, S.INTEGRATOR_COST[integ]), "seconds": seconds,
                  "mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "step_ops": gen.kernels.step.operations, "name": sp.name}))
"""


def measure(n: int, nodes: int, integ: str, tmp: Path) -> dict:
    out = tmp / f"o{n}_{nodes}_{integ}"
    res = subprocess.run([sys.executable, "-c", CHILD, str(n), str(nodes), integ, str(out)],
                         capture_output=True, text=True, check=True)
    row = json.loads(res.stdout.strip().splitlines()[-1])
    c = out / f"{row['name']}.c"
    row["kb"] = c.stat().st_size / 1024
    cc = toolchain.host_cc()
    t = time.perf_counter()
    subprocess.run([cc, "-std=c99", "-O2", "-c", str(c), "-o", str(tmp / "k.o")], check=True, cwd=out)
    row["cc"] = time.perf_counter() - t
    return row


def main() -> int:
    lines = ["# Generation budget: calibration", "",
             "Real builds of the order-n family (`cfgen build --order n`, nodes and integrator changed), one "
             "process each. *estimate* is `limits.operations_estimate` (n*N*(n+1)/2 RBF terms times the "
             "integrator's cost), which `cfgen` compares with the budget `spec.MAX_OPERATIONS` (overridable "
             "by `[codegen] max_operations`). Made by `.venv/bin/python benchmarks/budget.py`.", "",
             "| order | nodes | integrator | estimate | generate (s) | peak memory (MB) | .c (kB) | step ops "
             "| cc -O2 (s) | ms per estimated op |",
             "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory() as tmp:
        for n, nodes, integ in CASES:
            r = measure(n, nodes, integ, Path(tmp))
            per_op = 1000 * r["seconds"] / r["estimate"]
            lines.append(f"| {n} | {nodes} | {integ} | {r['estimate']:,} | {r['seconds']:.2f} | {r['mb']:.0f} | "
                         f"{r['kb']:.0f} | {r['step_ops']:,} | {r['cc']:.2f} | {per_op:.3f} |")
            print(lines[-1], flush=True)
    from cfgen import spec

    lines += ["", f"Budget: {spec.MAX_OPERATIONS:,} estimated operations; integrator costs "
              + ", ".join(f"{k} {v:g}" for k, v in spec.INTEGRATOR_COST.items()) + "."]
    dest = ROOT / "benchmarks" / "results" / "budget.md"
    dest.write_text("\n".join(lines) + "\n")
    print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
