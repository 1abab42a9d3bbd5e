"""The symbolic controller, assembled for any order n from one strategy per [design] option.

The strategies (cfgen.design.options: `command` for reference, `compensation`, `network`) hold the
equations of their option; this module walks the causal chain, i = 1..n in order (v_i needs
alpha_{i-1} only), calling them, and makes the CasADi Functions of the controller:

    v_i      = y_r (i = 1; r[0] with reference = exact) or alpha_{i-1}
    x_i^c, x_i^c', z_{i,1} - v_i            the reference strategy (filter i, or r for step 1)
    e_i, s_i, extra_i                       the compensation strategy (paper: S_i, S_i, dphi_i)
    alpha_i  = ( compensation's -k_i e_i - N_i(s_i) + x_i^c' + extra_i - f_model_i ) / g_i
    u        = alpha_n                      (N_i: the network strategy; f_model_i: [plant] f_model)

then the rates of each option's state block (filters, compensation, estimates: the layout's order).

Controller state: the blocks of a `layout.StateLayout` (the paper's: z, phi, theta, 4n+1 reals).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from cfgen.design import command, compensation, network, options
from cfgen.design.model import Model
from cfgen.plan.layout import StateLayout


@dataclass(frozen=True)
class Strategies:
    """The strategy classes a controller is assembled from, one per [design] option (the paper's by default)."""

    reference: type = command.Filter
    compensation: type = compensation.Paper
    network: type = network.Norm


PAPER = Strategies()
assert tuple(f for f in Strategies.__dataclass_fields__) == options.OPTIONS


@dataclass(frozen=True)
class Controller:
    model: Model
    state: ca.SX  # layout.size symbols, in the layout's order
    x: ca.SX
    y_r: ca.SX  # the reference input: y_r (reference = filter) or r = (y_r, y_r') (exact)
    u: ca.SX  # symbol for the plant input
    output: ca.Function  # (state, x, y_r) -> u
    derivative: ca.Function  # (state, x, y_r) -> state'
    signals: ca.Function  # (state, x, y_r) -> (v, dphi, S, Psi, alpha): for inspection and tests
    plant: ca.Function  # (x, u) -> x'
    # The same derivative split for the sampled-data forms: with the filter inputs v held, the
    # filters and the compensation are one linear block in lin = state[0 : 3n+1] = (z, phi).
    linear: ca.Function  # (lin, v) -> lin'                  eq. 3, 23
    adaptive: ca.Function  # (lin, rest, x, y_r) -> rest'     eq. 16 (and xi' with standard)
    layout: StateLayout
    reference_input: ca.Function  # t -> the reference input (y_r, or r = (y_r, y_r'))
    project: ca.Function | None = None  # state -> state with the estimates projected (None: no bound)
    lean: Lean | None = None  # the same functions with the RBF features as an input (cfgen.codegen.rbf)

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def nr(self) -> int:
        """Reals of the reference input (the C's NAME_NR with reference = exact): 1 or 2."""
        return int(self.y_r.numel())

    @property
    def nf(self) -> int:
        """Command filters (inputs v of the linear block): n, or n - 1 with reference = exact."""
        return self.layout.block("z").rows(self.n) if "z" in [b.name for b in self.layout.blocks] else 0

    @property
    def nw(self) -> int:
        return self.layout.size


@dataclass(frozen=True)
class Lean:
    """The controller's functions with the RBF features as their last input psi (docs/rbf.md):
    each equals the Controller's function of the same name at psi = features(x). psi holds
    Psi_1..Psi_n (network = "norm") or the n N nodes xi_ij, row by row (network = "weights")."""

    psi: ca.SX
    features: ca.Function  # x -> psi, the direct formulas
    output: ca.Function
    derivative: ca.Function
    signals: ca.Function
    adaptive: ca.Function
    standard: bool  # the features are the network module's (cfgen.codegen.rbf may evaluate them its own way)
    kind: str | None = None  # which: "energy" (Psi_i) or "nodes" (xi_ij); None: the direct formulas only


class _Functions:
    """Makes each Function twice: with psi as an input (for `Lean`), and with psi replaced by its values."""

    def __init__(self, net: Any, x, opts: dict):
        self.net, self.x, self.opts = net, x, opts
        self.lean: dict[str, ca.Function] = {}

    def __call__(self, name: str, ins: list, outs: list, inames: list, onames: list) -> ca.Function:
        psi, opts = self.net.psi, self.opts
        self.lean[name] = ca.Function(name, [*ins, psi], outs, [*inames, "psi"], onames, opts)
        full = ca.substitute(outs, [psi], [self.net.features(self.x)])
        return ca.Function(name, ins, full, inames, onames, opts)

    def done(self) -> Lean:
        net = self.net
        features = ca.Function("rbf", [self.x], [net.features(self.x)], ["x"], ["psi"], self.opts)
        return Lean(net.psi, features, standard=net.standard, kind=net.kind, **self.lean)


@dataclass
class Chain:
    """One evaluation of the causal chain over a state vector: what the strategies read and add, by step."""

    x: Any  # the plant state (the model's x)
    r: Any  # the reference input
    z: Any  # the reference strategy's view of the filters
    own: list  # the compensation strategy's view of its state
    theta: list  # the estimates, one entry per step (the network strategy's rows)
    v: list = field(default_factory=list)  # filter inputs v_i
    xc: list = field(default_factory=list)  # commands x_i^c
    dxc: list = field(default_factory=list)  # x_i^c'
    fe: list = field(default_factory=list)  # filter errors z_{i,1} - v_i
    e: list = field(default_factory=list)  # tracking errors of the law
    s: list = field(default_factory=list)  # the errors the network and the adaptation read
    extra: list = field(default_factory=list)  # the compensation's term of alpha_i
    alpha: list = field(default_factory=list)


class _Assembly:
    """The strategies of one controller, bound to its model and layout."""

    def __init__(self, model: Model, strategies: Strategies, lay: StateLayout, center_map: Callable | None):
        self.m, self.lay = model, lay
        self.cmd = strategies.reference(model, lay)
        self.comp = strategies.compensation(model, lay)
        self.net = strategies.network(model, lay, center_map)

    def known(self, i):
        """f_model_i(xbar_i), the part of f_i the controller knows ([plant] f_model), or None (0, the paper's)."""
        return None if self.m.f_model is None else self.m.f_model[i]

    def chain(self, st, r) -> Chain:
        """The causal chain i = 1..n over the state vector st, reference input r."""
        c = Chain(self.m.x, r, self.cmd.read(st), self.comp.read(st), self.net.read(st))
        for i in range(self.m.n):
            c.v.append(self.cmd.first_input(r) if i == 0 else c.alpha[i - 1])
            for lst, val in zip((c.xc, c.dxc, c.fe), self.cmd.command(c.z, i, c.v[i], r), strict=True):
                lst.append(val)
            for lst, val in zip((c.e, c.s, c.extra), self.comp.step(c, i), strict=True):
                lst.append(val)
            c.alpha.append(self.law(c, i))
        return c

    def law(self, c: Chain, i: int):
        """alpha_i = (numerator + x_i^c' + extra_i - f_model_i) / g_i (eq. 14, 19 and docs/designs.md)."""
        numerator = self.comp.numerator(self.net, c, i) + c.dxc[i] + c.extra[i]
        fm = self.known(i)
        return (numerator if fm is None else numerator - fm) / self.m.g[i]

    def rates(self, c: Chain) -> tuple[list, list, list]:
        """The rates of the filters, the compensation and the estimates."""
        return (self.cmd.rates(c.z, c.v[self.cmd.lag:]), self.comp.rates(c),
                self.net.rates(c.s, c.theta))

    def linear(self, lin, v) -> list:
        """The linear block's rates (filters, and the compensation's rows if it is linear) with its inputs v held."""
        z = self.cmd.read(lin)
        own = self.comp.read(lin) if self.comp.block and self.lay.block(self.comp.block).linear else []
        return self.cmd.rates(z, v) + (self.comp.linear_rates(own, self.cmd.errors(z, v)) if own else [])


def build(model: Model, strategies: Strategies = PAPER, layout: StateLayout | None = None,
          center_map: Callable | None = None) -> Controller:
    """Assemble the controller of order n from `strategies`, its state in `layout` (default: the paper's);
    center_map: the RBF centers' SX values (cfgen.tune.parametric)."""
    lay = layout or StateLayout(model.n)
    asm = _Assembly(model, strategies, lay, center_map)
    s, x, r = ca.SX.sym("s", lay.size), model.x, asm.cmd.symbol()
    c = asm.chain(s, r)
    dz, dcomp, dtheta = asm.rates(c)
    opts = _options(model)
    fns = _Functions(asm.net, x, opts)
    ins, names = [s, x, r], ["state", "x", "y_r"]
    output = fns("output", ins, [c.alpha[-1]], names, ["u"])
    derivative = fns("derivative", ins, [ca.vertcat(*dz, *dcomp, *dtheta)], names, ["dstate"])
    psis = [asm.net.energy(i, x) for i in range(model.n)]
    signals = fns("signals", ins, [ca.vertcat(*c.v[asm.cmd.lag:]), ca.vertcat(*dcomp), ca.vertcat(*c.s),
                                   ca.vertcat(*psis), ca.vertcat(*c.alpha)], names, ["v", "dphi", "S", "Psi", "alpha"])
    m = lay.linear_size
    lin, vs, rest = ca.SX.sym("lin", m), ca.SX.sym("v", asm.cmd.rows), ca.SX.sym("theta", lay.size - m)
    lrates = asm.linear(lin, [vs[k] for k in range(asm.cmd.rows)])
    linear = ca.Function("linear", [lin, vs], [ca.vertcat(*lrates) if lrates else ca.SX(0, 1)], ["lin", "v"],
                         ["dlin"], opts)
    rest_rates = ca.vertcat(*(q for part in asm.rates(asm.chain(ca.vertcat(lin, rest), r)) for q in part))[m:]
    adaptive = fns("adaptive", [lin, rest, x, r], [rest_rates], ["lin", "theta", "x", "y_r"], ["dtheta"])
    ref_in = ca.Function("reference_input", [model.t], [asm.cmd.signal()], ["t"], ["y_r"], opts)
    u, plant = _plant(model, opts)
    return Controller(model, s, x, r, u, output, derivative, signals, plant, linear, adaptive, lay, ref_in,
                      _projection(asm.net, lay, opts), fns.done())


def _projection(net: Any, lay: StateLayout, opts: dict) -> ca.Function | None:
    """state -> state with the estimates projected ([control] theta_max), None without bounds."""
    ps = ca.SX.sym("s", lay.size)
    projected = net.project(ps, lay)
    return None if projected is None else ca.Function("project", [ps], [projected], ["state"], ["projected"], opts)


def _options(model: Model) -> dict:
    """CasADi options of the Functions. A spec whose parameters are SX symbols (the parametric
    build of cfgen.tune.parametric, one compiled loop for every candidate of `cfgen tune`) leaves them free."""
    sp = model.spec
    values = (*sp.filter.beta, *sp.filter.gamma, sp.compensation.a, sp.compensation.b, sp.compensation.c,
              *sp.control.k, *sp.control.eps, *sp.control.sigma, *sp.control.h, sp.rbf.width)
    return {"cse": True, "allow_free": True} if any(isinstance(v, ca.SX) for v in values) else {"cse": True}


def _plant(model: Model, opts: dict) -> tuple[ca.SX, ca.Function]:
    n, x, u = model.n, model.x, ca.SX.sym("u")
    rates = [model.g[i] * (x[i + 1] if i < n - 1 else u) + model.f[i] for i in range(n)]  # eq. 1
    return u, ca.Function("plant", [x, u], [ca.vertcat(*rates)], ["x", "u"], ["dx"], opts)
