"""How much sensor noise the high-order members (N >= 6) survive (issue #20, item 4): writes
benchmarks/results/family_noise.md.

For each member and each candidate design (the rule, family.design(n); then the high-order rule, DESIGN with
HIGH_ORDER, with a few keys changed: `candidates`), its own NAME.c
(double) in the campaign library's C loop (cfgen.campaign: the plant from the spec's text, RK4 in
double, 4 sub-steps, 20 s): the nominal plant, f x 0.5 and f x 2, and the noise margin, the largest
sensor-noise sd of 1e-9, 1e-8, ..., 1e-3 (on every state) at which seeds 1 and 2 both track to 0.05 on
[10, 20] s with no refused sample (the sweep stops at the first sd that fails). The robust bar needs
1e-3 (and seeds 1..5, benchmarks/family_robust.py).

    .venv/bin/python benchmarks/family_noise.py [--orders 6 7 8]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import family_robust as fr  # noqa: E402

from cfgen import family  # noqa: E402
from cfgen.campaign import loop, run, worker  # noqa: E402
from cfgen.spec import from_dict  # noqa: E402
from cfgen.spec.uncertainty import Scenario  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "family_noise.md"
LEVELS = [10.0 ** e for e in range(-9, -2)]  # 1e-9 .. 1e-3
SEEDS = (1, 2)
HIGH_RULE: dict[str, dict[str, Any]] = {"control": {}}  # no change to the high-order rule (a non-empty dict: `base`)


def candidates(n: int) -> list[tuple[str, dict[str, dict[str, Any]]]]:
    """(label, changes to the high-order rule, `base`): the rule (family.design(n)), at N = 6 the high-order
    rule that its per-step row replaced, then without the network damping below step N - 1
    (eps_i = 10 for i <= N - 2, where f_i = 0: the damping gain theta Psi / (2 eps^2) drops from 44 to
    0.4 at step 1), then slower filters and a wider actuator bound over that."""
    low = {"eps": [10.0] * (n - 2) + [1.0, 1.0]}

    def u(b: float) -> dict[str, float]:
        return {"u_min": -b, "u_max": b}

    rising = [float(round(v, 3)) for v in np.linspace(30, 80, n)]
    own = [("the high-order rule (HIGH_ORDER)", HIGH_RULE)] if n in family.ROBUST else []  # N = 6's row replaces it
    return [
        ("the rule (family.design)", {}),
        *own,
        ("A: eps_i = 10 below step N - 1", {"control": low}),
        ("A, beta 100, gamma 1, |u| <= 500",
         {"control": low, "filter": {"beta": 100, "gamma": 1}, "actuator": u(500)}),
        ("A, beta 50, gamma 0.7, |u| <= 500",
         {"control": low, "filter": {"beta": 50, "gamma": 0.7}, "actuator": u(500)}),
        ("A, beta 40, gamma 0.7, |u| <= 5000",
         {"control": low, "filter": {"beta": 40, "gamma": 0.7}, "actuator": u(5000)}),
        ("A, beta 30..80 rising, gamma 0.7, |u| <= 5000",
         {"control": low, "filter": {"beta": rising, "gamma": 0.7}, "actuator": u(5000)}),
    ]


def base(n: int, changes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The rule a candidate changes: family.design(n) for the rule itself, else the high-order rule
    (DESIGN with HIGH_ORDER), which the candidates were made for (also at N = 6, whose own row is per step)."""
    return family.design(n) if not changes else family.with_changes(family.DESIGN, family.HIGH_ORDER)


def measure(n: int, changes: dict[str, dict[str, Any]], work: Path) -> list[str]:
    """nominal, f x 0.5, f x 2 cells and the noise margin of member n with `changes` (to `base`)."""
    sp = from_dict(family.member(n, rule=family.with_changes(base(n, changes), changes)), source=f"order{n}")
    folder = fr.build(sp, work, "noise")
    lib = loop.build(folder, folder.parent)
    steps, tail_from, _ = run.window(sp, 20.0)

    def cells(scs: list[Scenario]) -> list[str]:
        res = worker.run_rows(str(lib.path), np.array([loop.row(sp, s) for s in scs]), steps, tail_from)
        return [fr.cell(r[0], int(r[3]), bool(r[5])) for r in res]

    out = cells([Scenario("nominal"), Scenario("f x 0.5", f_scale=0.5), Scenario("f x 2", f_scale=2.0)])
    margin = "none"
    for sd in LEVELS:
        got = cells([Scenario(f"noise {k}", noise=(sd,) * n, noise_seed=k) for k in SEEDS])
        if not fr.tracks(dict(enumerate(got))):
            break
        margin = f"{sd:.0e}"
    return [*out, margin]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orders", type=int, nargs="+", default=[6, 7, 8])
    args = ap.parse_args(argv)
    lines = ["# Noise margin of the high-order members", "",
             "Made by `.venv/bin/python benchmarks/family_noise.py` (its docstring says what runs). Margin: the "
             "largest sensor-noise sd (every state, seeds 1 and 2) of 1e-9 .. 1e-3 that tracks to 0.05 on "
             "[10, 20] s; the robust bar is 1e-3.", "",
             "| N | design | nominal | f x 0.5 | f x 2 | noise margin |", "|---:|---|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory(prefix="cfgen-family-noise-") as tmp:
        for n in args.orders:
            for label, changes in candidates(n):
                row = f"| {n} | {label} | " + " | ".join(measure(n, changes, Path(tmp))) + " |"
                lines.append(row)
                print(row, flush=True)
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
