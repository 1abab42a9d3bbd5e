"""The validated model: a spec's expressions lowered to CasADi SX, with the structure checks.

Strict-feedback form (eq. 1) requires f_i and g_i to depend on x_1..x_i only,
and the controller divides by g_i, so g_i must not vanish identically. These
are checked here on the symbolic functions (after CasADi's simplification, so
`x2 - x2` does not count as depending on x2).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import SpecError
from .spec import Spec


@dataclass(frozen=True)
class Model:
    spec: Spec
    x: ca.SX  # n plant states
    t: ca.SX  # time, for the reference only
    f: tuple[ca.SX, ...]  # unknown to the controller: plant model only
    g: tuple[ca.SX, ...]  # known gains
    y_r: ca.SX  # reference as a function of t

    @property
    def n(self) -> int:
        return self.spec.n


def build(spec: Spec) -> Model:
    """Lower the spec's expressions to SX and check the strict-feedback structure."""
    n = spec.n
    states = spec.plant.states
    x = ca.SX.sym("x", n)
    env = {name: x[i] for i, name in enumerate(states)}
    t = ca.SX.sym("t")
    f = tuple(ca.SX(e.lower(env)) for e in spec.plant.f)
    g = tuple(ca.SX(e.lower(env)) for e in spec.plant.g)
    y_r = ca.SX(spec.y_r.lower({"t": t}))
    for key, e, v, sx in ([(f"plant.f[{i + 1}]", spec.plant.f[i], x, fi) for i, fi in enumerate(f)]
                          + [(f"plant.g[{i + 1}]", spec.plant.g[i], x, gi) for i, gi in enumerate(g)]
                          + [("reference.y_r", spec.y_r, t, y_r)]):
        bad = _nonfinite_constant(sx, v)
        if bad is not None:
            raise SpecError(key, f"'{e.canonical[:60]}' simplifies to a non-finite constant ({bad!r}); "
                                 "a part of it divides by zero or leaves the domain of a function")
    for kind, funcs in (("f", f), ("g", g)):
        for i, fn in enumerate(funcs):
            for j in range(i + 1, n):
                if ca.depends_on(fn, x[j]):
                    raise SpecError(
                        f"plant.{kind}[{i + 1}]",
                        f"{kind}_{i + 1} = '{getattr(spec.plant, kind)[i].text}' depends on {states[j]}, "
                        f"but strict-feedback form allows only {_span(states, i)}",
                    )
    for i, gi in enumerate(g):
        if _identically_zero(gi, x):
            raise SpecError(
                f"plant.g[{i + 1}]",
                f"g_{i + 1} = '{spec.plant.g[i].text}' is identically zero (the controller divides by it)",
            )
    return Model(spec, x, t, f, g, y_r)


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


def _identically_zero(expr: ca.SX, x: ca.SX) -> bool:
    """Zero symbolically, or zero at every one of 256 random points of [-5, 5]^n and at 0."""
    if expr.is_zero():
        return True
    fn = ca.Function("g", [x], [expr])
    pts = np.random.default_rng(12345).uniform(-5.0, 5.0, size=(x.numel(), 256))
    pts = np.hstack([np.zeros((x.numel(), 1)), pts])
    vals = np.asarray(fn.map(pts.shape[1])(pts)).ravel()
    return bool(np.all(vals == 0.0))
