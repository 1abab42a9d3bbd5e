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
    alpha_i = (-k_i S_i - S_i theta_i Psi_i / (2 eps_i^2) - S_i/2 + beta_i z_{i,2} + dphi_i) / g_i
    u = alpha_n
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from .layout import StateLayout
from .model import Model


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
        for xk, mk in zip(xbar, mu):
            d2 = d2 + (xk - (mk if isinstance(mk, ca.SX) else float(mk))) ** 2  # SX: cfgen.parametric
        total = total + ca.exp(-2.0 / width**2 * d2)
    return total


def _scaled_distances(xbar, centers, widths):
    """sum_k (x_k - mu_jk)^2 / w_k^2 per center j."""
    out = []
    for mu in centers:
        d2 = 0
        for xk, mk, wk in zip(xbar, mu, widths, strict=True):
            d2 = d2 + (xk - float(mk)) ** 2 / float(wk) ** 2
        out.append(d2)
    return out


def rbf_nodes(xbar, centers, widths):
    """docs/designs.md: phi_i = (xi_i1, ..., xi_iN, 1), xi_ij = exp(-sum_k (x_k - mu_jk)^2 / w_k^2)."""
    return [ca.exp(-d2) for d2 in _scaled_distances(xbar, centers, widths)] + [1.0]


def weights_term(S, theta, phi):
    """docs/designs.md, network = "weights": N_i(S) = theta_i^T phi_i + S/2."""
    return sum(t * p for t, p in zip(theta, phi, strict=True)) + S / 2.0


def weights_law(S, phi, theta, h, sigma):
    """docs/designs.md: theta_i' = h_i S phi_i - sigma_i theta_i (a vector)."""
    return [h * S * p - sigma * t for p, t in zip(phi, theta, strict=True)]


def network_law(S, N, z2, dphi, g, k, beta):
    """Eq. 14 with a network term N_i(S): alpha_i = (-k_i S - N_i(S) + beta_i z_{i,2} + dphi_i) / g_i."""
    return (-k * S - N + beta * z2 + dphi) / g


def projection_norm(theta, theta_max):
    """docs/designs.md: theta_i <- min(theta_i, theta_max_i)."""
    return [ca.fmin(theta[0], theta_max)]


def projection_ball(theta, theta_max):
    """docs/designs.md: theta_i <- theta_i min(1, theta_max_i / |theta_i|), as theta_max / max(|theta|, theta_max)."""
    norm = ca.sqrt(sum(t * t for t in theta))
    scale = theta_max / ca.fmax(norm, theta_max)
    return [t * scale for t in theta]


def virtual_law(S, theta, Psi, z2, dphi, g, k, eps, beta):
    """Eq. 14 (and 19 for i = n): alpha_i, with z_{i,1}' = beta_i z_{i,2} from the filter."""
    return (-k * S - S * theta * Psi / (2.0 * eps**2) - S / 2.0 + beta * z2 + dphi) / g


def adaptive_law(S, Psi, theta, h, eps, sigma):
    """Eq. 16: theta_i' = h_i S_i^2 Psi_i / (2 eps_i^2) - sigma_i theta_i."""
    return h * S**2 * Psi / (2.0 * eps**2) - sigma * theta


@dataclass(frozen=True)
class Design:
    """One choice of each block; the paper's design is `PAPER`."""

    command_filter: Callable = command_filter
    compensation_rate: Callable = compensation_rate
    compensation_last: Callable = compensation_last
    rbf_energy: Callable = rbf_energy
    virtual_law: Callable = virtual_law
    adaptive_law: Callable = adaptive_law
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
    y_r: ca.SX
    u: ca.SX  # symbol for the plant input
    output: ca.Function  # (state, x, y_r) -> u
    derivative: ca.Function  # (state, x, y_r) -> state'
    signals: ca.Function  # (state, x, y_r) -> (v, dphi, S, Psi, alpha): for inspection and tests
    plant: ca.Function  # (x, u) -> x'
    # The same derivative split for the sampled-data forms: with the filter inputs v held, the
    # filters and the compensation are one linear block in lin = state[0 : 3n+1] = (z, phi).
    linear: ca.Function  # (lin, v) -> lin'            eq. 3, 23
    adaptive: ca.Function  # (lin, theta, x) -> theta'  eq. 16
    layout: StateLayout
    project: ca.Function | None = None  # state -> state with the estimates projected (None: no bound)

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def nw(self) -> int:
        return self.layout.size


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

    def Psi(self, i, x):  # Lemma 1, on xbar_i = (x_1..x_i)
        return self.d.rbf_energy([x[k] for k in range(i + 1)], self.centers[:, : i + 1], self.widths(i))

    def phi(self, i, x):  # network = "weights": the nodes and the bias node of step i
        return self.d.rbf_nodes([x[k] for k in range(i + 1)], self.centers[:, : i + 1],
                                tuple(self.rb.width_of(k) for k in range(i + 1)))

    def theta_rates(self, S, Psi, theta, x=None):  # eq. 16, or the weights law on theta rows
        kp = self.kp
        if self.weights:
            return [r for i in range(len(S))
                    for r in self.d.weights_law(S[i], self.phi(i, x), theta[i], kp.h[i], kp.sigma[i])]
        return [self.d.adaptive_law(S[i], Psi[i], theta[i], kp.h[i], kp.eps[i], kp.sigma[i])
                for i in range(len(S))]

    @property
    def weights(self) -> bool:
        return self.m.spec.network == "weights"

    def alpha(self, i, S, theta, x, Psi, z2, dphi):
        """alpha_i (eq. 14) with the spec's network term."""
        g, k, beta = self.m.g[i], self.kp.k[i], self.fp.beta[i]
        if self.weights:
            return self.d.network_law(S, self.d.weights_term(S, theta, self.phi(i, x)), z2, dphi, g, k, beta)
        return self.d.virtual_law(S, theta, Psi, z2, dphi, g, k, self.kp.eps[i], beta)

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
    build of cfgen.parametric, one compiled loop for every candidate of `cfgen tune`) leaves them free."""
    sp = model.spec
    values = (*sp.filter.beta, *sp.filter.gamma, sp.compensation.a, sp.compensation.b, sp.compensation.c,
              *sp.control.k, *sp.control.eps, *sp.control.sigma, *sp.control.h, sp.rbf.width)
    return {"cse": True, "allow_free": True} if any(isinstance(v, ca.SX) for v in values) else {"cse": True}


def build(model: Model, design: Design = PAPER, layout: StateLayout | None = None) -> Controller:
    """Assemble the controller of order n from the blocks of `design`, its state in `layout`
    (default: the paper's)."""
    n = model.n
    lay = layout or StateLayout(n)
    blk = _Blocks(model, design)
    s = ca.SX.sym("s", lay.size)
    x, y_r = model.x, ca.SX.sym("y_r")
    z1, z2, phi = _split(s, lay)
    theta = blk.rows(lay.take(s, "theta"), n)
    # the causal chain, i = 1..n: v_i -> dphi_i -> alpha_i -> v_{i+1}
    v, dphi, S, Psi, alpha = [], [], [], [], []
    for i in range(n):
        v.append(y_r if i == 0 else alpha[i - 1])
        dphi.append(blk.dphi(i, phi, z1, v[i]))
        S.append(blk.S(i, x, z1, phi))
        Psi.append(blk.Psi(i, x))
        alpha.append(blk.alpha(i, S[i], theta[i], x, Psi[i], z2[i], dphi[i]))
    lin_rates = blk.linear_rates(z1, z2, phi, v, dphi)
    deriv = ca.vertcat(*lin_rates, *blk.theta_rates(S, Psi, theta, x))
    opts = _options(model)
    ins, names = [s, x, y_r], ["state", "x", "y_r"]
    output = ca.Function("output", ins, [alpha[-1]], names, ["u"], opts)
    derivative = ca.Function("derivative", ins, [deriv], names, ["dstate"], opts)
    signals = ca.Function("signals", ins, [ca.vertcat(*v), ca.vertcat(*lin_rates[lay.slice("phi")]), ca.vertcat(*S),
                                           ca.vertcat(*Psi), ca.vertcat(*alpha)],
                          names, ["v", "dphi", "S", "Psi", "alpha"], opts)
    # the split used by the zero-order-hold forms
    nt = lay.block("theta").size(n)
    lin, vs, th = ca.SX.sym("lin", lay.linear_size), ca.SX.sym("v", n), ca.SX.sym("theta", nt)
    lz1, lz2, lphi = _split(lin, lay)
    linear = ca.Function("linear", [lin, vs], [ca.vertcat(*blk.linear_rates(lz1, lz2, lphi, [vs[i] for i in range(n)]))],
                         ["lin", "v"], ["dlin"], opts)
    lS = [blk.S(i, x, lz1, lphi) for i in range(n)]
    adaptive = ca.Function("adaptive", [lin, th, x],
                           [ca.vertcat(*blk.theta_rates(lS, Psi, blk.rows([th[i] for i in range(nt)], n), x))],
                           ["lin", "theta", "x"], ["dtheta"], opts)
    u = ca.SX.sym("u")
    rates = [model.g[i] * (x[i + 1] if i < n - 1 else u) + model.f[i] for i in range(n)]  # eq. 1
    plant = ca.Function("plant", [x, u], [ca.vertcat(*rates)], ["x", "u"], ["dx"], opts)
    ps = ca.SX.sym("s", lay.size)
    projected = blk.project(ps, lay)
    project = None if projected is None else ca.Function("project", [ps], [projected], ["state"], ["projected"], opts)
    return Controller(model, s, x, y_r, u, output, derivative, signals, plant, linear, adaptive, lay, project)
