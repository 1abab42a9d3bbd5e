"""The RBF features of a generated controller, computed once per call (docs/rbf.md).

The RBF terms depend on x only, which is held over a sample, so the kernels (output,
derivative, step with all its integrator stages) take them as an input `psi`
(`controller.Lean`), and one static helper `NAME_rbf(x, psi)` computes them:
Psi_1..Psi_n (network = "norm") or the n N nodes xi_ij (network = "weights").

Centers from a range (mu_jk = lo_k + d_k j, j = 0..N-1, the same j in every coordinate) make
the terms of step i a Gaussian in j. With t_k = x_k - mu_{j0,k} at a node j0,

    term(j0 + m) = exp(-sum_{k<=i} a_k (t_k - m d_k)^2) = T0 exp(2 b0 m - A_i m^2),
    T0 = exp(-sum a_k t_k^2),  b0 = sum a_k d_k t_k,  A_i = sum_{k<=i} a_k d_k^2,

(a_k = 2 / w_k^2 for Psi, 1 / w_k^2 for the nodes), so successive terms have the ratios
r_m = term(j0+m+1) / term(j0+m) = r_0 G^m with r_0 = exp(2 b0 - A_i) and G = exp(-2 A_i), a
constant; the walk downwards is the same with b0 -> -b0. The helper walks outward from j0, the
node nearest the peak j* = (sum_k a_k d_k (x_k - lo_k)) / A_i, where every ratio is <= 1: a term
never exceeds T0 <= 1, so nothing overflows and a far x underflows cleanly to 0. Every `BLOCK`
nodes it restarts the term with an exact exp and the ratio from r_0 H^b (H = G^BLOCK, a
constant), which keeps the drift of the products to a few ulp times BLOCK^2 / 2. That is 3 exp
calls per step i (plus one per block), against N for the direct sum.

Explicit `[rbf] centers` (and a design's own RBF blocks, or a single node) keep the direct sum:
unrolled from the CasADi expressions when small, a loop over `static const` tables otherwise.
The NumPy reference (cfgen.oracle.reference) keeps the direct formulas: it is the oracle the tests
compare this with.
"""

from __future__ import annotations

import math
from typing import Any

from cfgen.codegen import cprint
from cfgen.codegen.printed import Helper
from cfgen.core import text
from cfgen.design.controller import Controller
from cfgen.spec.schema import grid_spacing

# restart the recurrence with an exact exp every BLOCK nodes (the products drift by about
# BLOCK^2 / 2 rounding errors between restarts); a walk of at most SHORT_WALK nodes needs none
# (tests/codegen/test_rbf_lean.py's sweep: in float the same error with and without restarts at N = 30,
# and 1.2e-13 in double at N = 200 with blocks of 32)
BLOCK = {"double": 32, "float": 16}
SHORT_WALK = 32
# exp(2 b0) with |2 b0| <= A_i gives both first ratios of an inner peak when exp(A_i) cannot overflow
SHARED_MAX_A = 80.0
UNROLL_MAX_TERMS = 32  # explicit centers: unroll the direct sum up to n N terms, else loop over a table


def _finite(values: list[float], real: str) -> str:
    """C initializer of constants; one below the smallest normal number is 0 (a decayed factor)."""
    tiny = cprint.smallest_normal(real)
    return ", ".join(cprint.literal(v if abs(v) >= tiny else 0.0, real) for v in values)


def helper(ctrl: Controller, prefix: str, real: str) -> Helper:
    """NAME_rbf for the controller: the recurrence on a grid, else the direct sum."""
    sp = ctrl.model.spec
    rb, n = sp.rbf, sp.n
    lean = ctrl.lean
    if lean is None:
        raise ValueError("the controller has no lean functions")
    weights = lean.kind == "nodes"  # the features are the weights' nodes xi_ij (else Psi_i)
    a_num = 1.0 if weights else 2.0
    suffix = "f" if real == "float" else ""
    mp = text.macro_prefix(prefix)
    base: dict[str, Any] = {"weights": weights, "size": f"{mp}_N * {mp}_NODES" if weights else f"{mp}_N",
                            "nodes": rb.nodes, "exp": "exp" + suffix, "zero": cprint.literal(0.0, real),
                            "one": cprint.literal(1.0, real), "half": cprint.literal(0.5, real),
                            "two": cprint.literal(2.0, real)}
    a = [a_num / rb.width_of(k) ** 2 for k in range(n)]
    try:
        if lean.standard and rb.range is not None and rb.nodes > 1:
            return _grid(base, rb, a, real)
        if lean.standard and rb.nodes * n > UNROLL_MAX_TERMS:
            return Helper("table", **base, tables={"a": _finite(a, real)},
                          rows=tuple(_finite(list(c), real) for c in rb.centers), exps=f"{n * rb.nodes}")
    except cprint.LiteralError:  # a constant the real type cannot hold: the direct formulas then
        pass
    return _unrolled(base, ctrl, prefix, real)


def _grid(base: dict, rb, a: list[float], real: str) -> Helper:
    n, N = len(a), rb.nodes
    spans = rb.range if isinstance(rb.range[0], tuple) else (rb.range,) * n
    lo = [float(s[0]) for s in spans]
    d = [grid_spacing(float(s[0]), float(s[1]), N) for s in spans]
    A = [sum(a[k] * d[k] ** 2 for k in range(i + 1)) for i in range(n)]
    block = BLOCK[real] if N - 1 > SHORT_WALK else N
    tables = {"lo": _finite(lo, real), "d": _finite(d, real), "a": _finite(a, real),
              "ad": _finite([a[k] * d[k] for k in range(n)], real), "A": _finite(A, real),
              "G": _finite([math.exp(-2.0 * v) for v in A], real),
              "H": _finite([math.exp(-2.0 * block * v) for v in A], real),
              "E": _finite([math.exp(-v) for v in A], real)}
    shared = max(A) < SHARED_MAX_A
    restarts = max(0, (N - 1) // block)
    return Helper("grid", **base, block=block, shared=shared, tables=tables,
                  exps=f"at most {n * ((2 if shared else 3) + restarts)}")


def _unrolled(base: dict, ctrl: Controller, prefix: str, real: str) -> Helper:
    assert ctrl.lean is not None
    rt = f"{prefix}_real"
    sig = f"const {rt} x[{text.macro_prefix(prefix)}_N], {rt} psi[{base['size']}]"
    k = cprint.print_function(ctrl.lean.features, f"{prefix}_rbf", sig, rt, real, [lambda j: f"x[{j}]"],
                              [lambda j: f"psi[{j}]"], None, ("x",))
    n, N = ctrl.n, base["nodes"]
    return Helper("unrolled", **base, text=k.text, exps=f"{n * N}")
