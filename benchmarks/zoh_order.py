"""Generation time of ZOH builds at high order, where the paper's compensation makes one large block.

    .venv/bin/python benchmarks/zoh_order.py [--baseline REV] [--quick]

With the paper's compensation the command filters and phi form one linear block of 3n + 1 states,
whose ZOH integral (discretize.zoh_matrices) dominates a `zoh-rk4` build at high order. For an
order-n chain (g_i = 1, f_i = 0.1 x_1, the paper's other numbers, dt = 1 ms), each in a fresh
process: the seconds of `generate.generate` in double (median of 3), and one hash over every file
of the double and float builds of all orders. With --baseline REV the same runs for that revision
(exported by `git archive`), so the table says whether the files are the same. Writes
benchmarks/results/zoh_order.md (--quick: n = 2, 4, prints only: the CI test).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from scaling import export

ROOT = Path(__file__).resolve().parent.parent
ORDERS = (2, 4, 8, 12, 16)

CHILD = r"""
import copy, hashlib, json, statistics, sys, time, tomllib
from cfgen import generate, spec as specmod
base = tomllib.load(open(sys.argv[1], "rb"))
orders = [int(v) for v in sys.argv[2].split(",")]
digest, seconds = hashlib.sha256(), {}
for n in orders:
    d = copy.deepcopy(base)
    d["name"], d["plant"] = f"p{n}", {"order": n, "g": ["1"] * n, "f": ["0.1*x1"] * n}
    d["control"]["k"], d["filter"] = [5.0] * n, {"beta": 50, "gamma": 2}
    d.pop("initial", None)
    times = []
    for real in ("double", "float"):
        d["codegen"] = {"integrator": "zoh-rk4", "dt": 0.001, "real": real}
        spec = specmod.from_dict(d, source="chain.toml")
        for _ in range(3 if real == "double" else 1):
            from cfgen.codegen import discretize
            discretize._block_integral.cache_clear()  # each run computes its blocks
            t = time.perf_counter()
            gen = generate.generate(spec)
            times.append(time.perf_counter() - t)
        for name, data in gen.rendered.files.items():
            digest.update(name.encode() + b"\0" + data)
    seconds[n] = statistics.median(times[:3])
print(json.dumps({"seconds": seconds, "hash": digest.hexdigest()}))
"""


def measure(checkout: Path, orders: tuple[int, ...]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    res = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "examples" / "paper.toml"),
                          ",".join(map(str, orders))], cwd=checkout, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr)
    out = json.loads(res.stdout.strip().splitlines()[-1])
    return {"seconds": {int(k): v for k, v in out["seconds"].items()}, "hash": out["hash"]}


def table(runs: list[tuple[str, dict]], orders: tuple[int, ...]) -> str:
    head = "| n (block of 3n + 1 states) | " + " | ".join(label for label, _ in runs) + " |"
    lines = [head, "|---|" + "---|" * len(runs)]
    lines += [f"| {n} ({3 * n + 1}) | " + " | ".join(f"{r['seconds'][n]:.2f} s" for _, r in runs) + " |"
              for n in orders]
    same = len({r["hash"] for _, r in runs}) == 1
    hashes = ", ".join(f"{label}: `{r['hash'][:16]}`" for label, r in runs)
    return ("Generation time of an order-n `zoh-rk4` build with the paper's compensation (double, median of 3,\n"
            "one process per revision), made by `benchmarks/zoh_order.py`. Hash of every file of the double and\n"
            f"float builds of all orders: {hashes}" + (" (the same files)." if same and len(runs) > 1 else ".")
            + "\n\n" + "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", metavar="REV", help="also time this git revision (e.g. 2b71461)")
    ap.add_argument("--quick", action="store_true", help="n = 2, 4; print only")
    args = ap.parse_args(argv)
    orders = (2, 4) if args.quick else ORDERS
    runs = [("this checkout", measure(ROOT, orders))]
    with tempfile.TemporaryDirectory() as tmp:
        if args.baseline:
            runs.insert(0, (f"before ({args.baseline})", measure(export(args.baseline, Path(tmp)), orders)))
    text = table(runs, orders)
    if not args.quick:
        (ROOT / "benchmarks" / "results" / "zoh_order.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
