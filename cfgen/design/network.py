"""[design] network, in SX: the RBF features, the network term N_i(s), the estimates' law and their
projection (docs/designs.md, "Network term N_i and adaptive law", "Projection").

One strategy class per value, bound to a model and its state layout by the assembler
(cfgen.design.controller). The laws read the features as the symbols `psi` and `values` holds what
they stand for, so that a kernel can take them as an input computed once per call (cfgen.codegen.rbf).

    norm:     N_i(s) = s theta_i Psi_i / (2 eps_i^2) + s/2,  theta_i' = h_i s^2 Psi_i / (2 eps_i^2) - sigma_i theta_i
    weights:  N_i(s) = theta_i^T phi_i + s/2,                theta_i' = h_i s phi_i - sigma_i theta_i
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np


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


class Norm:
    """network = "norm" (the paper's): one scalar estimate per step, the feature Psi_i (Lemma 1)."""

    kind: str | None = "energy"  # the features cfgen.codegen.rbf knows how to compute (None: only the direct formulas)

    def __init__(self, model: Any, layout: Any, center_map: Callable | None = None):
        sp = model.spec
        self.model, self.layout, self.kp, self.rb = model, layout, sp.control, sp.rbf
        self.centers = np.asarray(self.rb.centers, dtype=float)
        self.center_map = center_map  # centers -> their SX values (cfgen.tune.parametric maps node indices)
        self.psi = ca.SX.sym("psi", model.n * self.features_per_step)
        self.values: dict[int, list] = {}  # step -> the values of its psi symbols
        self._d2_x: Any = None  # the x of the partial sums _d2[k][j] = |xbar_{k+1} - mu_j|^2 (_energy)
        self._d2: list[Any] = []  # SX column vectors over the nodes

    @property
    def features_per_step(self) -> int:
        return 1

    @property
    def standard(self) -> bool:
        """The features are this module's (cfgen.codegen.rbf may evaluate them its own way)."""
        return self.kind is not None and self.center_map is None

    # -- features ---------------------------------------------------------------------------
    def widths(self, i: int):
        """The width argument of step i: the scalar w, or (w_1..w_i) when given per state."""
        return self.rb.width if self.rb.widths is None else tuple(self.rb.widths[: i + 1])

    def _centers(self, i: int):
        """The centers' first i + 1 coordinates (mapped by center_map, if any)."""
        c = self.centers[:, : i + 1]
        return c if self.center_map is None else self.center_map(c)

    def _energy(self, i: int, x):
        """Psi_i's expression (Lemma 1). With this module's formula and one width, the partial sums
        |xbar_k - mu_j|^2 are shared across i (built once for all i, not n(n+1)/2 times; the C is
        the same: CasADi's cse merged them already)."""
        if self.center_map is not None or self.rb.widths is not None or isinstance(self.rb.width, ca.SX):
            return rbf_energy([x[k] for k in range(i + 1)], self._centers(i), self.widths(i))
        if self._d2_x is not x:
            self._d2_x, self._d2 = x, []
        while len(self._d2) <= i:  # one SX vector over the nodes per coordinate (the same scalar graph)
            k = len(self._d2)
            prev = self._d2[-1] if self._d2 else 0
            self._d2.append(prev + (x[k] - ca.DM(self.centers[:, k])) ** 2)
        return ca.sum1(ca.exp(-2.0 / self.rb.width**2 * self._d2[i]))

    def energy(self, i: int, x):
        """Psi_i on xbar_i = (x_1..x_i): the symbol psi[i], its value built once (x is the model's x)."""
        if i not in self.values:
            self.values[i] = [self._energy(i, x)]
        return self.psi[i]

    def features(self, x) -> ca.SX:
        """The values of the psi symbols, in x (every step's, in the order of psi)."""
        for i in range(self.model.n):  # any not asked for yet
            self.step_features(i, x)
        return ca.vertcat(*[v for i in range(self.model.n) for v in self.values[i]])

    def step_features(self, i: int, x) -> None:
        """Build step i's feature values (into `values`)."""
        self.energy(i, x)

    # -- estimates --------------------------------------------------------------------------
    def read(self, st) -> list:
        """theta as one entry per step (here a scalar)."""
        return self.rows(self.layout.take(st, "theta"))

    def rows(self, theta: list) -> list:
        return list(theta)

    def term(self, s, theta, i: int):
        """N_i(s) = s theta_i Psi_i / (2 eps_i^2) + s/2 (eq. 14)."""
        return s * theta * self.energy(i, self.model.x) / (2.0 * self.kp.eps[i] ** 2) + s / 2.0

    def less(self, lhs, s, theta, i: int):
        """lhs - N_i(s), its terms subtracted one by one (eq. 14 as written)."""
        return lhs - s * theta * self.energy(i, self.model.x) / (2.0 * self.kp.eps[i] ** 2) - s / 2.0

    def rates(self, S: list, theta: list) -> list:
        """Eq. 16: theta_i' = h_i S_i^2 Psi_i / (2 eps_i^2) - sigma_i theta_i, flat."""
        kp = self.kp
        return [kp.h[i] * S[i] ** 2 * self.energy(i, self.model.x) / (2.0 * kp.eps[i] ** 2) - kp.sigma[i] * theta[i]
                for i in range(len(S))]

    def entries(self, row) -> list:
        """One step's estimate as a list of reals."""
        return [row]

    def project_row(self, row, bound) -> list:
        """docs/designs.md: theta_i <- min(theta_i, theta_max_i)."""
        return [ca.fmin(row, bound)]

    def project(self, s, lay: Any):
        """The state with the estimates projected (docs/designs.md), or None without bounds."""
        bounds = self.kp.theta_bounds(lay.n)
        if all(b == float("inf") for b in bounds):
            return None
        out: list = []
        for i, row in enumerate(self.read(s)):
            out += self.entries(row) if bounds[i] == float("inf") else self.project_row(row, bounds[i])
        sl = lay.slice("theta")
        return ca.vertcat(s[:sl.start], *out, s[sl.stop:])


class Weights(Norm):
    """network = "weights": theta_i in R^{N+1}, the nodes phi_i = (xi_i1, ..., xi_iN, 1) (docs/designs.md)."""

    kind = "nodes"

    @property
    def features_per_step(self) -> int:
        return self.rb.nodes

    def energy(self, i: int, x):
        """Psi_i, for the signals only (the laws read the nodes)."""
        return self._energy(i, x)

    def nodes(self, i: int, x) -> list:
        """phi_i: the nodes (symbols psi[i N + j]) and the bias node of step i."""
        nodes = rbf_nodes([x[k] for k in range(i + 1)], self._centers(i),
                          tuple(self.rb.width_of(k) for k in range(i + 1)))
        N = self.rb.nodes
        self.values.setdefault(i, nodes[:N])
        return [self.psi[i * N + j] for j in range(N)] + list(nodes[N:])

    def step_features(self, i: int, x) -> None:
        self.nodes(i, x)

    def rows(self, theta: list) -> list:
        c = self.rb.nodes + 1
        return [list(theta[i * c:(i + 1) * c]) for i in range(self.model.n)]

    def term(self, s, theta, i: int):
        """N_i(s) = theta_i^T phi_i + s/2."""
        return sum(t * p for t, p in zip(theta, self.nodes(i, self.model.x), strict=True)) + s / 2.0

    def less(self, lhs, s, theta, i: int):
        return lhs - self.term(s, theta, i)

    def rates(self, S: list, theta: list) -> list:
        """theta_i' = h_i S_i phi_i - sigma_i theta_i (a vector per step), flat."""
        kp, x = self.kp, self.model.x
        return [kp.h[i] * S[i] * p - kp.sigma[i] * t for i in range(len(S))
                for p, t in zip(self.nodes(i, x), theta[i], strict=True)]

    def entries(self, row) -> list:
        return list(row)

    def project_row(self, row, bound) -> list:
        """docs/designs.md: theta_i <- theta_i min(1, theta_max_i / |theta_i|), computed as
        theta_max / max(|theta|, theta_max)."""
        norm = ca.sqrt(sum(t * t for t in row))
        scale = bound / ca.fmax(norm, bound)
        return [t * scale for t in row]
