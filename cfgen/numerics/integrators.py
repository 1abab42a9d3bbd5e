"""Integrators of one controller sample, and the one explicit Runge-Kutta helper of cfgen.

An `Integrator` advances the controller state over one sample dt with x and y_r held. It
is written once, against a `Problem` (what is integrated), and runs on CasADi SX (the
generated C: `discretize.step_function`) and on NumPy (the reference: `NumpyTwin.step`)
alike. Each has a name (the spec's `codegen.integrator`), its dt limit on an eigenvalue of
the controller's linear parts, and its cost factor for the generation budget. The registry
holds the built-ins; `register` adds one (spec.py, discretize and the reference then accept it):

  euler      forward Euler on the whole state                                  ExplicitRK
  rk4        classic Runge-Kutta on the whole state                            ExplicitRK
  zoh-euler  the linear block (filters and compensation) exact, theta by Euler ExactLinear
  zoh-rk4    the linear block exact, theta by RK4 (stages see the exact block) ExactLinear

`explicit_rk` (any Butcher tableau) is also what integrates the plant between samples in the
simulations and in `cfgen check`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Protocol

from cfgen.core.registry import Registry


# -- explicit Runge-Kutta ------------------------------------------------------------------
@dataclass(frozen=True)
class Tableau:
    """An explicit Runge-Kutta method: a (row i: its i coefficients), weights b, as fractions."""

    a: tuple[tuple[Fraction, ...], ...]
    b: tuple[Fraction, ...]

    @staticmethod
    def of(a: Sequence[Sequence[int | str]], b: Sequence[int | str]) -> Tableau:
        """Tableau.of([[], ["1/2"]], [0, 1]): entries as ints or fraction strings."""
        return Tableau(tuple(tuple(Fraction(v) for v in row) for row in a), tuple(Fraction(v) for v in b))

    def __post_init__(self) -> None:
        if len(self.a) != len(self.b) or any(len(r) != i for i, r in enumerate(self.a)):
            raise ValueError("an explicit tableau has row i of length i and one weight per stage")

    @functools.cached_property
    def c(self) -> tuple[Fraction, ...]:
        """The stage nodes, as fractions of the step."""
        return tuple(sum(row, Fraction(0)) for row in self.a)

    @functools.cached_property
    def row_weights(self) -> tuple[tuple[int, tuple[tuple[int, int], ...]], ...]:
        """Each row of a over its common denominator (`_weights`), computed once, not every step."""
        return tuple(_weights(row) for row in self.a)

    @functools.cached_property
    def b_weights(self) -> tuple[int, tuple[tuple[int, int], ...]]:
        return _weights(self.b)

    @functools.cached_property
    def gain_terms(self) -> tuple[tuple[int, int, float], ...]:
        """(k, mode, value) per term p_k z^k of R(z), k >= 1, for `stability_gain`: mode 0 p_k = 1,
        mode 1 p_k = 1 / value (divided, exactly as 1 / d), mode 2 p_k = value (multiplied)."""
        out = []
        for k, p in enumerate(self.stability[1:], start=1):
            if p == 1:
                out.append((k, 0, 1.0))
            elif p.numerator == 1:
                out.append((k, 1, float(p.denominator)))
            else:
                out.append((k, 2, float(p)))
        return tuple(out)

    @functools.cached_property
    def stability(self) -> tuple[Fraction, ...]:
        """Coefficients of the stability polynomial R(z) = sum_k p_k z^k: p_0 = 1, p_k = b^T A^(k-1) 1."""
        s = len(self.b)
        vec = [Fraction(1)] * s
        out = [Fraction(1)]
        for _ in range(s):
            out.append(sum((bi * vi for bi, vi in zip(self.b, vec, strict=True)), Fraction(0)))
            vec = [sum((self.a[i][j] * vec[j] for j in range(i)), Fraction(0)) for i in range(s)]
        while len(out) > 1 and out[-1] == 0:
            out.pop()
        return tuple(out)


def _weights(coeffs: Sequence[Fraction]) -> tuple[int, tuple[tuple[int, int], ...]]:
    """The common denominator d of the non-zero coefficients, and (index, integer weight) pairs."""
    terms = [(i, c) for i, c in enumerate(coeffs) if c != 0]
    if not terms:
        return 1, ()
    d = math.lcm(*(c.denominator for _, c in terms))
    return d, tuple((i, int(c * d)) for i, c in terms)


def _combine(y: Any, h: float, weights: tuple[int, tuple[tuple[int, int], ...]], ks: Sequence[Any]) -> Any:
    """y + (h / d) * (w_1 k_1 + w_2 k_2 + ...), the coefficients over their common denominator d
    (weight 0 left out, weight 1 not multiplied): for RK4 exactly y + h/6 * (k1 + 2 k2 + 2 k3 + k4)."""
    d, terms = weights
    if not terms:
        return y
    total: Any = None
    for i, w in terms:
        term = ks[i] if w == 1 else w * ks[i]
        total = term if total is None else total + term
    return y + (h / d) * total


def explicit_rk(f: Callable[[Fraction, Any], Any], y: Any, h: float, tableau: Tableau) -> Any:
    """One step of length h: f(c, q) is the rate at stage node c (a fraction of the step) and
    state q. Only + and * on the states: works on CasADi SX and NumPy arrays alike."""
    ks: list[Any] = []
    for c, row in zip(tableau.c, tableau.row_weights, strict=True):
        ks.append(f(c, _combine(y, h, row, ks)))
    return _combine(y, h, tableau.b_weights, ks)


EULER = Tableau.of([[]], [1])
RK4 = Tableau.of([[], ["1/2"], [0, "1/2"], [0, 0, 1]], ["1/6", "1/3", "1/3", "1/6"])


def stability_gain(tableau: Tableau, z: complex) -> float:
    """|R(z)|, the method's amplification of y' = lam y over one step, z = h lam."""
    total: complex = 1
    for k, mode, v in tableau.gain_terms:
        zk = z if k == 1 else z**k
        term = zk if mode == 0 else (zk / v if mode == 1 else zk * v)
        total = total + term
    return abs(total)


@functools.lru_cache(maxsize=1024)
def rk_dt_max(tableau: Tableau, lam: complex) -> float:
    """Largest h with |R(h lam)| <= 1, lam in the left half-plane (inf: every h). Cached: a loop
    has the same eigenvalue many times over (equal command filters), and this is a search."""
    if lam == 0:
        return math.inf
    if lam.real >= 0:
        return 0.0
    r = abs(lam)  # no overflow or underflow of |lam|^2 for any finite lam
    if tableau.stability == (Fraction(1), Fraction(1)):  # forward Euler: the circle |1 + z| <= 1, in closed form
        return -2 * (lam.real / r) / r
    # walk out along the ray until |R| > 1 (RK4's region reaches |z| = 2.83), then bisect
    degree = len(tableau.stability) - 1
    lo, hi = 0.0, (3.0 if degree <= 4 else 2.0 * degree**2) / r
    steps = 600
    for k in range(1, steps + 1):
        if stability_gain(tableau, hi * k / steps * lam) > 1 + 1e-12:
            lo, hi = hi * (k - 1) / steps, hi * k / steps
            break
    else:
        return math.inf
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if stability_gain(tableau, mid * lam) <= 1 + 1e-12 else (lo, mid)
    return lo


# -- integrators ---------------------------------------------------------------------------
class Problem(Protocol):
    """What an integrator advances: one sample of the controller, x and y_r held, in SX
    (`discretize.SXProblem`, for the generated step) or NumPy (`reference.NumpyProblem`, for the oracle)."""

    def rate(self, s: Any) -> Any:
        """The whole state's derivative at s."""

    def split(self, s: Any) -> tuple[Any, Any]:
        """(linear block, rest = theta) of a state."""

    def join(self, lin: Any, rest: Any) -> Any:
        """The state from its two parts."""

    def linear_exact(self, tau: float) -> Any:
        """The linear block's exact solution at tau from the sample's start, its inputs v held."""

    def rest_rate(self, lin: Any, rest: Any) -> Any:
        """theta' given the linear block's value at that time."""


@dataclass(frozen=True)
class Integrator:
    """A named way to advance one sample; subclasses define `step` and `dt_max`."""

    name: str
    doc: str
    cost: float  # generation budget factor (limits.operations_estimate), euler = 1

    def step(self, p: Problem, s: Any, dt: float) -> Any:
        raise NotImplementedError

    def dt_max(self, lam: complex, linear: bool) -> float:
        """Largest stable dt on an eigenvalue lam of the linear block (linear) or of theta's law."""
        raise NotImplementedError


@dataclass(frozen=True)
class ExplicitRK(Integrator):
    """An explicit Runge-Kutta method on the whole state."""

    tableau: Tableau = field(default=EULER)

    def step(self, p: Problem, s: Any, dt: float) -> Any:
        return explicit_rk(lambda c, q: p.rate(q), s, dt, self.tableau)

    def dt_max(self, lam: complex, linear: bool) -> float:
        return rk_dt_max(self.tableau, lam)


@dataclass(frozen=True)
class ExactLinear(Integrator):
    """The linear block solved exactly over the sample, theta by an explicit RK method whose
    stages see the linear block's exact value at their node."""

    tableau: Tableau = field(default=EULER)

    def step(self, p: Problem, s: Any, dt: float) -> Any:
        lin, rest = p.split(s)
        at = {Fraction(0): lin, Fraction(1): p.linear_exact(dt)}
        for c in self.tableau.c:
            if c not in at:
                at[c] = p.linear_exact(float(c) * dt)
        theta = explicit_rk(lambda c, q: p.rest_rate(at[c], q), rest, dt, self.tableau)
        return p.join(at[Fraction(1)], theta)

    def dt_max(self, lam: complex, linear: bool) -> float:
        return math.inf if linear else rk_dt_max(self.tableau, lam)


_REGISTRY: Registry[Integrator] = Registry("integrator")


def register(integrator: Integrator) -> Integrator:
    """Add an integrator (its name must be new); returns it."""
    return _REGISTRY.add(integrator.name, integrator)


def unregister(name: str) -> None:
    """Remove an integrator added by `register` (for tests); the built-ins stay."""
    _REGISTRY.remove(name)


def get(name: str) -> Integrator:
    try:
        return _REGISTRY.get(name)
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}") from None


def names() -> tuple[str, ...]:
    return _REGISTRY.names()


class _Costs(Mapping[str, float]):
    """integrator name -> its cost factor (euler 1), read from the registry at each look-up."""

    def __getitem__(self, name: str) -> float:
        if name not in names():
            raise KeyError(name)
        return get(name).cost

    def __iter__(self) -> Iterator[str]:
        return iter(names())

    def __len__(self) -> int:
        return len(names())


COSTS: Mapping[str, float] = _Costs()  # the generation budget's factors (spec.limits.operations_estimate)


for _i in (ExplicitRK("euler", "forward Euler on the whole state", 1.0, EULER),
           ExplicitRK("rk4", "classic Runge-Kutta on the whole state", 1.2, RK4),
           ExactLinear("zoh-euler", "linear block exact, theta by forward Euler", 1.2, EULER),
           ExactLinear("zoh-rk4", "linear block exact, theta by RK4", 2.0, RK4)):
    register(_i)
BUILTIN = _REGISTRY.seal()
