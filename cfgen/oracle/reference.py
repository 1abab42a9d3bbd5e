"""Independent NumPy reference of the controller: the oracle the generated C is checked against.

Written from the equations of H. Li (2025) (numbers below are the paper's) as the project's
own documentation states them (README.md, "The equations"; docs/paper-reproduction.md), without
the symbolic (CasADi) construction: the tests compare this module with the generated C, so the
two must not share equations. Shared are only the spec, the NumPy lowering of its expressions,
the state layout (`cfgen.plan.layout`, which is API: names and offsets, no equations) and the
integrators' algorithms (`cfgen.numerics.integrators`, run here on NumPy through `NumpyProblem`).

One `NumpyTwin` (the NumPy twin of the generated controller) evaluates the controller (`signals`,
`output`, `derivative`) by one generic causal chain over the NumPy twins of the spec's [design]
options (cfgen.oracle.options: `command`, `compensation`, `network`, each from docs/designs.md), steps
it over one sample with the runtime guard (`step`), and evaluates the plant and y_r. The closed-loop
drivers that use it are in `cfgen.oracle.simulation`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cfgen.numerics import integrators
from cfgen.oracle import options as oracle_options
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec import Spec
from cfgen.spec.expr import affine, numpy_function

# Statuses of NAME_step / NAME_output, as the generated header documents them (written from
# docs/faults.md, not taken from the templates): 0 good, 1 good but clamped, the rest refused.
OK, SATURATED, ERR_INPUT, ERR_GAIN, ERR_NONFINITE, ERR_U_RANGE = 0, 1, 2, 4, 8, 16
REFUSED = ERR_INPUT | ERR_GAIN | ERR_NONFINITE | ERR_U_RANGE


class NumpyTwin:
    """The NumPy twin of the generated controller (eq. 3, 14, 16, 19, 23 and the [design] options'
    equations) and the plant of eq. 1."""

    def __init__(self, spec: Spec, layout: StateLayout | None = None):
        self.spec = spec
        self.exact = plan.of(spec).exact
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
        # the [design] options' NumPy twins (cfgen.oracle.options; docs/designs.md), one generic chain below
        self.command = oracle_options.twin(spec, "reference")(self)
        self.comp = oracle_options.twin(spec, "compensation")(self)
        self.net = oracle_options.twin(spec, "network")(self)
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
        self.nf = self.command.rows  # command filters: 2..n with the exact reference
        self._theta = self.layout.slice("theta")
        self.linear_size = self.layout.linear_size  # lin = s[:linear_size] = (z, phi)
        self._zoh: dict[float, tuple[np.ndarray, np.ndarray]] = {}  # tau -> exact propagators, computed once

    # -- state -----------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        return np.array(self.layout.initial(self.spec), dtype=float)

    def initial_x(self) -> np.ndarray:
        return np.array(self.spec.initial.x, dtype=float)

    # -- one evaluation --------------------------------------------------------------------
    def project(self, s: np.ndarray) -> np.ndarray:
        """docs/designs.md, after every sample: the estimates projected by the network's rule."""
        if not np.isfinite(self.theta_max).any():
            return s
        s = s.copy()
        s[self._theta] = self.net.project(s[self._theta], self.theta_max)
        return s

    def _gains(self, x: np.ndarray) -> np.ndarray:
        return np.array(self._g(*x), dtype=float)  # np.float64 items, see plant

    def known(self, x: np.ndarray) -> np.ndarray:
        """f_model_i(xbar_i), i = 1..n: what alpha_i subtracts before dividing by g_i (docs/designs.md;
        zeros without [plant] f_model, the paper's design)."""
        return np.zeros(self.n) if self._fm is None else np.array(self._fm(*x), dtype=float)

    def evaluate(self, s: np.ndarray, x, y_r) -> dict[str, Any]:
        """One evaluation at (s, x, y_r): v, dphi (the compensation's rates), S, e (x_i - x_i^c), Psi, nodes,
        alpha, g and u (alpha_n clamped); y_r = r = (y_r, y_r') with reference = exact. The causal chain
        i = 1..n: v_i -> x_i^c, filter error -> e_i, s_i, extra_i (compensation) -> N_i(s_i) -> alpha_i."""
        n, cmd, comp = self.n, self.command, self.comp
        s, x = np.asarray(s, dtype=float), np.asarray(x, dtype=float).reshape(n)
        z, own, theta = cmd.read(s), comp.read(s), self.net.rows(s[self._theta])
        g, feat = self._gains(x), self.net.features(x)
        gl, fm = list(g), self.known(x).tolist()  # g_i as np.float64: 1/0 -> inf
        y, dy = cmd.split(y_r)
        v, fe, ztilde, e, S, extra, alpha = ([0.0] * n for _ in range(7))
        for i in range(n):
            v[i] = y if i == 0 else alpha[i - 1]
            xc, dxc, fe[i] = cmd.command(i, v[i], z, y, dy)
            ztilde[i] = x[i] - xc
            e[i], S[i], extra[i] = comp.errors(i, ztilde[i], fe[i], own, S, gl)
            alpha[i] = (-self.k[i] * e[i] - self.net.term(i, S[i], theta, feat) + dxc + extra[i] - fm[i]) / gl[i]
        u = min(max(alpha[n - 1], self.u_min), self.u_max)  # actuator limits, if any
        return {"v": np.array(v[cmd.lag:]), "dphi": comp.rates(own, extra, fe, alpha, u, gl), "S": np.array(S),
                "e": np.array(ztilde), "Psi": feat["Psi"], "nodes": feat["nodes"], "alpha": np.array(alpha), "g": g,
                "u": u}

    # -- a consistent start (docs/designs.md, "A consistent start") ----------------------
    def start(self, x, y_r) -> np.ndarray:
        """The controller state consistent with the measurement x and the reference y_r (or r = (y_r,
        y_r') with reference = exact), unguarded: for i = 1..n in order, filter i at its input
        (z_{i,1} = v_i, z_{i,2} = 0), e_i = x_i - x_i^c, the compensation signal making the compensated
        error zero (phi_i = e_i, paper; xi_i = e_i, standard), alpha_i evaluated there; phi_{n+1} = 0
        and theta as [initial] gives it (NAME_init's)."""
        n, cmd, comp = self.n, self.command, self.comp
        x = np.asarray(x, dtype=float).reshape(n)
        s = np.zeros(self.size)
        s[self._theta] = self.initial_state()[self._theta]
        theta = self.net.rows(s[self._theta])
        g, feat, fm = self._gains(x), self.net.features(x), self.known(x)  # fm: f_model_i, subtracted by every law
        y, dy = cmd.start_input(y_r)
        z1, own, alpha = [0.0] * n, comp.read(s), 0.0
        for i in range(n):
            xc, dxc = (y, dy) if i < cmd.lag else ((y if i == 0 else alpha), 0.0)  # z_{i,1} = v_i, z_{i,2} = 0
            z1[i] = xc
            e = x[i] - xc
            s_i = comp.start(i, e, own)
            alpha = comp.start_law(i, e, self.net.term(i, s_i, theta, feat), dxc, fm[i], g[i], x, own)
        comp.place_start(s, own)
        cmd.place_start(s, z1)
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
        return self.command.reference_input(t)

    def rates(self, s: np.ndarray, sig: dict) -> np.ndarray:
        """The controller state's derivative at s, given its evaluation `sig` (eq. 3, the compensation's, eq. 16)."""
        s = np.asarray(s, dtype=float)
        ds = np.empty(self.size)
        self.command.rates(ds, s, sig["v"])
        self.comp.write(ds, sig["dphi"])
        ds[self._theta] = self.net.rates(sig["S"], s[self._theta], sig)
        return ds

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
        """A, B of lin' = A lin + B v for lin = (filters, phi with the paper's compensation), v the filters' inputs."""
        m = self.linear_size
        A, B = np.zeros((m, m)), np.zeros((m, self.nf))
        self.command.linear(A, B)
        self.comp.linear(A, B, self.command)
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

    def __init__(self, ref: NumpyTwin, s: np.ndarray, x, y_r: float, sig: dict[str, Any]):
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
        """The rest's rows of the whole derivative at (lin, rest), x and y_r held."""
        s = self.join(lin, rest)
        return self.ref.rates(s, self.ref.evaluate(s, self.x, self.y_r))[self.ref.linear_size:]
