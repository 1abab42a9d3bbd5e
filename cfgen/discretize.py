"""Sampled-data form: one sample of the controller as an SX function, and its stability limit.

    step(state_k, x_k, y_r(k)) -> (u_k, state_{k+1})

u_k is the output at the state before the update; the state is then integrated
over one sample time dt with x and y_r held (zero-order hold). Integrators:

  euler      forward Euler on the whole state
  rk4        classic Runge-Kutta on the whole state (v_i = alpha_{i-1} re-evaluated per stage)
  zoh-euler  the linear block (filters, eq. 3, and compensation, eq. 23) solved exactly over
             the sample with its inputs v held; theta (eq. 16) by forward Euler
  zoh-rk4    the same linear block exact; theta by RK4, its stages seeing the linear block's
             exact solution at t_k + dt/2 and t_k + dt

With v held, lin = (z, phi) obeys lin' = A lin + B v, so over a time tau
    lin(tau) = lin + (A G(tau)) lin + (G(tau) B) v,   G(tau) = integral_0^tau e^{A s} ds,
computed at generation time from the exponential of an augmented matrix. Storing A G = e^{A tau} - I
rather than e^{A tau} keeps the small increments exact in float.

Every constant that reaches the C must be the same on every machine, so these matrices are
computed in mpmath at ZOH_DIGITS significant digits (pure integer arithmetic: no BLAS, no
CPU-specific kernels) and rounded to double once. A LAPACK/BLAS expm differs in the last bits
between OpenBLAS core types, which changed the generated C. The eigenvalues behind the dt
limit are computed the same way, so the refusal of a dt never depends on the machine either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import mpmath
import numpy as np

from .controller import Controller
from .cprint import smallest_normal
from .errors import SpecError


def euler(F: ca.Function, s, x, y_r, dt: float):
    """Forward Euler: s + dt F(s)."""
    return s + dt * F(s, x, y_r)


def rk4(F: ca.Function, s, x, y_r, dt: float):
    """Classic fourth-order Runge-Kutta with x and y_r held over the sample."""
    k1 = F(s, x, y_r)
    k2 = F(s + dt / 2 * k1, x, y_r)
    k3 = F(s + dt / 2 * k2, x, y_r)
    k4 = F(s + dt * k3, x, y_r)
    return s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def linear_block(ctrl: Controller) -> tuple[np.ndarray, np.ndarray]:
    """A (3n+1 square) and B (3n+1 by n) of lin' = A lin + B v, from the SX linear block."""
    n = ctrl.n
    lin, v = ca.SX.sym("lin", 3 * n + 1), ca.SX.sym("v", n)
    rate = ctrl.linear(lin, v)
    jac = ca.Function("linear_jacobian", [lin, v], [ca.jacobian(rate, lin), ca.jacobian(rate, v)])
    A, B = jac(np.zeros(3 * n + 1), np.zeros(n))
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


def _zoh_at(A: np.ndarray, B: np.ndarray, tau: float, digits: int, tiny: float) -> tuple[np.ndarray, np.ndarray]:
    m = A.shape[0]
    with mpmath.workdps(digits):
        aug = mpmath.zeros(2 * m, 2 * m)
        At = _mp_matrix(A, tau)
        for i in range(m):
            for j in range(m):
                aug[i, j] = At[i, j]
            aug[i, m + i] = mpmath.mpf(tau)
        G = mpmath.expm(aug)[:m, m:]
        return _to_double(_mp_matrix(A) * G, tiny), _to_double(G * _mp_matrix(B), tiny)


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
        if all(np.array_equal(a, b) for a, b in zip(prev, cur)):
            break
        prev = cur
    return prev


def eigenvalues(M: np.ndarray) -> list[complex]:
    """Eigenvalues of a small matrix, machine-independent (mpmath, then rounded to complex)."""
    with mpmath.workdps(40):
        ev = [complex(e) for e in mpmath.eig(_mp_matrix(M), left=False, right=False)]
    ev = [complex(z.real, 0.0) if abs(z.imag) <= 1e-30 * abs(z) else z for z in ev]
    return sorted(ev, key=lambda z: (z.real, z.imag))


def _zoh(ctrl: Controller, s, x, y_r, dt: float, theta_rk4: bool):
    n = ctrl.n
    m = 3 * n + 1
    A, B = linear_block(ctrl)
    lin, theta = s[:m], s[m:]
    v = ctrl.signals(s, x, y_r)[0]

    tiny = smallest_normal(ctrl.model.spec.codegen.real)

    def lin_at(tau: float):
        P, Q = zoh_matrices(A, B, tau, tiny)
        return lin + ca.mtimes(ca.sparsify(ca.DM(P)), lin) + ca.mtimes(ca.sparsify(ca.DM(Q)), v)

    lin_end = lin_at(dt)
    F = ctrl.adaptive
    if not theta_rk4:
        return ca.vertcat(lin_end, theta + dt * F(lin, theta, x))
    lin_mid = lin_at(dt / 2)
    k1 = F(lin, theta, x)
    k2 = F(lin_mid, theta + dt / 2 * k1, x)
    k3 = F(lin_mid, theta + dt / 2 * k2, x)
    k4 = F(lin_end, theta + dt * k3, x)
    return ca.vertcat(lin_end, theta + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))


def step_function(ctrl: Controller, dt: float, integrator: str) -> ca.Function:
    """The SX Function (state, x, y_r) -> (u, next state) for one sample of length dt."""
    s, x, y_r = ctrl.state, ctrl.x, ctrl.y_r
    u = ctrl.output(s, x, y_r)
    if integrator == "euler":
        nxt = euler(ctrl.derivative, s, x, y_r, dt)
    elif integrator == "rk4":
        nxt = rk4(ctrl.derivative, s, x, y_r, dt)
    elif integrator in ("zoh-euler", "zoh-rk4"):
        nxt = _zoh(ctrl, s, x, y_r, dt, theta_rk4=integrator == "zoh-rk4")
    else:
        raise ValueError(f"unknown integrator {integrator!r}")
    return ca.Function("step", [s, x, y_r], [u, nxt], ["state", "x", "y_r"], ["u", "next"], {"cse": True})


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


def _rk4_gain(z: complex) -> float:
    return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def _dt_max(lam: complex, method: str) -> float:
    """Largest dt with |R(dt*lam)| <= 1 for Euler (R = 1 + z) or RK4, lam in the left half-plane."""
    if lam == 0:
        return math.inf
    if lam.real >= 0:
        return 0.0
    r = abs(lam)  # no overflow or underflow of |lam|^2 for any finite lam
    if method == "euler":
        return -2 * (lam.real / r) / r
    # RK4: walk out along the ray until |R| > 1 (the region reaches at most |z| = 2.83), then bisect
    lo, hi = 0.0, 3.0 / abs(lam)
    steps = 600
    for k in range(1, steps + 1):
        if _rk4_gain(hi * k / steps * lam) > 1 + 1e-12:
            lo, hi = hi * (k - 1) / steps, hi * k / steps
            break
    else:
        return math.inf
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _rk4_gain(mid * lam) <= 1 + 1e-12 else (lo, mid)
    return lo


def blocks(ctrl: Controller) -> list[tuple[str, list[complex]]]:
    """The linear parts and their eigenvalues: filters, compensation, and theta's -sigma_i."""
    n = ctrl.n
    A, _ = linear_block(ctrl)
    out = [(f"command filter {i + 1} (eq. 3)", _eigvals(A[2 * i:2 * i + 2, 2 * i:2 * i + 2], "filter.beta"))
           for i in range(n)]
    out.append(("compensation (eq. 23)", _eigvals(A[2 * n:, 2 * n:], "compensation.a")))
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


def stability_limit(spec, integrator: str | None = None) -> Limit:
    """The dt limit of `integrator` (default: the spec's) on the spec's linear blocks."""
    from . import controller, model

    return limit_of(controller.build(model.build(spec)), integrator or spec.codegen.integrator)


def limit_of(ctrl: Controller, integrator: str) -> Limit:
    """The integrator's dt limit on the linear blocks (exact ZOH parts have none)."""
    best = Limit(integrator, math.inf, "none", 0j)
    for name, eigs in blocks(ctrl):
        exact = integrator.startswith("zoh-") and not name.startswith("adaptive")
        method = "euler" if integrator in ("euler", "zoh-euler") else "rk4"
        for lam in eigs:
            lim = math.inf if exact else _dt_max(complex(lam), method)
            if lim < best.dt_max:
                best = Limit(integrator, lim, name, complex(lam))
    return best


def check_dt(ctrl: Controller) -> str | None:
    """Refuse the spec's dt beyond the limit (SpecError), or return a warning when allowed."""
    cg = ctrl.model.spec.codegen
    lim = limit_of(ctrl, cg.integrator)
    if lim.allows(cg.dt):
        return None
    lam = lim.eigenvalue
    msg = (f"dt = {cg.dt:g} s is beyond the stability limit {lim.dt_max:.4g} s of {cg.integrator} on the "
           f"{lim.block} (eigenvalue {lam.real:.4g}{lam.imag:+.4g}j)")
    if cg.allow_unstable_dt:
        return msg
    raise SpecError("codegen.dt", f"{msg}; use dt < {lim.dt_max:.4g}, integrator = \"zoh-euler\" or "
                    "\"zoh-rk4\", or allow_unstable_dt = true (--allow-unstable-dt)")
