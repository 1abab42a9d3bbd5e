"""How the robust rows of the high-order members (family.ROBUST, N >= 6) are found (issue #20, item 6):
a linear model of the loop's noise gain, then CMA-ES on the compiled C loop. Prints what it finds; the
members under the whole robust set are measured by benchmarks/family_robust.py.

1. The linear model (`linear_model`): the standard/exact design on the chain x_i' = x_{i+1}, x_N' = u + d,
   with the network term as a fixed damping D_i = theta_i Psi_i / (2 eps_i^2) + 1/2 and the measurement
   m_i = x_i + n_i:

       ztilde_i = m_i - x_i^c,  s_i = ztilde_i - xi_i
       alpha_i  = -k_i ztilde_i - D_i s_i + x_i^c' - s_{i-1},   u = alpha_N
       z_{i,1}' = beta_i z_{i,2},  z_{i,2}' = -2 gamma_i beta_i z_{i,2} - beta_i (z_{i,1} - alpha_{i-1})   (i >= 2)
       xi_i'    = -k_i xi_i + (z_{i+1,1} - alpha_i) + xi_{i+1},  xi_N' = -k_N xi_N
       x_1^c = y_r, x_1^c' = y_r' (reference = "exact"),  x_i^c = z_{i,1}, x_i^c' = beta_i z_{i,2}

   The sensor noise (sd 1e-3 per sample, held for dt) gives the stationary covariance P of the
   ZOH-discretized loop, Ad P Ad' - P + sd^2 Bd Bd' = 0: the RMS of every plant state and of u. The
   tracking error at w = 1 (y_r = sin t) and the error that a unit disturbance d on x_{N-1}' and x_N'
   leaves at w = 0 and 2 (f_{N-1} = 2 x_{N-1}^2 = 1 - cos 2t along the trajectory) come from the
   frequency response. `linear_score` minimises log10 of the noise RMS of x_{N-1} (+ 0.3 that of x_N,
   + 0.1 that of u) under: error <= etol, every eigenvalue left of -margin, also with the plant's
   Jacobian terms d(2 x^2)/dx = +-8 and +-2 added, and the start-up of NAME_init_at (z_{i,2} = 0) moving
   x_{N-1} by at most 0.2.
2. CMA-ES on the C loop (`cfgen.tune.parametric.Loop`: the product's step, rk4, with k, eps, beta, gamma
   as runtime data; theta_i held at theta_max = 1 by sigma = 0), from the linear optimum, on the robust
   set: nominal, f x 0.5, f x 2, noise sd 1e-3 seeds 1..5, 1 sample of delay, x_1(0) + 0.1 (every run
   started by NAME_init_at). Cost: the worst peak |y - y_r| on [10, 20] s, plus 10 + 10 x (the fraction
   of the run lost) per failed scenario.

    .venv/bin/python benchmarks/family_high.py N [--linear-evals 3000] [--c-evals 600] [--seed 1]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import cma
import numpy as np
from scipy.linalg import expm, solve_discrete_lyapunov

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import family  # noqa: E402
from cfgen.spec import from_dict  # noqa: E402
from cfgen.spec.uncertainty import Scenario  # noqa: E402
from cfgen.tune import parametric  # noqa: E402
from cfgen.tune.parameters import Run  # noqa: E402

PSI = [17.5, 11.4, 9.0, 5.8, 5.2, 4.0, 3.5, 3.0, 2.6, 2.3]  # Psi_i at the start (30 nodes, width 3, on [-3, 3])
DT, SD = 1e-3, 1e-3
U_BOUND = 1000.0


def linear_model(n: int, k, d, beta, gamma) -> tuple[np.ndarray, ...]:
    """A, B_noise, B_reference (y_r, y_r'), B_disturbance (on x_{N-1}', x_N'), and u = Cu w + Du n of the
    linear loop in the module docstring; w = [x_1..x_N, z_{2,1}, z_{2,2}, .., z_{N,2}, xi_1..xi_N]."""
    k, d, beta, gamma = (np.broadcast_to(v, n).astype(float) for v in (k, d, beta, gamma))
    nw = n + 2 * (n - 1) + n

    def zi(i: int) -> int:
        return n + 2 * (i - 2)

    def xii(i: int) -> int:
        return n + 2 * (n - 1) + i - 1

    def rates(w, noise, r, dist):
        m = w[:n] + noise
        xc, xcd = np.zeros(n + 1), np.zeros(n + 1)
        xc[1], xcd[1] = r[0], r[1]
        for i in range(2, n + 1):
            xc[i], xcd[i] = w[zi(i)], beta[i - 1] * w[zi(i) + 1]
        alpha, s = np.zeros(n + 1), np.zeros(n + 1)
        for i in range(1, n + 1):
            zt = m[i - 1] - xc[i]
            s[i] = zt - w[xii(i)]
            alpha[i] = -k[i - 1] * zt - d[i - 1] * s[i] + xcd[i] - s[i - 1]
        dw = np.zeros(nw)
        dw[: n - 1] = w[1:n]
        dw[n - 1] = alpha[n]
        dw[n - 2] += dist[0]
        dw[n - 1] += dist[1]
        for i in range(2, n + 1):
            j = zi(i)
            dw[j] = beta[i - 1] * w[j + 1]
            dw[j + 1] = -2 * gamma[i - 1] * beta[i - 1] * w[j + 1] - beta[i - 1] * (w[j] - alpha[i - 1])
        for i in range(1, n):
            dw[xii(i)] = -k[i - 1] * w[xii(i)] + (w[zi(i + 1)] - alpha[i]) + w[xii(i + 1)]
        dw[xii(n)] = -k[n - 1] * w[xii(n)]
        return dw, alpha[n]

    z = np.zeros
    a = np.column_stack([rates(e, z(n), z(2), z(2))[0] for e in np.eye(nw)])
    bn = np.column_stack([rates(z(nw), e, z(2), z(2))[0] for e in np.eye(n)])
    br = np.column_stack([rates(z(nw), z(n), e, z(2))[0] for e in np.eye(2)])
    bd = np.column_stack([rates(z(nw), z(n), z(2), e)[0] for e in np.eye(2)])
    cu = np.array([rates(e, z(n), z(2), z(2))[1] for e in np.eye(nw)])
    du = np.array([rates(z(nw), e, z(2), z(2))[1] for e in np.eye(n)])
    return a, bn, br, bd, cu, du


def unpack(n: int, y: np.ndarray) -> tuple[np.ndarray, ...]:
    """k, D, beta, gamma (beta_1, gamma_1 unused: reference = "exact") of the linear search's log10 point y."""
    k, d = 10 ** y[:n], 0.5 + 10 ** y[n:2 * n]
    return k, d, np.r_[1.0, 10 ** y[2 * n:3 * n - 1]], np.r_[1.0, 10 ** y[3 * n - 1:4 * n - 2]]


def noise_rms(a: np.ndarray, bn: np.ndarray, cu: np.ndarray, du: np.ndarray) -> tuple[np.ndarray, float]:
    """RMS of the plant states and of u under sensor noise of sd SD per sample on every state."""
    nw, n = a.shape[0], bn.shape[1]
    m = expm(np.block([[a, bn], [np.zeros((n, nw + n))]]) * DT)
    ad, bdn = m[:nw, :nw], m[:nw, nw:]
    p = solve_discrete_lyapunov(ad, SD ** 2 * bdn @ bdn.T)
    return np.sqrt(np.abs(np.diag(p)[:n])), float(np.sqrt(abs(cu @ p @ cu + SD ** 2 * du @ du)))


def startup(a: np.ndarray, n: int, beta: np.ndarray) -> float:
    """Peak |x_{N-1}| of the linear loop over 5 s from NAME_init_at's mismatch: z_{i,2} = 0 where the
    trajectory has x_{i+1}(0) / beta_i."""
    w = np.zeros(a.shape[0])
    for i in range(2, n + 1):
        w[n + 2 * (i - 2) + 1] = -(0.0, 1.0, 0.0, -1.0)[(i) % 4] / beta[i - 1]
    step, peak = expm(a * 0.02), 0.0
    for _ in range(250):
        w = step @ w
        peak = max(peak, abs(w[n - 2]))
    return peak


def linear_score(n: int, y: np.ndarray, etol: float = 0.025, margin: float = 0.5, detail: bool = False) -> Any:
    """The linear search's cost of y (module docstring, step 1), or its figures with `detail`."""
    k, d, beta, gamma = unpack(n, y)
    a, bn, br, bd, cu, du = linear_model(n, k, d, beta, gamma)
    worst = np.linalg.eigvals(a).real.max()
    for jac in (-8, 8):
        for c in (-2, 2):
            e = np.zeros_like(a)
            e[n - 2, n - 2], e[n - 1, n - 2], e[n - 1, n - 1] = jac, 2, c
            worst = max(worst, np.linalg.eigvals(a + e).real.max())
    if worst > -margin and not detail:
        return 150 + 10 * worst
    xr, ur = noise_rms(a, bn, cu, du)
    eye = np.eye(a.shape[0])
    e_ref = abs(np.linalg.solve(1j * eye - a, br @ np.array([1.0, 1j]))[0] - 1.0)
    e_d = abs(np.linalg.solve(-a, bd @ np.ones(2))[0]) + abs(np.linalg.solve(2j * eye - a, bd @ np.ones(2))[0])
    err, sx = e_ref + 2 * e_d, startup(a, n, beta)  # f x 2 doubles the disturbance
    cost = math.log10(xr[n - 2]) + 0.3 * math.log10(xr[n - 1]) + 0.1 * math.log10(ur)
    cost += (10 + 200 * (err - etol) if err > etol else 0) + (5 + 5 * math.log10(sx / 0.2) if sx > 0.2 else 0)
    if detail:
        return {"cost": cost, "rightmost": worst, "x_rms": xr, "u_rms": ur, "error": err, "startup": sx,
                "k": k, "D": d, "beta": beta, "gamma": gamma}
    return cost


def linear_search(n: int, evals: int, seed: int, etol: float, margin: float) -> np.ndarray:
    """CMA-ES over log10 (k_i, D_i - 1/2, beta_i, gamma_i) of the linear model."""
    y0 = np.r_[np.log10([1.5] * n), np.log10([0.1] * (n - 2) + [5, 5]), np.log10([40] * (n - 1)),
               np.log10([0.7] * (n - 1))]
    lo = [-1.5] * n + [-3] * n + [0] * (n - 1) + [-0.4] * (n - 1)
    hi = [1.5] * n + [2.5] * n + [3] * (n - 1) + [0.5] * (n - 1)
    es = cma.CMAEvolutionStrategy(y0, 0.4, {"seed": seed, "maxfevals": evals, "verbose": -9, "bounds": [lo, hi]})
    es.optimize(lambda y: linear_score(n, y, etol, margin))
    return np.asarray(es.result.xbest)


def robust_set(n: int) -> list[Scenario]:
    """The corners of benchmarks/family_robust.py, the x_1(0) offset as a campaign row (started by NAME_init_at)."""
    out = [Scenario(f"noise {s}", noise=(SD,) * n, noise_seed=s) for s in (1, 2, 3, 4, 5)]
    return [*out, Scenario("f x 2", f_scale=2.0), Scenario("x1(0) + 0.1", x0_offset=(0.1,) + (0.0,) * (n - 1)),
            Scenario("nominal"), Scenario("f x 0.5", f_scale=0.5), Scenario("delay 1", delay=1)]


def held_theta(n: int) -> dict[str, dict[str, Any]]:
    """The changes to family.design(n) that hold theta_i at theta_max = 1 (the network a fixed damping)."""
    return {"control": {"theta_max": [1.0] * n, "sigma": [0.0] * n, "h": [1e-6] * n},
            "actuator": {"u_min": -U_BOUND, "u_max": U_BOUND}}


class CLoop:
    """The member's parametric C loop with k, eps, beta, gamma per step as the search's log10 point."""

    def __init__(self, n: int):
        self.n = n
        rule = family.with_changes(family.design(n), held_theta(n))
        self.spec = from_dict(family.member(n, rule=rule), source=f"order{n}")
        self.loop = parametric.Loop(self.spec, "rk4")
        lay = self.loop.layout
        self.p0 = lay.values(self.spec)
        self.at = [lay.index("control.k"), lay.index("control.eps"), lay.index("filter.beta")[1:],
                   lay.index("filter.gamma")[1:]]
        self.rows = [(s.label, self.loop.row(s)) for s in robust_set(n)]

    def p_of(self, y: np.ndarray) -> np.ndarray:
        p, n = self.p0.copy(), self.n
        for idx, part in zip(self.at, (y[:n], y[n:2 * n], y[2 * n:3 * n - 1], y[3 * n - 1:]), strict=True):
            p[idx] = 10 ** np.asarray(part)
        return np.array([float(f"{v:.4g}") for v in p])

    def runs(self, y: np.ndarray) -> dict[str, Run]:
        p = self.p_of(y)
        return {label: self.loop.run(p, 20.0, substeps=4, row=row) for label, row in self.rows}

    def cost(self, y: np.ndarray) -> float:
        runs = self.runs(y).values()
        lost = sum(10 + 10 * (1 - r.samples / 20001) for r in runs if not r.completed)
        return lost + max((r.peak for r in runs if r.completed), default=0.0)

    def rule_changes(self, y: np.ndarray) -> dict[str, dict[str, Any]]:
        """The row of family.ROBUST for the point y."""
        p, lay = self.p_of(y), self.loop.layout
        pick = lambda key: [float(p[j]) for j in lay.index(key)]  # noqa: E731
        out = held_theta(self.n)
        out["control"].update(k=pick("control.k"), eps=pick("control.eps"))
        out["filter"] = {"beta": [200.0, *pick("filter.beta")[1:]], "gamma": [2.0, *pick("filter.gamma")[1:]]}
        return out


def c_point(n: int, y_linear: np.ndarray) -> np.ndarray:
    """The C search's point of a linear optimum: eps_i from D_i = Psi_i / (2 eps_i^2) + 1/2 with theta_i = 1."""
    k, d, beta, gamma = unpack(n, y_linear)
    eps = np.sqrt(np.array(PSI[:n]) / (2 * np.maximum(d - 0.5, 1e-9)))
    return np.r_[np.log10(k), np.log10(eps), np.log10(beta[1:]), np.log10(gamma[1:])]


def c_search(cl: CLoop, y0: np.ndarray, evals: int, seed: int) -> tuple[np.ndarray, float]:
    """CMA-ES on the C loop from y0 until every scenario tracks to 0.035 or the evaluations run out."""
    n = cl.n
    lo = [-1.5] * n + [-3] * n + [0] * (n - 1) + [-0.4] * (n - 1)
    hi = [1.8] * n + [3] * n + [3.3] * (n - 1) + [0.5] * (n - 1)
    es = cma.CMAEvolutionStrategy(y0, 0.15, {"seed": seed, "maxfevals": evals, "verbose": -9, "bounds": [lo, hi]})
    best, yb = cl.cost(y0), y0
    while not es.stop() and best > 0.035:
        ys = es.ask()
        costs = [cl.cost(np.asarray(y)) for y in ys]
        es.tell(ys, costs)
        if min(costs) < best:
            best, yb = min(costs), np.asarray(ys[int(np.argmin(costs))])
            print(f"  C search: {es.countevals} evaluations, cost {best:.4f}", flush=True)
    return yb, best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int)
    ap.add_argument("--linear-evals", type=int, default=3000)
    ap.add_argument("--c-evals", type=int, default=600)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--etol", type=float, default=0.025)
    ap.add_argument("--margin", type=float, default=0.5)
    args = ap.parse_args(argv)
    n = args.n
    yl = linear_search(n, args.linear_evals, args.seed, args.etol, args.margin)
    fig = linear_score(n, yl, args.etol, args.margin, detail=True)
    print(f"linear optimum, N = {n}: " + ", ".join(
        f"{k} {np.array2string(np.asarray(v), precision=4)}" for k, v in fig.items()), flush=True)
    cl = CLoop(n)
    y, best = c_search(cl, c_point(n, yl), args.c_evals, args.seed)
    for label, r in cl.runs(y).items():
        print(f"  {label}: {r.what}, peak {r.peak:.4f}, peak |u| {r.peak_u:.4g}")
    print(f"family.ROBUST[{n}] = {cl.rule_changes(y)}  (cost {best:.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
