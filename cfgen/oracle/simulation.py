"""Closed-loop simulations of a spec: the sampled-data loop and the continuous-time loop.

    simulate_sampled(spec, duration)              the reference controller stepped at dt
    simulate_sampled(spec, T, controller=c, plant=c.plant)   any controller with .step/.output
    simulate_continuous(spec, duration)           [x; controller state] by solve_ivp, u = alpha_n

Both drive a `reference.NumpyTwin` (the twin of the spec's design, `twins.of`) through its
public methods only, and return a `Trajectory`. Between samples the plant is integrated by
classic RK4 (`plant_rk4`, the operations of `integrators.explicit_rk` and of the C loops), u held.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from cfgen.core.errors import SpecError
from cfgen.oracle import twins
from cfgen.oracle.reference import REFUSED
from cfgen.oracle.trajectory import Trajectory
from cfgen.spec import budget
from cfgen.spec.schema import Spec

X_LIMIT = 1e6  # |x| above this counts as divergence
STATE_LIMIT = 1e6  # and, in the continuous run, a controller state above this (the solver would crawl)


@functools.cache
def _rk4_source(n: int) -> Callable[..., tuple]:
    """Classic RK4 on n scalars, printed as straight-line Python (generated names only) and compiled once per n."""
    xs = [f"x{i}" for i in range(n)]

    def stage(k: str, scale: str | None, prev: str | None) -> str:
        args = xs if prev is None else [f"{x} + {scale} * {prev}{i}" for i, x in enumerate(xs)]
        return f"        {''.join(f'{k}{i}, ' for i in range(n))}= rhs({', '.join(args)}, u)"

    body = [stage("a", None, None), stage("b", "h2", "a"), stage("c", "h2", "b"), stage("d", "h", "c")]
    body += [f"        x{i} = x{i} + h6 * (a{i} + 2 * b{i} + 2 * c{i} + d{i})" for i in range(n)]
    src = (f"def flow(rhs, {', '.join(xs)}, u, h, h2, h6, m):\n    for _ in range(m):\n" + "\n".join(body)
           + f"\n    return ({''.join(x + ', ' for x in xs)})\n")
    namespace: dict[str, Any] = {}
    exec(compile(src, "<cfgen.oracle.simulation.plant_rk4>", "exec"), namespace)  # noqa: S102  (generated names only)
    return namespace["flow"]


def plant_rk4(rhs: Callable[..., Any], x: np.ndarray, u: float, dt: float, substeps: int) -> np.ndarray:
    """x after dt with u held: classic RK4 in `substeps` equal sub-steps of rhs(x_1, ..., x_n, u) ->
    (x_1', ..., x_n') on np.float64 scalars (`NumpyTwin.rhs`; `on_scalars(plant)` for a plant(x, u) -> x'
    on arrays). The operations and their order are those of `integrators.explicit_rk` with RK4 on arrays
    and of the C loops' templates/plant_rk4.c.j2, so the same doubles (tests/app/test_simulate.py), without
    an array per stage."""
    h = dt / substeps
    xs = np.asarray(x, dtype=float)
    return np.array(_rk4_source(len(xs))(rhs, *xs, np.float64(u), h, h / 2, h / 6, substeps), dtype=float)


def on_scalars(plant: Callable[[np.ndarray, Any], Any]) -> Callable[..., Any]:
    """A plant(x, u) -> x' on arrays (a compiled controller's `plant`, a test's function) as the
    rhs(x_1, ..., x_n, u) that `plant_rk4` takes."""
    return lambda *xu: np.asarray(plant(np.array(xu[:-1], dtype=float), xu[-1]), dtype=float)


def _bad(*arrays) -> bool:
    """Non-finite anywhere, or |x| (the first array) above X_LIMIT."""
    if any(not np.all(np.isfinite(a)) for a in arrays):
        return True
    return bool(np.max(np.abs(arrays[0])) > X_LIMIT)


def _escape(x: np.ndarray, s: np.ndarray, u: float) -> str:
    """Why a sample of a sampled run stops it ("" when it does not): a non-finite value,
    |x| above X_LIMIT or a controller state above STATE_LIMIT."""
    ax, as_ = float(np.max(np.abs(x))), float(np.max(np.abs(s))) if s.size else 0.0
    if ax <= X_LIMIT and as_ <= STATE_LIMIT and math.isfinite(u):  # the usual sample (NaN fails <=)
        return ""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(s)) and math.isfinite(u)):
        return "non-finite value"
    if np.max(np.abs(x)) > X_LIMIT:
        return f"|x| > {X_LIMIT:g}"
    if s.size and np.max(np.abs(s)) > STATE_LIMIT:
        return f"controller state > {STATE_LIMIT:g}"
    return ""


def status_name(status: int) -> str:
    """The names of the bits of a status: "ERR_GAIN", "ERR_INPUT|ERR_GAIN", "OK"."""
    from cfgen.core.status import STATUS

    bits = [k for k, v in STATUS.items() if v and status & v]
    return "|".join(bits) or "OK"


def _python_loop(controller, ref, plant, x, s, t, rows, dt: float, substeps: int, units: float = 0.0) -> int:
    """The sampled loop, one call per sample (and per plant evaluation): fills the rows
    (X, ST, U, YR, STATUS) up to the last one recorded, which it returns (the first that escapes, or K)."""
    X, ST, U, YR, STATUS = rows
    K = len(t) - 1
    rhs = ref.rhs if plant is None else on_scalars(plant)
    with np.errstate(all="ignore"):
        for k in range(K + 1):
            budget.tick(units)  # the running command's meter: progress (cfgen.spec.budget)
            y = ref.reference(t[k])
            X[k], ST[k], YR[k] = x, s, y
            r = ref.reference_input(t[k])  # y_r, or (y_r, y_r') with reference = exact
            if k == K:
                U[k] = controller.output(s, x, r)
            else:
                u, s_next = controller.step(s, x, r)
                U[k] = u
            STATUS[k] = int(getattr(controller, "status", 0))
            if _escape(X[k], ST[k], float(U[k])) or k == K:
                return k
            x = plant_rk4(rhs, x, u, dt, substeps)
            s = np.asarray(s_next, dtype=float)
    return K


def _compiled_loop(fast, ref, x, s, t, rows, dt: float, substeps: int, units: float) -> int:
    """The sampled loop of a compiled controller with its own compiled plant, in one C call
    (`fast`: its `sampled_loop`): fills the rows as `_python_loop` does and returns the last one."""
    X, ST, U, YR, STATUS = rows
    with np.errstate(all="ignore"):
        YR[:] = [ref.reference(tk) for tk in t]
        r = np.array([np.atleast_1d(np.asarray(ref.reference_input(tk), dtype=float)) for tk in t])
        Xc, Sc, Uc, Stc = fast(x, s, r, dt, substeps, X_LIMIT, STATE_LIMIT)
    budget.tick(len(t) * units)
    last = len(Uc) - 1
    X[:last + 1], ST[:last + 1], U[:last + 1], STATUS[:last + 1] = Xc, Sc, Uc, Stc
    return last


def simulate_sampled(spec: Spec, duration: float, controller=None, plant=None, dt: float | None = None,
                     substeps: int = 10, start: str = "initial") -> Trajectory:
    """Sampled-data closed loop: the controller steps once per sample, u held over the sample,
    the plant integrated by classic RK4 with `substeps` sub-steps per sample. The controller starts at
    the spec's [initial] state (start = "initial", NAME_init), or as a firmware starts it (start =
    "init_at": NAME_init_at from x(0) and the reference input at t = 0; the loops of cfgen tune and
    cfgen robust start so).

    If any value becomes non-finite, |x| > X_LIMIT or a controller state > STATE_LIMIT, the
    run stops: the arrays end at the first sample k where x_k, state_k or u_k failed that check
    (that row included), diverged=True. A sample the controller refuses (its `status` after the
    call, & REFUSED: the runtime guard) does not stop the run (the controller's safe u is applied,
    as on a target) but marks it diverged too, the message naming the count and the first one.
    """
    dt = float(spec.codegen.dt if dt is None else dt)
    controller, ref = _controller_and_reference(spec, controller, dt)
    K = int(round(duration / dt))
    n = spec.n
    t = np.arange(K + 1) * dt  # t_k = k*dt, never accumulated
    X, ST = np.full((K + 1, n), np.nan), np.full((K + 1, ref.size), np.nan)
    U, YR = np.full(K + 1, np.nan), np.full(K + 1, np.nan)
    STATUS = np.zeros(K + 1, dtype=np.int64)
    x, s = _start(controller, ref, start)
    rows = (X, ST, U, YR, STATUS)
    fast = getattr(controller, "sampled_loop", None)
    if fast is not None and plant is not None and plant == getattr(controller, "plant", None):
        last = _compiled_loop(fast, ref, x, s, t, rows, dt, substeps, budget.step_units(spec) + budget.PYTHON_UNITS)
    else:
        last = _python_loop(controller, ref, plant, x, s, t, rows, dt, substeps, budget.reference_units(spec))
    m = last + 1
    return _sampled_trajectory(t[:m], X[:m], ST[:m], U[:m], YR[:m], STATUS[:m])


def _controller_and_reference(spec: Spec, controller, dt: float) -> tuple[Any, Any]:
    """The loop's controller (the reference's own when none is given, at `dt`) and the reference that
    gives the loop its plant, reference input and start (a given controller must sample at `dt`)."""
    if controller is None:
        ref = twins.of(spec if dt == spec.codegen.dt else spec.with_codegen(dt=dt))
        return ref, ref
    cdt = getattr(controller, "dt", None)
    if isinstance(cdt, (int, float)) and abs(cdt - dt) > 1e-12 * dt:
        raise ValueError(f"controller samples at dt={cdt}, simulation asked for dt={dt}")
    return controller, twins.of(spec)


def _start(controller, ref, start: str) -> tuple[np.ndarray, np.ndarray]:
    """x(0) and the controller's first state: the spec's [initial] state ("initial", NAME_init) or
    NAME_init_at's from x(0) and the reference input at t = 0 ("init_at"); a given controller reset."""
    x, s = ref.initial_x(), ref.initial_state()
    if controller is not ref and hasattr(controller, "reset"):
        controller.reset()  # a fresh start of what the state vector does not carry (u_last, the refusal count)
    if start == "init_at":
        s = ref.init_at(x, ref.reference_input(0.0))
    elif start != "initial":
        raise ValueError(f"start is 'initial' or 'init_at', not {start!r}")
    return x, s


def _sampled_trajectory(t: np.ndarray, X: np.ndarray, ST: np.ndarray, U: np.ndarray, YR: np.ndarray,
                        STATUS: np.ndarray) -> Trajectory:
    """The run up to its last sample, diverged when that sample escaped or when the controller refused
    any sample (the message names the escape, and the count and the first of the refused ones)."""
    diverged, msg = False, ""
    why = _escape(X[-1], ST[-1], float(U[-1]))
    if why:
        diverged, msg = True, f"{why} at t = {t[-1]:g}"
    refused = np.flatnonzero(STATUS & REFUSED)
    if refused.size:
        k0 = int(refused[0])
        note = (f"the controller refused {refused.size} of {len(t)} samples (first at t = {t[k0]:g}: "
                f"{status_name(int(STATUS[k0]))})")
        diverged, msg = True, f"{note}; {msg}" if msg else note
    return Trajectory(t, X, ST, U, YR, diverged, msg, status=STATUS)


def simulate_continuous(spec: Spec, duration: float, t_eval=None, rtol: float = 1e-10,
                        atol: float = 1e-12, method: str = "LSODA") -> Trajectory:
    """Continuous-time closed loop [x; controller state] with u = alpha_n, by solve_ivp.

    LSODA by default: the loop is stiff (filters at -beta*(gamma +- sqrt(gamma^2-1)), high-gain
    adaptive terms); on the paper's example over 20 s it needs ~6k evaluations where DOP853
    needs ~150k (20x slower) for the same result to ~1e-10 in x_1.

    t_eval defaults to a 1 ms grid on [0, duration]. On divergence (|x| > 1e6, a controller state
    > 1e6, a non-finite value, or the solver failing) the arrays hold the t_eval points reached,
    plus the point where the limit event fired, and end at the first non-finite row (included).
    A loop that cannot leave t = 0 (its derivative not finite at the initial state, or the solver
    failing before its first step) is a SpecError: there is no run to report.
    """
    from scipy.integrate import solve_ivp  # scipy only where a command needs it (not `cfgen build`)

    ref = twins.of(spec)
    if t_eval is None:
        t_eval = np.arange(int(round(duration / 1e-3)) + 1) * 1e-3
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = max(float(duration), float(t_eval[-1]))
    rhs, escape = _continuous_loop(spec, ref)
    y0 = np.concatenate((ref.initial_x(), ref.initial_state()))
    with np.errstate(all="ignore"):
        if not np.all(np.isfinite(rhs(0.0, y0))):
            raise _cannot_start(spec, ref, y0, "its derivative is not finite at the initial state")
        with warnings.catch_warnings(record=True) as caught:  # the solver's complaints go into the message
            warnings.simplefilter("always")
            sol = solve_ivp(rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                            events=escape)
    solver = f"solve_ivp ({method}): {sol.message}" + "".join(f"; {w.message}" for w in caught[:1])
    if sol.status == -1 and len(sol.t) == 0:
        raise _cannot_start(spec, ref, y0, f"the solver failed before its first step ({solver})")
    return _continuous_trajectory(spec, ref, sol, solver)


def _continuous_loop(spec: Spec, ref) -> tuple[Callable, Callable]:
    """The continuous loop's rate of [x; controller state] at (t, y), u = alpha_n (each evaluation
    metered by the budget), and the solver's terminal event: it crosses zero when max|x| or the
    controller state reaches its limit."""
    n = spec.n
    units = budget.evaluation_units(spec)

    def rhs(t, y):
        budget.tick(units, "the continuous loop's solver, whose steps a stiff loop multiplies")  # known only as it runs
        x, s = y[:n], y[n:]
        sig = ref.evaluate(s, x, ref.reference_input(t))
        return np.concatenate((ref.plant(x, sig["u"]), ref.rates(s, sig)))

    def escape(t, y):
        if not np.all(np.isfinite(y)):
            return math.nan  # no sign change (a jump to -1 here broke the event search); truncated below
        return min(X_LIMIT - np.max(np.abs(y[:n])), STATE_LIMIT - np.max(np.abs(y[n:])))
    escape.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads the event's attribute
    return rhs, escape


def _continuous_trajectory(spec: Spec, ref, sol, solver: str) -> Trajectory:
    """solve_ivp's solution as a Trajectory: the t_eval points reached, plus the point where the escape
    event fired, ending at the first non-finite row (included); u = alpha_n at each point."""
    n = spec.n
    t, Y = sol.t, sol.y.T
    diverged, msg = sol.status != 0, "" if sol.status == 0 else solver
    if sol.status == 1 and len(sol.t_events[0]):
        t = np.append(t, sol.t_events[0][0])
        Y = np.vstack((Y, sol.y_events[0][0]))
        msg = f"|x| reached {X_LIMIT:g} or the controller state {STATE_LIMIT:g} at t = {t[-1]:g}"
    bad = np.flatnonzero(~np.all(np.isfinite(Y), axis=1))
    if bad.size:  # the solver went on through non-finite values: the run ends at the first one
        t, Y = t[:bad[0] + 1], Y[:bad[0] + 1]
        diverged, msg = True, f"non-finite value at t = {t[-1]:g}"
    X, ST = Y[:, :n], Y[:, n:]
    YR = ref.reference_array(t)
    with np.errstate(all="ignore"):
        U = np.array([ref.output(s, x, ref.reference_input(tk)) for s, x, tk in zip(ST, X, t, strict=True)])
    if not diverged and _bad(X, ST, U):
        diverged, msg = True, "non-finite value or |x| > limit in the solution"
    return Trajectory(t, X, ST, U, YR, diverged, msg, int(sol.nfev))


def _cannot_start(spec: Spec, ref, y0: np.ndarray, why: str) -> SpecError:
    """The user error of a continuous loop that cannot leave t = 0: names the spec (its file, or the
    --set that made it) and, when some |g_i(x(0))| is below guard.g_floor, plant.g[i]."""
    x0, s0 = y0[:spec.n], y0[spec.n:]
    with np.errstate(all="ignore"):
        g = np.asarray(ref.evaluate(s0, x0, ref.reference_input(0.0))["g"], dtype=float)
    floor = spec.guard.g_floor
    small = [i for i, gi in enumerate(g) if not abs(gi) >= floor]  # NaN included
    key = f"plant.g[{small[0] + 1}]" if small else ""
    where = ": ".join(p for p in (spec.source, key) if p)
    note = (f"; g_{small[0] + 1}(x(0)) = {g[small[0]]:g} is below guard.g_floor = {floor:g} "
            "(the control law divides by it)") if small else ""
    return SpecError(where, f"the continuous-time closed loop cannot start: {why}{note}")
