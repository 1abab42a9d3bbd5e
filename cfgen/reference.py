"""Independent NumPy reference of the controller, and closed-loop simulations.

Written from the equations of H. Li (2025) (numbers below are the paper's) as
the project's controller document states them, without the symbolic (CasADi)
construction: the tests compare this module with the generated C, so the two
must not share code. Only the spec and the NumPy lowering of its expressions
are shared.

Controller state, 4n+1 reals, in this order:
    z[1][0], z[1][1], ..., z[n][0], z[n][1]   command filters (eq. 3)
    phi[1], ..., phi[n+1]                     compensation signals (eq. 23)
    theta[1], ..., theta[n]                   adaptive estimates (eq. 16)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from .spec import Spec

# Statuses of NAME_step / NAME_output, as the generated header documents them (written from
# docs/faults.md, not taken from the templates): 0 good, 1 good but clamped, the rest refused.
OK, SATURATED, ERR_INPUT, ERR_GAIN, ERR_NONFINITE, ERR_U_RANGE = 0, 1, 2, 4, 8, 16
REFUSED = ERR_INPUT | ERR_GAIN | ERR_NONFINITE | ERR_U_RANGE

X_LIMIT = 1e6  # |x| above this counts as divergence
STATE_LIMIT = 1e6  # and, in the continuous run, a controller state above this (the solver would crawl)


class Reference:
    """The controller of eq. 3, 14, 16, 19, 23 and the plant of eq. 1, in NumPy."""

    def __init__(self, spec: Spec):
        self.spec = spec
        n = self.n = spec.n
        self.size = 4 * n + 1
        self.dt = float(spec.codegen.dt)
        self.integrator = spec.codegen.integrator
        vec = lambda v: np.array(v, dtype=float)
        self.beta, self.gamma = vec(spec.filter.beta), vec(spec.filter.gamma)
        self.a, self.b, self.c = (float(spec.compensation.a), float(spec.compensation.b),
                                  float(spec.compensation.c))
        ctl = spec.control
        self.k, self.sigma, self.h = vec(ctl.k), vec(ctl.sigma), vec(ctl.h)
        self.inv_2eps2 = 1.0 / (2.0 * vec(ctl.eps) ** 2)  # 1/(2 eps_i^2), eq. 14 and 16
        self.u_min, self.u_max = float(spec.actuator.u_min), float(spec.actuator.u_max)  # u = clamp(alpha_n)
        gd = spec.guard  # the runtime guard of step and output
        self.g_floor, self.hold, self.u_abs_max = float(gd.g_floor), gd.safe_u == "hold", float(gd.u_abs_max)
        self.x_lo = vec(gd.x_min) if gd.x_min is not None else np.full(n, -np.inf)
        self.x_hi = vec(gd.x_max) if gd.x_max is not None else np.full(n, np.inf)
        self.u_zero = min(max(0.0, self.u_min), self.u_max)  # u_last after init: 0, or the limit nearest it
        self.u_last = self.u_zero  # u of the last good step (the safe u of "hold")
        self.status = OK  # of the last output or step call
        # RBF (Lemma 1): centers as an (N, n) array; step i uses its first i columns.
        self.mu = vec(spec.rbf.centers).reshape(spec.rbf.nodes, n)
        self.psi_scale = -2.0 / float(spec.rbf.width) ** 2  # xi^T xi has exponent -2|.|^2/w^2
        states = list(spec.plant.states)
        self._f = [e.numpy(states) for e in spec.plant.f]
        self._g = [e.numpy(states) for e in spec.plant.g]
        self._yr = spec.y_r.numpy(["t"])
        # views into the flat state
        self._z1 = slice(0, 2 * n, 2)
        self._z2 = slice(1, 2 * n, 2)
        self._phi = slice(2 * n, 3 * n + 1)
        self._theta = slice(3 * n + 1, 4 * n + 1)
        # zoh-*: exact propagators of the linear block over dt/2 and dt, computed once
        self._zoh = ((self._propagators(self.dt / 2), self._propagators(self.dt))
                     if self.integrator.startswith("zoh-") else None)

    # -- state -----------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        ini = self.spec.initial
        s = np.empty(self.size)
        s[self._z1] = [z[0] for z in ini.z]
        s[self._z2] = [z[1] for z in ini.z]
        s[self._phi] = ini.phi
        s[self._theta] = ini.theta
        return s

    def initial_x(self) -> np.ndarray:
        return np.array(self.spec.initial.x, dtype=float)

    # -- one evaluation --------------------------------------------------------------------
    def _psi(self, x: np.ndarray) -> np.ndarray:
        """Psi_i = xi_i^T xi_i = sum_j exp(-2|xbar_i - mu_ij|^2 / w^2), all i and j at once."""
        d2 = np.cumsum((x - self.mu) ** 2, axis=1)  # column i-1: |xbar_i - mu_ij|^2
        return np.exp(self.psi_scale * d2).sum(axis=0)

    def _gains(self, x: np.ndarray) -> np.ndarray:
        xs = list(x)  # np.float64 items, see _plant
        return np.array([g(*xs) for g in self._g], dtype=float)

    def _eval(self, s: np.ndarray, x, y_r: float) -> dict[str, np.ndarray]:
        n, a, b, c = self.n, self.a, self.b, self.c
        s = np.asarray(s, dtype=float)
        x = np.asarray(x, dtype=float).reshape(n)
        z1, z2, phi, theta = s[self._z1], s[self._z2], s[self._phi], s[self._theta]
        g = self._gains(x)
        e = x - z1                      # e_i = x_i - z_{i,1}
        S = e - phi[:n]                 # S_i = e_i - phi_i
        Psi = self._psi(x)
        # eq. 14/19 without dphi_i: -k S - S theta Psi/(2 eps^2) - S/2 + z_{i,1}' (= beta z_{i,2}, eq. 3)
        part = (-self.k * S - S * theta * Psi * self.inv_2eps2 - 0.5 * S + self.beta * z2).tolist()
        # causal chain i = 1..n: v_i -> dphi_i (eq. 23) -> alpha_i -> v_{i+1}; scalars (n is small)
        z1l, phil, gl = z1.tolist(), phi.tolist(), list(g)  # g_i as np.float64: 1/0 -> inf
        v, dphi, alpha = [0.0] * n, [0.0] * (n + 1), [0.0] * n
        for i in range(n):
            v[i] = float(y_r) if i == 0 else alpha[i - 1]
            prev = phil[i - 1] if i > 0 else 0.0  # phi_0 = 0
            dphi[i] = a * phil[i + 1] + b * (z1l[i] - v[i]) - a * prev - c * phil[i]
            alpha[i] = (part[i] + dphi[i]) / gl[i]
        dphi[n] = -c * phil[n] - a * phil[n - 1]  # phi_{n+1}' (eq. 23, last line)
        return {"v": np.array(v), "dphi": np.array(dphi), "S": S, "e": e, "Psi": Psi,
                "alpha": np.array(alpha), "g": g,
                "u": min(max(alpha[n - 1], self.u_min), self.u_max)}  # actuator limits, if any

    def _deriv(self, s: np.ndarray, sig: dict) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        z1, z2, theta = s[self._z1], s[self._z2], s[self._theta]
        S, Psi = sig["S"], sig["Psi"]
        ds = np.empty(self.size)
        ds[self._z1] = self.beta * z2                                                # eq. 3
        ds[self._z2] = -2.0 * self.gamma * self.beta * z2 - self.beta * (z1 - sig["v"])
        ds[self._phi] = sig["dphi"]                                                  # eq. 23
        ds[self._theta] = self.h * S * S * Psi * self.inv_2eps2 - self.sigma * theta  # eq. 16
        return ds

    # -- runtime guard ---------------------------------------------------------------------
    def reset(self) -> None:
        """Like NAME_init for the guard's memory: u_last back to its initial value."""
        self.u_last, self.status = self.u_zero, OK

    def _input_status(self, x, y_r) -> int:
        """ERR_INPUT: y_r or some x_i NaN/infinite or outside [x_min_i, x_max_i];
        ERR_GAIN: some g_i(x) not finite or |g_i(x)| < g_floor; else OK."""
        xa = np.asarray(x, dtype=float).reshape(self.n)
        if not math.isfinite(float(y_r)) or not np.isfinite(xa).all():
            return ERR_INPUT
        if (xa < self.x_lo).any() or (xa > self.x_hi).any():
            return ERR_INPUT
        g = self._gains(xa)
        if not np.isfinite(g).all() or (np.abs(g) < self.g_floor).any():
            return ERR_GAIN
        return OK

    def _u_status(self, alpha_n: float) -> int:
        if not math.isfinite(alpha_n):
            return ERR_NONFINITE
        return ERR_U_RANGE if abs(alpha_n) > self.u_abs_max else OK

    def _deliver(self, status: int, alpha_n: float, u_last: float) -> tuple[int, float]:
        """The status and u of a sample: the safe u if refused, else alpha_n clamped (SATURATED)."""
        if status != OK:
            return status, (u_last if self.hold else self.u_zero)
        u = min(max(alpha_n, self.u_min), self.u_max)
        return (SATURATED if u != alpha_n else OK), u

    def signals(self, state, x, y_r) -> dict[str, np.ndarray]:
        """v, dphi (n+1), S, e, Psi, alpha, g (n each) and u = alpha_n (clamped to the actuator limits)."""
        sig = self._eval(state, x, y_r)
        sig["u"] = np.float64(sig["u"])
        return sig

    def output(self, state, x, y_r) -> float:
        """u with the guard, as NAME_output on a fresh state (u_last initial); sets `status`."""
        status, alpha = self._input_status(x, y_r), math.nan
        if status == OK:
            with np.errstate(all="ignore"):
                alpha = float(self._eval(state, x, y_r)["alpha"][-1])
            status = self._u_status(alpha)
        self.status, u = self._deliver(status, alpha, self.u_zero)
        return float(u)

    def derivative(self, state, x, y_r) -> np.ndarray:
        return self._deriv(state, self._eval(state, x, y_r))

    def step(self, state, x, y_r) -> tuple[float, np.ndarray]:
        """u_k from the state before the update, and the state one sample dt later (x, y_r held),
        with the guard as NAME_step: a refused sample (`status` & REFUSED) gives the safe u and
        the state unchanged; u_last carries over from call to call like the C struct's."""
        s = np.asarray(state, dtype=float)
        status, alpha, nxt = self._input_status(x, y_r), math.nan, s
        if status == OK:
            with np.errstate(all="ignore"):
                _, nxt = self._step(s, x, y_r)
                alpha = float(self._eval(s, x, y_r)["alpha"][-1])
            status = self._u_status(alpha)
            if status == OK and not np.isfinite(nxt).all():
                status = ERR_NONFINITE
        self.status, u = self._deliver(status, alpha, self.u_last)
        if status != OK:
            return float(u), s.copy()
        self.u_last = float(u)
        return float(u), nxt

    def _step(self, s: np.ndarray, x, y_r) -> tuple[float, np.ndarray]:
        """The unguarded step: eq. 3, 16, 23 integrated over dt by the spec's integrator."""
        sig = self._eval(s, x, y_r)
        u, k1, dt = float(sig["u"]), self._deriv(s, sig), self.dt
        if self.integrator == "euler":
            return u, s + dt * k1
        if self.integrator.startswith("zoh-"):
            return u, self._zoh_step(s, x, sig)
        f = lambda q: self._deriv(q, self._eval(q, x, y_r))
        k2 = f(s + 0.5 * dt * k1)
        k3 = f(s + 0.5 * dt * k2)
        k4 = f(s + dt * k3)
        return u, s + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    # -- zero-order hold of the linear block ----------------------------------------------
    def _linear_block(self) -> tuple[np.ndarray, np.ndarray]:
        """A, B of lin' = A lin + B v for lin = (z_11, z_12, ..., z_n2, phi_1..phi_{n+1}), from eq. 3, 23."""
        n, a, b, c = self.n, self.a, self.b, self.c
        m = 3 * n + 1
        A, B = np.zeros((m, m)), np.zeros((m, n))
        for i in range(n):
            z1, z2, p = 2 * i, 2 * i + 1, 2 * n + i
            A[z1, z2] = self.beta[i]                                       # z_{i,1}' = beta z_{i,2}
            A[z2, z2], A[z2, z1] = -2.0 * self.gamma[i] * self.beta[i], -self.beta[i]
            B[z2, i] = self.beta[i]                                        # ... - beta (z_{i,1} - v_i)
            A[p, p + 1], A[p, p], A[p, z1] = a, -c, b                      # eq. 23, row i
            if i > 0:
                A[p, p - 1] = -a
            B[p, i] = -b
        A[m - 1, m - 1], A[m - 1, m - 2] = -c, -a                          # phi_{n+1}'
        return A, B

    def _propagators(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """lin(tau) = E lin + F v exactly, with v held: E = expm(A tau), F = int_0^tau expm(A s) ds B."""
        A, B = self._linear_block()
        m, n = A.shape[0], self.n
        big = np.zeros((m + n, m + n))
        big[:m, :m], big[:m, m:] = A * tau, B * tau
        M = expm(big)
        return M[:m, :m], M[:m, m:]

    def _zoh_step(self, s: np.ndarray, x, sig: dict) -> np.ndarray:
        """zoh-euler / zoh-rk4: linear block exact over dt; theta by Euler, or RK4 whose stages
        see the linear block's exact solution at dt/2 and dt."""
        (Eh, Fh), (E, F) = self._zoh
        n, m, v = self.n, 3 * self.n + 1, sig["v"]
        lin, theta = s[:m], s[m:]
        lin_end = E @ lin + F @ v
        x = np.asarray(x, dtype=float).reshape(n)
        Psi = sig["Psi"]  # depends on x only: held

        def rate(lin_t, th):  # eq. 16 with S_i = x_i - z_{i,1} - phi_i at that time
            S = x - lin_t[0:2 * n:2] - lin_t[2 * n:3 * n]
            return self.h * S * S * Psi * self.inv_2eps2 - self.sigma * th

        dt = self.dt
        if self.integrator == "zoh-euler":
            theta_end = theta + dt * rate(lin, theta)
        else:
            lin_mid = Eh @ lin + Fh @ v
            k1 = rate(lin, theta)
            k2 = rate(lin_mid, theta + 0.5 * dt * k1)
            k3 = rate(lin_mid, theta + 0.5 * dt * k2)
            k4 = rate(lin_end, theta + dt * k3)
            theta_end = theta + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return np.concatenate([lin_end, theta_end])

    # -- plant and reference ---------------------------------------------------------------
    def plant(self, x, u) -> np.ndarray:
        """eq. 1: x_i' = g_i x_{i+1} + f_i (i < n), x_n' = g_n u + f_n."""
        return np.array(self._plant(list(np.asarray(x, dtype=float)), np.float64(u)), dtype=float)

    def _plant(self, xs: list, u) -> list:
        # xs holds np.float64 (not float): IEEE inf/nan like C, never ZeroDivisionError or complex
        nxt = xs[1:] + [u]
        return [g(*xs) * w + f(*xs) for g, f, w in zip(self._g, self._f, nxt)]

    def plant_rk4(self, x, u, dt: float, substeps: int) -> np.ndarray:
        """The plant over dt with u held: classic RK4, `substeps` equal sub-steps (on lists, fast)."""
        xs, u, h, fp = list(np.asarray(x, dtype=float)), np.float64(u), dt / substeps, self._plant
        for _ in range(substeps):
            k1 = fp(xs, u)
            k2 = fp([p + 0.5 * h * q for p, q in zip(xs, k1)], u)
            k3 = fp([p + 0.5 * h * q for p, q in zip(xs, k2)], u)
            k4 = fp([p + h * q for p, q in zip(xs, k3)], u)
            xs = [p + (h / 6.0) * (q1 + 2.0 * q2 + 2.0 * q3 + q4) for p, q1, q2, q3, q4 in zip(xs, k1, k2, k3, k4)]
        return np.array(xs)

    def reference(self, t) -> float:
        return float(self._yr(np.float64(t)))

    def reference_array(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(np.asarray(self._yr(t), dtype=float), t.shape).copy()


@dataclass
class Trajectory:
    t: np.ndarray       # (K+1,)
    x: np.ndarray       # (K+1, n)
    state: np.ndarray   # (K+1, 4n+1)
    u: np.ndarray       # (K+1,) sampled: u[k] applied over [t_k, t_k+dt), u[K] = output at t_K
    y_r: np.ndarray     # (K+1,)
    diverged: bool = False
    message: str = ""   # why the run stopped early, if it did
    evaluations: int = 0  # right-hand side evaluations of the continuous run's solver

    @property
    def y(self) -> np.ndarray:
        return self.x[:, 0]


def _bad(*arrays) -> bool:
    """Non-finite anywhere, or |x| (the first array) above X_LIMIT."""
    if any(not np.all(np.isfinite(a)) for a in arrays):
        return True
    return bool(np.max(np.abs(arrays[0])) > X_LIMIT)


def simulate_sampled(spec: Spec, duration: float, controller=None, plant=None, dt: float | None = None,
                     substeps: int = 10) -> Trajectory:
    """Sampled-data closed loop: the controller steps once per sample, u held over the sample,
    the plant integrated by classic RK4 with `substeps` sub-steps per sample.

    If any value becomes non-finite or |x| > 1e6, the run stops: the arrays end at the first
    sample k where x_k, state_k or u_k failed that check (that row included), diverged=True.
    """
    dt = float(spec.codegen.dt if dt is None else dt)
    if controller is None:
        ref = Reference(spec if dt == spec.codegen.dt else spec.with_codegen(dt=dt))
        controller = ref
    else:
        ref = Reference(spec)
        cdt = getattr(controller, "dt", None)
        if isinstance(cdt, (int, float)) and abs(cdt - dt) > 1e-12 * dt:
            raise ValueError(f"controller samples at dt={cdt}, simulation asked for dt={dt}")
    K = int(round(duration / dt))
    n, h = spec.n, dt / substeps
    t = np.arange(K + 1) * dt  # t_k = k*dt, never accumulated
    X, ST = np.full((K + 1, n), np.nan), np.full((K + 1, ref.size), np.nan)
    U, YR = np.full(K + 1, np.nan), np.full(K + 1, np.nan)
    x, s = ref.initial_x(), ref.initial_state()
    diverged, msg, last = False, "", K
    with np.errstate(all="ignore"):
        for k in range(K + 1):
            y = ref.reference(t[k])
            X[k], ST[k], YR[k] = x, s, y
            if k == K:
                U[k] = controller.output(s, x, y)
            else:
                u, s_next = controller.step(s, x, y)
                U[k] = u
            if _bad(X[k], ST[k], U[k:k + 1]):
                diverged, last = True, k
                msg = f"non-finite value or |x| > {X_LIMIT:g} at t = {t[k]:g}"
                break
            if k == K:
                break
            if plant is None:  # the spec's plant: the same RK4, on lists (faster)
                x = ref.plant_rk4(x, u, dt, substeps)
            else:
                for _ in range(substeps):  # classic RK4, u held
                    k1 = np.asarray(plant(x, u), dtype=float)
                    k2 = np.asarray(plant(x + 0.5 * h * k1, u), dtype=float)
                    k3 = np.asarray(plant(x + 0.5 * h * k2, u), dtype=float)
                    k4 = np.asarray(plant(x + h * k3, u), dtype=float)
                    x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            s = np.asarray(s_next, dtype=float)
    m = last + 1
    return Trajectory(t[:m], X[:m], ST[:m], U[:m], YR[:m], diverged, msg)


def simulate_continuous(spec: Spec, duration: float, t_eval=None, rtol: float = 1e-10,
                        atol: float = 1e-12, method: str = "LSODA") -> Trajectory:
    """Continuous-time closed loop [x; controller state] with u = alpha_n, by solve_ivp.

    LSODA by default: the loop is stiff (filters at -beta*(gamma +- sqrt(gamma^2-1)), high-gain
    adaptive terms); on the paper's example over 20 s it needs ~6k evaluations where DOP853
    needs ~150k (20x slower) for the same result to ~1e-10 in x_1.

    t_eval defaults to a 1 ms grid on [0, duration]. On divergence (|x| > 1e6, or the solver
    failing) the arrays hold the t_eval points reached, plus the point where the event fired.
    """
    ref = Reference(spec)
    n = spec.n
    if t_eval is None:
        t_eval = np.arange(int(round(duration / 1e-3)) + 1) * 1e-3
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = max(float(duration), float(t_eval[-1]))

    def rhs(t, y):
        x, s = y[:n], y[n:]
        sig = ref._eval(s, x, ref.reference(t))
        return np.concatenate((ref.plant(x, sig["u"]), ref._deriv(s, sig)))

    def escape(t, y):  # crosses zero when max|x| or the controller state reaches its limit
        if not np.all(np.isfinite(y)):
            return -1.0
        return min(X_LIMIT - np.max(np.abs(y[:n])), STATE_LIMIT - np.max(np.abs(y[n:])))
    escape.terminal = True

    y0 = np.concatenate((ref.initial_x(), ref.initial_state()))
    with np.errstate(all="ignore"):
        sol = solve_ivp(rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                        events=escape)
    t, Y = sol.t, sol.y.T
    diverged, msg = sol.status != 0, "" if sol.status == 0 else sol.message
    if sol.status == 1 and len(sol.t_events[0]):
        t = np.append(t, sol.t_events[0][0])
        Y = np.vstack((Y, sol.y_events[0][0]))
        msg = f"|x| reached {X_LIMIT:g} or the controller state {STATE_LIMIT:g} at t = {t[-1]:g}"
    X, ST = Y[:, :n], Y[:, n:]
    YR = ref.reference_array(t)
    with np.errstate(all="ignore"):
        U = np.array([ref.output(s, x, y) for s, x, y in zip(ST, X, YR)])
    if not diverged and _bad(X, ST, U):
        diverged, msg = True, "non-finite value or |x| > limit in the solution"
    return Trajectory(t, X, ST, U, YR, diverged, msg, int(sol.nfev))
