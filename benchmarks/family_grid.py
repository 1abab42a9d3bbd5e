"""The grid behind the family's first design rule (cfgen/family/rule.py DESIGN, N <= 6): writes
benchmarks/results/family_grid.md.

Each cell is the member's spec on that rule at every N (the high-order rule of N >= 7 is not
this grid's: docs/family.md), with k, beta, gamma and the actuator clamp replaced (the filters
restarted at their commands for the new beta), generated, compiled with the C closed-loop
harness (cfgen.verify.harness) and run for 20 s at dt = 1 ms: the peak |y - sin(t)| on [10, 20] s when
the loop completed without a refused sample, else "diverged".

    .venv/bin/python benchmarks/family_grid.py [--orders 5,6,7,8]
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from cfgen import family, generate
from cfgen.spec import from_dict
from cfgen.verify import harness

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "family_grid.md"
K = (2, 3, 5)
BETA = (200, 1000)
GAMMA = (0.7, 2.0)
CLAMP: tuple[float | None, ...] = (None, 6.0)


def cell(n: int, k: float, beta: float, gamma: float, clamp: float | None) -> str:
    d: dict[str, Any] = family.member(n)  # on the first rule (DESIGN) at every N: the grid that chose it
    d["control"] = dict(family.DESIGN["control"], k=k)
    d["filter"] = {"beta": beta, "gamma": gamma}
    x, xd = family.start(n)
    d["initial"] = {"x": x, "z": [[a, b / beta] for a, b in zip(x, xd, strict=True)]}
    if clamp is None:
        del d["actuator"]
    else:
        d["actuator"] = {"u_min": -clamp, "u_max": clamp}
    sp = from_dict(d, source=f"order{n}")
    with tempfile.TemporaryDirectory(prefix="cfgen-grid-") as tmp:
        folder = Path(tmp) / sp.name
        generate.build(sp, folder)
        r = harness.run(harness.compile_loop(folder, tmp, name="loop"), steps=round(20.0 / sp.codegen.dt),
                        tail=0.5)
    refused = sum(v for key, v in r.counts.items() if key.startswith("err"))
    return f"{r.tail_max:.3g}" if r.bounded and refused == 0 else "diverged"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--orders", default="5,6,7,8")
    args = ap.parse_args()
    orders = [int(v) for v in args.orders.split(",")]
    combos = list(itertools.product(K, BETA, GAMMA, CLAMP))
    with ThreadPoolExecutor(2) as pool:  # each cell is a compile and a C run: two at a time
        cells = {n: list(pool.map(lambda c, n=n: cell(n, *c), combos)) for n in orders}
    lines = ["# The family's design grid", "", "Written by `.venv/bin/python benchmarks/family_grid.py` "
             "(the grid behind the design rule in cfgen/family/rule.py). Each cell: the family member with k, beta, "
             "gamma and the actuator clamp replaced, compiled C closed loop for 20 s; peak |y - sin(t)| on "
             "[10, 20] s, or diverged (stopped, or a refused sample). The rule: k = 3, beta = 200, gamma = 2, "
             "|u| <= 6.", "",
             "| k | beta | gamma | \\|u\\| clamp | " + " | ".join(f"N = {n}" for n in orders) + " |",
             "|---:|---:|---:|---:|" + "---:|" * len(orders)]
    for j, (k, beta, gamma, clamp) in enumerate(combos):
        lines.append(f"| {k} | {beta} | {gamma} | {'none' if clamp is None else f'{clamp:g}'} | "
                     + " | ".join(cells[n][j] for n in orders) + " |")
    OUT.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
