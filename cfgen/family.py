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

Design rule (DESIGN, a function of nothing but N; the paper's own parameters stay in
examples/paper.toml): compensation = "standard" (Farrell et al. 2009, stable at every order
where the paper's eq. 23 with a = b = 3 is not, docs/designs.md; its xi_N' = -k_N xi_N +
g_N (sat(u0) - u0) absorbs the actuator clamp), reference = "exact" (no lag of filter 1),
k_i = 3, eps_i = 0.3 (stronger network damping than the paper's 1), h = 20, sigma = 0.1,
theta_max = 20 (projection: the largest estimate seen in the loops is 17, at N = 6),
beta = 200, gamma = 2, 30 RBF nodes on [-3, 3], an actuator |u| <= 6 (the exact-tracking input
needs 4.4), integrator zoh-rk4 (the filters solved exactly, no dt limit from beta).
The initial state is the exact-tracking trajectory at t = 0 and each filter starts at its
command (z_{i,1} = x_i(0), z_{i,2} = x_i'(0)/beta).

How it was obtained: grids over k, beta, gamma, eps and the clamp of the compiled C loop
(cfgen.harness); `benchmarks/family_grid.py` reruns the one that decided it
(benchmarks/results/family_grid.md). Without a clamp N = 6 diverges for every setting tried
(the start-up |u| reaches 1e5); with |u| <= 6 (or 10, 20) k = 2 and k = 3 track every N from
1 to 6, k = 3 the closer; nothing in the grids tracks N = 7 or 8.

Measured (compiled C closed loop, cfgen.harness, 20 s, dt = 1 ms; tests/test_family.py;
benchmarks/results/family.md): N = 1..6 are bounded and track to 0.035 or better on
[10, 20] s with no refused sample (u is clamped at start-up from N = 3). N >= 7 DIVERGE within
about 1 s, and the loop linearized at the initial state is unstable (+2.5 at N = 7). Even where
it is stable it is far from normal: max_t ||e^{At}|| grows about 30-fold per order (4.4 at
N = 2, 1.2e5 at N = 5, 4.6e6 at N = 6, 1.9e8 at N = 7): each command filter's derivative
estimate passes its input's fast components on amplified by about beta, so a start-up mismatch
grows by that much per step. N >= 7 is NOT a working controller.
"""

from __future__ import annotations

from typing import Any

from .errors import SpecError
from .spec import MAX_ORDER, Spec, from_dict

TRACKS = range(1, 7)  # the members that track in the documented loop (the docstring, tests/test_family.py)


def caveat(n: int) -> str | None:
    """The warning of `cfgen build --order n` for a member that does not track, else None."""
    if n in TRACKS:
        return None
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


def member(n: int) -> dict[str, Any]:
    """The spec content of order-n member, as a dict (the TOML structure)."""
    if not isinstance(n, int) or not 1 <= n <= MAX_ORDER:
        raise SpecError("--order", f"must be an integer from 1 to {MAX_ORDER}, got {n!r}")
    x, xd = start(n)
    beta = float(DESIGN["filter"]["beta"])
    return {
        "name": f"order{n}",
        "plant": {"order": n, "states": [f"x{i}" for i in range(1, n + 1)], "g": ["1"] * n, "f": plant_f(n)},
        "reference": {"y_r": "sin(t)"},
        "design": dict(DESIGN["design"]),
        "filter": dict(DESIGN["filter"]),
        "compensation": dict(DESIGN["compensation"]),
        "control": dict(DESIGN["control"]),
        "rbf": dict(DESIGN["rbf"]),
        "actuator": dict(DESIGN["actuator"]),
        "initial": {"x": x, "z": [[xi, di / beta] for xi, di in zip(x, xd, strict=True)]},
        "codegen": dict(DESIGN["codegen"]),
    }


def spec(n: int) -> Spec:
    return from_dict(member(n), source=f"order{n}")
