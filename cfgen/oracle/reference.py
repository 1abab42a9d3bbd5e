"""Independent NumPy reference of the controller: the oracle the generated C is checked against.

Written from the equations of H. Li (2025) (numbers below are the paper's) as the project's
own documentation states them (README.md, "The equations"; docs/paper-reproduction.md), without
the symbolic (CasADi) construction: the tests compare this module with the generated C, so the
two must not share equations. Shared are only the spec, the NumPy lowering of its expressions,
the state layout (`cfgen.plan.layout`, which is API: names and offsets, no equations) and the
integrators' algorithms (`cfgen.numerics.integrators`, run here on NumPy through `NumpyProblem`).

One `Reference` evaluates the controller (`signals`, `output`, `derivative`), steps it over one
sample with the runtime guard (`step`), and evaluates the plant and y_r. The closed-loop
drivers that use it are in `cfgen.oracle.simulation`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cfgen.numerics import integrators
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec import Spec
from cfgen.spec.expr import affine, numpy_function

# Statuses of NAME_step / NAME_output, as the generated header documents them (written from
# docs/faults.md, not taken from the templates): 0 good, 1 good but clamped, the rest refused.
OK, SATURATED, ERR_INPUT, ERR_GAIN, ERR_NONFINITE, ERR_U_RANGE = 0, 1, 2, 4, 8, 16
REFUSED = ERR_INPUT | ERR_GAIN | ERR_NONFINITE | ERR_U_RANGE


class Reference:
    """The controller of eq. 3, 14, 16, 19, 23 and the plant of eq. 1, in NumPy."""

    def __init__(self, spec: Spec, layout: StateLayout | None = None):
        self.spec = spec
        n = self.n = spec.n
        self.layout = layout or plan.layout_of(spec)
        self.size = self.layout.size
        self.dt = float(spec.codegen.dt)
        self.integrator = spec.codegen.integrator
        self._method = integrators.get(self.integrator)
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
        self.restart_after = int(gd.restart_after)  # 0: refusals latch; else step restarts after that many
        self.refused_run = 0  # refused samples of step in a row (the C struct's refused_run)
        self.stale_after = int(gd.stale_after)  # 0: no stale check; else x unchanged that long is refused
        self.x_last, self.y_r_last, self.stale_run = np.zeros(n), 0.0, 0  # the C struct's stale memory
        self.status = OK  # of the last output or step call
        # RBF (Lemma 1): centers as an (N, n) array; step i uses its first i columns.
        self.mu = vec(spec.rbf.centers).reshape(spec.rbf.nodes, n)
        self.psi_scale = -2.0 / float(spec.rbf.width) ** 2  # xi^T xi has exponent -2|.|^2/w^2
        # docs/designs.md: widths per coordinate (None: the one width above, the paper's network)
        self.w2 = vec(spec.rbf.widths) ** 2 if spec.rbf.widths is not None else None
        self.weights = spec.design.network == "weights"  # theta_i in R^{N+1} (docs/designs.md) instead of a scalar
        self.cols = spec.rbf.nodes + 1
        self.theta_max = vec(spec.control.theta_bounds(n))  # projection after every sample (inf: none)
        states = list(spec.plant.states)
        self._g = numpy_function(list(spec.plant.g), states)  # (g_1(x), ..., g_n(x))
        fm = spec.plant.f_model  # [plant] f_model, the part of f the controller knows (docs/designs.md)
        self._fm = numpy_function(list(fm), states) if fm is not None else None
        u_name = "u"
        while u_name in states:  # the input's name in rhs: any name that is not a state's
            u_name += "_"
        nxt = [*states[1:], u_name]
        # rhs(x_1, ..., x_n, u) -> (x_1', ..., x_n'), eq. 1, on np.float64 (IEEE inf/nan like C)
        self.rhs = numpy_function([affine(g, w, f) for g, w, f in zip(spec.plant.g, nxt, spec.plant.f, strict=True)],
                                  [*states, u_name])
        self._yr = spec.y_r.numpy(["t"])
        # [design] (docs/designs.md): the paper's design is evaluated by `evaluate`, the others by `_variant`
        self.compensation, self.exact = spec.design.compensation, plan.of(spec).exact
        self.paper = self.compensation == "paper" and not self.exact
        self.nf = n - 1 if self.exact else n  # command filters: 2..n with the exact reference
        self._dyr = spec.y_r.derivative("t").numpy(["t"]) if self.exact else None  # y_r' (cfgen.spec.expr, not CasADi)
        # views into the flat state
        lay = self.layout
        present = {b.name for b in lay.blocks}
        self._z1 = lay.slice("z", 0) if "z" in present else slice(0, 0)
        self._z2 = lay.slice("z", 1) if "z" in present else slice(0, 0)
        self._phi = lay.slice("phi") if "phi" in present else slice(0, 0)
        self._xi = lay.slice("xi") if "xi" in present else slice(0, 0)
        self._theta = lay.slice("theta")
        self.linear_size = lay.linear_size  # lin = s[:linear_size] = (z, phi)
        self._zoh: dict[float, tuple[np.ndarray, np.ndarray]] = {}  # tau -> exact propagators, computed once

    # -- state -----------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        return np.array(self.layout.initial(self.spec), dtype=float)

    def initial_x(self) -> np.ndarray:
        return np.array(self.spec.initial.x, dtype=float)

    # -- one evaluation --------------------------------------------------------------------
    def _psi(self, x: np.ndarray) -> np.ndarray:
        """Psi_i = xi_i^T xi_i = sum_j exp(-2|xbar_i - mu_ij|^2 / w^2), all i and j at once."""
        if self.w2 is not None:  # sum_j exp(-2 sum_{k<=i} (x_k - mu_jk)^2 / w_k^2)
            return np.exp(-2.0 * self._scaled(x)).sum(axis=0)
        d2 = np.cumsum((x - self.mu) ** 2, axis=1)  # column i-1: |xbar_i - mu_ij|^2
        return np.exp(self.psi_scale * d2).sum(axis=0)

    def _scaled(self, x: np.ndarray) -> np.ndarray:
        """(N, n): column i-1 holds sum_{k<=i} (x_k - mu_jk)^2 / w_k^2 for every node j."""
        w2 = self.w2 if self.w2 is not None else np.full(self.n, float(self.spec.rbf.width) ** 2)
        return np.cumsum((x - self.mu) ** 2 / w2, axis=1)

    def nodes(self, x: np.ndarray) -> np.ndarray:
        """(n, N+1): row i-1 is phi_i = (xi_i1, ..., xi_iN, 1) of docs/designs.md (bias node last)."""
        xi = np.exp(-self._scaled(np.asarray(x, dtype=float).reshape(self.n))).T
        return np.hstack([xi, np.ones((self.n, 1))])

    def _rows(self, theta: np.ndarray) -> np.ndarray:
        return theta.reshape(self.n, self.cols)

    def project(self, s: np.ndarray) -> np.ndarray:
        """docs/designs.md, after every sample: theta_i <- min(theta_i, theta_max_i) (norm), or
        theta_i scaled into the ball |theta_i| <= theta_max_i (weights)."""
        if not np.isfinite(self.theta_max).any():
            return s
        s = s.copy()
        if not self.weights:
            s[self._theta] = np.fmin(s[self._theta], self.theta_max)  # C fmin: a NaN gives theta_max
            return s
        rows = self._rows(s[self._theta]).copy()
        for i in range(self.n):
            norm = float(np.sqrt(np.dot(rows[i], rows[i])))
            if norm > self.theta_max[i]:
                rows[i] *= self.theta_max[i] / norm
        s[self._theta] = rows.reshape(-1)
        return s

    def _gains(self, x: np.ndarray) -> np.ndarray:
        return np.array(self._g(*x), dtype=float)  # np.float64 items, see plant

    def known(self, x: np.ndarray) -> np.ndarray:
        """f_model_i(xbar_i), i = 1..n: what alpha_i subtracts before dividing by g_i (docs/designs.md;
        zeros without [plant] f_model, the paper's design)."""
        return np.zeros(self.n) if self._fm is None else np.array(self._fm(*x), dtype=float)

    def evaluate(self, s: np.ndarray, x, y_r: float) -> dict[str, Any]:
        """One evaluation at (s, x, y_r): v, dphi, S, e, Psi, alpha, g and u (alpha_n clamped).
        Designs other than the paper's take y_r = r = (y_r, y_r') with reference = exact."""
        if not self.paper:
            return self._variant(np.asarray(s, dtype=float), np.asarray(x, dtype=float).reshape(self.n), y_r)
        n, a, c = self.n, self.a, self.c
        s = np.asarray(s, dtype=float)
        x = np.asarray(x, dtype=float).reshape(n)
        z1, z2, phi, theta = s[self._z1], s[self._z2], s[self._phi], s[self._theta]
        g = self._gains(x)
        e = x - z1                      # e_i = x_i - z_{i,1}
        S = e - phi[:n]                 # S_i = e_i - phi_i
        Psi = self._psi(x)
        if self.weights:  # docs/designs.md: N_i(S) = theta_i^T phi_i + S/2
            nodes = self.nodes(x)
            net = (self._rows(theta) * nodes).sum(axis=1) + 0.5 * S
        else:  # eq. 14: N_i(S) = S theta_i Psi_i / (2 eps_i^2) + S/2
            nodes = None
            net = S * theta * Psi * self.inv_2eps2 + 0.5 * S
        # eq. 14/19 without dphi_i: -k S - N_i(S) + z_{i,1}' (= beta z_{i,2}, eq. 3)
        part = (-self.k * S - net + self.beta * z2).tolist()
        # causal chain i = 1..n: v_i -> dphi_i (eq. 23) -> alpha_i -> v_{i+1}; scalars (n is small)
        z1l, phil, gl = z1.tolist(), phi.tolist(), list(g)  # g_i as np.float64: 1/0 -> inf
        v, dphi, alpha = [0.0] * n, [0.0] * (n + 1), [0.0] * n
        fm = self.known(x).tolist()  # f_model_i: the known part of f_i, cancelled through g_i
        for i in range(n):
            v[i] = float(y_r) if i == 0 else alpha[i - 1]
            dphi[i] = self.compensation_rate(i, phil, z1l[i], v[i])
            alpha[i] = (part[i] + dphi[i] - fm[i]) / gl[i]
        dphi[n] = -c * phil[n] - a * phil[n - 1]  # phi_{n+1}' (eq. 23, last line)
        return {"v": np.array(v), "dphi": np.array(dphi), "S": S, "e": e, "Psi": Psi, "nodes": nodes,
                "alpha": np.array(alpha), "g": g,
                "u": min(max(alpha[n - 1], self.u_min), self.u_max)}  # actuator limits, if any

    def compensation_rate(self, i: int, phi: list, z1_i: float, v_i: float) -> float:
        """eq. 23, row i (0-based): dphi_i = a phi_{i+1} + b (z_{i,1} - v_i) - a phi_{i-1} - c phi_i, phi_0 = 0."""
        a, b, c = self.a, self.b, self.c
        prev = phi[i - 1] if i > 0 else 0.0
        return a * phi[i + 1] + b * (z1_i - v_i) - a * prev - c * phi[i]

    def _variant(self, s: np.ndarray, x: np.ndarray, r) -> dict[str, Any]:
        """docs/designs.md: compensation paper | standard | none, reference filter | exact."""
        n, comp, lag = self.n, self.compensation, 1 if self.exact else 0  # step i has filter row i - lag
        z1, z2, theta = s[self._z1].tolist(), s[self._z2].tolist(), s[self._theta]
        phi, xi = s[self._phi].tolist(), s[self._xi].tolist()
        g = self._gains(x)
        gl, fm = list(g), self.known(x).tolist()
        Psi = self._psi(x)
        y_r, dy_r = (float(r[0]), float(r[1])) if self.exact else (float(r), math.nan)
        v, fe, e, S, alpha = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
        dcomp: list[float] = []
        for i in range(n):
            v[i] = y_r if i == 0 else alpha[i - 1]
            if i < lag:  # x_1^c = y_r, x_1^c' = y_r'; no filter error
                xc, dxc = y_r, dy_r
            else:
                xc, dxc = z1[i - lag], self.beta[i] * z2[i - lag]
                fe[i] = xc - v[i]
            e[i] = x[i] - xc
            extra = 0.0
            if comp == "paper":
                below = phi[i - 1] if i > 0 else 0.0
                dcomp.append(self.a * (phi[i + 1] - below) + self.b * fe[i] - self.c * phi[i])
                e[i] -= phi[i]  # S_i = x_i - x_i^c - phi_i drives everything
                extra = dcomp[i]
                S[i] = e[i]
            elif comp == "standard":
                S[i] = e[i] - xi[i]  # s_i = ztilde_i - xi_i
                extra = -gl[i - 1] * S[i - 1] if i > 0 else 0.0
            else:
                S[i] = e[i]
            net = S[i] * theta[i] * Psi[i] * self.inv_2eps2[i] + 0.5 * S[i]
            alpha[i] = (-self.k[i] * e[i] - net + dxc + extra - fm[i]) / gl[i]
        u = min(max(alpha[n - 1], self.u_min), self.u_max)
        if comp == "paper":
            dcomp.append(-self.c * phi[n] - self.a * phi[n - 1])
        elif comp == "standard":
            dcomp = [-self.k[i] * xi[i] + gl[i] * (fe[i + 1] + xi[i + 1]) for i in range(n - 1)]
            dcomp.append(-self.k[n - 1] * xi[n - 1] + gl[n - 1] * (u - alpha[n - 1]))
        return {"v": np.array(v[lag:]), "dphi": np.array(dcomp), "S": np.array(S), "e": np.array(e), "Psi": Psi,
                "alpha": np.array(alpha), "g": g, "u": u}

    # -- a consistent start (docs/designs.md, "A consistent start") ----------------------
    def start(self, x, y_r) -> np.ndarray:
        """The controller state consistent with the measurement x and the reference y_r (or r = (y_r,
        y_r') with reference = exact), unguarded: for i = 1..n in order, filter i at its input
        (z_{i,1} = v_i, z_{i,2} = 0), e_i = x_i - x_i^c, the compensation signal making the compensated
        error zero (phi_i = e_i, paper; xi_i = e_i, standard), alpha_i evaluated there; phi_{n+1} = 0
        and theta as [initial] gives it (NAME_init's)."""
        n, lag = self.n, 1 if self.exact else 0
        x = np.asarray(x, dtype=float).reshape(n)
        s = np.zeros(self.size)
        s[self._theta] = self.initial_state()[self._theta]
        g, Psi, fm = self._gains(x), self._psi(x), self.known(x)  # fm: f_model_i, subtracted by every law
        y_r, dy_r = (float(y_r[0]), float(y_r[1])) if self.exact else (float(y_r), 0.0)
        z1, phi = [0.0] * n, [0.0] * (n + 1)  # phi_0 = phi_{n+1} = 0 (phi[n])
        alpha = 0.0
        for i in range(n):
            xc, dxc = (y_r, dy_r) if i < lag else ((y_r if i == 0 else alpha), 0.0)  # z_{i,1} = v_i, z_{i,2} = 0
            z1[i] = xc
            e = x[i] - xc
            net0 = float(self._rows(s[self._theta])[i] @ self.nodes(x)[i]) if self.weights else 0.0  # N_i(0)
            if self.compensation == "paper":
                phi[i] = e  # S_i = e_i - phi_i = 0
                below = phi[i - 1] if i > 0 else 0.0
                rest = -net0 + dxc - self.a * below - self.c * phi[i] - fm[i]  # alpha_i g_i without a phi_{i+1}
                # phi_{i+1} = x_{i+1} - z_{i+1,1} = x_{i+1} - alpha_i: alpha_i (g_i + a) = rest + a x_{i+1}
                alpha = (rest + self.a * x[i + 1]) / (g[i] + self.a) if i < n - 1 else rest / g[i]
            elif self.compensation == "standard":
                s[self._xi.start + i] = e  # s_i = e_i - xi_i = 0, so g_{i-1} s_{i-1} = 0 too
                alpha = (-self.k[i] * e - net0 + dxc - fm[i]) / g[i]
            else:  # S_i = e_i (network = "norm": weights come with the paper's compensation only)
                net = e * s[self._theta][i] * Psi[i] * self.inv_2eps2[i] + 0.5 * e
                alpha = (-self.k[i] * e - net + dxc - fm[i]) / g[i]
        if self.compensation == "paper":
            s[self._phi] = phi
        s[self._z1] = z1[lag:]
        return s

    def init_at(self, x, y_r) -> np.ndarray:
        """NAME_init_at: the start of `start` with the guard of step (sets `status`): on refused inputs, or a
        start that is not finite (ERR_NONFINITE), the state of NAME_init. u_last as after NAME_init."""
        self.reset()
        status = self._input_status(x, y_r)
        s = self.initial_state()
        if status == OK:
            with np.errstate(all="ignore"):
                start = self.start(x, y_r)
            if np.isfinite(start).all():
                s = start
            else:
                status = ERR_NONFINITE
        self.status = status
        return s

    def reference_input(self, t) -> Any:
        """What the controller takes at time t: y_r(t), or r = (y_r(t), y_r'(t)) with reference = exact."""
        if not self.exact:
            return self.reference(t)
        assert self._dyr is not None
        return np.array([self.reference(t), float(self._dyr(np.float64(t)))])

    def rates(self, s: np.ndarray, sig: dict) -> np.ndarray:
        """The controller state's derivative at s, given its evaluation `sig` (eq. 3, 23, 16)."""
        s = np.asarray(s, dtype=float)
        if not self.paper:
            return self._variant_rates(s, sig)
        z1, z2, theta = s[self._z1], s[self._z2], s[self._theta]
        S, Psi = sig["S"], sig["Psi"]
        ds = np.empty(self.size)
        ds[self._z1] = self.beta * z2                                                # eq. 3
        ds[self._z2] = -2.0 * self.gamma * self.beta * z2 - self.beta * (z1 - sig["v"])
        ds[self._phi] = sig["dphi"]                                                  # eq. 23
        ds[self._theta] = self.theta_rate(S, theta, Psi, sig["nodes"])
        return ds

    def _variant_rates(self, s: np.ndarray, sig: dict) -> np.ndarray:
        lag = 1 if self.exact else 0
        ds = np.empty(self.size)
        beta, gamma = self.beta[lag:], self.gamma[lag:]
        ds[self._z1] = beta * s[self._z2]
        ds[self._z2] = -2.0 * gamma * beta * s[self._z2] - beta * (s[self._z1] - sig["v"])
        ds[self._phi if self.compensation == "paper" else self._xi] = sig["dphi"]
        S = sig["S"]
        ds[self._theta] = self.h * S * S * sig["Psi"] * self.inv_2eps2 - self.sigma * s[self._theta]
        return ds

    def theta_rate(self, S: np.ndarray, theta: np.ndarray, Psi: np.ndarray, nodes: np.ndarray | None) -> np.ndarray:
        """eq. 16 (norm), or theta_i' = h_i S_i phi_i - sigma_i theta_i (weights, docs/designs.md), flat."""
        if self.weights:
            assert nodes is not None
            rate = (self.h * S)[:, None] * nodes - self.sigma[:, None] * self._rows(theta)
            return rate.reshape(-1)
        return self.h * S * S * Psi * self.inv_2eps2 - self.sigma * theta  # eq. 16

    # -- runtime guard ---------------------------------------------------------------------
    def reset(self) -> None:
        """Like NAME_init for the guard's memory: u_last back to its initial value."""
        self.u_last, self.status, self.refused_run = self.u_zero, OK, 0
        self.x_last, self.y_r_last, self.stale_run = np.zeros(self.n), 0.0, 0

    def _stale_count(self, x, y_r) -> int:
        """[guard] stale_after (docs/faults.md, "A frozen sensor"): the stale run after a sample of step whose
        inputs pass the checks, given x_last and y_r_last of the last good sample: 0 if some x_i differs
        from x_last_i, one more (up to stale_after) if x equals it while y_r (r[0]) is above or below
        y_r_last, else unchanged."""
        xa = np.asarray(x, dtype=float).reshape(self.n)
        if (xa != self.x_last).any():
            return 0
        y = float(np.asarray(y_r, dtype=float).reshape(-1)[0])
        moved = y < self.y_r_last or y > self.y_r_last
        return min(self.stale_run + 1, self.stale_after) if moved else self.stale_run

    def _input_status(self, x, y_r) -> int:
        """ERR_INPUT: y_r or some x_i NaN/infinite or outside [x_min_i, x_max_i];
        ERR_GAIN: some g_i(x) not finite or |g_i(x)| < g_floor; else OK."""
        xa = np.asarray(x, dtype=float).reshape(self.n)
        if not np.isfinite(np.asarray(y_r, dtype=float)).all() or not np.isfinite(xa).all():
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
        sig = self.evaluate(state, x, y_r)
        sig["u"] = np.float64(sig["u"])
        return sig

    def output(self, state, x, y_r) -> float:
        """u with the guard, as NAME_output on a fresh state (u_last initial); sets `status`."""
        status, alpha = self._input_status(x, y_r), math.nan
        if status == OK:
            with np.errstate(all="ignore"):
                alpha = float(self.evaluate(state, x, y_r)["alpha"][-1])
            status = self._u_status(alpha)
        self.status, u = self._deliver(status, alpha, self.u_zero)
        return float(u)

    def derivative(self, state, x, y_r) -> np.ndarray:
        return self.rates(state, self.evaluate(state, x, y_r))

    def step(self, state, x, y_r) -> tuple[float, np.ndarray]:
        """u_k from the state before the update, and the state one sample dt later (x, y_r held),
        with the guard as NAME_step: a refused sample (`status` & REFUSED) gives the safe u and
        the state unchanged; u_last carries over from call to call like the C struct's."""
        s = np.asarray(state, dtype=float)
        status, alpha, nxt = self._input_status(x, y_r), math.nan, s
        if self.stale_after and status == OK:  # counted on samples whose inputs pass, refused ones after too
            self.stale_run = self._stale_count(x, y_r)
            if self.stale_run >= self.stale_after:
                status = ERR_INPUT
        if status == OK:
            with np.errstate(all="ignore"):
                restart = 0 < self.restart_after <= self.refused_run  # [guard] restart_after (docs/faults.md)
                sig, nxt = self._step(self.start(x, y_r) if restart else s, x, y_r)
                alpha = float(sig["alpha"][-1])
            status = self._u_status(alpha)
            if status == OK and not np.isfinite(nxt).all():
                status = ERR_NONFINITE
        self.status, u = self._deliver(status, alpha, self.u_last)
        if status != OK:
            self.refused_run = min(self.refused_run + 1, self.restart_after)
            return float(u), s.copy()
        self.u_last, self.refused_run = float(u), 0
        self.x_last = np.array(x, dtype=float).reshape(self.n)
        self.y_r_last = float(np.asarray(y_r, dtype=float).reshape(-1)[0])
        return float(u), nxt

    def _step(self, s: np.ndarray, x, y_r) -> tuple[dict[str, Any], np.ndarray]:
        """The unguarded step: the evaluation at s, and eq. 3, 16, 23 integrated over dt by the
        spec's integrator (its first stage is that evaluation)."""
        sig = self.evaluate(s, x, y_r)
        return sig, self.project(self._method.step(NumpyProblem(self, s, x, y_r, sig), s, self.dt))

    # -- zero-order hold of the linear block ----------------------------------------------
    def linear_block(self) -> tuple[np.ndarray, np.ndarray]:
        """A, B of lin' = A lin + B v for lin = (z_11, z_12, ..., z_n2, phi_1..phi_{n+1}), from eq. 3, 23."""
        n, a, b, c = self.n, self.a, self.b, self.c
        m, lay = self.linear_size, self.layout
        if not self.paper:
            return self._variant_linear_block()
        A, B = np.zeros((m, m)), np.zeros((m, n))
        for i in range(n):
            z1, z2, p = lay.index("z", i, 0), lay.index("z", i, 1), lay.index("phi", i)
            A[z1, z2] = self.beta[i]                                       # z_{i,1}' = beta z_{i,2}
            A[z2, z2], A[z2, z1] = -2.0 * self.gamma[i] * self.beta[i], -self.beta[i]
            B[z2, i] = self.beta[i]                                        # ... - beta (z_{i,1} - v_i)
            A[p, p + 1], A[p, p], A[p, z1] = a, -c, b                      # eq. 23, row i
            if i > 0:
                A[p, p - 1] = -a
            B[p, i] = -b
        last, prev = lay.index("phi", n), lay.index("phi", n - 1)
        A[last, last], A[last, prev] = -c, -a                              # phi_{n+1}'
        return A, B

    def _variant_linear_block(self) -> tuple[np.ndarray, np.ndarray]:
        """A, B for lin = (filters, phi with the paper's compensation), v the filters' inputs."""
        n, m, lay, lag = self.n, self.linear_size, self.layout, 1 if self.exact else 0
        A, B = np.zeros((m, m)), np.zeros((m, self.nf))
        for row in range(self.nf):
            i = row + lag
            z1, z2 = lay.index("z", row, 0), lay.index("z", row, 1)
            A[z1, z2] = self.beta[i]
            A[z2, z2], A[z2, z1], B[z2, row] = -2.0 * self.gamma[i] * self.beta[i], -self.beta[i], self.beta[i]
        if self.compensation == "paper":
            for i in range(n + 1):
                p = lay.index("phi", i)
                A[p, p] = -self.c
                if i > 0:
                    A[p, p - 1] = -self.a
                if i < n:
                    A[p, p + 1] = self.a
                if i < n and i >= lag:  # b (z_{i,1} - v_i) of an existing filter
                    A[p, lay.index("z", i - lag, 0)] += self.b
                    B[p, i - lag] -= self.b
        return A, B

    def propagators(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """lin(tau) = E lin + F v exactly, with v held: E = expm(A tau), F = int_0^tau expm(A s) ds B."""
        if tau not in self._zoh:
            from scipy.linalg import expm  # scipy only where a command needs it (not `cfgen build`)

            A, B = self.linear_block()
            m, n = A.shape[0], B.shape[1]
            big = np.zeros((m + n, m + n))
            big[:m, :m], big[:m, m:] = A * tau, B * tau
            M = expm(big)
            self._zoh[tau] = (M[:m, :m], M[:m, m:])
        return self._zoh[tau]

    def adaptive_rate(self, lin: np.ndarray, theta: np.ndarray, x, Psi: np.ndarray,
                      nodes: np.ndarray | None = None) -> np.ndarray:
        """theta' with S_i = x_i - z_{i,1} - phi_i from the linear block's value lin, x held."""
        n = self.n
        S = np.asarray(x, dtype=float).reshape(n) - lin[self._z1] - lin[self._phi][:n]
        return self.theta_rate(S, theta, Psi, nodes)

    # -- plant and reference ---------------------------------------------------------------
    def plant(self, x, u) -> np.ndarray:
        """eq. 1: x_i' = g_i x_{i+1} + f_i (i < n), x_n' = g_n u + f_n."""
        # np.float64 items (not float): IEEE inf/nan like C, never ZeroDivisionError or complex
        return np.array(self.rhs(*np.asarray(x, dtype=float), np.float64(u)), dtype=float)

    def reference(self, t) -> float:
        return float(self._yr(np.float64(t)))

    def reference_array(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(np.asarray(self._yr(t), dtype=float), t.shape).copy()


class NumpyProblem:
    """One sample of the reference controller, x and y_r held, for an `integrators.Integrator`."""

    def __init__(self, ref: Reference, s: np.ndarray, x, y_r: float, sig: dict[str, Any]):
        self.ref, self.s0, self.x, self.y_r, self.sig = ref, s, x, y_r, sig

    def rate(self, s: np.ndarray) -> np.ndarray:
        if s is self.s0:  # the first stage: the evaluation the step already made
            return self.ref.rates(s, self.sig)
        return self.ref.rates(s, self.ref.evaluate(s, self.x, self.y_r))

    def split(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return s[:self.ref.linear_size], s[self.ref.linear_size:]

    def join(self, lin: np.ndarray, rest: np.ndarray) -> np.ndarray:
        return np.concatenate([lin, rest])

    def linear_exact(self, tau: float) -> np.ndarray:
        if self.ref.linear_size == 0:  # no linear block (exact reference, n = 1, no phi)
            return self.s0[:0]
        E, F = self.ref.propagators(tau)
        return E @ self.s0[:self.ref.linear_size] + F @ self.sig["v"]

    def rest_rate(self, lin: np.ndarray, rest: np.ndarray) -> np.ndarray:
        if not self.ref.paper:  # the rest's rows of the whole derivative at (lin, rest), x and y_r held
            s = self.join(lin, rest)
            return self.ref.rates(s, self.ref.evaluate(s, self.x, self.y_r))[self.ref.linear_size:]
        return self.ref.adaptive_rate(lin, rest, self.x, self.sig["Psi"], self.sig["nodes"])  # x only: held
