"""The designs of docs/designs.md compared: tracking on the paper example, and the linearized loop
of a chain of integrators against the order. Writes benchmarks/results/designs.md.

1. Each shipped example (examples/*.toml) with each design (its own parameters, the design's keys
   changed; or its tuned spec from benchmarks/results/tuned/), the generated C (double) in a
   compiled closed loop (cfgen.verify.harness: C step, C plant by RK4, u held): peak and RMS |y - y_r|
   on the second half of the run and peak |u| over the run.
2. The chain of integrators x_i' = x_{i+1}, x_n' = u (f = 0, g = 1), k_i = 5, gamma = 2,
   beta = 1000, a = b = 3, c = 5, reference filter: the largest real part of the continuous loop
   linearized at rest with theta frozen (cfgen.verify.check.linearize), n = 1..10, per compensation.

    .venv/bin/python benchmarks/designs.py          # writes benchmarks/results/designs.md
    .venv/bin/python benchmarks/designs.py --quick  # paper only, 2 s, one case per design, n = 1..3, prints only
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import tomllib
from pathlib import Path

from cfgen import generate
from cfgen import spec as specmod
from cfgen.verify import check, harness

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "designs.md"
EXAMPLES = (("paper", 20.0), ("varying_gain", 20.0), ("arm", 20.0), ("compressor", 200.0))  # (name, seconds)
# (label, [design] keys, [compensation] changes); None: the tuned spec, benchmarks/results/tuned/NAME.toml
CASES = (("paper/filter (as printed)", {}, {}), ("paper/filter, b = 0", {}, {"b": 0}),
         ("standard/filter", {"compensation": "standard"}, {}),
         ("standard/exact", {"compensation": "standard", "reference": "exact"}, {}),
         ("none/exact", {"compensation": "none", "reference": "exact"}, {}),
         ("weights", {"network": "weights"}, {}), ("weights, b = 0", {"network": "weights"}, {"b": 0}),
         ("tuned (`cfgen tune`)", None, {}))
TUNED = ROOT / "benchmarks" / "results" / "tuned"


def example(name: str) -> dict:
    with open(ROOT / "examples" / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def paper_dict() -> dict:
    return example("paper")


def case_spec(name: str, design: dict | None, compensation: dict) -> specmod.Spec | None:
    """The example with the case's design, or its tuned spec (None when there is none)."""
    if design is None:
        path = TUNED / f"{name}.toml"
        return specmod.load(path) if path.exists() else None
    d = copy.deepcopy(example(name))
    d.setdefault("design", {}).update(design)
    d["compensation"].update(compensation)
    return specmod.from_dict(d, source=f"examples/{name}.toml")


def tracking(work: Path, examples=EXAMPLES, cases=CASES) -> list[str]:
    """One row per design, one column per example: peak / RMS |y - y_r| on the run's second half,
    peak |u| over the run, of the generated C (double) in the compiled closed loop."""
    head = " | ".join(f"{n} ({t:g} s)" for n, t in examples)
    rows = [f"| design | {head} |", "|---|" + "---|" * len(examples)]
    for k, (label, design, compensation) in enumerate(cases):
        cells = []
        for name, seconds in examples:
            sp = case_spec(name, design, compensation)
            if sp is None:
                cells.append("no tune confirmed (tune.md)")
                continue
            folder = work / f"case{k}_{name}"
            generate.build(sp, folder)
            r = harness.run(harness.compile_loop(folder, work, name=f"loop{k}_{name}"),
                            steps=round(seconds / sp.codegen.dt), tail=0.5)
            cells.append(f"{r.tail_max:.3g} / {r.tail_rms:.3g}, u {r.max_u:.3g}" if r.bounded else "**diverged**")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return rows


def chain(n: int, comp: str, network: str = "norm") -> specmod.Spec:
    return specmod.from_dict({
        "name": "chain", "plant": {"order": n, "states": [f"x{i + 1}" for i in range(n)], "g": ["1"] * n,
                                   "f": ["0"] * n},
        "reference": {"y_r": "sin(t)"}, "filter": {"beta": 1000, "gamma": 2},
        "compensation": {"a": 3, "b": 3, "c": 5}, "control": {"k": 5, "eps": 1, "sigma": 0.1, "h": 20},
        "rbf": {"nodes": 3, "width": 3, "range": [-3, 3]}, "initial": {"x": [0.0] * n},
        "codegen": {"integrator": "zoh-rk4", "dt": 0.001}, "design": {"compensation": comp, "network": network}})


def stability(orders=range(1, 11)) -> list[str]:
    designs = (("paper", "paper", "norm"), ("standard", "standard", "norm"), ("none", "none", "norm"),
               ("weights (paper compensation)", "paper", "weights"))
    rows = ["| n | " + " | ".join(d[0] for d in designs) + " |", "|---:|" + "---:|" * len(designs)]
    for n in orders:
        vals = [max(e.real for e in check.linearize(chain(n, c, net)).eigenvalues) for _, c, net in designs]
        rows.append(f"| {n} | " + " | ".join(f"{v:.4g}" for v in vals) + " |")
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the paper example over 2 s, the designs but the tuned "
                    "one and the b = 0 variants, orders 1 to 3; prints only")
    quick = ap.parse_args(argv).quick
    examples = (("paper", 2.0),) if quick else EXAMPLES
    cases = tuple(c for c in CASES if c[1] is not None and not c[2]) if quick else CASES
    with tempfile.TemporaryDirectory(prefix="cfgen-designs-") as tmp:
        track = tracking(Path(tmp), examples, cases)
    lines = ["# Designs compared", "", "Written by `.venv/bin/python benchmarks/designs.py` (docs/designs.md has the "
             "equations).", "", "## Each design on each shipped example, generated C in a closed loop",
             "", "Cells: peak / RMS \\|y - y_r\\| on the second half of the run, peak \\|u\\| over the run; "
             "the example's own parameters with the design's keys changed, or its tuned spec "
             "(benchmarks/results/tuned/, `.venv/bin/python benchmarks/tune.py`).", "", *track, "",
             "## Linearized loop of a chain of integrators at rest (theta frozen)", "",
             "f = 0, g = 1, k_i = 5, gamma = 2, beta = 1000, a = b = 3, c = 5, reference filter: the largest real "
             "part of the eigenvalues of the continuous loop (cfgen.verify.check.linearize; negative: stable). "
             "The weights network linearizes like the norm one at rest (theta = 0), so its column follows its "
             "compensation's.",
             "",
             *stability(range(1, 4) if quick else range(1, 11)), ""]
    if quick:
        print("\n".join(lines))
        return
    OUT.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
