"""Sampled-data form: one sample of the controller as an SX function, and its stability limit.

    step(state_k, x_k, y_r(k)) -> (u_k, state_{k+1})

u_k is the output at the state before the update; the state is then integrated
over one sample time dt with x and y_r held (zero-order hold), by one of the integrators of
`cfgen.numerics.integrators` (euler, rk4, zoh-euler, zoh-rk4, and any registered there): this module
gives them the controller as an `integrators.Problem` in SX (`SXProblem`). For zoh-*, the
linear block (filters, eq. 3, and compensation, eq. 23) is solved exactly over the sample
with its inputs v held; theta (eq. 16) by the integrator's Runge-Kutta stages.

With v held, lin = (z, phi) obeys lin' = A lin + B v, so over a time tau
    lin(tau) = lin + (A G(tau)) lin + (G(tau) B) v,   G(tau) = integral_0^tau e^{A s} ds,
computed at generation time block by block: in closed form for a 2 x 2 block (each command filter),
else by a series in integer fixed point (`_integral_fixed`). Storing A G = e^{A tau} - I
rather than e^{A tau} keeps the small increments exact in float.

Every constant that reaches the C must be the same on every machine, so these matrices are
computed in mpmath at ZOH_DIGITS significant digits (pure integer arithmetic: no BLAS, no
CPU-specific kernels) and rounded to double once. A LAPACK/BLAS expm differs in the last bits
between OpenBLAS core types, which changed the generated C. The eigenvalues behind the dt
limit are computed the same way, so the refusal of a dt never depends on the machine either.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import casadi as ca
import mpmath
import numpy as np

from cfgen.codegen.cprint import smallest_normal
from cfgen.core.errors import SpecError
from cfgen.design.controller import Controller
from cfgen.numerics import integrators


def linear_block(ctrl: Controller) -> tuple[np.ndarray, np.ndarray]:
    """A (3n+1 square) and B (3n+1 by n) of lin' = A lin + B v, from the SX linear block."""
    n, m = ctrl.nf, ctrl.layout.linear_size
    lin, v = ca.SX.sym("lin", m), ca.SX.sym("v", n)
    rate = ctrl.linear(lin, v)
    jac = ca.Function("linear_jacobian", [lin, v], [ca.jacobian(rate, lin), ca.jacobian(rate, v)])
    A, B = jac(np.zeros(m), np.zeros(n))
    return np.array(A), np.array(B)


ZOH_DIGITS = 40  # least working precision of the ZOH matrices (a double holds ~16 digits)
_MAX_DIGITS = 400


def _mp_matrix(M: np.ndarray, scale: float = 1.0) -> mpmath.matrix:
    """M * scale in mpmath, each double entry taken exactly."""
    out = mpmath.matrix(*M.shape)
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            out[i, j] = mpmath.mpf(float(M[i, j])) * mpmath.mpf(scale)
    return out


def _to_double(M: mpmath.matrix, tiny: float) -> np.ndarray:
    """Every entry rounded to the nearest double once; entries below `tiny` in magnitude are 0."""
    out = np.array([[float(M[i, j]) for j in range(M.cols)] for i in range(M.rows)], dtype=float)
    out[np.abs(out) < tiny] = 0.0
    return out


def diagonal_blocks(A: np.ndarray) -> list[list[int]]:
    """The index sets of A's diagonal blocks (the connected components of its sparsity pattern),
    each sorted, in order of their first index. e^{A s} is block diagonal with them."""
    m = A.shape[0]
    seen = [False] * m
    out = []
    for start in range(m):
        if seen[start]:
            continue
        comp, todo, seen[start] = [], [start], True
        while todo:
            i = todo.pop()
            comp.append(i)
            for j in range(m):
                if not seen[j] and (A[i, j] != 0 or A[j, i] != 0):
                    seen[j] = True
                    todo.append(j)
        out.append(sorted(comp))
    return out


def _integral_2x2(a, b, c, d, tau):
    """G(tau) = integral_0^tau e^{A s} ds of A = [[a, b], [c, d]] (mpf entries) in closed form.

    With mu = tr A / 2 and delta^2 = mu^2 - det A (delta imaginary for complex eigenvalues),
    e^{A s} = e^{mu s} (cosh(delta s) I + sinh(delta s) / delta (A - mu I)), so
    G = I1 I + I2 (A - mu I) with I1, I2 from E(lam) = (e^{lam tau} - 1) / lam at lam = mu +- delta.
    Cancellations (delta -> 0, lam -> 0) are caught by the precision loop of `zoh_matrices`."""
    mu, det = (a + d) / 2, a * d - b * c
    delta = mpmath.sqrt(mpmath.mpc(mu * mu - det))

    def E(lam):  # integral_0^tau e^{lam s} ds
        return tau if lam == 0 else mpmath.expm1(lam * tau) / lam

    if delta == 0:  # repeated eigenvalue mu: I2 = integral_0^tau s e^{mu s} ds
        I1 = E(mu)
        I2 = tau * tau / 2 if mu == 0 else (tau * mpmath.exp(mu * tau) - I1) / mu
    else:
        ep, em = E(mu + delta), E(mu - delta)
        I1, I2 = mpmath.re((ep + em) / 2), mpmath.re((ep - em) / (2 * delta))
    out = mpmath.matrix(2, 2)
    out[0, 0], out[0, 1] = I1 + I2 * (a - mu), I2 * b
    out[1, 0], out[1, 1] = I2 * c, I1 + I2 * (d - mu)
    return out


@functools.lru_cache(maxsize=512)
def _block_integral(key: bytes, tau: float, digits: int) -> mpmath.matrix:
    """G(tau) of one diagonal block (`key`: its entries' bytes, then its size) at `digits`: in closed
    form for a 2 x 2 block (every command filter), else by a series in integer fixed point (an
    unstable block by the exponential of the augmented matrix [[A tau, tau I], [0, 0]]).
    Remembered: specs that share a filter or dt (and the precisions of `zoh_matrices`) reuse it;
    callers only read the matrix."""
    k = key[-1]
    Ab = np.frombuffer(key[:-1], dtype=float).reshape(k, k)
    with mpmath.workdps(digits):
        if k == 2:
            a, b, c, d = (mpmath.mpf(float(v)) for v in Ab.ravel())
            return _integral_2x2(a, b, c, d, mpmath.mpf(tau))
        fixed = _integral_fixed(Ab, tau)
        return _integral_expm(Ab, tau) if fixed is None else fixed


def _fixed_product(X: list[list[int]], Y: list[list[int]], bits: int) -> list[list[int]]:
    """X Y of fixed-point matrices (integers over 2^bits), each entry rounded once."""
    half, cols = 1 << (bits - 1), list(zip(*Y, strict=True))
    return [[(sum(a * b for a, b in zip(row, col, strict=True)) + half) >> bits for col in cols]
            for row in X]


def _sparse_product(rows: list[list[tuple[int, int]]], Y: list[list[int]], bits: int) -> list[list[int]]:
    """X Y of fixed-point matrices, X given by its nonzero entries (j, value) per row."""
    half, k = 1 << (bits - 1), len(Y[0])
    return [[(sum(v * Y[j][c] for j, v in row) + half) >> bits for c in range(k)] for row in rows]


def _integral_fixed(Ab: np.ndarray, tau: float) -> mpmath.matrix | None:
    """G(tau) of any square block in integer fixed point (Python ints over 2^bits: the same bits on
    every machine, and 5-10x faster than mpmath's expm), every entry to mpmath's working precision.

    X = A tau / 2^s with |X| <= 1/2 (each double taken exactly); phi1(X) = sum_j X^j / (j+1)! by
    Horner over X's nonzero entries; then s doublings of the time, E <- 2E + E^2 and P <- P + E P / 2
    (E = e^{X} - I = X P, P = phi1(X)); G = tau P. Fixed point resolves small entries less finely
    than large ones, so the bits are raised until every entry that a path of A's nonzeros reaches
    (where G can be nonzero) holds the working precision plus guard bits, or is known to be below
    2^-1100, where every double is 0. None (the caller's mpmath expm decides) if e^{A tau} leaves
    the range of a double: an unstable block."""
    k, want = Ab.shape[0], mpmath.mp.prec + 16
    exact = [[Fraction(float(v)) * Fraction(tau) for v in row] for row in Ab]
    norm, s = Fraction(max(sum(abs(v) for v in row) for row in exact)), 0
    while norm > Fraction(1, 2):
        norm, s = norm / 2, s + 1
    reach = _reachable(Ab)
    lg_tau = math.log2(tau)
    extra = 0  # bits beyond the working precision, for the smallest reachable entry
    while True:
        bits = mpmath.mp.prec + 32 + 2 * s + k.bit_length() + extra  # guard bits for each doubling
        P = _phi1_fixed(exact, norm, s, bits)
        if P is None:
            return None
        # an entry's significant bits (its error is a few units of 2^-bits); enough, or the entry
        # times tau is below 2^-1100, where every double is 0
        short = max((want - abs(P[i][j]).bit_length() for i, js in enumerate(reach) for j in js
                     if (abs(P[i][j]) + 8).bit_length() - bits + lg_tau >= -1100), default=0)
        if short <= 0:
            break
        extra += min(short, want) + 32
    out, t = mpmath.matrix(k, k), mpmath.mpf(tau)
    for i in range(k):
        for j in range(k):
            out[i, j] = mpmath.ldexp(mpmath.mpf(P[i][j]), -bits) * t
    return out


def _phi1_fixed(exact: list[list[Fraction]], norm: Fraction, s: int, bits: int) -> list[list[int]] | None:
    """phi1(A tau) over 2^bits (see `_integral_fixed`), None if e^{A tau} exceeds 2^1100."""
    k = len(exact)
    one = 1 << bits
    X = [[round(v * one / (1 << s)) for v in row] for row in exact]
    rows = [[(j, v) for j, v in enumerate(row) if v] for row in X]  # X is sparse (a chain of filters)
    terms = 0  # J with |X|^J / (J+1)! below 2^-bits
    if norm:
        lg = math.log2(norm.numerator) - math.log2(norm.denominator)  # no underflow of a tiny norm
        while terms * lg - math.lgamma(terms + 2) / math.log(2) > -bits:
            terms += 1
    P = [[one if i == j else 0 for j in range(k)] for i in range(k)]
    for m in range(terms + 1, 1, -1):  # P <- I + X P / m: phi1 = I + X/2 (I + X/3 (I + ...))
        XP = _sparse_product(rows, P, bits)
        P = [[(v + m // 2) // m + (one if i == c else 0) for c, v in enumerate(r)] for i, r in enumerate(XP)]
    if s:
        E = _sparse_product(rows, P, bits)
        for _ in range(s):
            EP, EE = _fixed_product(E, P, bits), _fixed_product(E, E, bits)
            P = [[a + (b >> 1) for a, b in zip(ra, rb, strict=True)] for ra, rb in zip(P, EP, strict=True)]
            E = [[2 * a + b for a, b in zip(ra, rb, strict=True)] for ra, rb in zip(E, EE, strict=True)]
            if max(abs(v) for r in E for v in r) >> (bits + 1100):  # beyond 2^1100 > the largest double
                return None
    return P


def _reachable(A: np.ndarray) -> list[set[int]]:
    """For each i, the j that a path i -> ... -> j of A's nonzero entries reaches (i itself included):
    where (A^m)_ij can be nonzero for some m >= 0."""
    k = A.shape[0]
    out = []
    for start in range(k):
        seen, todo = {start}, [start]
        while todo:
            i = todo.pop()
            for j in np.flatnonzero(A[i]).tolist():
                if j not in seen:
                    seen.add(j)
                    todo.append(j)
        out.append(seen)
    return out


def _integral_expm(Ab: np.ndarray, tau: float) -> mpmath.matrix:
    """G(tau) of any square block, at the working precision: the top right block of the exponential
    of [[A tau, tau I], [0, 0]]."""
    k = Ab.shape[0]
    aug = mpmath.zeros(2 * k, 2 * k)
    At = _mp_matrix(Ab, tau)
    for i in range(k):
        for j in range(k):
            aug[i, j] = At[i, j]
        aug[i, k + i] = mpmath.mpf(tau)
    return mpmath.expm(aug)[:k, k:]


def _zoh_at(A: np.ndarray, B: np.ndarray, tau: float, digits: int, tiny: float) -> tuple[np.ndarray, np.ndarray]:
    """A G(tau) and G(tau) B, G(tau) = integral_0^tau e^{A s} ds, block by block (G is block diagonal
    with `diagonal_blocks(A)`: the command filters of the standard and none compensations are
    independent 2 x 2 blocks), equal blocks computed once."""
    m = A.shape[0]
    AG, GB = np.zeros((m, m)), np.zeros((m, B.shape[1]))
    with mpmath.workdps(digits):
        done: dict[bytes, tuple[np.ndarray, mpmath.matrix]] = {}  # filters with the same beta, gamma: once
        for idx in diagonal_blocks(A):
            k = len(idx)
            Ab = np.ascontiguousarray(A[np.ix_(idx, idx)])
            key = Ab.tobytes() + bytes([k])
            if key not in done:
                Gb = _block_integral(key, tau, digits)
                done[key] = (_to_double(_mp_matrix(Ab) * Gb, tiny), Gb)
            AG[np.ix_(idx, idx)], Gb = done[key]
            rows = np.asarray(idx)
            cols = np.flatnonzero(np.any(B[rows, :] != 0, axis=0))  # a filter block reads one input
            if cols.size:
                GB[np.ix_(rows, cols)] = _to_double(Gb * _mp_matrix(np.ascontiguousarray(B[np.ix_(rows, cols)])), tiny)
    return AG, GB


def zoh_matrices(A: np.ndarray, B: np.ndarray, tau: float, tiny: float = 0.0,
                 digits: int = ZOH_DIGITS) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A tau} - I, G(tau) B) with G(tau) = integral_0^tau e^{A s} ds, rounded to double once.

    Computed in mpmath (the same bits on every machine: no BLAS), at a precision raised with
    the norm of A tau (the cancellation of scaling and squaring) until two precisions round to
    the same doubles. Entries below `tiny` (the real type's smallest normal number: transients
    that decayed within tau) are exactly 0.
    """
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and math.isfinite(tau)):
        raise SpecError("filter", "the command filter / compensation parameters give a non-finite "
                        "linear block (eq. 3, 23): use smaller beta, gamma, a, b, c")
    norm = float(np.max(np.sum(np.abs(A), axis=1))) * tau if A.size else 0.0
    d = min(_MAX_DIGITS, digits + math.ceil(norm / math.log(10)))
    prev = _zoh_at(A, B, tau, d, tiny)
    while d < _MAX_DIGITS:
        d = min(_MAX_DIGITS, d + max(20, d // 2))
        cur = _zoh_at(A, B, tau, d, tiny)
        if all(np.array_equal(a, b) for a, b in zip(prev, cur, strict=True)):
            break
        prev = cur
    return prev


def _toeplitz_tridiagonal(M: np.ndarray) -> tuple[float, float, float] | None:
    """(diagonal, subdiagonal, superdiagonal) when M is tridiagonal and constant along each of them."""
    m = M.shape[0]
    if m < 2 or M.shape != (m, m):
        return None
    d, lo, up = float(M[0, 0]), float(M[1, 0]), float(M[0, 1])
    T = d * np.eye(m) + lo * np.eye(m, k=-1) + up * np.eye(m, k=1)
    return (d, lo, up) if np.array_equal(T, M) else None


def eigenvalues(M: np.ndarray) -> list[complex]:
    """Eigenvalues of a small matrix, machine-independent (mpmath, then rounded to complex).

    A tridiagonal Toeplitz matrix (the paper's compensation block, eq. 23) has them in closed form,
    d + 2 sqrt(lo up) cos(k pi / (m + 1)), k = 1..m, evaluated at the same precision: the general
    QR iteration of mpmath is a tenth of a `cfgen build --order 10`."""
    with mpmath.workdps(40):
        tt = _toeplitz_tridiagonal(M)
        if tt is not None:
            d, lo, up = (mpmath.mpf(v) for v in tt)
            m = M.shape[0]
            root = mpmath.sqrt(mpmath.mpc(lo * up))
            ev = [complex(d + 2 * root * mpmath.cos(k * mpmath.pi / (m + 1))) for k in range(1, m + 1)]
        else:
            ev = [complex(e) for e in mpmath.eig(_mp_matrix(M), left=False, right=False)]
    ev = [complex(z.real, 0.0) if abs(z.imag) <= 1e-30 * abs(z) else z for z in ev]
    return sorted(ev, key=lambda z: (z.real, z.imag))


class SXProblem:
    """One sample of the controller in SX, the `integrators.Problem` of the generated step: the whole state's
    derivative, and for the exact linear block its zero-order-hold solution (matrices in mpmath).
    With `psi` (the symbols of `ctrl.lean`), the RBF features are that input, not expressions in x."""

    def __init__(self, ctrl: Controller, s, x, y_r, psi=None, zoh: dict | None = None):
        self.ctrl, self.x, self.y_r, self.m = ctrl, x, y_r, ctrl.layout.linear_size
        self.s0 = s
        self._AB: tuple[np.ndarray, np.ndarray] | None = None
        self._v: Any = None
        self.zoh = zoh  # None: the ZOH matrices as numbers; a dict: as symbols, tau -> (P, Q), filled here
        self._fns: Any = ctrl if psi is None else ctrl.lean
        self._extra: tuple = () if psi is None else (psi,)

    def _call(self, name: str, *args):
        return getattr(self._fns, name)(*args, *self._extra)

    def rate(self, s):
        return self._call("derivative", s, self.x, self.y_r)

    def split(self, s):  # 2-D slices: a 1-by-1 SX sliced as s[:0] is 1-by-0, a row (order 1, no linear block)
        return s[:self.m, :], s[self.m:, :]

    def join(self, lin, rest):
        return ca.vertcat(lin, rest)

    def linear_exact(self, tau: float):
        if self.m == 0:  # no linear block (reference = exact, n = 1, no phi)
            return self.s0[:0, :]
        lin = self.s0[:self.m]
        if self._v is None:  # the filters' inputs v, built once for every sub-interval
            self._v = self._call("signals", self.s0, self.x, self.y_r)[0]
        v = self._v
        if self.zoh is not None:  # the parametric loop of cfgen tune: P and Q are inputs, per candidate
            P, Q = self.zoh.setdefault(tau, (ca.SX.sym(f"zoh{len(self.zoh)}P", self.m, self.m),
                                             ca.SX.sym(f"zoh{len(self.zoh)}Q", self.m, v.numel())))
            return lin + ca.mtimes(P, lin) + ca.mtimes(Q, v)
        if self._AB is None:
            self._AB = linear_block(self.ctrl)
        A, B = self._AB
        P, Q = zoh_matrices(A, B, tau, smallest_normal(self.ctrl.model.spec.codegen.real))
        return lin + ca.mtimes(ca.sparsify(ca.DM(P)), lin) + ca.mtimes(ca.sparsify(ca.DM(Q)), v)

    def rest_rate(self, lin, rest):
        return self._call("adaptive", lin, rest, self.x, self.y_r)


def step_function(ctrl: Controller, dt: float, integrator: str, lean: bool = False,
                  params: ca.SX | None = None, zoh: dict | None = None) -> ca.Function:
    """The SX Function (state, x, y_r) -> (u, next state) for one sample of length dt; lean: with the
    RBF features as a fourth input psi (ctrl.lean), (state, x, y_r, psi) -> (u, next state); params:
    the symbols of a controller built with its parameters as SX (cfgen.tune.parametric), then the first
    input, (p, state, x, y_r) -> (u, next state). zoh (with params, a zoh-* integrator): an empty dict that
    the step fills with the symbols (P, Q) of the ZOH matrices of each sub-interval tau it solves exactly,
    in its order; the first input is then p followed by each P and Q, column by column."""
    s, x, y_r = ctrl.state, ctrl.x, ctrl.y_r
    psi = ctrl.lean.psi if lean and ctrl.lean is not None else None
    prob = SXProblem(ctrl, s, x, y_r, psi, zoh)
    u = prob._call("output", s, x, y_r)
    nxt = integrators.get(integrator).step(prob, s, dt)
    if ctrl.project is not None:  # docs/designs.md: the estimates' projection, after the whole step
        nxt = ctrl.project(nxt)
    extra, names = ([], []) if psi is None else ([psi], ["psi"])
    if params is not None and zoh:
        params = ca.vertcat(params, *(ca.vec(M) for pq in zoh.values() for M in pq))
    first, first_names = ([], []) if params is None else ([params], ["p"])
    return ca.Function("step", [*first, s, x, y_r, *extra], [u, nxt], [*first_names, "state", "x", "y_r", *names],
                       ["u", "next"], {"cse": True})


# -- stability limit -------------------------------------------------------------------------
@dataclass(frozen=True)
class Limit:
    """The largest stable dt of an integrator on the linear parts of the controller."""

    integrator: str
    dt_max: float  # inf: unconditionally stable
    block: str  # which block sets the limit
    eigenvalue: complex

    def allows(self, dt: float) -> bool:
        return dt < self.dt_max


def blocks(ctrl: Controller) -> list[tuple[str, list[complex]]]:
    """The linear parts and their eigenvalues: filters, compensation, and theta's -sigma_i."""
    n, lay, nf = ctrl.n, ctrl.layout, ctrl.nf
    A, _ = linear_block(ctrl)
    names = [b.name for b in lay.blocks]
    zi = [slice(lay.index("z", i, 0), lay.index("z", i, 1) + 1) for i in range(nf)]
    out = [(f"command filter {i + 1 + n - nf} (eq. 3)", _eigvals(A[zi[i], zi[i]], "filter.beta")) for i in range(nf)]
    if "phi" in names:
        p = lay.slice("phi")
        out.append(("compensation (eq. 23)", _eigvals(A[p, p], "compensation.a")))
    if "xi" in names:  # integrated with theta (not in the linear block): xi_i' = -k_i xi_i + ...
        out += [(f"adaptive part: compensation xi_{i + 1}", [complex(-k)]) for i, k in
                enumerate(ctrl.model.spec.control.k)]
    out += [(f"adaptive law {i + 1} (eq. 16)", [complex(-s)]) for i, s in enumerate(ctrl.model.spec.control.sigma)]
    return out


def _eigvals(M: np.ndarray, key: str) -> list[complex]:
    """Eigenvalues of a block, or a SpecError naming the parameter behind it (never LinAlgError)."""
    try:
        if not np.all(np.isfinite(M)):
            raise np.linalg.LinAlgError("non-finite entries")
        return eigenvalues(M)
    except (np.linalg.LinAlgError, ZeroDivisionError, ValueError, OverflowError) as exc:
        raise SpecError(key, f"the linear block's eigenvalues cannot be computed ({exc})") from None


def stability_limit(ctrl: Controller, integrator: str | None = None) -> Limit:
    """The dt limit of `integrator` (default: the spec's) on the controller's linear blocks (exact ZOH
    parts have none)."""
    integrator = integrator or ctrl.model.spec.codegen.integrator
    integ = integrators.get(integrator)
    best = Limit(integrator, math.inf, "none", 0j)
    for name, eigs in blocks(ctrl):
        linear = not name.startswith("adaptive")
        for lam in eigs:
            lim = integ.dt_max(complex(lam), linear)
            if lim < best.dt_max:
                best = Limit(integrator, lim, name, complex(lam))
    return best


def check_dt(ctrl: Controller) -> str | None:
    """Refuse the spec's dt beyond the limit (SpecError), or return a warning when allowed."""
    cg = ctrl.model.spec.codegen
    lim = stability_limit(ctrl)
    if lim.allows(cg.dt):
        return None
    lam = lim.eigenvalue
    msg = (f"dt = {cg.dt:g} s is beyond the stability limit {lim.dt_max:.4g} s of {cg.integrator} on the "
           f"{lim.block} (eigenvalue {lam.real:.4g}{lam.imag:+.4g}j)")
    if cg.allow_unstable_dt:
        return msg
    raise SpecError("codegen.dt", f"{msg}; use dt < {lim.dt_max:.4g}, integrator = \"zoh-euler\" or "
                    "\"zoh-rk4\", or allow_unstable_dt = true (--allow-unstable-dt)")
