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
    """Lemma 1: Psi = xi^T xi = sum_j exp(-2 |xbar - mu_j|^2 / w^2), centers: (N, i) array."""
    total = 0
    for mu in centers:
        d2 = 0
        for xk, mk in zip(xbar, mu):
            d2 = d2 + (xk - (mk if isinstance(mk, ca.SX) else float(mk))) ** 2  # SX: cfgen.parametric
        total = total + ca.exp(-2.0 / width**2 * d2)
    return total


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

    def Psi(self, i, x):  # Lemma 1, on xbar_i = (x_1..x_i)
        return self.d.rbf_energy([x[k] for k in range(i + 1)], self.centers[:, : i + 1], self.rb.width)

    def theta_rates(self, S, Psi, theta):  # eq. 16
        kp = self.kp
        return [self.d.adaptive_law(S[i], Psi[i], theta[i], kp.h[i], kp.eps[i], kp.sigma[i])
                for i in range(len(S))]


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
    theta = lay.take(s, "theta")
    # the causal chain, i = 1..n: v_i -> dphi_i -> alpha_i -> v_{i+1}
    v, dphi, S, Psi, alpha = [], [], [], [], []
    for i in range(n):
        v.append(y_r if i == 0 else alpha[i - 1])
        dphi.append(blk.dphi(i, phi, z1, v[i]))
        S.append(blk.S(i, x, z1, phi))
        Psi.append(blk.Psi(i, x))
        alpha.append(design.virtual_law(S[i], theta[i], Psi[i], z2[i], dphi[i], model.g[i],
                                        blk.kp.k[i], blk.kp.eps[i], blk.fp.beta[i]))
    lin_rates = blk.linear_rates(z1, z2, phi, v, dphi)
    deriv = ca.vertcat(*lin_rates, *blk.theta_rates(S, Psi, theta))
    opts = _options(model)
    ins, names = [s, x, y_r], ["state", "x", "y_r"]
    output = ca.Function("output", ins, [alpha[-1]], names, ["u"], opts)
    derivative = ca.Function("derivative", ins, [deriv], names, ["dstate"], opts)
    signals = ca.Function("signals", ins, [ca.vertcat(*v), ca.vertcat(*lin_rates[lay.slice("phi")]), ca.vertcat(*S),
                                           ca.vertcat(*Psi), ca.vertcat(*alpha)],
                          names, ["v", "dphi", "S", "Psi", "alpha"], opts)
    # the split used by the zero-order-hold forms
    lin, vs, th = ca.SX.sym("lin", lay.linear_size), ca.SX.sym("v", n), ca.SX.sym("theta", n)
    lz1, lz2, lphi = _split(lin, lay)
    linear = ca.Function("linear", [lin, vs], [ca.vertcat(*blk.linear_rates(lz1, lz2, lphi, [vs[i] for i in range(n)]))],
                         ["lin", "v"], ["dlin"], opts)
    lS = [blk.S(i, x, lz1, lphi) for i in range(n)]
    adaptive = ca.Function("adaptive", [lin, th, x], [ca.vertcat(*blk.theta_rates(lS, Psi, [th[i] for i in range(n)]))],
                           ["lin", "theta", "x"], ["dtheta"], opts)
    u = ca.SX.sym("u")
    rates = [model.g[i] * (x[i + 1] if i < n - 1 else u) + model.f[i] for i in range(n)]  # eq. 1
    plant = ca.Function("plant", [x, u], [ca.vertcat(*rates)], ["x", "u"], ["dx"], opts)
    return Controller(model, s, x, y_r, u, output, derivative, signals, plant, linear, adaptive, lay)
