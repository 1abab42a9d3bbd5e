"""Error of each integrator against the continuous-time loop, for the paper example.

For dt in 0.1, 1, 5, 10 ms and each integrator, the generated C (double) runs the sampled
closed loop for 20 s (C step, C plant by RK4 with sub-steps of at most 0.1 ms, u held); the
error is the largest |y - y_cont| and |u - u_cont| at the sample times, against
scipy's solve_ivp of the continuous loop (rtol 1e-10). Writes a Markdown table to
benchmarks/results/integrators.md.

    .venv/bin/python benchmarks/integrators.py
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cfgen import generate
from cfgen import spec as specmod
from cfgen.codegen import discretize
from cfgen.design import designs
from cfgen.oracle.simulation import simulate_continuous, simulate_sampled
from cfgen.verify.binding import CController

ROOT = Path(__file__).resolve().parent.parent
DTS = (0.0001, 0.001, 0.005, 0.01)
INTEGRATORS = ("euler", "rk4", "zoh-euler", "zoh-rk4")
T = 20.0


def main() -> int:
    base = specmod.load(ROOT / "examples" / "paper.toml")
    t0 = time.time()
    cont = simulate_continuous(base, T, t_eval=np.arange(int(round(T / DTS[0])) + 1) * DTS[0])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for integ in INTEGRATORS:
            for dt in DTS:
                sp = base.renamed("bench").with_codegen(dt=dt, integrator=integ)
                limit = discretize.stability_limit(designs.build_controller(sp)).dt_max
                folder = Path(tmp) / f"{integ}_{dt}"
                generate.build(sp, folder)
                c = CController(folder, workdir=tmp)
                tr = simulate_sampled(sp, T, controller=c, plant=c.plant, substeps=max(1, round(dt / 1e-4)))
                every = int(round(dt / DTS[0]))
                if tr.diverged:
                    ey = eu = math.inf
                else:
                    ey = float(np.max(np.abs(tr.x[:, 0] - cont.x[::every, 0])))
                    eu = float(np.max(np.abs(tr.u - cont.u[::every])))
                rows.append((integ, dt, ey, eu, limit))
                print(f"{integ:10s} dt = {dt * 1e3:5.1f} ms: max|y - y_c| = {ey:.3e}, max|u - u_c| = {eu:.3e}",
                      flush=True)
    lines = ["| integrator | stability limit on the linear blocks | "
             + " | ".join(f"dt = {dt * 1e3:g} ms" for dt in DTS) + " |",
             "|---|---|" + "---|" * len(DTS)]
    for integ in INTEGRATORS:
        cells = [r for r in rows if r[0] == integ]
        lim = cells[0][4]
        lim_s = "none (exact)" if lim > 1 else f"{lim * 1e3:.2f} ms"
        if integ.startswith("zoh-"):
            lim_s = f"{lim:.1f} s (theta's -sigma only)"
        lines.append(f"| {integ} | {lim_s} | " + " | ".join(
            f"{r[2]:.2e} / {r[3]:.2e}" if math.isfinite(r[2]) else "diverges" for r in cells) + " |")
    out = ROOT / "benchmarks" / "results" / "integrators.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("Paper example, 20 s: max |y - y_cont| / max |u - u_cont| at the sample times, "
                   "generated C (double) against the continuous-time loop (solve_ivp, rtol 1e-10).\n"
                   "Made by `benchmarks/integrators.py`.\n\n" + "\n".join(lines) + "\n")
    print(f"wrote {out.relative_to(ROOT)} in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
