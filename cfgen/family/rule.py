"""The built-in family of order-N plants behind `cfgen build --order N`.

Plant of member N (g_i = 1, y_r = sin(t)): a chain of integrators that ends in the paper's
two nonlinear steps,

    f_i = 0 (i <= N - 2),   f_{N-1} = 2*x_{N-1}^2,   f_N = x_{N-1} + cos(x_N)     (N >= 2)
    f_1 = 2*x1^2                                                                  (N = 1)

so N = 2 is the paper's plant exactly (eq. 21). Why not the "obvious" extension f_1 = 2*x1^2,
f_i = x_{i-1} + cos(x_i): along the trajectory with x_1 = sin(t) exactly, that plant needs
peak |u| = 584 at N = 6, 4.6e5 at N = 8 and 3.7e11 at N = 10 (the cos of a large signal,
differentiated N - 2 times; computed from the flat output, whatever the controller), so no
controller tracks it with a plausible input. Here the exact-tracking input stays 4.4 at every N.

Design rule (`design(n)`, a function of nothing but N; the paper's own parameters stay in
examples/paper.toml). DESIGN, for N <= 5: compensation = "standard" (Farrell et al. 2009, stable at every order
where the paper's eq. 23 with a = b = 3 is not, docs/designs.md; its xi_N' = -k_N xi_N +
g_N (sat(u0) - u0) absorbs the actuator clamp), reference = "exact" (no lag of filter 1),
k_i = 3, eps_i = 0.3 (stronger network damping than the paper's 1), h = 20, sigma = 0.1,
theta_max = 20 (projection: the largest estimate seen in the loops is 17, at N = 6),
beta = 200, gamma = 2, 30 RBF nodes on [-3, 3], an actuator |u| <= 6 (the exact-tracking input
needs 4.4), integrator zoh-rk4 (the filters solved exactly, no dt limit from beta).
The initial state is the exact-tracking trajectory at t = 0 and each filter starts at its
command (z_{i,1} = x_i(0), z_{i,2} = x_i'(0)/beta).

Robust (ROBUST, issue #20): N = 2..5 change DESIGN per member so that they track to 0.05 under
f x 0.5, f x 2, sensor noise sd 1e-3 (seeds 1..5), 1 sample of delay and x_1(0) + 0.1 started by
NAME_init_at, in double and float (benchmarks/family_robust.py, tests/family/test_family.py): |u| <= 50
at N = 2..4 (the clamp of 6 leaves no room for f x 2 or the noise), k = 5 at N = 2, beta = 100 at
N = 4, and beta = 30, gamma = 0.7, k = 2, |u| <= 500 at N = 5 (the sensor noise alone drives |u|
to about 220 there). N = 6 has a row of its own, one value per step (below); N = 7, 8 track the
nominal plant but not the noise (docs/family.md).

The robust row of N = 6 (issue #20, item 6; benchmarks/family_high.py, docs/family.md "The high-order
members under noise"). Each command filter differentiates its noisy input, so under the high-order
rule the sensor noise reaches x_{N-1} (whose f_{N-1} = 2 x_{N-1}^2 then escapes) amplified through
the whole chain. A linear model of the loop (the network term as the fixed damping D_i =
theta_i Psi_i / (2 eps_i^2) + 1/2, the plant a chain, the noise held for dt) gives the stationary
noise RMS of every state (a discrete Lyapunov equation) and the tracking error at w = 1: under the
high-order rule at sd 1e-3 the RMS of x_5 is 2.5, of u 4.6e6; beta 40, gamma 0.7 with no damping below
step N - 1 (a noise margin of 1e-4 from [initial]) 3.0 and 4.2e3. Minimising that RMS
(CMA-ES over k_i, D_i, beta_i, gamma_i per step, with the error at w = 1 at most 0.025 and every
eigenvalue left of -0.5) and then CMA-ES on the compiled C loop over the robust set (26 evaluations)
give: theta_i held at theta_max = 1 (sigma = 0, h = 1e-6: the network a fixed damping), D_i about 0.5
at steps 1, 2 and 4, 3.1 at step 3, 270 at step N - 1 (where f_{N-1} acts) and 9 at step N; k_4 = 30
and slow filters 4 and 5 (beta 10 and 16.5); the x_5 RMS 0.054 and u RMS 240 (linear). It tracks every
corner to 0.033 in double and float; the actuator: |u| <= 200 diverges under noise, 500 tracks to 0.036,
1000 to 0.033 (unclamped peak 1187, noise-driven).

How it was obtained: grids over k, beta, gamma, eps and the clamp of the compiled C loop
(cfgen.verify.harness); `benchmarks/family_grid.py` reruns the one that decided it
(benchmarks/results/family_grid.md). Without a clamp N = 6 diverges for every setting tried
(the start-up |u| reaches 1e5); with |u| <= 6 (or 10, 20) k = 2 and k = 3 track every N from
1 to 6, k = 3 the closer.

From N = 7 the rule above diverges within 8 samples, and N = 6 tracks under it only from the
exact start (1e-4 off in x_1(0) breaks it): each command filter's derivative
estimate passes a fast mismatch between its state and its input on amplified by about beta,
so a start-up mismatch at a low step grows by orders of magnitude up the chain. The high-order
rule (HIGH_ORDER, for N >= HIGH = 6) removes that mismatch at t = 0 and damps from the first sample:
  - a consistent start (`consistent_start`, by the NumPy reference): every filter on its slow
    manifold, the state it would have after tracking its input for a long time (the derivative
    states of `slow_start`: the series of beta^2 / (s^2 + 2 gamma beta s + beta^2) in s, to s^8,
    applied to the exact trajectory), each filter i + 1 at alpha_i(0) plus that lag, and
    xi_i(0) = e_i(0) ([initial] xi), so that every compensated error S_i(0) is 0: no damping or
    cross term acts on the filters' lag at t = 0;
  - the estimates start at their projection bound, theta_i(0) = theta_max = 5, so the network's
    damping acts from the first sample (the loop linearized at x0 is stable, -0.91 at N = 7,
    where it is +2.5 with theta = 0), with eps = 1 so that damping stays moderate, k = 1.5,
    and an actuator |u| <= 20 for the start-up (the tracking input still needs 4.4).
Found by grids of the compiled C loop over theta(0) = theta_max in {3, 5, 8}, eps in {0.3, 1, 2},
k in {0.7, 1, 1.5, 2, 3}, h in {2, 20} and |u| <= {6, 10, 20, 50} (with the filters on their slow
manifold, before the consistent start, which N = 8 needed: docs/family.md).

Measured (compiled C closed loop, cfgen.verify.harness, 20 s, dt = 1 ms; tests/family/test_family.py;
benchmarks/results/family.md): N = 1..8 are bounded and track to 0.035 or better on [10, 20] s
with no refused sample (u clamped at start-up at N = 3 and from N = 6). N >= 9 DIVERGE within a
few samples. The loops are far from normal: max_t ||e^{At}|| of the loop linearized at the
initial state grows about 30-fold per order (4.4 at N = 2, 1.2e5 at N = 5 under DESIGN, 9.8e3
under ROBUST's slower filters, 4.6e6 at N = 6, 1.5e11 at N = 8), so what is left of the start-up
transient at N = 9 is amplified past recovery. N >= 9 is NOT a working controller. And from
N = 6 the members track from the start their controller was made for: the controller's start
unchanged, N = 6 tolerates an x_1(0) offset of 1e-4 (not 1e-2), N = 7 1e-6 and N = 8 none, where
N = 1..4 track with 0.1 (N = 5 1e-4, but 0.1 from NAME_init_at). With the controller's start
made for the offset x(0) (`member(n, x0)`), N = 6..8 track with 0.1 (benchmarks/family.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cfgen.core.errors import SpecError
from cfgen.oracle import twins
from cfgen.plan import plan
from cfgen.spec.schema import MAX_ORDER, Spec, from_dict

TRACKS = range(1, 9)  # the members that track in the documented loop (the docstring, tests/family/test_family.py)
ROBUST_TRACKS = range(1, 7)  # the members that track under every corner of the robust set (ROBUST below)


def caveat(n: int) -> str | None:
    """The warning of `cfgen build --order n` for a member that does not track, or tracks only the
    nominal plant; else None."""
    if n in ROBUST_TRACKS:
        return None
    if n in TRACKS:
        return (f"the built-in order-{n} member tracks the nominal plant but diverges under sensor noise "
                f"of sd 1e-3 (the family tracks robustly for N = {ROBUST_TRACKS.start}..{ROBUST_TRACKS.stop - 1}; "
                "docs/family.md)")
    return (f"the built-in order-{n} member does not track: its documented closed loop diverges "
            f"(the family's rule works for N = {TRACKS.start}..{TRACKS.stop - 1}; docs/family.md)")


# the family's design rule, the same for every N (see the docstring)
DESIGN: dict[str, Any] = {
    "design": {"compensation": "standard", "reference": "exact"},
    "filter": {"beta": 200, "gamma": 2},
    "compensation": {"a": 3, "b": 3, "c": 5},  # unused by "standard"; kept as the paper's
    "control": {"k": 3, "eps": 0.3, "sigma": 0.1, "h": 20, "theta_max": 20},
    "actuator": {"u_min": -6, "u_max": 6},
    "rbf": {"nodes": 30, "width": 3, "range": [-3, 3]},
    "codegen": {"real": "double", "dt": 0.001, "integrator": "zoh-rk4"},
}


HIGH = 6  # the first order of the high-order rule
HIGH_ORDER: dict[str, Any] = {  # what the high-order rule changes in DESIGN (see the docstring)
    "control": {"k": 1.5, "eps": 1.0, "theta_max": 5},
    "actuator": {"u_min": -20, "u_max": 20},
}
SERIES_TERMS = 8  # powers of s in the slow-manifold series of slow_start


# What each member N <= 5 changes in DESIGN so that it tracks to 0.05 under every corner of the robust
# set (f x 0.5, f x 2, noise sd 1e-3 on every state with seeds 1..5, 1 sample of delay, x_1(0) + 0.1
# from NAME_init_at), in double and in float: found by the grids of benchmarks/family_robust.py. The
# actuator bound leaves the tracking |u| of every corner room (at N = 3, 4 it clamps only the start-up
# from [initial]; at N = 5 the noise-driven u needs 500: docs/family.md, "The robust rule"). N = 1
# keeps DESIGN; N = HIGH has its own per-step row (below); N > HIGH keep HIGH_ORDER (noise makes them
# diverge: docs/family.md).
ROBUST: dict[int, dict[str, Any]] = {
    2: {"control": {"k": 5}, "actuator": {"u_min": -50, "u_max": 50}},
    3: {"actuator": {"u_min": -50, "u_max": 50}},
    4: {"filter": {"beta": 100}, "actuator": {"u_min": -50, "u_max": 50}},
    5: {"filter": {"beta": 30, "gamma": 0.7}, "control": {"k": 2}, "actuator": {"u_min": -500, "u_max": 500}},
    # N >= HIGH: one value per step, found by benchmarks/family_high.py (docs/family.md, "The high-order members
    # under noise"): theta_i = theta_max = 1 held (sigma = 0, h = 1e-6), so the network term is the fixed damping
    # Psi_i / (2 eps_i^2), weak where f_i = 0 and strong at step N - 1; slow filters in the middle of the chain
    6: {"filter": {"beta": [200, 175.9, 452.7, 10.01, 16.5, 625.3], "gamma": [2, 3.106, 0.84, 1.759, 3.144, 0.5211]},
        "control": {"k": [0.4168, 2.764, 2.138, 29.63, 2.519, 2.613],
                    "eps": [22.33, 27.67, 1.306, 28.36, 0.09848, 0.4801],
                    "theta_max": [1.0] * 6, "sigma": [0.0] * 6, "h": [1e-6] * 6},
        "actuator": {"u_min": -1000, "u_max": 1000}},
}


def with_changes(rule: dict[str, Any], changes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A copy of `rule` with each section's keys in `changes` replaced."""
    out = {key: dict(val) for key, val in rule.items()}
    for key, val in changes.items():
        out.setdefault(key, {}).update(val)
    return out


def design(n: int) -> dict[str, Any]:
    """The rule of member n: DESIGN, with HIGH_ORDER over it from N = HIGH and ROBUST's row for n."""
    return with_changes(with_changes(DESIGN, HIGH_ORDER if n >= HIGH else {}), ROBUST.get(n, {}))


def _filter_series(beta: float, gamma: float, terms: int) -> list[float]:
    """c_0..c_terms of 1 / (1 + a s + b s^2) = sum_m c_m s^m, a = 2 gamma / beta, b = 1 / beta^2:
    the filter's steady response to an input v is z_1 = sum_m c_m v^(m)."""
    a, b = 2.0 * gamma / beta, 1.0 / (beta * beta)
    c = [1.0]
    for m in range(1, terms + 1):
        c.append(-a * c[m - 1] - (b * c[m - 2] if m >= 2 else 0.0))
    return c


def _per_filter(value: Any, n: int) -> list[float]:
    """One value per filter from one value or one per step."""
    return [float(v) for v in value] if isinstance(value, list | tuple) else [float(value)] * n


def slow_start(n: int, beta: Any, gamma: Any, terms: int = SERIES_TERMS) -> list[list[float]]:
    """[z_{i,1}, z_{i,2}] of filters i = 1..n on their slow manifold along the exact-tracking
    trajectory: filter i tracks v_i = x_{i-1}' = sin^(i-1)(t) (v_1 = y_r), see the docstring.
    beta, gamma: one value, or one per filter (filter i its own series)."""
    betas, gammas = _per_filter(beta, n), _per_filter(gamma, n)
    rows = []
    for i in range(1, n + 1):
        beta = betas[i - 1]
        c = _filter_series(beta, gammas[i - 1], terms)
        z1 = sum(cm * _dsin(i - 1 + m) for m, cm in enumerate(c))
        z2 = sum(cm * _dsin(i + m) for m, cm in enumerate(c)) / beta
        rows.append([z1, z2])
    return rows


def consistent_start(d: dict[str, Any]) -> dict[str, Any]:
    """[initial] of a high-order member (spec dict `d` with the slow start and theta(0)) made consistent
    with its controller at t = 0, by the NumPy reference: xi_i(0) = e_i(0), so that every compensated
    error S_i(0) = e_i - xi_i is 0 (no damping or cross term acts on the filters' lag), and each filter
    i + 1 at alpha_i(0) plus the slow-manifold lag (the series of `slow_start` from its s^1 term on).
    alpha_i reads filters 2..i and xi_1..xi_i only, so n sweeps reach the fixed point."""

    sp = from_dict(d, source="family")
    n, lay, ref = sp.n, plan.layout_of(sp), twins.of(sp)
    slow = slow_start(n, list(sp.filter.beta), list(sp.filter.gamma))
    lag = [slow[i - 1][0] - _dsin(i - 1) for i in range(2, n + 1)]  # filter i's z_{i,1} - v_i(0), slow manifold
    state, x0 = np.array(lay.initial(sp)), np.array(sp.initial.x)
    r0: Any = np.array([0.0, _dsin(1)])  # r = (y_r, y_r') at t = 0 (reference = "exact")
    z1, xi = lay.slice("z", 0), lay.slice("xi")
    for _ in range(n):
        state[xi] = ref.evaluate(state, x0, r0)["e"]
        state[z1] = ref.evaluate(state, x0, r0)["alpha"][: n - 1] + np.array(lag)
    rows = [list(r) for r in d["initial"]["z"]]
    for k, value in enumerate(state[z1]):
        rows[k + 1][0] = float(value)  # spec row k + 1 = filter k + 2 (row 0, filter 1, is unused)
    return {**d["initial"], "z": rows, "xi": [float(v) for v in state[xi]]}


def plant_f(n: int) -> list[str]:
    if n == 1:
        return ["2*x1^2"]
    return ["0"] * (n - 2) + [f"2*x{n - 1}^2", f"x{n - 1} + cos(x{n})"]


def _dsin(m: int) -> float:
    """The m-th derivative of sin at 0."""
    return (0.0, 1.0, 0.0, -1.0)[m % 4]


def start(n: int) -> tuple[list[float], list[float]]:
    """x(0) and x'(0) on the trajectory with x_1 = sin(t) exactly (x_{i+1} = x_i' - f_i)."""
    if n == 1:
        return [0.0], [1.0]
    x = [_dsin(i) for i in range(n - 1)]
    xd = [_dsin(i + 1) for i in range(n - 1)]
    p, dp = x[-1], xd[-1]
    x.append(dp - 2 * p * p)  # x_N = x_{N-1}' - 2 x_{N-1}^2
    xd.append(_dsin(n) - 4 * p * dp)
    return x, xd


def member(n: int, x0: list[float] | None = None, rule: dict[str, Any] | None = None) -> dict[str, Any]:
    """The spec content of order-n member, as a dict (the TOML structure). `x0`: the plant's initial
    state when it is not the exact-tracking one; from N = HIGH the controller's start is then made
    consistent with it (`consistent_start` at x0), which the high-order members need. `rule`: a design
    in place of `design(n)` (the grids of benchmarks/family_robust.py)."""
    if not isinstance(n, int) or not 1 <= n <= MAX_ORDER:
        raise SpecError("--order", f"must be an integer from 1 to {MAX_ORDER}, got {n!r}")
    x, xd = start(n)
    if x0 is not None:
        if len(x0) != n:
            raise SpecError("x0", f"expected {n} values, got {len(x0)}")
        x = [float(v) for v in x0]
    rule = design(n) if rule is None else rule
    beta, gamma = rule["filter"]["beta"], rule["filter"]["gamma"]  # one value, or one per step
    initial: dict[str, Any] = {"x": x}
    if n >= HIGH:
        initial["z"] = slow_start(n, beta, gamma)
        tm = rule["control"]["theta_max"]  # one bound, or one per step
        initial["theta"] = [float(v) for v in tm] if isinstance(tm, list | tuple) else [tm] * n
    else:
        initial["z"] = [[xi, di / bi] for xi, di, bi in zip(x, xd, _per_filter(beta, n), strict=True)]
    d = {
        "name": f"order{n}",
        "plant": {"order": n, "states": [f"x{i}" for i in range(1, n + 1)], "g": ["1"] * n, "f": plant_f(n)},
        "reference": {"y_r": "sin(t)"},
        **{key: rule[key] for key in ("design", "filter", "compensation", "control", "rbf", "actuator")},
        "initial": initial,
        "codegen": rule["codegen"],
    }
    if n >= HIGH:
        d["initial"] = consistent_start(d)
    return d


def offset(n: int, dx: float, restart: bool = False) -> dict[str, Any]:
    """Member n with the plant's x_1(0) moved by dx (the robustness columns of benchmarks/family.py):
    the controller's start left as it was, or with `restart` made for the new x(0) (`member(n, x0)`)."""
    x0 = list(start(n)[0])
    x0[0] += dx
    if restart:
        return member(n, x0)
    d = member(n)
    d["initial"]["x"] = x0
    return d


def spec(n: int) -> Spec:
    return from_dict(member(n), source=f"order{n}")
