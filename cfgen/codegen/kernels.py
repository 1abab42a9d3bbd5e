"""Discretized kernels: the controller's SX functions printed as C, ready for the templates.

Kernels per controller: output (u = alpha_n), derivative (state'), step (u and
the next state over one sample), gains (g_i(x), for the runtime guard of NAME_step
and NAME_output: the laws divide by them), plant (x') and reference (y_r(t), for
the embedding example). Inputs are read straight from the caller's struct and
arrays, so the C reads `s->theta[1]` rather than an index into a flat vector.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cfgen.codegen import cprint, discretize, rbf
from cfgen.codegen.printed import Kernels
from cfgen.core import text
from cfgen.design.controller import Controller
from cfgen.plan.layout import StateLayout


@dataclass(frozen=True)
class _Io:
    """How the kernels of one controller read their inputs in C: the state struct `s`, the measurement
    `x`, the reference input (`y_r`, or `r` = (y_r, y_r') with reference = exact: docs/designs.md) and the
    RBF features `psi` (cfgen.codegen.rbf)."""

    prefix: str
    layout: StateLayout
    exact: bool

    @property
    def rt(self) -> str:
        return f"{self.prefix}_real"

    @property
    def reference(self) -> str:
        """The reference input's C parameter, and its name."""
        return f"const {self.rt} *r" if self.exact else f"{self.rt} y_r"

    @property
    def yname(self) -> str:
        return "r" if self.exact else "y_r"

    @property
    def ins(self) -> str:
        """The parameters of a kernel of the controller's state: s, x and the reference input."""
        return f"const {self.prefix}_state *s, const {self.rt} *x, {self.reference}"

    def read_state(self, k: int) -> str:
        return self.layout.lvalue(k, "s")

    @staticmethod
    def read_x(k: int) -> str:
        return f"x[{k}]"

    def read_yr(self, k: int) -> str:
        return f"r[{k}]" if self.exact else "y_r"


def build(ctrl: Controller, prefix: str, real: str, dt: float, integrator: str) -> Kernels:
    """The printed kernels of the controller (see the module's docstring), in `real`, its step for `dt`
    and `integrator`."""
    io = _Io(prefix, ctrl.layout, ctrl.nr > 1)
    lean = _lean(ctrl, "kernels.build")
    names = signal_names(ctrl)
    u_note = lambda k: f"u = alpha_{ctrl.n} (eq. 14, 19)"  # noqa: E731

    def lean_kernel(fn: ca.Function, what: str, sig: str, outs: list, notes: list) -> cprint.Kernel:
        """A kernel that takes psi (`controller.Lean`), its named signals marked."""
        return cprint.print_function(fn, f"{prefix}_{what}_kernel", f"{io.ins}, const {io.rt} *psi, {sig}", io.rt,
                                     real, [io.read_state, io.read_x, io.read_yr, lambda k: f"psi[{k}]"], outs, notes,
                                     ("s", "x", io.yname, "psi"), signal_marks(fn, lean.signals, names))

    output = lean_kernel(lean.output, "output", f"{io.rt} *u", [lambda k: "*u"], [u_note])
    derivative = _derivative_kernel(ctrl, io, real, names)
    step = lean_kernel(discretize.step_function(ctrl, dt, integrator, lean=True), "step",
                       f"{io.rt} *u, {prefix}_state *next", [lambda k: "*u", lambda k: io.layout.lvalue(k, "next")],
                       [u_note, lambda k: f"{io.layout.labels()[k]} at the next sample"])
    return Kernels(output, derivative, step, _gains_kernel(ctrl, io, real), _plant_kernel(ctrl, io, real),
                   reference_kernel(ctrl, io.rt, real), _start_kernel(ctrl, io, real), io.layout,
                   rbf.helper(ctrl, prefix, real))


def _lean(ctrl: Controller, who: str):
    """The controller's lean functions (`controller.Lean`: psi an input), which the kernels print."""
    if ctrl.lean is None:
        raise ValueError(f"{who} needs a controller with lean functions (controller.build)")
    return ctrl.lean


def _derivative_kernel(ctrl: Controller, io: _Io, real: str, names: list[list[str]]) -> cprint.Kernel:
    """NAME_derivative_kernel, for NAME_sim.c (simulation only): it evaluates the RBF terms by the direct
    formulas, no psi input, so the firmware file's NAME_rbf stays its only internal helper of that name
    (MISRA rule 5.9)."""
    labels, equations = io.layout.labels(), io.layout.equations()
    return cprint.print_function(ctrl.derivative, f"{io.prefix}_derivative_kernel", f"{io.ins}, {io.rt} *dstate",
                                 io.rt, real, [io.read_state, io.read_x, io.read_yr], [lambda k: f"dstate[{k}]"],
                                 [lambda k: f"{labels[k]}' ({equations[k]})"], ("s", "x", io.yname),
                                 signal_marks(ctrl.derivative, ctrl.signals, names))


def _gains_kernel(ctrl: Controller, io: _Io, real: str) -> cprint.Kernel:
    """NAME_gains_kernel: g_i(x), for the runtime guard of NAME_step and NAME_output (the laws divide by them)."""
    m, rt = ctrl.model, io.rt
    gains_fn = ca.Function("gains", [m.x], [ca.vertcat(*m.g)], ["x"], ["g"], {"cse": True})
    return cprint.print_function(gains_fn, f"{io.prefix}_gains_kernel", f"const {rt} *x, {rt} *g", rt, real,
                                 [io.read_x], [lambda k: f"g[{k}]"], [lambda k: f"g_{k + 1}(xbar_{k + 1}) (eq. 1)"],
                                 ("x",))


def _plant_kernel(ctrl: Controller, io: _Io, real: str) -> cprint.Kernel:
    """NAME_plant_kernel: the plant's x' (eq. 1) at x and u."""
    rt = io.rt
    return cprint.print_function(ctrl.plant, f"{io.prefix}_plant_kernel", f"const {rt} *x, {rt} u, {rt} *dx", rt, real,
                                 [io.read_x, lambda k: "u"], [lambda k: f"dx[{k}]"],
                                 [lambda k: f"x_{k + 1}' (eq. 1)"], ("x", "u"))


def _start_kernel(ctrl: Controller, io: _Io, real: str) -> cprint.Kernel:
    """NAME_start_kernel: the consistent start of NAME_init_at (`start_function`), psi as an input."""
    labels, rt = io.layout.labels(), io.rt
    return cprint.print_function(
        start_function(ctrl), f"{io.prefix}_start_kernel",
        f"const {rt} *x, {io.reference}, const {rt} *psi, {io.prefix}_state *next", rt, real,
        [io.read_x, io.read_yr, lambda k: f"psi[{k}]"], [lambda k: io.layout.lvalue(k, "next")],
        [lambda k: f"{labels[k]} at the start"], ("x", io.yname, "psi"))


def start_function(ctrl: Controller, params: ca.SX | None = None) -> ca.Function:
    """(x, y_r or r, psi) -> the state of NAME_init_at (docs/designs.md, "A consistent start"), from the
    controller's own signals: for i = 1..n in order, filter i at its input (z_{i,1} = v_i, z_{i,2} = 0),
    the compensation signal i set to the error S_i it leaves (so that S_i = 0: S_i is x_i - x_i^c minus
    it), then alpha_i there, the input of filter i + 1. alpha_i reads rows 1..i only, except the paper's
    dphi_i, which reads phi_{i+1} = x_{i+1} - alpha_i: alpha_i is affine in it (slope B), solved as
    alpha_i = (A + B x_{i+1}) / (1 + B). Every other entry (theta, phi_{n+1}) starts as NAME_init's.
    params: the symbols of a controller built with its parameters as SX (cfgen.tune.parametric), then the
    first input, (p, x, y_r, psi) -> state."""
    lean = _lean(ctrl, "start_function")
    n, lay = ctrl.n, ctrl.layout
    present = {b.name for b in lay.blocks}
    x, r, psi = ca.SX.sym("x", n), ca.SX.sym("r", ctrl.nr), ca.SX.sym("psi", lean.psi.numel())
    st = _start_state(ctrl, present)
    comp = next((c for c in ("phi", "xi") if c in present), None)
    lag = 1 if ctrl.nr > 1 else 0  # reference = exact: no filter 1 (row r of z is filter r + 2)

    def signals(state: list) -> list:
        return list(lean.signals(ca.vertcat(*state), x, r if ctrl.nr > 1 else r[0], psi))

    alpha: ca.SX = r[0]
    for i in range(n):
        if i >= lag and "z" in present:
            st[lay.index("z", i - lag, 0)], st[lay.index("z", i - lag, 1)] = alpha, ca.SX(0.0)  # v_1 = y_r
        if comp is not None:
            st[lay.index(comp, i)] = signals(st)[2][i]  # S_i with its compensation signal at 0
        if i == n - 1:
            break
        alpha = _alpha_through_phi(signals, st, lay, i, x) if comp == "phi" else signals(st)[4][i]
    first, first_names = ([], []) if params is None else ([params], ["p"])
    return ca.Function("start", [*first, x, r, psi], [ca.densify(ca.vertcat(*st))], [*first_names, "x", "y_r", "psi"],
                       ["state"], {"cse": True})


def _start_state(ctrl: Controller, present: set[str]) -> list:
    """NAME_init's state as SX entries, those of the filters and the compensation 0 (`start_function`
    sets them)."""
    lay = ctrl.layout
    st: list = [ca.SX(v) for v in lay.initial(ctrl.model.spec)]
    for name in present & {"z", "phi", "xi"}:
        for k in range(*lay.slice(name).indices(lay.size)):
            st[k] = ca.SX(0.0)
    return st


def _alpha_through_phi(signals: Callable[[list], list], st: list, lay: StateLayout, i: int, x: ca.SX) -> ca.SX:
    """alpha_i at the start with the paper's compensation, whose dphi_i reads phi_{i+1} = x_{i+1} - alpha_i:
    alpha_i is affine in phi_{i+1} (A at 0, slope B), so alpha_i = (A + B x_{i+1}) / (1 + B); phi_{i+1}
    stays 0 in `st`."""
    p = ca.SX.sym("p")
    st[lay.index("phi", i + 1)] = p
    law = signals(st)[4][i]
    slope, at0 = ca.jacobian(law, p), ca.substitute(law, p, ca.SX(0.0))
    st[lay.index("phi", i + 1)] = ca.SX(0.0)
    return (at0 + slope * x[i + 1]) / (1.0 + slope)


# the outputs of Controller.signals by name: (signal name, what and equation) of entry i (1-based)
_SIGNALS = {"v": ("v", "input of command filter {i}, eq. 3"), "dphi": ("dphi", "eq. 23"),
            "S": ("S", "error of step {i}, sec. 3"), "Psi": ("Psi", "RBF energy, Lemma 1"),
            "alpha": ("alpha", "virtual law, eq. 14")}


def signal_names(ctrl: Controller) -> list[list[str]]:
    """The comment naming each entry of each output of ctrl.signals: 'S_2 (error of step 2, sec. 3)'."""
    out = []
    standard = any(b.name == "xi" for b in ctrl.layout.blocks)  # its compensation's state: xi (docs/designs.md)
    for j in range(ctrl.signals.n_out()):
        name, eq = _SIGNALS[ctrl.signals.name_out(j)]
        if name == "dphi" and standard:  # the compensation rates are xi_i' (docs/designs.md)
            name, eq = "dxi", "compensation rate, Farrell et al. 2009"
        size = ctrl.signals.size1_out(j)
        labels = []
        for i in range(size):
            note = eq.format(i=i + 1)
            if name == "alpha" and i == size - 1:
                note = "u, eq. 14, 19"
            labels.append(f"{name}_{i + 1} ({note})")
        out.append(labels)
    return out


def signal_marks(fn: ca.Function, signals: ca.Function, names: list[list[str]], seed: int = 1) -> dict[int, str]:
    """Instruction index -> the named signals (S_i, Psi_i, alpha_i, v_i, dphi_i) its register holds,
    for the first instruction of `fn` (inputs: state, x, reference) that computes each one.

    Found by value: `fn`'s instructions and the signals evaluated at one random point of generic
    values; a signal is the first instruction whose value equals it (to 1e-12 relative). The
    step's later integrator stages evaluate the signals at other points and are not marked.
    """
    rng = random.Random(seed)  # the standard library's (NumPy's Generator costs 30 ms of import)
    point = [np.array([rng.uniform(0.1, 0.9) * rng.choice((-1.0, 1.0)) for _ in range(fn.size1_in(j))])
             for j in range(fn.n_in())]
    regs = np.asarray(ca.Function("regs", fn.sx_in(), [fn.instructions_sx()])(*point)).ravel()
    vals = [np.asarray(v).ravel() for v in signals.call(point)]
    skip = {ca.OP_OUTPUT, ca.OP_CONST}
    marks: dict[int, list[str]] = {}
    for j, labels in enumerate(names):
        for i, label in enumerate(labels):
            target = vals[j][i]
            if not np.isfinite(target):
                continue
            hit = np.flatnonzero(np.abs(regs - target) <= 1e-12 * max(1.0, abs(target)))
            first = next((int(k) for k in hit if fn.instruction_id(int(k)) not in skip), None)
            if first is not None:
                marks.setdefault(first, []).append(label)
    return {k: "; ".join(v) for k, v in marks.items()}


def reference_kernel(ctrl: Controller, rt: str, real: str) -> cprint.Kernel:
    """reference_kernel(t, &y_r), or with reference = exact reference_kernel(t, r): r[0] = y_r(t),
    r[1] = y_r'(t) (differentiated by CasADi)."""
    m = ctrl.model
    what = f"y_r(t) = {text.c_comment(m.spec.y_r.canonical)}"
    if ctrl.nr == 1:
        ref_fn = ca.Function("reference", [m.t], [m.y_r], ["t"], ["y_r"], {"cse": True})
        return cprint.print_function(ref_fn, "reference_kernel", f"{rt} t, {rt} *y_r", rt, real, [lambda k: "t"],
                                     [lambda k: "*y_r"], [lambda k: what], ("t",))
    return cprint.print_function(ctrl.reference_input, "reference_kernel", f"{rt} t, {rt} *r", rt, real,
                                 [lambda k: "t"], [lambda k: f"r[{k}]"],
                                 [lambda k: what if k == 0 else "y_r'(t), its derivative"], ("t",))
