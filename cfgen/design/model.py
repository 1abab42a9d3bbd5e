"""The validated model: a spec's expressions lowered to CasADi SX, with the structure checks.

Strict-feedback form (eq. 1) requires f_i and g_i to depend on x_1..x_i only,
and the controller divides by g_i, so g_i must not vanish identically. These
are checked here on the symbolic functions (after CasADi's simplification, so
`x2 - x2` does not count as depending on x2).

The gain check (gain_check) decides "g_i is zero" symbolically where it can
(CasADi simplification; a constant below the guard floor), else by evaluating
g_i over the RBF range (where the controller is meant to work) against a bound
on its own rounding error (running error analysis, error_bound): g_i is
numerically zero at a point when |g_i| <= ZERO_TOL x that bound, so residues
such as (x+1)^2 - x^2 - 2x - 1 or cosh(x)^2 - sinh(x)^2 - 1 count as zero while
a genuinely small gain such as 1e-10*x1 does not. An
analytic g_i (no abs, min, max, sign, ...) that is zero on the whole range is
zero everywhere: refused. A piecewise one may vanish on the range and not
elsewhere (max(0, x1 - 5.5)): only a warning, like a g_i that is below the guard
floor on part of the range.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cfgen.core.errors import SpecError
from cfgen.spec import Spec, expr


@dataclass(frozen=True)
class Model:
    spec: Spec
    x: ca.SX  # n plant states
    t: ca.SX  # time, for the reference only
    f: tuple[ca.SX, ...]  # unknown to the controller: plant model only
    g: tuple[ca.SX, ...]  # known gains
    y_r: ca.SX  # reference as a function of t
    warnings: tuple[str, ...] = ()  # from the gain check: cfgen could not decide, or g_i is small somewhere
    f_model: tuple[ca.SX, ...] | None = None  # [plant] f_model: the part of f the controller knows (None: 0)

    @property
    def n(self) -> int:
        return self.spec.n

    @property
    def dy_r(self) -> ca.SX:
        """y_r'(t): the reference differentiated symbolically (CasADi's jacobian in t), for
        reference = "exact" (docs/designs.md)."""
        return ca.jacobian(self.y_r, self.t)


@contextmanager
def as_written() -> Iterator[None]:
    """CasADi builds SX without simplifying on the fly meanwhile: x2/x2 stays a division, 0*x1 a product."""
    before = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        yield
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(before)


def _plant_expressions(spec: Spec) -> list[tuple[str, tuple[expr.Expr, ...]]]:
    """(kind, expressions) of the plant's functions of the states: f, g, and f_model when given."""
    p = spec.plant
    return [("f", p.f), ("g", p.g)] + ([("f_model", p.f_model)] if p.f_model is not None else [])


def _lower_all(spec: Spec, x: ca.SX) -> dict[str, tuple[ca.SX, ...]]:
    """f, g (and f_model when given) of the spec as SX, by kind."""
    env = {name: x[i] for i, name in enumerate(spec.plant.states)}
    return {kind: tuple(ca.SX(e.lower(env)) for e in exprs) for kind, exprs in _plant_expressions(spec)}


def build(spec: Spec) -> Model:
    """Lower the spec's expressions to SX and check the strict-feedback structure.

    The model holds them as written (`as_written`), what the C computes; the checks read them as
    CasADi simplifies them, so that x2 - x2 does not depend on x2 and log(x1 - x1) is -inf."""
    n = spec.n
    states = spec.plant.states
    x = ca.SX.sym("x", n)
    t = ca.SX.sym("t")
    sx_of, y_r = _lower_all(spec, x), ca.SX(spec.y_r.lower({"t": t}))
    exprs = dict(_plant_expressions(spec))
    for key, e, v, sx in ([(f"plant.{kind}[{i + 1}]", exprs[kind][i], x, fi)
                           for kind, funcs in sx_of.items() for i, fi in enumerate(funcs)]
                          + [("reference.y_r", spec.y_r, t, y_r)]):
        bad = _nonfinite_constant(sx, v)
        if bad is not None:
            raise SpecError(key, f"'{e.canonical[:60]}' simplifies to a non-finite constant ({bad!r}); "
                                 "a part of it divides by zero or leaves the domain of a function")
    for kind, funcs in sx_of.items():
        for i, fn in enumerate(funcs):
            for j in range(i + 1, n):
                if ca.depends_on(fn, x[j]):
                    raise SpecError(
                        f"plant.{kind}[{i + 1}]",
                        f"{kind}_{i + 1} = '{exprs[kind][i].text}' depends on {states[j]}, "
                        f"but strict-feedback form allows only {_span(states, i)}",
                    )
    g = sx_of["g"]
    warnings = tuple(w for i, gi in enumerate(g) if (w := gain_check(spec, i, gi, x)))
    env = {name: x[i] for i, name in enumerate(states)}
    for key, e, names in ([(f"plant.{kind}[{i + 1}]", ei, env) for kind, es in exprs.items() for i, ei in enumerate(es)]
                          + [("reference.y_r", spec.y_r, {"t": t})]):
        refuse_simplified_away(e, names, key)
    return Model(spec, x, t, sx_of["f"], g, y_r, warnings, sx_of.get("f_model"))


def _keeps_value(node: ast.AST, args: list[ca.SX]) -> bool:
    """Whether CasADi's rewrite of this operation keeps its value wherever it has one: -(-x) is x, a - (-b)
    is a + b, and an
    operation with a constant operand (x + 0 is x, 2*x is x + x, x^2 is sq(x), x^-1 is 1/x, x^0.5 is
    sqrt(x): the same but for the sign of a zero and x = -inf) unless that constant is a zero factor
    (0*x) or a zero numerator (0/x)."""
    if isinstance(node, ast.UnaryOp):
        return True
    if isinstance(node, ast.BinOp) and not isinstance(node.op, ast.Pow) and any(a.is_op(ca.OP_NEG) for a in args):
        return True  # a - (-b) is a + b, (-a)*(-b) is a*b: exactly
    if not isinstance(node, ast.BinOp) or not any(a.is_constant() for a in args):
        return False
    if isinstance(node.op, ast.Mult):
        return not any(a.is_constant() and float(a) == 0.0 for a in args)
    return not (isinstance(node.op, ast.Div) and args[0].is_constant() and float(args[0]) == 0.0)


def refuse_simplified_away(e: expr.Expr, env: dict[str, ca.SX], key: str) -> None:
    """Refuse (SpecError naming `key`) an expression one of whose operations CasADi's simplification
    replaces by a value that differs where the operation as written has none: x2/x2 is 1 in the C but
    NaN at x2 = 0 in the reference, likewise x1 - x1 (inf - inf), 0*x1 (0*inf), 0/x1, x1*(1/x1),
    log(exp(x1)) (overflow), sqrt(x1^2). Checked operation by operation, operands simplified as in the
    C: each operation must be kept as written or rewritten only as in _KEEPS_VALUE."""
    value: dict[int, ca.SX] = {}  # id(node) -> its SX, simplified: each operand lowered once

    def lowered(node: ast.expr) -> ca.SX:
        return value[id(node)] if id(node) in value else _lower_node(node, env)  # an operation or a leaf

    for node in expr.operations(e):
        args = [lowered(a) for a in expr.operands(node)]
        simple = value[id(node)] = ca.SX(expr.apply(node, args))
        if isinstance(node, ast.Call) and node.func.id not in expr.BUILTIN:  # type: ignore[attr-defined]
            continue  # a registered function's own SX (register_function): its implementation, not a rewrite
        with as_written():
            kept = ca.SX(expr.apply(node, args))
        if ca.is_equal(simple, kept, 1) or _keeps_value(node, args):
            continue
        to = f" to {float(simple):g}" if simple.is_constant() else ""
        raise SpecError(key, f"CasADi simplifies '{expr.canonical(node)[:60]}'{to} in the C, which then differs "
                             "from the expression as written where that has no value (0/0, inf - inf, 0*inf, "
                             "overflow); write it simplified")


def _lower_node(node: ast.expr, env: dict[str, ca.SX]) -> ca.SX:
    """A subtree of a checked expression lowered onto SX (simplified, as in the C)."""
    return ca.SX(expr.Expr(expr.canonical(node), node, frozenset()).lower(env))


def _nonfinite_constant(expr: ca.SX, x: ca.SX) -> float | None:
    """A non-finite constant in `expr` after CasADi's simplification (log(x1 - x1) gives -inf), or None."""
    fn = ca.Function("c", [x], [expr])
    for k in range(fn.n_instructions()):
        if fn.instruction_id(k) == ca.OP_CONST:
            v = float(fn.instruction_constant(k))
            if not np.isfinite(v):
                return v
    return None


def _span(states: tuple[str, ...], i: int) -> str:
    return states[0] if i == 0 else f"{states[0]}..{states[i]}"


U = 2.0**-53  # unit roundoff of double
ZERO_TOL = 8.0  # |g| <= ZERO_TOL x (its rounding error bound) counts as zero at a point
SAMPLES = 512
# CasADi operations that make an expression non-analytic (piecewise): it may vanish on a box only
_PIECEWISE = {getattr(ca, f"OP_{k}") for k in ("FABS", "SIGN", "FMIN", "FMAX", "FLOOR", "CEIL", "FMOD", "COPYSIGN",
                                               "IF_ELSE_ZERO", "LT", "LE", "EQ", "NE", "NOT", "AND", "OR")
              if hasattr(ca, f"OP_{k}")}


def error_bound(expr: ca.SX) -> tuple[ca.SX, bool]:
    """A first-order bound on the rounding error of evaluating `expr` in double, as an SX expression,
    and whether any operation is piecewise.

    Running error analysis over the graph: a constant carries U |c| (a decimal is not exact), a
    state none, and each operation e = op(a, b) adds |de/da| err(a) + |de/db| err(b) + 2 U |e|.
    """
    err: dict[int, ca.SX] = {}
    piecewise, stack = False, [(expr, False)]
    while stack:
        e, ready = stack.pop()
        h = e.element_hash()
        if h in err:
            continue
        if e.is_leaf():
            err[h] = U * ca.fabs(e) if e.is_constant() else ca.SX(0)
            continue
        deps = [e.dep(k) for k in range(e.n_dep())]
        if not ready:
            stack.append((e, True))
            stack.extend((d, False) for d in deps if d.element_hash() not in err)
            continue
        piecewise |= e.op() in _PIECEWISE
        y = ca.SX.sym("y", len(deps))
        local = ca.SX.unary(e.op(), y[0]) if len(deps) == 1 else ca.SX.binary(e.op(), y[0], y[1])
        grad = ca.substitute(ca.jacobian(local, y), y, ca.vertcat(*deps))
        err[h] = 2 * U * ca.fabs(e) + sum(ca.fabs(grad[k]) * err[d.element_hash()] for k, d in enumerate(deps))
    return err[expr.element_hash()], piecewise


def _box(spec: Spec) -> np.ndarray:
    """Per coordinate, the span of the RBF centers: [[lo_1, hi_1], ...] (widened when a point)."""
    c = np.asarray(spec.rbf.centers, dtype=float)
    lo, hi = c.min(axis=0), c.max(axis=0)
    pad = np.where(hi > lo, 0.0, np.maximum(1.0, np.abs(lo)))
    return np.stack([lo - pad, hi + pad], axis=1)


def _samples(box: np.ndarray, spread: float = 1.0) -> np.ndarray:
    """SAMPLES points (columns) of the box scaled by `spread` about its middle, with its middle first."""
    mid, half = box.mean(axis=1), (box[:, 1] - box[:, 0]) / 2 * spread
    u = np.random.default_rng(20250).uniform(-1.0, 1.0, size=(box.shape[0], SAMPLES - 1))
    return np.hstack([mid[:, None], mid[:, None] + half[:, None] * u])


def _zero_at(fn: ca.Function, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point: finite?, numerically zero (within ZERO_TOL x its error bound)?, and |g|."""
    g, bound = np.asarray(fn.map(pts.shape[1])(pts))
    finite = np.isfinite(g) & np.isfinite(bound)
    with np.errstate(invalid="ignore"):
        zero = finite & (np.abs(g) <= ZERO_TOL * bound)
    return finite, zero, np.abs(g)


def gain_check(spec: Spec, i: int, gi: ca.SX, x: ca.SX) -> str | None:
    """Refuse g_i (SpecError) when it is zero, symbolically or numerically; return a warning when
    cfgen cannot decide or g_i is zero or below the guard floor on part of the RBF range."""
    key, text = f"plant.g[{i + 1}]", f"g_{i + 1} = '{spec.plant.g[i].text}'"
    floor = spec.guard.g_floor
    simple = ca.simplify(gi)
    if gi.is_zero() or simple.is_zero():
        raise SpecError(key, f"{text} is identically zero (the controller divides by it)")
    if simple.is_constant():
        c = float(ca.evalf(simple))
        if not np.isfinite(c):
            raise SpecError(key, f"{text} is the constant {c}: not finite (the controller divides by it)")
        if abs(c) < floor:
            raise SpecError(key, f"{text} is the constant {c:.6g}, {'numerically zero and ' if abs(c) < 1e-9 else ''}"
                            f"below the guard floor g_floor = {floor:g}: the controller would refuse every sample "
                            "(fix g or lower guard.g_floor)")
        return None
    bound, piecewise = error_bound(simple)
    fn = ca.Function("gain_error", [x], [ca.vertcat(simple, bound)])
    box = _box(spec)
    where = "the RBF range " + " x ".join(f"[{lo:g}, {hi:g}]" for lo, hi in box[: i + 1])
    finite, zero, mag = _zero_at(fn, _samples(box))
    if not finite.any():
        return f"{key}: {text} is not finite anywhere on {where}: the controller would refuse every sample"
    if zero[finite].all():
        if not piecewise:
            raise SpecError(key, f"{text} is numerically zero: within its rounding error at all "
                                 f"{int(finite.sum())} sample points of {where}, and an analytic expression "
                                 "that vanishes there vanishes everywhere (the controller divides by it)")
        wide_finite, wide_zero, _ = _zero_at(fn, _samples(box, 1e3))
        if wide_zero[wide_finite].all():
            return (f"{key}: {text} vanishes at every sample point, inside {where} and far outside it; it is "
                    "piecewise (abs, min, max, sign, ...), so cfgen cannot decide whether it is identically zero")
        return (f"{key}: {text} vanishes on the whole of {where}: the controller refuses every sample there "
                "(ERR_GAIN)")
    low = finite & (mag < floor)
    share = low.sum() / finite.sum()
    if share >= 0.01:
        part = "all" if share == 1 else f"part ({100 * share:.0f}% of sample points)"
        return (f"{key}: {text} is zero or below the guard floor g_floor = {floor:g} on {part} of {where}: "
                "the controller refuses those samples (ERR_GAIN)")
    return None
