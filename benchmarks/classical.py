"""The paper's claim, measured: classical backstepping against cfgen's command-filtered law.

Classical backstepping has no command filters: alpha_i needs the time derivative of
alpha_{i-1}, written out analytically along the closed-loop dynamics, so each step
differentiates everything before it. Here it is built symbolically with CasADi for the family
plants of `cfgen build --order n` (cfgen/family/rule.py: g_i = 1, f_1 = 2 x1^2, f_i = x_{i-1} + cos(x_i),
y_r = sin(t)), with the same gains k_i, eps_i, h_i, sigma_i and the same RBF network (the same
`network.rbf_energy` block, the same centers and width) as cfgen's controller:

    e_1 = x_1 - y_r(t),   e_i = x_i - alpha_{i-1}
    alpha_i = (-k_i e_i - e_i theta_i Psi_i(xbar_i) / (2 eps_i^2) - e_i/2 - g_{i-1} e_{i-1} + d_{i-1}) / g_i
    d_0 = y_r'(t),   d_{i-1} = sum_{k<i} d alpha_{i-1}/d x_k  g_k x_{k+1}
                             + sum_{k<i} d alpha_{i-1}/d theta_k  theta_k'  + d alpha_{i-1}/d t
    theta_k' = h_k e_k^2 Psi_k / (2 eps_k^2) - sigma_k theta_k           (eq. 16 with e_k for S_k)
    u = alpha_n

Choice (the "rbf" law, the table's main columns): f_i is unknown, as for cfgen; the RBF term
stands for it and the derivative d_{i-1} uses only the known part of x_k' (g_k x_{k+1}), as in
adaptive neural backstepping. The "known f" law (last columns) is the textbook form with f known:
alpha_i = (-k_i e_i - g_{i-1} e_{i-1} - f_i + d_{i-1}) / g_i, d_{i-1} along x_k' = g_k x_{k+1} + f_k, no
network. The derivatives are CasADi jacobians (`ca.jacobian(alpha, v) @ v'`).

Both laws and cfgen's u (its output kernel: u = alpha_n from the controller state, x and y_r)
are measured the same way: `ca.Function(..., {"cse": True})` and its n_instructions (SX
instructions, inputs and outputs included), then printed by cfgen's own C printer
(`cprint.print_function`, the same printer for all), which gives the arithmetic operations and
the C bytes and lines of the function. Writes benchmarks/results/classical.md and
docs/figures/classical.png.

    .venv/bin/python benchmarks/classical.py [--quick] [--out DIR]

--quick: n = 1..4; --out DIR: write DIR/classical.md and DIR/classical.png instead.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import casadi as ca
import numpy as np

from benchmarks import figure
from cfgen import family
from cfgen.codegen import cprint
from cfgen.design import designs, model, network

ORDERS = tuple(range(1, 9))
QUICK_ORDERS = (1, 2, 3, 4)


def classical_law(n: int, known_f: bool) -> tuple[ca.Function, float]:
    """u = alpha_n of classical backstepping for family member n, and the seconds to build it."""
    t0 = time.perf_counter()
    sp = family.spec(n)
    m = model.build(sp)
    x, t, g, f = m.x, m.t, m.g, m.f
    kp, rb = sp.control, sp.rbf
    centers = np.asarray(rb.centers, dtype=float)
    theta = ca.SX.sym("theta", n)
    dy_r = ca.jacobian(m.y_r, t)
    alpha: list = []
    e: list = []
    dtheta: list = []
    for i in range(n):
        e.append(x[i] - (m.y_r if i == 0 else alpha[i - 1]))
        if i == 0:
            d = dy_r
        else:  # the analytic time derivative of alpha_{i-1} along the dynamics
            xs = ca.vertcat(*[x[k] for k in range(i)])
            xdot = ca.vertcat(*[g[k] * x[k + 1] + (f[k] if known_f else 0) for k in range(i)])
            d = ca.mtimes(ca.jacobian(alpha[i - 1], xs), xdot) + ca.jacobian(alpha[i - 1], t)
            if not known_f:
                ths = ca.vertcat(*[theta[k] for k in range(i)])
                d = d + ca.mtimes(ca.jacobian(alpha[i - 1], ths), ca.vertcat(*dtheta))
        cross = g[i - 1] * e[i - 1] if i > 0 else 0
        if known_f:
            alpha.append((-kp.k[i] * e[i] - cross - f[i] + d) / g[i])
        else:
            Psi = network.rbf_energy([x[k] for k in range(i + 1)], centers[:, : i + 1], rb.width)
            alpha.append((-kp.k[i] * e[i] - e[i] * theta[i] * Psi / (2.0 * kp.eps[i] ** 2) - e[i] / 2.0 - cross + d)
                         / g[i])
            dtheta.append(kp.h[i] * e[i] ** 2 * Psi / (2.0 * kp.eps[i] ** 2) - kp.sigma[i] * theta[i])  # eq. 16
    ins, names = ([x, t], ["x", "t"]) if known_f else ([theta, x, t], ["theta", "x", "t"])
    fn = ca.Function("classical", ins, [alpha[-1]], names, ["u"], {"cse": True})
    return fn, time.perf_counter() - t0


def printed(fn: ca.Function) -> cprint.Kernel:
    """`fn` through cfgen's C printer (inputs read from arrays named after them)."""
    names = tuple(fn.name_in())
    readers = [(lambda k, a=a: f"{a}[{k}]") for a in names]
    sig = ", ".join(f"const double *{a}" for a in names) + ", double *u"
    return cprint.print_function(fn, f"{fn.name()}_kernel", sig, "double", "double", readers,
                                 [lambda k: "*u"], None, names)


def cfgen_law(n: int) -> tuple[ca.Function, float]:
    t0 = time.perf_counter()
    ctrl = designs.build_controller(family.spec(n))
    return ctrl.output, time.perf_counter() - t0


def row(n: int) -> dict:
    out: dict = {"n": n}
    for key, (fn, secs) in (("cfgen", cfgen_law(n)), ("classical", classical_law(n, False)),
                            ("known_f", classical_law(n, True))):
        k = printed(fn)
        out[key] = {"sx": fn.n_instructions(), "ops": k.operations, "bytes": len(k.text.encode()),
                    "lines": k.text.count("\n"), "seconds": secs}
    return out


def table(rows: list[dict]) -> list[str]:
    head = ("| n | cfgen SX instr. | cfgen ops | cfgen C bytes | classical SX instr. | classical ops "
            "| classical C bytes | classical / cfgen ops | known-f classical ops | known-f C bytes "
            "| build s (cfgen / classical) |")
    out = [head, "|" + "---:|" * (head.count("|") - 1)]
    for r in rows:
        c, k, kf = r["cfgen"], r["classical"], r["known_f"]
        out.append(f"| {r['n']} | {c['sx']:,} | {c['ops']:,} | {c['bytes']:,} | {k['sx']:,} | {k['ops']:,} | "
                   f"{k['bytes']:,} | {k['ops'] / c['ops']:.2f} | {kf['ops']:,} | {kf['bytes']:,} | "
                   f"{c['seconds']:.2f} / {k['seconds']:.2f} |")
    return out


def plot(rows: list[dict], dest: Path) -> None:
    ns = [r["n"] for r in rows]
    laws = (("cfgen", "cfgen (command filtered)"), ("classical", "classical, same RBF terms"),
            ("known_f", "classical, f known"))
    panels = [(label, [(name, ns, [r[law][key] for r in rows]) for law, name in laws])
              for key, label in (("ops", "arithmetic operations of u"), ("bytes", "C of u (bytes)"))]
    figure.log_panels(panels, "Explosion of complexity: u = alpha_n, family plants, 30 RBF nodes, same C printer",
                      dest, (1, 2), (10, 4))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n = 1..4 only")
    ap.add_argument("--out", type=Path, help="folder for classical.md and classical.png")
    args = ap.parse_args(argv)
    rows = []
    for n in QUICK_ORDERS if args.quick else ORDERS:
        rows.append(row(n))
        print(table(rows)[-1], flush=True)
    md = args.out / "classical.md" if args.out else ROOT / "benchmarks" / "results" / "classical.md"
    png = args.out / "classical.png" if args.out else ROOT / "docs" / "figures" / "classical.png"
    growth = [(r["n"], r["classical"]["ops"] / rows[0]["classical"]["ops"], r["cfgen"]["ops"] / rows[0]["cfgen"]["ops"])
              for r in rows]
    lines = ["# Classical backstepping against command filtering (the paper's first claim)", "",
             f"Made by `.venv/bin/python benchmarks/classical.py{' --quick' if args.quick else ''}`. The control law "
             "u = alpha_n for the family plants of `cfgen build --order n` (30 RBF nodes), built in CasADi SX with "
             "common subexpressions eliminated and printed by cfgen's own C printer (docs/scaling.md says how the "
             "classical law is built). *SX instr.*: `Function.n_instructions()`; *ops*: arithmetic operations "
             "in the printed C; *C bytes*: the printed function.", "", *table(rows), "",
             "Growth from n = 1 (operations of u at n over those at n = 1): "
             + "; ".join(f"n = {n}: classical x{a:,.1f}, cfgen x{b:.1f}" for n, a, b in growth) + "."]
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(lines) + "\n")
    plot(rows, png)
    print(f"wrote {md} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
