"""The `cfgen build --order N` family (cfgen/family/rule.py) measured: writes benchmarks/results/family.md.

For N = 1..10: the member's generated C (double) in the compiled closed loop (cfgen.verify.harness: C
step, C plant by RK4, u held), 20 s at the member's dt: bounded or not, peak and RMS
|y - sin(t)| on [10, 20] s, peak |u| over the run, refused samples; and the largest real part of
the loop linearized at the initial state (continuous, theta frozen; cfgen.verify.check.linearize), with
its transient amplification max_t ||e^{At}||_2 over t in (0, 1] s (how far from normal the loop
is: a perturbation can grow by that factor before it decays, even where the loop is stable).
N = 9 and 10 are beyond the family's documented range (1..8) and are built the same way.

    .venv/bin/python benchmarks/family.py [--max-order N]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from cfgen import family, generate
from cfgen.spec import from_dict
from cfgen.verify import check, harness

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "family.md"


def amplification(A: np.ndarray) -> float:
    """max ||e^{At}||_2 over t = 0.01, 0.02, ..., 1 s."""
    step = expm(A * 0.01)
    E, out = np.eye(len(A)), 1.0
    for _ in range(100):
        E = E @ step
        out = max(out, float(np.linalg.norm(E, 2)))
    return out


OFFSETS = (1e-6, 1e-4, 1e-2, 0.1)  # of x_1(0), the controller's start unchanged


def tracks(sp, work: Path, tag: str) -> tuple[harness.Result, int, bool]:
    """The member's compiled C loop: its result, refused samples, and whether it tracks to 0.05."""
    folder = work / f"{sp.name}{tag}"
    generate.build(sp, folder)
    r = harness.run(harness.compile_loop(folder, work, name=f"loop{tag}"), steps=round(20.0 / sp.codegen.dt),
                    tail=0.5)
    refused = sum(int(v) for k, v in r.counts.items() if k.startswith("err"))
    return r, refused, bool(r.bounded and refused == 0 and r.tail_max <= 0.05)


def tolerated(n: int, work: Path, restart: bool) -> str:
    """The largest of OFFSETS added to x_1(0) (the plant off the documented start) that still tracks;
    restart: the controller's start made for that x(0) (family.member(n, x0)), else left as it was."""
    best = "none"
    for k, dx in enumerate(OFFSETS):
        d = family.offset(n, dx, restart)
        if not tracks(from_dict(d, source=f"order{n}"), work, f"_dx{k}{'r' if restart else ''}")[2]:
            break
        best = f"{dx:g}"
    return best


def bounded_cell(r: harness.Result, refused: int) -> str:
    """The *bounded* column: yes only for a run that stayed bounded with no refused sample; no for
    one that left the bounds (stopped early); refused for one that stayed within them only because
    the controller refused samples and applied its safe u (that is not bounded either)."""
    if not r.bounded:
        return "**no**"
    return f"**refused** ({refused:,} of {int(r.steps):,} samples)" if refused else "yes"


def row(n: int, work: Path) -> str:
    sp = family.spec(n)
    r, refused, ok_track = tracks(sp, work, "")
    lin = check.linearize(sp)
    eig = max(e.real for e in lin.eigenvalues)
    sat = r.counts["saturated"]
    track = (f"{r.tail_max:.3g} | {r.tail_rms:.3g}" if r.bounded and not refused else "- | -")
    ok = "yes" if ok_track else "**no**"
    off = tolerated(n, work, False) if ok_track else "-"
    off_restart = tolerated(n, work, True) if ok_track else "-"
    return (f"| {n} | {bounded_cell(r, refused)} | {track} | {r.max_u:.3g} | {sat} | {refused} | {eig:.3g} | "
            f"{amplification(lin.A):.2g} | {ok} | {off} | {off_restart} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-order", type=int, default=10)
    args = ap.parse_args()
    lines = ["# The --order N family", "", "Written by `.venv/bin/python benchmarks/family.py` (cfgen/family/rule.py "
             "has the plant and the design rule). Compiled C closed loop, 20 s; errors on [10, 20] s (- where the run "
             "was not bounded or had refused samples); *bounded*: yes, no (left the bounds), or refused (kept "
             "within them by refused samples and the safe u: not bounded); tracks: bounded, no refused sample "
             "and peak error <= 0.05. "
             "*x_1(0) offset*: the largest of "
             f"{', '.join(map(str, OFFSETS))} added to the plant's x_1(0), the controller's start unchanged, "
             "with which the member still tracks; *controller started for it*: the same with the controller's "
             "start made for that x(0) (`family.member(n, x0)`: for N >= 7 the consistent start at x0).", "",
             "| N | bounded | peak \\|y - y_r\\| | RMS | peak \\|u\\| | clamped samples | refused samples | "
             "largest Re(eig), linearized at x0 | max ||e^{At}|| | tracks to 0.05 | x_1(0) offset still tracked | "
             "same, controller started for it |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|"]
    with tempfile.TemporaryDirectory(prefix="cfgen-family-") as tmp:
        for n in range(1, args.max_order + 1):
            lines.append(row(n, Path(tmp)))
            print(lines[-1], flush=True)
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
