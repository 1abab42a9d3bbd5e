"""Scaling of cfgen with the order n and the RBF node count N, and the speed of `cfgen build`.

For each n = 1..10 and N in 10..200: the family plant of `cfgen build --order n`
(cfgen.family.member) with [rbf] nodes = N, and for it
  - the generation time: `generate.generate` in this process, median of a few runs (after one
    warm-up build, so imports and template compilation are not counted);
  - the operation count: cfgen's budget estimate (`limits.operations_estimate`, n*N*(n+1)/2 RBF
    terms for euler) and the arithmetic operations of NAME_step's kernel as printed
    (`cprint.Kernel.operations`);
  - the generated NAME.c: lines, bytes, and the `size` text of its gcc -O2 object;
  - x86-64 instructions per NAME_step: callgrind on a small driver (x held near 0.1*i, y_r = 0, each
    step from the initial state),
    the difference of a long and a short run divided by the difference of their lengths, so the
    process setup and NAME_init cancel.
A spec the generation budget refuses is reported as "refused (budget)" (the budget is not raised).

The speed of `cfgen build --order 10` (wall and CPU seconds of the whole command in a fresh
process, median of 5) is measured for this checkout and, with --baseline REV, for a git revision
exported to a temporary folder and run with the same interpreter (the before/after of the speed
changes: scipy imported only where a command needs it, the controller built once, the Jinja
bytecode cache).

    .venv/bin/python benchmarks/scaling.py [--quick] [--out DIR] [--baseline REV]

writes DIR/scaling.md and DIR/scaling.png (default: benchmarks/results/scaling.md and
docs/figures/scaling.png). --quick: n = 1, 2, N = 10, one run each, no command timing.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks import figure
from cfgen import family, generate
from cfgen import spec as specmod
from cfgen.core import output, toolchain
from cfgen.core.errors import SpecError
from cfgen.numerics.integrators import COSTS as INTEGRATOR_COST
from cfgen.spec.limits import operations_estimate

ORDERS = tuple(range(1, 11))
NODES = (10, 25, 50, 100, 200)
QUICK_ORDERS, QUICK_NODES = (1, 2), (10,)
BASELINE = "509a965"  # main before the speed changes of issue 9 point 5
DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

/* NAME_step over argv[1] samples, x held near 0.1*i (a small variation, so nothing is constant), each
 * from the initial state (a struct copy: the family's higher orders diverge with x held, and a refused
 * sample would skip the kernel). */
int main(int argc, char **argv)
{{
    long steps = argc > 1 ? atol(argv[1]) : 1;
    long k;
    long refused = 0;
    int i;
    {name}_state s;
    {name}_state s0;
    {name}_real x[{n}];
    {name}_real u = 0;
    {ref_decl}
    double acc = 0.0;

    {name}_init(&s0);
    for (k = 0; k < steps; k++) {{
        s = s0;
        for (i = 0; i < {n}; i++) {{
            x[i] = ({name}_real)(0.1 * (i + 1) + 0.001 * (double)(k % 7));
        }}
        if ({name}_step(&s, x, {ref_arg}, &u) != 0) {{
            refused++;
        }}
        acc += (double)u;
    }}
    printf("%ld %g\n", refused, acc);
    return 0;
}}
"""


def member_spec(n: int, nodes: int) -> specmod.Spec:
    """The order-n family plant with `nodes` RBF nodes (SpecError when the budget refuses it)."""
    d = family.member(n)
    d["name"] = f"o{n}_N{nodes}"
    d["rbf"]["nodes"] = nodes
    return specmod.from_dict(d, source=f"order{n}, {nodes} nodes")


def callgrind_instructions(exe: Path, steps: int, tmp: Path) -> tuple[int, int]:
    """(instructions of the whole run, refused samples) of `exe steps` under callgrind."""
    out = tmp / f"cg.{steps}.out"
    res = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), str(steps)],
                         capture_output=True, text=True, check=True, timeout=1800)
    m = re.search(r"^(?:summary|totals):\s+(\d+)", out.read_text(), re.M)
    if m is None:
        raise RuntimeError(f"no totals in {out}")
    return int(m.group(1)), int(res.stdout.split()[0])


def measure(n: int, nodes: int, reps: int, steps: tuple[int, int], tmp: Path) -> dict:
    row: dict = {"n": n, "N": nodes, "estimate": operations_estimate(n, nodes, INTEGRATOR_COST["euler"])}
    try:
        sp = member_spec(n, nodes)
    except SpecError as exc:
        row["refused"] = str(exc)
        return row
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        gen = generate.generate(sp)
        times.append(time.perf_counter() - t)
    row["seconds"] = statistics.median(times)
    row["step_ops"] = gen.kernels.step.operations
    folder = tmp / sp.name
    folder.mkdir()
    output.write_files(gen.rendered.files, folder)
    c = folder / f"{sp.name}.c"
    text = c.read_bytes()
    row["lines"], row["bytes"] = text.count(b"\n"), len(text)
    cc = toolchain.host_cc()
    obj = folder / f"{sp.name}.o"
    subprocess.run([cc, "-std=c99", "-O2", "-c", str(c), "-o", str(obj)], check=True, cwd=folder)
    size = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=True).stdout
    row["text"] = int(size.splitlines()[1].split()[0])
    exact = sp.design.reference == "exact"  # the step takes r = (y_r, y_r')
    ref_decl = f"const {sp.name}_real r[2] = {{0.0, 0.0}};" if exact else ""
    (folder / "driver.c").write_text(DRIVER.format(name=sp.name, n=n, ref_decl=ref_decl,
                                                   ref_arg="r" if exact else f"({sp.name}_real)0.0"))
    exe = folder / "driver"
    subprocess.run([cc, "-std=c99", "-O2", f"-I{folder}", str(folder / "driver.c"), str(obj), "-o", str(exe), "-lm"],
                   check=True, cwd=folder)
    (i1, r1), (i2, r2) = (callgrind_instructions(exe, k, folder) for k in steps)
    row["per_step"] = (i2 - i1) / (steps[1] - steps[0])
    row["refused_steps"] = r2
    shutil.rmtree(folder)
    return row


def command_seconds(checkout: Path, runs: int) -> dict:
    """Wall and CPU seconds of `python -m cfgen build --order 10` run in `checkout` (median of runs),
    and whether the build imports scipy or matplotlib (one more run, through cfgen.__main__.main:
    the command itself ends without the interpreter's teardown, so nothing can be asked after it)."""
    child = ("import sys\nsys.argv = ['cfgen'] + sys.argv[1:]\nfrom cfgen.__main__ import main\nmain()\n"
             "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'matplotlib'})\n"
             "print('HEAVY', ','.join(heavy) or '-', file=sys.stderr)\n")
    walls, cpus, heavy = [], [], "-"
    with tempfile.TemporaryDirectory() as tmp:
        # bytecode cached, as in an installed cfgen (this machine's environment may disable it); the
        # first, unmeasured run writes it, and the Jinja cache
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPATH"] = str(checkout)
        args = ["build", "--order", "10", "--out", f"{tmp}/o10", "--force"]
        for k in range(runs + 2):
            t = time.perf_counter()
            before = os.times()
            cmd = [sys.executable, "-c", child, *args] if k == runs + 1 else [sys.executable, "-m", "cfgen", *args]
            res = subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True)
            after = os.times()
            if 0 < k <= runs:
                walls.append(time.perf_counter() - t)
                cpus.append(after.children_user - before.children_user + after.children_system
                            - before.children_system)
            if res.returncode not in (0, 1):
                raise RuntimeError(res.stderr)
        heavy = res.stderr.split("HEAVY ")[-1].strip()
    return {"wall": statistics.median(walls), "cpu": statistics.median(cpus), "heavy": heavy}


def export(rev: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def cell(row: dict, key: str, fmt: str) -> str:
    return "refused (budget)" if "refused" in row else format(row[key], fmt)


def table(rows: list[dict]) -> list[str]:
    out = ["| n | N | budget estimate | step operations | generate (s) | .c lines | .c bytes | -O2 text (B) "
           "| x86-64 instructions per step |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        per = cell(r, "per_step", ",.0f")
        if "refused" not in r and r["refused_steps"]:
            per += f" ({r['refused_steps']} refused samples)"
        out.append(f"| {r['n']} | {r['N']} | {r['estimate']:,} | {cell(r, 'step_ops', ',')} | "
                   f"{cell(r, 'seconds', '.3f')} | {cell(r, 'lines', ',')} | {cell(r, 'bytes', ',')} | "
                   f"{cell(r, 'text', ',')} | {per} |")
    return out


def plot(rows: list[dict], dest: Path) -> None:
    nodes = sorted({r["N"] for r in rows})
    panels = []
    for key, label in (("seconds", "generation time (s)"), ("step_ops", "operations in NAME_step"),
                       ("bytes", "NAME.c (bytes)"), ("per_step", "x86-64 instructions per step")):
        kept = [[r for r in rows if r["N"] == N and "refused" not in r] for N in nodes]
        panels.append((label, [(f"N = {N}", [r["n"] for r in rs], [r[key] for r in rs])
                               for N, rs in zip(nodes, kept, strict=True) if rs]))
    figure.log_panels(panels, "cfgen scaling: family plants of `cfgen build --order n`, N RBF nodes, euler, double",
                      dest, (2, 2), (10, 7.5))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grid, one run each, no command timing")
    ap.add_argument("--out", type=Path, help="folder for scaling.md and scaling.png")
    ap.add_argument("--baseline", metavar="REV", help=f"also time `cfgen build --order 10` at REV (e.g. {BASELINE})")
    args = ap.parse_args(argv)
    orders, nodes = (QUICK_ORDERS, QUICK_NODES) if args.quick else (ORDERS, NODES)
    reps, steps = (1, (2, 6)) if args.quick else (3, (10, 50))
    md = args.out / "scaling.md" if args.out else ROOT / "benchmarks" / "results" / "scaling.md"
    png = args.out / "scaling.png" if args.out else ROOT / "docs" / "figures" / "scaling.png"
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        generate.generate(member_spec(1, 10))  # warm-up: imports, templates
        for n in orders:
            for N in nodes:
                rows.append(measure(n, N, reps, steps, Path(tmp)))
                print(table([rows[-1]])[-1], flush=True)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    cc = toolchain.host_cc()
    lines = ["# Scaling with the order n and the RBF node count N", "",
             f"Made by `.venv/bin/python benchmarks/scaling.py{' --quick' if args.quick else ''}` "
             f"({machine}; {toolchain.version(cc)}). Family plants of `cfgen build --order n` "
             "(cfgen/family/rule.py) with `[rbf] nodes = N`, euler, double, dt = 1 ms. *budget estimate*: "
             "`limits.operations_estimate` (the generation budget refuses above "
             f"{specmod.MAX_OPERATIONS:,}); *step operations*: arithmetic operations of NAME_step's kernel as "
             f"printed; *generate*: `generate.generate` in process, median of {reps} after a warm-up; "
             "*-O2 text*: `size` of NAME.c compiled with gcc -O2; *instructions per step*: callgrind, "
             f"({steps[1]} - {steps[0]}) steps differenced, x held near 0.1 i, each step from the initial state "
             "(the driver copies it in, a few instructions).", "", *table(rows), ""]
    refused = [r for r in rows if "refused" in r]
    lines.append(f"Refused by the generation budget: {len(refused)} of {len(rows)} points"
                 + (" (" + "; ".join(f"n = {r['n']}, N = {r['N']}" for r in refused) + ")." if refused else "."))
    if not args.quick:
        lines += ["", "## `cfgen build --order 10`", "",
                  "The whole command in a fresh process (`python -m cfgen build --order 10 --out TMP --force`), "
                  "median of 5 after one unmeasured run (Python bytecode and the Jinja cache written, as "
                  "for an installed cfgen); CPU is user + system of the child. With other jobs on the machine "
                  "the wall time exceeds the CPU time; on an idle machine they are close. *before* is the "
                  "revision exported with `git archive`, run by the same interpreter.", "",
                  "| checkout | wall (s) | CPU (s) | imports scipy / matplotlib |", "|---|---:|---:|---|"]
        timings = [("this checkout", ROOT)]
        with tempfile.TemporaryDirectory() as btmp:
            if args.baseline:
                timings.insert(0, (f"before ({args.baseline})", export(args.baseline, Path(btmp))))
            for label, where in timings:
                r = command_seconds(where, 5)
                lines.append(f"| {label} | {r['wall']:.2f} | {r['cpu']:.2f} | {r['heavy'].replace(',', ', ')} |")
                print(lines[-1], flush=True)
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(lines) + "\n")
    plot(rows, png)
    print(f"wrote {md} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
