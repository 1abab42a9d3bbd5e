"""The `--order N` family under the robust set of corners (issue #20, item 6): writes
benchmarks/results/family_robust.md, and with --grids the searches behind family.ROBUST
(benchmarks/results/family_robust_grids.md).

Each member's own NAME.c (double, and its float build) in the campaign library's C loop
(cfgen.campaign: the plant from the spec's text, integrated independently in double by RK4, 4
sub-steps), 20 s, scored on [10, 20] s, under CORNERS: nominal, f x 0.5, f x 2, sensor noise sd 1e-3
on every state (seeds 1..5) and 1 sample of delay; and x_1(0) + 0.1 with the controller started by
NAME_init_at from that x(0) (the binding's C loop, CController.sampled_loop, the plant by RK4 in
C), where the folder has it. A cell is the peak |y - y_r| on [10, 20] s, or DIV (the plant left
|x| <= 1e6 or went non-finite), or REF (samples refused: not bounded, whatever the error).

    .venv/bin/python benchmarks/family_robust.py [--max-order N]
    .venv/bin/python benchmarks/family_robust.py --grids        # the searches (minutes)
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import (
    family,  # noqa: E402
    generate,
)
from cfgen.campaign import loop, run, worker  # noqa: E402
from cfgen.core import status as codes  # noqa: E402
from cfgen.oracle import twins  # noqa: E402
from cfgen.spec import Spec, from_dict  # noqa: E402
from cfgen.spec.uncertainty import Scenario  # noqa: E402

OUT = ROOT / "benchmarks" / "results"
BAR = 0.05          # peak |y - y_r| on [10, 20] s
SEEDS = (1, 2, 3, 4, 5)
NOISE = 1e-3
OFFSET = 0.1        # of x_1(0), started by NAME_init_at
INIT_AT = f"x1(0) + {OFFSET:g}, init_at"


def corners(n: int) -> list[Scenario]:
    """The campaign corners of the robust set."""
    out = [Scenario("nominal"), Scenario("f x 0.5", f_scale=0.5), Scenario("f x 2", f_scale=2.0)]
    out += [Scenario(f"noise {k}", noise=(NOISE,) * n, noise_seed=k) for k in SEEDS]
    return [*out, Scenario("delay 1", delay=1)]


def cell(peak: float, refused: int, diverged: bool) -> str:
    """A run's figure: refused before diverged before the error (a refused run is never 'bounded')."""
    if refused:
        return "REF"
    return "DIV" if diverged or not math.isfinite(peak) else f"{peak:.3f}"


def tracks(cells: dict[str, str]) -> bool:
    return all(c not in ("REF", "DIV", "-") and float(c) <= BAR for c in cells.values())


def build(sp: Spec, work: Path, tag: str) -> Path:
    folder = work / tag / sp.name
    generate.build(sp, folder)
    return folder


def campaign_cells(sp: Spec, folder: Path) -> tuple[dict[str, str], float]:
    """The corners in the campaign library: their cells and the largest |u| applied."""
    lib = loop.build(folder, folder.parent)
    steps, tail_from, _ = run.window(sp, 20.0)
    scs = corners(sp.n)
    res = worker.run_rows(str(lib.path), np.array([loop.row(sp, s) for s in scs]), steps, tail_from)
    cells = {s.label: cell(r[0], int(r[3]), bool(r[5])) for s, r in zip(scs, res, strict=True)}
    return cells, float(res[:, 2].max())


def init_at_cell(sp: Spec, folder: Path) -> str:
    """x_1(0) + OFFSET, the controller started by NAME_init_at at that x(0): the binding's C loop, 20 s.
    '-' where the folder has no NAME_init_at."""
    from cfgen.verify.binding import CController

    c = CController(folder, workdir=folder.parent)
    if not hasattr(c, "init_at"):
        return "-"
    ref = twins.of(sp)
    t = np.arange(int(round(20.0 / sp.codegen.dt)) + 1) * sp.codegen.dt
    r = np.array([ref.reference_input(tk) for tk in t]).reshape(len(t), -1)
    x0 = list(family.start(sp.n)[0])
    x0[0] += OFFSET
    s0 = c.init_at(x0, r[0])
    if c.status:
        return "REF"
    X, _, _, status = c.sampled_loop(x0, s0, r, sp.codegen.dt, 4, 1e6, 1e12)
    refused = int(np.count_nonzero(np.asarray(status) & codes.ERR_MASK))
    tail = t[: len(X)] >= 10.0
    peak = float(np.abs(X[tail, 0] - np.sin(t[: len(X)][tail])).max()) if len(X) == len(t) else math.inf
    return cell(peak, refused, len(X) < len(t))


def member_cells(n: int, real: str, work: Path, rule: dict[str, Any] | None = None) -> tuple[dict[str, str], float]:
    """Every corner of member n (its rule, or `rule`) built in `real`: cells and the largest |u| applied in
    the campaign corners."""
    d = family.member(n, rule=rule)
    d["codegen"] = {**d["codegen"], "real": real}
    sp = from_dict(d, source=f"order{n}")
    folder = build(sp, work, f"{real}{n}")
    cells, peak_u = campaign_cells(sp, folder)
    cells[INIT_AT] = init_at_cell(sp, folder)
    return cells, peak_u


def table(orders: range, work: Path) -> list[str]:
    labels = [s.label for s in corners(1)] + [INIT_AT]
    lines = ["| N | real | " + " | ".join(labels)
             + " | peak \\|u\\| applied (campaign corners) | \\|u\\| bound | tracks to 0.05 |",
             "|---:|---|" + "---:|" * len(labels) + "---:|---:|---|"]
    for n in orders:
        for real in ("double", "float"):
            cells, peak_u = member_cells(n, real, work)
            ok = "yes" if tracks(cells) else "**no**"
            lines.append(f"| {n} | {real} | " + " | ".join(cells[k] for k in labels)
                         + f" | {peak_u:.3g} | {family.design(n)['actuator']['u_max']:g} | {ok} |")
            print(lines[-1], flush=True)
    return lines


# The searches behind family.ROBUST (docs/family.md): (order, base changes, axes "section.key": values).
GRIDS: list[tuple[int, dict[str, dict[str, Any]], dict[str, list[Any]]]] = [
    (2, {}, {"control.k": [3, 5, 8], "control.eps": [0.3, 0.2], "actuator.u_max": [20, 50]}),
    (3, {}, {"actuator.u_max": [6, 20, 50, 200, 1000]}),
    (4, {}, {"filter.beta": [100, 200], "actuator.u_max": [6, 20, 50, 100, 1000]}),
    (5, {}, {"filter.gamma": [0.7, 1, 1.4], "filter.beta": [20, 30, 40, 60], "control.k": [1, 1.5, 2],
             "control.eps": [0.3, 0.6], "actuator.u_max": [1000]}),
    (5, {"filter": {"gamma": 0.7, "beta": 30}, "control": {"k": 2}},
     {"actuator.u_max": [10, 20, 50, 100, 200, 500]}),
    (6, {}, {"filter.gamma": [0.7, 1], "filter.beta": [20, 30, 40, 60], "control.k": [1, 1.5, 2],
             "control.eps": [0.3, 1], "actuator.u_max": [1000]}),
    (6, {}, {"filter.gamma": [0.7], "filter.beta": [10, 15, 20, 30], "control.k": [1, 2], "control.eps": [2, 4],
             "control.theta_max": [1, 5], "actuator.u_max": [5000]}),
]


def changes_of(base: dict[str, dict[str, Any]], keys: list[str], values: tuple[Any, ...]) -> dict[str, dict[str, Any]]:
    out = {k: dict(v) for k, v in base.items()}
    for key, value in zip(keys, values, strict=True):
        section, name = key.split(".")
        out.setdefault(section, {})[name] = value
        if name == "u_max":
            out[section]["u_min"] = -value
    return out


def grids(work: Path) -> list[str]:
    """Each grid over family.design(n) (double, the campaign corners; no init_at column): one row a point."""
    lines: list[str] = []
    labels = [s.label for s in corners(1)]
    for n, base, axes in GRIDS:
        keys = list(axes)
        lines += ["", f"N = {n}, over family.design({n}) with {base or 'nothing'} changed:", "",
                  "| " + " | ".join(keys) + " | " + " | ".join(labels) + " | peak \\|u\\| | worst |",
                  "|" + "---:|" * (len(keys) + len(labels) + 2)]
        for values in itertools.product(*axes.values()):
            rule = family.with_changes(family.design(n), changes_of(base, keys, values))
            d = family.member(n, rule=rule)
            sp = from_dict(d, source=f"order{n}")
            cells, peak_u = campaign_cells(sp, build(sp, work, f"grid{n}"))
            worst = "fails" if not tracks(cells) else max(cells.values(), key=float)
            lines.append("| " + " | ".join(f"{v:g}" for v in values) + " | " + " | ".join(cells[k] for k in labels)
                         + f" | {peak_u:.3g} | {worst} |")
            print(lines[-1], flush=True)
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-order", type=int, default=10)
    ap.add_argument("--grids", action="store_true")
    args = ap.parse_args(argv)
    head = ("Made by `.venv/bin/python benchmarks/family_robust.py" + (" --grids" if args.grids else "")
            + "` (its docstring says what runs). A cell: the peak |y - y_r| on [10, 20] s, DIV (diverged) or REF "
            "(samples refused); tracks: every cell at most 0.05.")
    with tempfile.TemporaryDirectory(prefix="cfgen-family-robust-") as tmp:
        if args.grids:
            body, out = grids(Path(tmp)), OUT / "family_robust_grids.md"
        else:
            body, out = table(range(1, args.max_order + 1), Path(tmp)), OUT / "family_robust.md"
    out.write_text("\n".join(["# The --order N family, robust", "", head, "", *body]) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
