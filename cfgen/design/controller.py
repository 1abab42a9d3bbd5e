"""The symbolic controller: the paper's blocks, in CasADi SX, assembled for any order n.

Each block is a small function of SX values with the paper's equation number;
`Design` holds one choice of each block, so a variant of the controller (another
compensation, another network) is a `Design` with one field replaced.

Controller state: the blocks of a `layout.StateLayout` (the paper's: z, phi, theta, 4n+1 reals).

One evaluation, for i = 1..n in order (causal: v_i needs alpha_{i-1} only):
    v_i     = y_r (i = 1) or alpha_{i-1}
    dphi_i  = a*phi_{i+1} + b*(z_{i,1} - v_i) - a*phi_{i-1} - c*phi_i,   phi_0 = 0
    S_i     = x_i - z_{i,1} - phi_i
    Psi_i   = sum_j exp(-2 |xbar_i - mu_ij|^2 / w^2)
    alpha_i = (-k_i S_i - S_i theta_i Psi_i / (2 eps_i^2) - S_i/2 + beta_i z_{i,2} + dphi_i - f_model_i) / g_i
    u = alpha_n                     (f_model_i: [plant] f_model, the part of f_i known; 0 in the paper)

That is the paper's design (compensation = "paper", reference = "filter"); `build` assembles
the other compensations and the exact reference of docs/designs.md in `_build_variant`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cfgen.design.model import Model
from cfgen.plan.layout import StateLayout


# -- the blocks ------------------------------------------------------------------------------
def command_filter(z1, z2, v, beta, gamma):
    """Eq. 3: second-order command filter with input v; returns (z1', z2')."""
    return beta * z2, -2.0 * gamma * beta * z2 - beta * (z1 - v)


def compensation_rate(phi_prev, phi_i, phi_next, z1, v, a, b, c):
    """Eq. 23, rows 1..n: dphi_i = a phi_{i+1} + b (z_{i,1} - v_i) - a phi_{i-1} - c phi_i."""
    return a * phi_next + b * (z1 - v) - a * phi_prev - c * phi_i


def compensation_last(phi_n, phi_last, a, c):
    """Eq. 23, last row: phi_{n+1}' = -c phi_{n+1} - a phi_n."""
    return -c * phi_last - a * phi_n


def rbf_energy(xbar, centers, width):
    """Lemma 1: Psi = xi^T xi = sum_j exp(-2 |xbar - mu_j|^2 / w^2), centers: (N, i) array;
    `width` a tuple: one w_k per coordinate, exponent -2 sum_k (x_k - mu_jk)^2 / w_k^2."""
    if isinstance(width, tuple):
        return sum(ca.exp(-2.0 * d2) for d2 in _scaled_distances(xbar, centers, width))
    total = 0
    for mu in centers:
        d2 = 0
        for xk, mk in zip(xbar, mu, strict=True):
            d2 = d2 + (xk - _real(mk)) ** 2  # SX: cfgen.tune.parametric
        total = total + ca.exp(-2.0 / width**2 * d2)
    return total


def _scaled_distances(xbar, centers, widths):
    """sum_k (x_k - mu_jk)^2 / w_k^2 per center j."""
    out = []
    for mu in centers:
        d2 = 0
        for xk, mk, wk in zip(xbar, mu, widths, strict=True):  # SX centers and widths: cfgen.tune.parametric
            d2 = d2 + (xk - _real(mk)) ** 2 / _real(wk) ** 2
        out.append(d2)
    return out


def _real(v):
    """A float, or v itself when it is an SX (the parametric build of cfgen.tune.parametric)."""
    return v if isinstance(v, ca.SX) else float(v)


def rbf_nodes(xbar, centers, widths):
    """docs/designs.md: phi_i = (xi_i1, ..., xi_iN, 1), xi_ij = exp(-sum_k (x_k - mu_jk)^2 / w_k^2)."""
    return [ca.exp(-d2) for d2 in _scaled_distances(xbar, centers, widths)] + [1.0]


def weights_term(S, theta, phi):
    """docs/designs.md, network = "weights": N_i(S) = theta_i^T phi_i + S/2."""
    return sum(t * p for t, p in zip(theta, phi, strict=True)) + S / 2.0


def weights_law(S, phi, theta, h, sigma):
    """docs/designs.md: theta_i' = h_i S phi_i - sigma_i theta_i (a vector)."""
    return [h * S * p - sigma * t for p, t in zip(phi, theta, strict=True)]


def known_cancelled(numerator, fm):
    """docs/designs.md, [plant] f_model: the numerator of alpha_i less f_model_i(xbar_i), the part of f_i the
    controller knows, so that alpha_i cancels it through g_i (fm None: the paper's design, f_model = 0)."""
    return numerator if fm is None else numerator - fm


def network_law(S, N, z2, dphi, g, k, beta, fm=None):
    """Eq. 14 with a network term N_i(S): alpha_i = (-k_i S - N_i(S) + beta_i z_{i,2} + dphi_i - f_model_i) / g_i."""
    return known_cancelled(-k * S - N + beta * z2 + dphi, fm) / g


def projection_norm(theta, theta_max):
    """docs/designs.md: theta_i <- min(theta_i, theta_max_i)."""
    return [ca.fmin(theta[0], theta_max)]


def projection_ball(theta, theta_max):
    """docs/designs.md: theta_i <- theta_i min(1, theta_max_i / |theta_i|), as theta_max / max(|theta|, theta_max)."""
    norm = ca.sqrt(sum(t * t for t in theta))
    scale = theta_max / ca.fmax(norm, theta_max)
    return [t * scale for t in theta]


def virtual_law(S, theta, Psi, z2, dphi, g, k, eps, beta, fm=None):
    """Eq. 14 (and 19 for i = n): alpha_i, with z_{i,1}' = beta_i z_{i,2} from the filter (less f_model_i:
    known_cancelled)."""
    return known_cancelled(-k * S - S * theta * Psi / (2.0 * eps**2) - S / 2.0 + beta * z2 + dphi, fm) / g


def adaptive_law(S, Psi, theta, h, eps, sigma):
    """Eq. 16: theta_i' = h_i S_i^2 Psi_i / (2 eps_i^2) - sigma_i theta_i."""
    return h * S**2 * Psi / (2.0 * eps**2) - sigma * theta


def network_term(s, theta, Psi, eps):
    """N_i(s) of docs/designs.md, network = "norm": s theta Psi / (2 eps^2) + s/2 (eq. 14)."""
    return s * theta * Psi / (2.0 * eps**2) + s / 2.0


def general_law(e, s, N, dxc, extra, g, k, fm=None):
    """alpha_i = (-k_i e_i - N_i(s_i) + x_i^c' + extra_i - f_model_i) / g_i (docs/designs.md): e = S_i,
    extra = dphi_i (paper); e = S_i, extra = 0 (none); e = ztilde_i, extra = -g_{i-1} s_{i-1} (standard)."""
    return known_cancelled(-k * e - N + dxc + extra, fm) / g


def standard_rate(xi_i, xi_next, ferr_next, g, k):
    """docs/designs.md, standard, i < n: xi_i' = -k_i xi_i + g_i (z_{i+1,1} - v_{i+1}) + g_i xi_{i+1}."""
    return -k * xi_i + g * ferr_next + g * xi_next


def standard_last(xi_n, du, g, k):
    """docs/designs.md, standard: xi_n' = -k_n xi_n + g_n (sat(u0) - u0)."""
    return -k * xi_n + g * du


@dataclass(frozen=True)
class Design:
    """One choice of each block; the paper's design is `PAPER`. `compensation` and `reference`
    are the spec's [design] options (docs/designs.md)."""

    command_filter: Callable = command_filter
    compensation_rate: Callable = compensation_rate
    compensation_last: Callable = compensation_last
    rbf_energy: Callable = rbf_energy
    virtual_law: Callable = virtual_law
    adaptive_law: Callable = adaptive_law
    network_term: Callable = network_term
    general_law: Callable = general_law
    standard_rate: Callable = standard_rate
    standard_last: Callable = standard_last
    compensation: str = "paper"  # "paper" | "standard" | "none"
    reference: str = "filter"  # "filter" | "exact"

    @property
    def is_paper(self) -> bool:
        return self.compensation == "paper" and self.reference == "filter"
    # network = "weights" (docs/designs.md)
    rbf_nodes: Callable = rbf_nodes
    weights_term: Callable = weights_term
    weights_law: Callable = weights_law
    network_law: Callable = network_law
    projection_norm: Callable = projection_norm
    projection_ball: Callable = projection_ball


PAPER = Design()


# -- assembly --------------------------------------------------------------------------------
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
    standard: bool  # the design's RBF blocks are this module's (cfgen.codegen.rbf may evaluate them its own way)


class _Functions:
    """Makes each Function twice: with psi as an input (for `Lean`), and with psi replaced by its values."""

    def __init__(self, blk: _Blocks, x, opts: dict):
        self.blk, self.x, self.opts = blk, x, opts
        self.lean: dict[str, ca.Function] = {}

    def __call__(self, name: str, ins: list, outs: list, inames: list, onames: list) -> ca.Function:
        psi, opts = self.blk.psi, self.opts
        self.lean[name] = ca.Function(name, [*ins, psi], outs, [*inames, "psi"], onames, opts)
        full = ca.substitute(outs, [psi], [self.blk.features(self.x)])
        return ca.Function(name, ins, full, inames, onames, opts)

    def done(self) -> Lean:
        blk = self.blk
        features = ca.Function("rbf", [self.x], [blk.features(self.x)], ["x"], ["psi"], self.opts)
        standard = blk.d.rbf_energy is rbf_energy and blk.d.rbf_nodes is rbf_nodes
        return Lean(blk.psi, features, standard=standard, **self.lean)


def _split(s, layout: StateLayout):
    """(z1, z2, phi) lists of a vector holding at least the linear-block entries."""
    return layout.take(s, "z", 0), layout.take(s, "z", 1), layout.take(s, "phi")


class _Blocks:
    """The design's blocks bound to one spec's parameters."""

    def __init__(self, model: Model, design: Design):
        self.d, self.m = design, model
        sp = model.spec
        self.fp, self.cp, self.kp, self.rb = sp.filter, sp.compensation, sp.control, sp.rbf
        self.centers = np.asarray(self.rb.centers, dtype=float)
        # The RBF features (docs/rbf.md): the laws read the symbols psi, and `values` holds what
        # they stand for, so a kernel can take them as an input computed once per call (cfgen.codegen.rbf).
        self.psi = ca.SX.sym("psi", model.n * (self.rb.nodes if self.weights else 1))
        self.values: dict[int, list] = {}
        self._d2_x: Any = None  # the x of the partial sums _d2[k][j] = |xbar_{k+1} - mu_j|^2 (_energy)
        self._d2: list[Any] = []  # SX column vectors over the nodes

    def dphi(self, i, phi, z1, v):  # eq. 23, row i (0-based), phi_0 = 0
        prev = phi[i - 1] if i > 0 else 0.0
        return self.d.compensation_rate(prev, phi[i], phi[i + 1], z1[i], v, self.cp.a, self.cp.b, self.cp.c)

    def linear_rates(self, z1, z2, phi, v, dphi=None):
        """(z, phi)' given the filter inputs v; dphi_1..n may be passed when already computed."""
        n = len(z1)
        dz = []
        for i in range(n):
            dz.extend(self.d.command_filter(z1[i], z2[i], v[i], self.fp.beta[i], self.fp.gamma[i]))
        rows = list(dphi) if dphi is not None else [self.dphi(i, phi, z1, v[i]) for i in range(n)]
        return dz + rows + [self.d.compensation_last(phi[n - 1], phi[n], self.cp.a, self.cp.c)]

    def S(self, i, x, z1, phi):
        return x[i] - z1[i] - phi[i]

    def widths(self, i):
        """The width argument of step i: the scalar w, or (w_1..w_i) when given per state."""
        return self.rb.width if self.rb.widths is None else tuple(self.rb.widths[: i + 1])

    def Psi(self, i, x):  # Lemma 1, on xbar_i = (x_1..x_i): the symbol psi[i] (network = "norm")
        if not self.weights and i in self.values:  # its value is built once (x is the model's x)
            return self.psi[i]
        energy = self._energy(i, x)
        if self.weights:  # only for the signals (the weights law reads the nodes)
            return energy
        self.values[i] = [energy]
        return self.psi[i]

    def _energy(self, i, x):
        """Psi_i's expression (Lemma 1). With the module's rbf_energy and one width, the partial sums
        |xbar_k - mu_j|^2 are shared across i (built once for all i, not n(n+1)/2 times; the C is
        the same: CasADi's cse merged them already)."""
        if self.d.rbf_energy is not rbf_energy or self.rb.widths is not None or isinstance(self.rb.width, ca.SX):
            return self.d.rbf_energy([x[k] for k in range(i + 1)], self.centers[:, : i + 1], self.widths(i))
        if self._d2_x is not x:
            self._d2_x, self._d2 = x, []
        while len(self._d2) <= i:  # one SX vector over the nodes per coordinate (the same scalar graph)
            k = len(self._d2)
            prev = self._d2[-1] if self._d2 else 0
            self._d2.append(prev + (x[k] - ca.DM(self.centers[:, k])) ** 2)
        return ca.sum1(ca.exp(-2.0 / self.rb.width**2 * self._d2[i]))

    def phi(self, i, x):  # network = "weights": the nodes (symbols psi[i N + j]) and the bias node of step i
        nodes = self.d.rbf_nodes([x[k] for k in range(i + 1)], self.centers[:, : i + 1],
                                 tuple(self.rb.width_of(k) for k in range(i + 1)))
        N = self.rb.nodes
        self.values.setdefault(i, nodes[:N])
        return [self.psi[i * N + j] for j in range(N)] + list(nodes[N:])

    def features(self, x) -> ca.SX:
        """The values of the psi symbols, in x (every step's Psi or nodes, in the order of psi)."""
        n = self.m.n
        for i in range(n):  # any not asked for yet
            self.phi(i, x) if self.weights else self.Psi(i, x)
        return ca.vertcat(*[v for i in range(n) for v in self.values[i]])

    def theta_rates(self, S, Psi, theta, x=None):  # eq. 16, or the weights law on theta rows
        kp = self.kp
        if self.weights:
            return [r for i in range(len(S))
                    for r in self.d.weights_law(S[i], self.phi(i, x), theta[i], kp.h[i], kp.sigma[i])]
        return [self.d.adaptive_law(S[i], Psi[i], theta[i], kp.h[i], kp.eps[i], kp.sigma[i])
                for i in range(len(S))]

    @property
    def weights(self) -> bool:
        return self.m.spec.design.network == "weights"

    def known(self, i):
        """f_model_i(xbar_i), the part of f_i the controller knows ([plant] f_model), or None (0, the paper's)."""
        return None if self.m.f_model is None else self.m.f_model[i]

    def alpha(self, i, S, theta, x, Psi, z2, dphi):
        """alpha_i (eq. 14) with the spec's network term, less the known f_model_i."""
        g, k, beta, fm = self.m.g[i], self.kp.k[i], self.fp.beta[i], self.known(i)
        if self.weights:
            return self.d.network_law(S, self.d.weights_term(S, theta, self.phi(i, x)), z2, dphi, g, k, beta, fm)
        return self.d.virtual_law(S, theta, Psi, z2, dphi, g, k, self.kp.eps[i], beta, fm)

    def rows(self, theta, n):
        """theta as one entry per step: scalars (norm) or lists of nodes + 1 (weights)."""
        if not self.weights:
            return list(theta)
        c = self.rb.nodes + 1
        return [list(theta[i * c:(i + 1) * c]) for i in range(n)]

    def project(self, s, lay: StateLayout):
        """The state with the estimates projected (docs/designs.md), or None without bounds."""
        bounds = self.kp.theta_bounds(lay.n)
        if all(b == float("inf") for b in bounds):
            return None
        th = self.rows(lay.take(s, "theta"), lay.n)
        proj = self.d.projection_ball if self.weights else self.d.projection_norm
        out: list = []
        for i, row in enumerate(th):
            row = row if self.weights else [row]
            out += list(row) if bounds[i] == float("inf") else proj(row, bounds[i])
        sl = lay.slice("theta")
        return ca.vertcat(s[:sl.start], *out, s[sl.stop:])


def _options(model: Model) -> dict:
    """CasADi options of the Functions. A spec whose parameters are SX symbols (the parametric
    build of cfgen.tune.parametric, one compiled loop for every candidate of `cfgen tune`) leaves them free."""
    sp = model.spec
    values = (*sp.filter.beta, *sp.filter.gamma, sp.compensation.a, sp.compensation.b, sp.compensation.c,
              *sp.control.k, *sp.control.eps, *sp.control.sigma, *sp.control.h, sp.rbf.width)
    return {"cse": True, "allow_free": True} if any(isinstance(v, ca.SX) for v in values) else {"cse": True}


def build(model: Model, design: Design = PAPER, layout: StateLayout | None = None) -> Controller:
    """Assemble the controller of order n from the blocks of `design`, its state in `layout`
    (default: the paper's)."""
    if not design.is_paper:
        return _build_variant(model, design, layout)
    n = model.n
    lay = layout or StateLayout(n)
    blk = _Blocks(model, design)
    s = ca.SX.sym("s", lay.size)
    x, y_r = model.x, ca.SX.sym("y_r")
    z1, z2, phi = _split(s, lay)
    theta = blk.rows(lay.take(s, "theta"), n)
    # the causal chain, i = 1..n: v_i -> dphi_i -> alpha_i -> v_{i+1}
    v: list = []
    dphi: list = []
    S: list = []
    Psi: list = []
    alpha: list = []
    for i in range(n):
        v.append(y_r if i == 0 else alpha[i - 1])
        dphi.append(blk.dphi(i, phi, z1, v[i]))
        S.append(blk.S(i, x, z1, phi))
        Psi.append(blk.Psi(i, x))
        alpha.append(blk.alpha(i, S[i], theta[i], x, Psi[i], z2[i], dphi[i]))
    lin_rates = blk.linear_rates(z1, z2, phi, v, dphi)
    deriv = ca.vertcat(*lin_rates, *blk.theta_rates(S, Psi, theta, x))
    opts = _options(model)
    fns = _Functions(blk, x, opts)
    ins, names = [s, x, y_r], ["state", "x", "y_r"]
    output = fns("output", ins, [alpha[-1]], names, ["u"])
    derivative = fns("derivative", ins, [deriv], names, ["dstate"])
    signals = fns("signals", ins, [ca.vertcat(*v), ca.vertcat(*lin_rates[lay.slice("phi")]), ca.vertcat(*S),
                                   ca.vertcat(*Psi), ca.vertcat(*alpha)], names, ["v", "dphi", "S", "Psi", "alpha"])
    # the split used by the zero-order-hold forms
    nt = lay.block("theta").size(n)
    lin, vs, th = ca.SX.sym("lin", lay.linear_size), ca.SX.sym("v", n), ca.SX.sym("theta", nt)
    lz1, lz2, lphi = _split(lin, lay)
    lin_rates_v = blk.linear_rates(lz1, lz2, lphi, [vs[i] for i in range(n)])
    linear = ca.Function("linear", [lin, vs], [ca.vertcat(*lin_rates_v)],
                         ["lin", "v"], ["dlin"], opts)
    lS = [blk.S(i, x, lz1, lphi) for i in range(n)]
    adaptive = fns("adaptive", [lin, th, x, y_r],
                   [ca.vertcat(*blk.theta_rates(lS, Psi, blk.rows([th[i] for i in range(nt)], n), x))],
                   ["lin", "theta", "x", "y_r"], ["dtheta"])
    ref_in = ca.Function("reference_input", [model.t], [model.y_r], ["t"], ["y_r"], opts)
    u, plant = _plant(model, opts)
    return Controller(model, s, x, y_r, u, output, derivative, signals, plant, linear, adaptive, lay, ref_in,
                      _projection(blk, lay, opts), fns.done())


def _projection(blk: _Blocks, lay: StateLayout, opts: dict) -> ca.Function | None:
    """state -> state with the estimates projected ([control] theta_max), None without bounds."""
    ps = ca.SX.sym("s", lay.size)
    projected = blk.project(ps, lay)
    return None if projected is None else ca.Function("project", [ps], [projected], ["state"], ["projected"], opts)


def _plant(model: Model, opts: dict) -> tuple[ca.SX, ca.Function]:
    n, x, u = model.n, model.x, ca.SX.sym("u")
    rates = [model.g[i] * (x[i + 1] if i < n - 1 else u) + model.f[i] for i in range(n)]  # eq. 1
    return u, ca.Function("plant", [x, u], [ca.vertcat(*rates)], ["x", "u"], ["dx"], opts)


def _saturation_gap(model: Model, u0):
    """sat(u0) - u0 with the spec's actuator limits (0 without limits: sat is the identity)."""
    act = model.spec.actuator
    if not act.limited:
        return 0.0
    u = u0
    if math.isfinite(act.u_max):
        u = ca.fmin(u, act.u_max)
    if math.isfinite(act.u_min):
        u = ca.fmax(u, act.u_min)
    return u - u0


def _build_variant(model: Model, design: Design, layout: StateLayout | None) -> Controller:
    """docs/designs.md: compensation "paper" | "standard" | "none" with reference "filter" | "exact"."""
    n, comp, exact = model.n, design.compensation, design.reference == "exact"
    lay = layout or StateLayout(n)
    blk = _Blocks(model, design)
    fp, cp, kp = blk.fp, blk.cp, blk.kp
    s = ca.SX.sym("s", lay.size)
    x = model.x
    r = ca.SX.sym("r", 2) if exact else ca.SX.sym("y_r")
    names = [b.name for b in lay.blocks]
    first = 1 if exact else 0  # step of filter row 0
    nf = n - first

    def chain(st, rr):
        """The causal chain over one state vector: v, filter errors, rates and alpha."""
        z1 = lay.take(st, "z", 0) if "z" in names else []
        z2 = lay.take(st, "z", 1) if "z" in names else []
        phi = lay.take(st, "phi") if comp == "paper" else []
        xi = lay.take(st, "xi") if comp == "standard" else []
        th = lay.take(st, "theta")
        v: list[Any] = []
        ferr: list[Any] = []
        comp_rates: list[Any] = []
        sadapt: list[Any] = []
        Psi: list[Any] = []
        alpha: list[Any] = []
        s_prev: Any = 0.0
        for i in range(n):
            v.append((rr[0] if exact else rr) if i == 0 else alpha[i - 1])
            if i >= first:
                row = i - first
                xc, dxc, fe = z1[row], fp.beta[i] * z2[row], z1[row] - v[i]
            else:
                xc, dxc, fe = rr[0], rr[1], 0.0
            ferr.append(fe)
            Psi.append(blk.Psi(i, x))
            extra: Any = 0.0
            if comp == "paper":
                prev = phi[i - 1] if i > 0 else 0.0
                dphi = design.compensation_rate(prev, phi[i], phi[i + 1], fe, 0.0, cp.a, cp.b, cp.c)
                comp_rates.append(dphi)
                e = si = x[i] - xc - phi[i]
                extra = dphi
            elif comp == "standard":
                e = x[i] - xc
                si = e - xi[i]
                if i > 0:
                    extra = -model.g[i - 1] * s_prev
            else:
                e = si = x[i] - xc
            N = design.network_term(si, th[i], Psi[i], kp.eps[i])
            alpha.append(design.general_law(e, si, N, dxc, extra, model.g[i], kp.k[i], blk.known(i)))
            sadapt.append(si)
            s_prev = si
        if comp == "paper":
            comp_rates.append(design.compensation_last(phi[n - 1], phi[n], cp.a, cp.c))
        elif comp == "standard":
            comp_rates = [design.standard_rate(xi[i], xi[i + 1], ferr[i + 1], model.g[i], kp.k[i])
                          for i in range(n - 1)]
            comp_rates.append(design.standard_last(xi[n - 1], _saturation_gap(model, alpha[-1]), model.g[n - 1],
                                                   kp.k[n - 1]))
        dz = []
        for row in range(nf):
            dz.extend(design.command_filter(z1[row], z2[row], v[row + first], fp.beta[row + first],
                                            fp.gamma[row + first]))
        th_rates = [design.adaptive_law(sadapt[i], Psi[i], th[i], kp.h[i], kp.eps[i], kp.sigma[i]) for i in range(n)]
        return v[first:], comp_rates, sadapt, Psi, alpha, dz + comp_rates + th_rates

    v, comp_rates, S, Psi, alpha, deriv = chain(s, r)
    opts = _options(model)
    fns = _Functions(blk, x, opts)
    ins, inames = [s, x, r], ["state", "x", "y_r"]
    output = fns("output", ins, [alpha[-1]], inames, ["u"])
    derivative = fns("derivative", ins, [ca.vertcat(*deriv)], inames, ["dstate"])
    signals = fns("signals", ins, [ca.vertcat(*v), ca.vertcat(*comp_rates), ca.vertcat(*S),
                                   ca.vertcat(*Psi), ca.vertcat(*alpha)], inames, ["v", "dphi", "S", "Psi", "alpha"])
    m = lay.linear_size
    lin, vs, rest = ca.SX.sym("lin", m), ca.SX.sym("v", nf), ca.SX.sym("rest", lay.size - m)
    # the linear block (z, and phi with the paper's compensation) with its inputs v held
    lz1 = lay.take(lin, "z", 0) if nf else []
    lz2 = lay.take(lin, "z", 1) if nf else []
    lrates = []
    for row in range(nf):
        lrates.extend(design.command_filter(lz1[row], lz2[row], vs[row], fp.beta[row + first],
                                            fp.gamma[row + first]))
    if comp == "paper":
        lphi = lay.take(lin, "phi")
        fe = ([0.0] if exact else []) + [lz1[row] - vs[row] for row in range(nf)]
        for i in range(n):
            prev = lphi[i - 1] if i > 0 else 0.0
            lrates.append(design.compensation_rate(prev, lphi[i], lphi[i + 1], fe[i], 0.0, cp.a, cp.b, cp.c))
        lrates.append(design.compensation_last(lphi[n - 1], lphi[n], cp.a, cp.c))
    linear = ca.Function("linear", [lin, vs], [ca.vertcat(*lrates) if lrates else ca.SX(0, 1)], ["lin", "v"],
                         ["dlin"], opts)
    rest_rates = ca.vertcat(*chain(ca.vertcat(lin, rest), r)[5])[m:]
    adaptive = fns("adaptive", [lin, rest, x, r], [rest_rates], ["lin", "theta", "x", "y_r"], ["dtheta"])
    out_r = ca.vertcat(model.y_r, model.dy_r) if exact else model.y_r
    ref_in = ca.Function("reference_input", [model.t], [out_r], ["t"], ["y_r"], opts)
    u, plant = _plant(model, opts)
    return Controller(model, s, x, r, u, output, derivative, signals, plant, linear, adaptive, lay, ref_in,
                      _projection(blk, lay, opts), fns.done())
