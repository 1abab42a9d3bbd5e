"""network = "norm" against "weights", and the projection bound theta_max, in the compiled C loop.

    .venv/bin/python benchmarks/network.py          # writes benchmarks/results/network.md
    .venv/bin/python benchmarks/network.py --quick  # one case of each section, short runs, prints only (CI)

1. examples/paper.toml over 20 s: peak and RMS |y - y_r| on [10, 20] s and peak |u|, for the
   paper as printed (norm), norm with b = 0, and weights (b = 0: with the paper's b = 3 every
   weights candidate we tried diverged) at two choices of h and width.
2. A constant unknown (gravity, f_2 = -9.81, y_r = 0.5): the error on [54, 60] s.
3. examples/arm.toml under the fault scenarios of benchmarks/robustness.py, for theta_max none
   and finite bounds relative to the fault-free run's largest theta_i.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import robustness  # noqa: E402

from cfgen import generate
from cfgen import spec as specmod  # noqa: E402
from cfgen.spec import THETA_MAX_NORM  # noqa: E402
from cfgen.verify import harness  # noqa: E402


def load(name: str) -> dict[str, Any]:
    with open(ROOT / "examples" / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def variant(d: dict[str, Any], name: str, network: str = "norm", **sets: Any) -> dict[str, Any]:
    d = copy.deepcopy(d)
    d["name"] = name
    if network == "weights":
        d["design"] = {"network": "weights"}
        d.get("initial", {}).pop("theta", None)
    for key, v in sets.items():
        sec, k = key.split("__")
        d.setdefault(sec, {})[k] = v
    return d


def loop(d: dict[str, Any], work: Path) -> Path:
    out = work / d["name"]
    generate.build(specmod.from_dict(d), out)
    return harness.compile_loop(out, work)


PAPER = {  # label -> changes to examples/paper.toml
    "norm, as printed": ("norm", {}),
    "norm, b = 0": ("norm", {"compensation__b": 0.0}),
    "weights, b = 0, h = [2, 1], width 3": ("weights", {"compensation__b": 0.0, "control__h": [2, 1]}),
    "weights, b = 0, h = [10, 1], width 1": ("weights", {"compensation__b": 0.0, "control__h": [10, 1],
                                                         "rbf__width": 1.0}),
    "weights, b = 3 (paper), h = [2, 1], width 3": ("weights", {"control__h": [2, 1]}),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a norm and a weights paper row, norm gravity and two arm "
                    "bounds, each run a tenth as long; prints only")
    quick = ap.parse_args(argv).quick
    scale = 10 if quick else 1  # runs a tenth as long
    lines = ["# Network term: norm (the paper) and weights", "",
             "Made by `.venv/bin/python benchmarks/network.py`, C closed loop (cfgen.verify.harness: NAME_step",
             "against NAME_plant, RK4 with 4 sub-steps, u held). theta_max: the default (40 for norm,",
             "1000 for weights; never reached in these runs: max |theta_i| is shown).", "",
             "## examples/paper.toml, 20 s", "",
             "| design | bounded | peak error [10, 20] s | RMS error [10, 20] s | peak abs(u) | max abs(theta_i) |",
             "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory(prefix="cfgen-net-") as tmp:
        work = Path(tmp)
        paper = load("paper")
        for k, (label, (net, sets)) in enumerate([list(PAPER.items())[i] for i in (0, 2)] if quick else PAPER.items()):
            r = harness.run(loop(variant(paper, f"p{k}", net, **sets), work), steps=20000 // scale, tail=0.5)
            th = ", ".join(f"{r.values[f'max_theta{i + 1}']:.3g}" for i in range(2))
            if r.bounded:
                lines.append(f"| {label} | yes | {r.tail_max:.4g} | {r.tail_rms:.4g} | {r.max_u:.4g} | {th} |")
            else:
                lines.append(f"| {label} | no (at {r.steps * 0.001:.2f} s) | - | - | - | - |")
        lines += ["", "## A constant unknown: f_2 = -9.81 (gravity), y_r = 0.5, 60 s", "",
                  "The paper's example with f = [0, -9.81], b = 0, sigma = 0.01, 10 nodes (weights: h = [10, 2]).",
                  "With sigma > 0 the leak itself leaves an offset of order sigma theta / h.", "",
                  "| design | peak error [54, 60] s | peak abs(u) | final abs(theta_2) |", "|---|---|---|---|"]
        for net in ("norm",) if quick else ("norm", "weights"):
            d = variant(paper, f"g_{net}", net, plant__f=["0", "-9.81"], reference__y_r="0.5",
                        compensation__b=0.0, control__sigma=0.01, rbf__nodes=10,
                        **({"control__h": [10, 2]} if net == "weights" else {}))
            r = harness.run(loop(d, work), steps=60000 // scale, tail=0.1)
            lines.append(f"| {net} | {r.tail_max:.3g} | {r.max_u:.4g} | {r.theta2:.4g} |")
        lines += arm(work, quick)
    if quick:
        print("\n".join(lines))
        return 0
    out = ROOT / "benchmarks" / "results" / "network.md"
    out.write_text("\n".join(lines) + "\n")
    print(out.read_text())
    return 0


def arm(work: Path, quick: bool = False) -> list[str]:
    """examples/arm.toml: the fault scenarios of benchmarks/robustness.py against theta_max (quick: no bound
    and the default, a tenth as long)."""
    base = load("arm")
    steps, at = (4000, 1000) if quick else (40000, 10000)
    n = len(base["plant"]["f"])
    nominal_exe = loop(variant(base, "arm_none", control__theta_max=math.inf), work)  # no bound
    free = harness.run(nominal_exe, steps=steps)
    top = [free.values[f"max_theta{i + 1}"] for i in range(n)]
    faults = robustness.faults("arm")
    default_exe = loop(variant(base, "arm_default"), work)
    rows = {"none (inf)": (nominal_exe, free),
            f"the default ({THETA_MAX_NORM:g})": (default_exe, harness.run(default_exe, steps=steps))}
    for scale in () if quick else (1.5, 3.0, 10.0):
        exe = loop(variant(base, f"arm_{int(scale * 10)}", control__theta_max=[scale * t for t in top]), work)
        rows[f"{scale:g} x the fault-free max"] = (exe, harness.run(exe, steps=steps))
    head = " | ".join(faults)
    lines = ["", "## examples/arm.toml: sensor faults against theta_max", "",
             "The fault scenarios of benchmarks/robustness.py (one fault on x1 at t = 10 s of a 40 s run;",
             "survived: bounded, nothing refused in the last 4 s, final error within 2x the fault-free run",
             f"+ 1e-3). Fault-free max theta_i: {', '.join(f'{t:.4g}' for t in top)}.", "",
             f"| theta_max | {head} |", "|---|" + "---|" * len(faults)]
    for label, (exe, nom) in rows.items():
        cells = []
        for kw in faults.values():
            r = harness.run(exe, steps=steps, at=at, **kw)
            cells.append("yes" if robustness.survived(r, nom) else ("no" if r.bounded else "unbounded"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


if __name__ == "__main__":
    raise SystemExit(main())
