"""The built-in family of order-N plants behind `cfgen build --order N`.

Member N is a chain of N states with unit gains and the paper's nonlinearities,
extended the obvious way:

    g_i = 1,   f_1 = 2*x1^2,   f_i = x_{i-1} + cos(x_i)  (i >= 2),   y_r = sin(t)

so N = 2 is the paper's example exactly (eq. 21-22, all its parameters).

The paper's design loses stability as N grows unless the filters get faster
(tests/test_family.py checks each of these on the compiled C closed loop of
cfgen.harness, 20 s at dt = 1 ms, and on cfgen.check's linearization):
  - N = 1 and N = 2 are bounded and track with the paper's parameters (beta = 50);
  - N = 3 diverges with beta = 50 and is bounded with beta = 100 (used here: peak |u|
    116 at start-up, peak |y - y_r| 0.088 on [10, 20] s) and with beta = 200 (peak |u| 590);
  - for a chain of integrators the loop linearized at rest is unstable at N = 3 with
    beta = 50, k = 5; at N = 4 it needs beta near 1000 (or beta = 200 with k = 20,
    marginal); at N = 6 no choice of beta in {50, 200, 1000}, k in {5, 20} is stable.
  - N = 4 (beta = 200, k = [5, 20, 20, 20]) diverges: |x| passes 1e6 within 0.7 s.
For N >= 4 the member is generated with beta = 200, k = [5, 20, ...] and the C is correct
(it is checked against the reference like any other), but the closed loop is NOT stable
with these values: it is a starting point for tuning, not a working controller.
"""

from __future__ import annotations

from typing import Any

from .errors import SpecError
from .spec import MAX_ORDER, Spec, from_dict

PAPER: dict[str, Any] = {
    "filter": {"beta": 50, "gamma": 2},
    "compensation": {"a": 3, "b": 3, "c": 5},
    "control": {"k": [5, 20], "eps": 1, "sigma": 0.1, "h": 20},
    "rbf": {"nodes": 30, "width": 3, "range": [-3, 3]},
}


def tuning(n: int) -> dict[str, Any]:
    """Per-order defaults: the paper's for N <= 2, faster filters above."""
    k = [5] + [20] * (n - 1)
    if n <= 2:
        return {"beta": 50, "k": k}
    return {"beta": 100 if n == 3 else 200, "k": k}


def member(n: int) -> dict[str, Any]:
    """The spec content of order-n member, as a dict (the TOML structure)."""
    if not isinstance(n, int) or not 1 <= n <= MAX_ORDER:
        raise SpecError("--order", f"must be an integer from 1 to {MAX_ORDER}, got {n!r}")
    tune = tuning(n)
    f = ["2*x1^2"] + [f"x{i - 1} + cos(x{i})" for i in range(2, n + 1)]
    return {
        "name": f"order{n}",
        "plant": {"order": n, "states": [f"x{i}" for i in range(1, n + 1)], "g": ["1"] * n, "f": f},
        "reference": {"y_r": "sin(t)"},
        "filter": {"beta": tune["beta"], "gamma": PAPER["filter"]["gamma"]},
        "compensation": dict(PAPER["compensation"]),
        "control": {**PAPER["control"], "k": tune["k"]},
        "rbf": dict(PAPER["rbf"]),
        "initial": {"x": [0] * n},
        "codegen": {"real": "double", "dt": 0.001, "integrator": "euler"},
    }


def spec(n: int) -> Spec:
    return from_dict(member(n), source=f"order{n}")
