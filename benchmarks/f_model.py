"""[plant] f_model, the known part of f (docs/designs.md): a maglev-style plant with gravity known.

    .venv/bin/python benchmarks/f_model.py          # writes benchmarks/results/f_model.md
    .venv/bin/python benchmarks/f_model.py --quick  # the constant y_r, two rows, 4 s runs, prints only (CI)

tests/data/maglev.toml: x1' = x2, x2' = -g0 - 0.4 x2 + km u with gravity g0 = 9.81 in f_model (the
drag 0.4 x2 stays unknown), against the same plant with f_model left out (the paper's design: the
RBF network must dominate gravity too), each with the paper's 30 nodes and with fewer. Each row is
the generated C (NAME_step through cfgen.verify.binding) in the sampled loop of cfgen.oracle.simulation against
the spec's plant (RK4, u held), 40 s at dt = 1 ms; the error e = y - y_r on the second half
[20, 40] s: its mean over whole periods of y_r (the steady offset) and its peak. The tests
(tests/design/test_f_model.py) use the helpers below on shorter runs.
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import generate  # noqa: E402
from cfgen import spec as specmod  # noqa: E402
from cfgen.oracle.simulation import simulate_sampled  # noqa: E402
from cfgen.verify.binding import CController  # noqa: E402

SPEC = ROOT / "tests" / "data" / "maglev.toml"
DURATION = 40.0
REFERENCES = {"0.5 + 0.1 sin(t)": ("0.5 + 0.1*sin(t)", 2 * np.pi), "0.5 (constant)": ("0.5", None)}  # y_r, period
ROWS = [(False, 30), (False, 5), (True, 5), (True, 1)]  # (gravity in f_model, RBF nodes)


def maglev(known: bool, nodes: int, y_r: str | None = None) -> dict[str, Any]:
    """tests/data/maglev.toml with gravity in f_model or not (f_model left out), `nodes` RBF nodes,
    and another reference when given."""
    with open(SPEC, "rb") as fh:
        d = copy.deepcopy(tomllib.load(fh))
    d["name"] = f"mag_{'k' if known else 'f'}{nodes}"
    if not known:
        del d["plant"]["f_model"]
    d["rbf"]["nodes"] = nodes
    if y_r is not None:
        d["reference"]["y_r"] = y_r
    return d


def c_loop(d: dict[str, Any], work: Path, duration: float):
    """The generated C of spec content d in the sampled loop against its plant (a Trajectory)."""
    sp = specmod.from_dict(d)
    out = work / sp.name
    generate.build(sp, out)
    c = CController(out, workdir=work)
    return simulate_sampled(sp, duration, controller=c, plant=c.plant)


def second_half(traj, period: float | None) -> tuple[float, float, float]:
    """(mean, peak |.|) of y - y_r on the run's second half, and the peak |u| of the whole run. With a
    periodic y_r the mean is over the whole periods that end the run within that half (a part of a
    period of the tracking lag would count as an offset)."""
    end = traj.t[-1]
    start = end / 2 if period is None else end - period * np.floor(end / 2 / period)
    e = traj.y - traj.y_r
    mean = float(e[traj.t >= start - 1e-9].mean())
    return mean, float(np.abs(e[traj.t >= end / 2]).max()), float(np.abs(traj.u).max())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the constant y_r with gravity known and left out at 5 "
                    "nodes, 4 s runs; prints only")
    quick = ap.parse_args(argv).quick
    duration = 4.0 if quick else DURATION
    references = dict(list(REFERENCES.items())[1:]) if quick else REFERENCES
    rows = [(False, 5), (True, 5)] if quick else ROWS
    lines = ["Gravity in [plant] f_model. Made by `.venv/bin/python benchmarks/f_model.py`:",
             "tests/data/maglev.toml (x1' = x2, x2' = -g0 - 0.4 x2 + km u, g0 = 9.81, km = 2, the paper's",
             "parameters otherwise), the generated C in the sampled loop against the plant (RK4, u held),",
             f"{duration:g} s at dt = 1 ms. Offset: the mean of y - y_r over the whole periods of y_r in the",
             "second half (all of it for a constant y_r); peak: the largest magnitude of y - y_r on the",
             "second half.", "",
             "| y_r | f_model | RBF nodes | offset | peak error | peak abs(u) |", "|---|---|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory(prefix="cfgen-fmodel-") as tmp:
        for label, (y_r, period) in references.items():
            for k, (known, nodes) in enumerate(rows):
                d = maglev(known, nodes, y_r)
                d["name"] += f"_{len(y_r)}{k}"
                traj = c_loop(d, Path(tmp), duration)
                if traj.diverged:
                    lines.append(f"| {label} | {'gravity' if known else '0'} | {nodes} | diverged | - | - |")
                    continue
                offset, peak, peak_u = second_half(traj, period)
                lines.append(f"| {label} | {'[0, -g0]' if known else '0 (left out)'} | {nodes} | {offset:.3g} | "
                             f"{peak:.3g} | {peak_u:.4g} |")
    if quick:
        print("\n".join(lines))
        return 0
    out = ROOT / "benchmarks" / "results" / "f_model.md"
    out.write_text("\n".join(lines) + "\n")
    print(out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
