"""The parametric closed loop behind `cfgen tune`: one C compile for every candidate.

The controller's SX is built by `designs.build_controller` from a copy of the spec whose tunable
parameters are SX symbols p (the spec's dataclasses hold them where they hold numbers; CasADi
arithmetic takes either), so the printed C reads them from an array at run time. One call of
the compiled `cfgen_tune_run(p, ...)` (templates/tune_loop.c.j2) runs a whole sampled-data
closed loop in C: the controller's step, the runtime guard, the actuator clamp, and the plant by
RK4, and returns the metrics the tuner's cost needs. The plant is a scenario of the spec's
uncertainty given as runtime data (`cfgen.campaign.loop.row`: the f scale, the sensor noise, the delay on
u, the x(0) offsets, the plant parameters, the disturbance; `cfgen.campaign.loop.plant_function`), so the
same compile serves every candidate on every scenario. The step is the product's own,
`discretize.step_function` (the spec's integrator, and the estimates' projection of [control] theta_max),
with p as its first input: one code path, not a copy. The controller is the
spec's design (`designs.build_controller`: its [design] compensation and reference, its state
layout); the reference input is what that design reads, y_r or r = (y_r, y_r'), from
`Controller.reference_input`.

    loop = Loop(spec, "euler")
    r = loop.run(loop.layout.values(spec), 20.0)             # a Run: r.rms, r.peak_u, ... (nominal plant)
    r = loop.run(p, 20.0, row=loop.row(scenario))             # one scenario of uncertainty.corners
    loop.jacobian(p)       # the continuous loop linearized at the initial state (theta frozen)
    loop.linear_block(p)   # A of the filters and the paper's compensation, for the dt limit

The parameter vector (ParameterLayout): beta[n], gamma[n], a, b, c, k[n], eps[n], sigma[n], h[n],
width (or one width per coordinate, when the spec gives them so), and, when the RBF centers come
from a range, its low and high ends (or lo_k, hi_k per coordinate k; centers
lo_k + (hi_k - lo_k) j / (N - 1), by the spec's own spec.schema.grid_point). Both networks: network = "weights"
has the design's own layout (an n x (N + 1) theta block) and RBF nodes on the mapped centers.
The zoh-* forms solve the linear block exactly with matrices that depend on the parameters: the step
takes them as inputs after p (`discretize.step_function(..., zoh=...)`), and `Loop.with_zoh` computes
them per candidate by the product's own `discretize.zoh_matrices`, so the tune loop is the product's
step for every integrator.
"""

from __future__ import annotations

import ctypes
import math
import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from cfgen.campaign import loop as campaign_loop
from cfgen.codegen import cprint, discretize, kernels, render
from cfgen.core import toolchain
from cfgen.core.errors import SpecError
from cfgen.core.status import STATUS as C_STATUS
from cfgen.core.templating import environment
from cfgen.design import designs, model
from cfgen.plan import plan
from cfgen.spec.limits import MAX_DELAY
from cfgen.spec.schema import Compensation, Filter, Spec, grid_point
from cfgen.spec.uncertainty import Scenario
from cfgen.tune.parameters import Run, layout_of

METRICS = 11  # entries of cfgen_tune_run's out[]
# The search loop's flags: those of the binding (C99, no contraction, so the same bits as the product's
# arithmetic) at -O1, which compiles a large order's kernels in a fraction of -O2's time (benchmarks/tune.py)
FLAGS = ("-std=c99", "-O1", "-ffp-contract=off", "-fPIC", "-shared")


def symbolic(spec: Spec, p: ca.SX) -> tuple[Spec, Callable | None]:
    """A copy of the spec whose tunable parameters are the entries of p, and the map of its RBF centers to
    their SX values to build it with (with a range, the centers are the node indices j, which the map
    takes to lo_k + (hi_k - lo_k) j/(N-1) per coordinate k; None without a range)."""
    lay = layout_of(spec)

    def get(key: str) -> tuple[Any, ...]:  # SX entries where the spec holds floats
        return tuple(p[j] for j in lay.index(key))

    sym = replace(spec, filter=Filter(get("filter.beta"), get("filter.gamma")),
                  compensation=Compensation(get("compensation.a")[0], get("compensation.b")[0],
                                            get("compensation.c")[0]),
                  control=replace(spec.control, k=get("control.k"), eps=get("control.eps"),
                                  sigma=get("control.sigma"), h=get("control.h")))
    widths = get("rbf.width")
    rbf = replace(spec.rbf, width=widths[0], widths=widths if lay.per_width else None)
    if not lay.ranged:
        return replace(sym, rbf=rbf), None
    nodes = spec.rbf.nodes

    def center(k: int, j: float):  # coordinate k of node j
        _, lo, hi = lay.coordinate(p, k)
        return grid_point(lo, hi, j, nodes)

    def mapped(centers) -> list[list[Any]]:
        return [[center(k, float(j)) for k, j in enumerate(row)] for row in centers]

    idx = tuple((float(j),) * spec.n for j in range(nodes))
    return replace(sym, rbf=replace(rbf, centers=idx, range=None)), mapped


_LIBS: dict[str, ctypes.CDLL] = {}  # loaded libraries of this process, by path
_TMP = tempfile.TemporaryDirectory(prefix="cfgen-tune-")  # the loops' sources


class Loop:
    """The parametric controller of a spec compiled with its plant into a closed loop."""

    def __init__(self, spec: Spec, integrator: str | None = None):
        integrator = integrator or spec.codegen.integrator  # the product's own by default
        self.spec, self.integrator, self.layout = spec, integrator, layout_of(spec)
        dt = float(spec.codegen.dt)
        p = ca.SX.sym("p", self.layout.size)
        sym, center_map = symbolic(spec, p)
        numeric = model.build(spec)
        ctrl = designs.build_controller(sym, replace(numeric, spec=sym), center_map)
        self.state_layout = ctrl.layout
        s, x, r = ctrl.state, ctrl.x, ctrl.y_r
        zoh: dict = {}  # zoh-*: the ZOH matrices of each sub-interval, inputs after p (numbers per candidate)
        step = discretize.step_function(ctrl, dt, integrator, params=p, zoh=zoh)  # the product's step
        self.zoh_taus = tuple(zoh)
        p_all = step.sx_in(0)
        output = ca.Function("output", [p_all, s, x, r], [step(p_all, s, x, r)[0]], {"cse": True})
        # NAME_init_at's start (the product's start_function), its RBF features computed from x
        first, lean = kernels.start_function(ctrl, params=p), ctrl.lean
        assert lean is not None  # start_function needs it (controller.build makes it)
        start = ca.Function("start", [p, x, r], [first(p, x, r, lean.features(x))], {"cse": True})
        r0 = ctrl.reference_input(0.0)  # y_r(0), or (y_r(0), y_r'(0)) with reference = exact
        m = ctrl.layout.offset("theta")  # the loop over w = [x; z; phi or xi], u = alpha_n, theta frozen (as check)
        rates = ca.vertcat(ctrl.plant(x, ctrl.output(s, x, r0)), ctrl.derivative(s, x, r0)[:m])
        self._jac = ca.Function("loop_jacobian", [p, x, s], [ca.jacobian(rates, ca.vertcat(x, s[:m]))])
        ml = ctrl.layout.linear_size
        lin, v = ca.SX.sym("lin", ml), ca.SX.sym("v", ctrl.nf)
        self._lin = ca.Function("linear_block", [p, lin, v], [ca.jacobian(ctrl.linear(lin, v), lin)])
        self._lin_b = ca.Function("linear_input", [p, lin, v], [ca.jacobian(ctrl.linear(lin, v), v)])
        self._zoh_memo: dict[bytes, np.ndarray] = {}
        ini = spec.initial
        self.x0 = np.array(ini.x, dtype=float)
        self.s0 = np.array(ctrl.layout.initial(spec), dtype=float)
        self.source = self._source(spec, ctrl, numeric, step, output, start)
        self._run = self._load()

    def _source(self, spec: Spec, ctrl, numeric, step, output, start) -> str:
        n, real = spec.n, "double"
        rd = [lambda k: f"p[{k}]", lambda k: f"s[{k}]", lambda k: f"x[{k}]", lambda k: f"r[{k}]"]
        names = ("p", "s", "x", "r")
        kern = lambda fn, name, sig, outs, ins=rd, nm=names: cprint.print_function(  # noqa: E731
            fn, name, sig, "double", real, ins, outs, None, nm).text
        sig = "const double *p, const double *s, const double *x, const double *r"
        gains = ca.Function("gains", [numeric.x], [ca.vertcat(*numeric.g)], {"cse": True})
        plant = campaign_loop.plant_function(spec)  # the plant that may be: parameters, f scale, disturbance
        ref = ctrl.reference_input
        act = spec.actuator
        lit = lambda v: "INFINITY" if v == math.inf else "-INFINITY" if v == -math.inf else repr(float(v))  # noqa: E731
        as_tune = replace(spec, name="tune", codegen=replace(spec.codegen, real="double"))  # the checks' names, doubles
        return environment().get_template("tune_loop.c.j2").render(
            name=spec.name, integrator=self.integrator, dt=repr(float(spec.codegen.dt)), np=self.layout.size,
            npp=len(spec.plant.parameters), max_delay=MAX_DELAY,
            np_names=", ".join(q.name for q in spec.plant.parameters) or "none",
            n=n, nw=ctrl.layout.size, nr=ctrl.nr, design=spec.design, vector=plan.of(spec).vector_estimates,
            x0=", ".join(map(lit, self.x0)),
            s0=", ".join(map(lit, self.s0)),
            guard=render.guard_context(as_tune), rin=render.reference_input(as_tune), status=C_STATUS,
            u_min=lit(act.u_min), u_max=lit(act.u_max),
            step=kern(step, "step_kernel", f"{sig}, double *u, double *next", [lambda k: "*u", lambda k: f"next[{k}]"]),
            output=kern(output, "output_kernel", f"{sig}, double *u", [lambda k: "*u"]),
            start=kern(start, "start_kernel", "const double *p, const double *x, const double *r, double *s",
                       [lambda k: f"s[{k}]"], [lambda k: f"p[{k}]", lambda k: f"x[{k}]", lambda k: f"r[{k}]"],
                       ("p", "x", "r")),
            gains=kern(gains, "gains_kernel", "const double *x, double *g", [lambda k: f"g[{k}]"],
                       [lambda k: f"x[{k}]"], ("x",)),
            plant=kern(plant, "plant_kernel", "const double *x, double u, double t, const double *q, double fscale, "
                       "double dist, double *dx", [lambda k: f"dx[{k}]"],
                       [lambda k: f"x[{k}]", lambda k: "u", lambda k: "t", lambda k: f"q[{k}]", lambda k: "fscale",
                        lambda k: "dist"], ("x", "u", "t", "q", "fscale", "dist")),
            reference=kern(ref, "reference_kernel", "double t, double *r", [lambda k: f"r[{k}]"],
                           [lambda k: "t"], ("t",)))

    def _load(self):
        """Compile (once per content, toolchain.compile_shared) and load the loop's library."""
        work = Path(_TMP.name)
        src = work / f"tune_{self.spec.name}.c"
        src.write_text(self.source)  # the file's name is not in the hash; its content is
        lib = str(toolchain.compile_shared([src], list(FLAGS)))  # into toolchain.cache_dir()
        if lib not in _LIBS:
            _LIBS[lib] = ctypes.CDLL(lib)
        fn = _LIBS[lib].cfgen_tune_run
        dp = ctypes.POINTER(ctypes.c_double)
        fn.argtypes = [dp, dp, ctypes.c_long, ctypes.c_double, ctypes.c_int, ctypes.c_double, ctypes.c_double, dp,
                       dp]
        fn.restype = ctypes.c_int
        return fn

    def row(self, scenario: Scenario | None = None) -> np.ndarray:
        """A scenario of the spec's uncertainty (the nominal plant when None) as the loop's row of doubles."""
        return np.array(campaign_loop.row(self.spec, scenario or Scenario("nominal")), dtype=np.float64)

    def run(self, p: np.ndarray, duration: float, substeps: int = 10, x_bound: float = 1e6,
            u_bound: float = math.inf, trajectory: bool = False, row: np.ndarray | None = None) -> Run:
        """The closed loop over `duration` s with parameters p (steps = round(duration / dt)) on the plant of
        `row` (`Loop.row`; None: the nominal plant)."""
        steps = int(round(duration / float(self.spec.codegen.dt)))
        pa = np.ascontiguousarray(p, dtype=np.float64)
        if pa.shape != (self.layout.size,):
            raise ValueError(f"expected {self.layout.size} parameters, got shape {pa.shape}")
        pa = self.with_zoh(pa)
        out = np.zeros(METRICS)
        traj = np.full((steps + 1, self.spec.n + 1), np.nan) if trajectory else None
        dp = ctypes.POINTER(ctypes.c_double)
        ra = np.ascontiguousarray(self.row() if row is None else row, dtype=np.float64)
        if self._run(pa.ctypes.data_as(dp), ra.ctypes.data_as(dp), steps, duration / 2, substeps, x_bound, u_bound,
                     out.ctypes.data_as(dp), traj.ctypes.data_as(dp) if traj is not None else None) < 0:
            raise SpecError("[uncertainty] delay", f"a scenario's delay is outside 0..{MAX_DELAY} samples")
        done = int(out[1])
        f = [float(v) for v in out]
        return Run(int(f[0]), done, f[2], f[3], f[4], f[5], f[6], f[7], int(f[8]), f[9], f[10],
                   traj[:done] if traj is not None else None)

    def with_zoh(self, p: np.ndarray) -> np.ndarray:
        """p followed by the ZOH matrices (P, Q) of each of the step's sub-intervals at p, column by column:
        the product's own (discretize.zoh_matrices: mpmath, the same bits on every machine), computed once
        per candidate (the scenarios of one candidate share them). p itself with an explicit integrator."""
        if not self.zoh_taus:
            return p
        key = p.tobytes()
        if key not in self._zoh_memo:
            m = self.state_layout.linear_size
            A, B = (np.array(f(p, np.zeros(m), np.zeros(f.size1_in(2)))) for f in (self._lin, self._lin_b))
            tiny = cprint.smallest_normal(self.spec.codegen.real)
            mats = []
            for tau in self.zoh_taus:
                try:
                    P, Q = discretize.zoh_matrices(A, B, tau, tiny)
                except SpecError:  # a candidate whose linear block is not finite: NaN, refused by the loop
                    P, Q = np.full((m, m), np.nan), np.full(B.shape, np.nan)
                mats += [P.ravel(order="F"), Q.ravel(order="F")]
            self._zoh_memo = {key: np.ascontiguousarray(np.concatenate([p, *mats]))}  # the last candidate's
        return self._zoh_memo[key]

    def jacobian(self, p: np.ndarray) -> np.ndarray:
        """The continuous loop linearized at the initial state over [x; z; phi], theta frozen."""
        return np.array(self._jac(p, self.x0, self.s0))

    def linear_block(self, p: np.ndarray) -> np.ndarray:
        """A of lin' = A lin + B v (the filters, eq. 3, and the paper's compensation, eq. 23; empty for
        n = 1 with compensation = "none" and reference = "exact")."""
        lay = self.state_layout
        m = lay.linear_size
        if m == 0:
            return np.zeros((0, 0))
        return np.array(self._lin(p, np.zeros(m), np.zeros(self._lin.size1_in(2))))

    def explicit_rates(self, p: np.ndarray) -> np.ndarray:
        """The decay rates of the blocks integrated explicitly outside the linear block (every integrator,
        the ZOH forms included): sigma_i (eq. 16) and, with compensation = "standard", k_i (xi_i)."""
        sigma = p[self.layout.index("control.sigma")]
        if "xi" in [b.name for b in self.state_layout.blocks]:
            return np.concatenate([sigma, p[self.layout.index("control.k")]])
        return sigma
