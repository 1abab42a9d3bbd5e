"""The designs of docs/designs.md compared: tracking on the paper example, and the linearized loop
of a chain of integrators against the order. Writes benchmarks/results/designs.md.

1. examples/paper.toml, 20 s, the generated C (double) in a compiled closed loop (cfgen.harness:
   C step, C plant by RK4, u held): peak and RMS |y - y_r| on [10, 20] s and peak |u| over the run,
   for paper/filter (as printed), paper with b = 0, standard/filter, standard/exact, none/exact.
2. The chain of integrators x_i' = x_{i+1}, x_n' = u (f = 0, g = 1), k_i = 5, gamma = 2,
   beta = 1000, a = b = 3, c = 5, reference filter: the largest real part of the continuous loop
   linearized at rest with theta frozen (cfgen.check.linearize), n = 1..10, per compensation.

    .venv/bin/python benchmarks/designs.py
"""

from __future__ import annotations

import copy
import tempfile
import tomllib
from pathlib import Path

from cfgen import check, generate, harness
from cfgen import spec as specmod

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "designs.md"
CASES = (("paper/filter (as printed)", "paper", "filter", {}), ("paper/filter, b = 0", "paper", "filter", {"b": 0}),
         ("standard/filter", "standard", "filter", {}), ("standard/exact", "standard", "exact", {}),
         ("none/exact", "none", "exact", {}))


def paper_dict() -> dict:
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        return tomllib.load(fh)


def tracking(work: Path) -> list[str]:
    rows = ["| design | peak \\|y - y_r\\| on [10, 20] s | RMS on [10, 20] s | peak \\|u\\| | bounded |",
            "|---|---:|---:|---:|---|"]
    for k, (label, comp, ref, compensation) in enumerate(CASES):
        d = copy.deepcopy(paper_dict())
        d["design"] = {"compensation": comp, "reference": ref}
        d["compensation"].update(compensation)
        folder = work / f"case{k}"
        generate.build(specmod.from_dict(d), folder)
        r = harness.run(harness.compile_loop(folder, work, name=f"loop{k}"), steps=20000, tail=0.5)
        rows.append(f"| {label} | {r.tail_max:.4g} | {r.tail_rms:.4g} | {r.max_u:.4g} | "
                    f"{'yes' if r.bounded else 'no'} |")
    return rows


def chain(n: int, comp: str) -> specmod.Spec:
    return specmod.from_dict({
        "name": "chain", "plant": {"order": n, "states": [f"x{i + 1}" for i in range(n)], "g": ["1"] * n,
                                   "f": ["0"] * n},
        "reference": {"y_r": "sin(t)"}, "filter": {"beta": 1000, "gamma": 2},
        "compensation": {"a": 3, "b": 3, "c": 5}, "control": {"k": 5, "eps": 1, "sigma": 0.1, "h": 20},
        "rbf": {"nodes": 3, "width": 3, "range": [-3, 3]}, "initial": {"x": [0.0] * n},
        "codegen": {"integrator": "zoh-rk4", "dt": 0.001}, "design": {"compensation": comp}})


def stability() -> list[str]:
    comps = ("paper", "standard", "none")
    rows = ["| n | " + " | ".join(comps) + " |", "|---:|" + "---:|" * len(comps)]
    for n in range(1, 11):
        vals = [max(e.real for e in check.linearize(chain(n, c)).eigenvalues) for c in comps]
        rows.append(f"| {n} | " + " | ".join(f"{v:.4g}" for v in vals) + " |")
    return rows


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="cfgen-designs-") as tmp:
        track = tracking(Path(tmp))
    lines = ["# Designs compared", "", "Written by `.venv/bin/python benchmarks/designs.py` (docs/designs.md has the "
             "equations).", "", "## The paper example (examples/paper.toml), 20 s, generated C in a closed loop",
             "", *track, "", "## Linearized loop of a chain of integrators at rest (theta frozen)", "",
             "f = 0, g = 1, k_i = 5, gamma = 2, beta = 1000, a = b = 3, c = 5, reference filter: the largest real "
             "part of the eigenvalues of the continuous loop (cfgen.check.linearize; negative: stable).", "",
             *stability(), ""]
    OUT.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
