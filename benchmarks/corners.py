"""Nominal against the worst case: each shipped example and each `--order N` member (N = 1..8) in its
own C closed loop under every corner of its uncertainty (the spec's [uncertainty], else the default
set: f x 0.5, f x 2, sensor noise sd 1e-3 x each state's scale with 3 seeds, 1 sample of delay),
over cfgen verify's window (20 s, longer for a slow reference), scored on its second half. The plant
is integrated independently of the controller (the campaign library's RK4, in double, from the
spec's expressions).

    .venv/bin/python benchmarks/corners.py             # benchmarks/results/corners.md
    .venv/bin/python benchmarks/corners.py --quick --out DIR    # 2 examples, orders 1 and 2
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import family, generate
from cfgen.app import shipped
from cfgen.campaign import run
from cfgen.design import flat
from cfgen.spec.folder import load_spec
from cfgen.verify import check


def _show(v: float) -> str:
    return "diverged" if not math.isfinite(v) else f"{v:.3g}"


def rows(name: str, folder: Path, work: Path) -> str:
    spec = load_spec(folder)
    duration = check.duration_of(spec)[0]
    cases = run.corners(folder, work, duration)
    _, _, amp = run.window(spec, duration)
    tol = spec.uncertainty.tolerance * amp
    nom = cases[0].figures
    bad = [c for c in cases[1:] if c.figures["diverged"] or c.figures["refused"] or c.figures["peak_error"] > tol]
    worst = max(cases, key=lambda c: (c.figures["diverged"], c.figures["peak_error"]))
    w = worst.figures
    fails = ", ".join(c.scenario.label for c in bad) or "none"
    lo, hi = spec.uncertainty.f_scale
    need = " / ".join(_show(flat.peak_input(spec, duration / 2, duration, s)) for s in (1.0, lo, hi))
    act = spec.actuator
    bound = _show(max(abs(act.u_min), abs(act.u_max))) if act.limited else "none"
    return (f"| {name} | {_show(nom['peak_error'])} | {_show(nom['rms_error'])} | {_show(nom['peak_u'])} | "
            f"{worst.scenario.label} | {_show(w['peak_error'])} | {_show(w['rms_error'])} | {_show(w['peak_u'])} | "
            f"{_show(tol)} | {len(cases) - 1 - len(bad)} of {len(cases) - 1} | {fails} | {need} | {bound} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    examples = ["paper", "order3"] if args.quick else sorted(shipped.SHIPPED)
    orders = [1, 2] if args.quick else list(range(1, 9))
    command = "benchmarks/corners.py" + (" --quick" if args.quick else "")
    lines = [f"Nominal against the worst corner of each loop's uncertainty, in its C closed loop (over cfgen "
             f"verify's window: 20 s, 125.7 s for the compressor's slow reference; scored on its second half; "
             f"tolerance: the spec's, 0.2 x the reference's amplitude by default). Exact tracking's peak abs(u): "
             f"the input that makes x_1 = y_r exactly on the scored half (cfgen.design.flat), for the nominal plant "
             f"and the uncertainty's lowest and highest f scale: what any controller needs. Beyond the actuator "
             f"bound, no controller tracks that plant within it. Made by `{command}`.",
             "",
             "| loop | nominal peak error | nominal RMS | nominal peak abs(u) | worst corner | its peak error | "
             "its RMS | its peak abs(u) | tolerance | corners that track | corners that do not | "
             "exact tracking's peak abs(u): nominal / f lo / f hi | actuator bound abs(u) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="cfgen-corners-") as tmp:
        work = Path(tmp)
        for name in examples:
            lines.append(rows(f"generated/{name}", ROOT / "generated" / name, work))
            print(lines[-1], flush=True)
        for n in orders:
            out = work / f"order{n}"
            generate.build(family.spec(n), out)
            lines.append(rows(f"--order {n}", out, work))
            print(lines[-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "corners.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
