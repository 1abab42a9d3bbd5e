"""The NumPy twin of [design] network, written from docs/designs.md ("RBF network", "Network term N_i
and adaptive law", "Projection"), not from the SX code. On xbar_i = (x_1..x_i), centers mu_j, widths w_k:

    xi_ij = exp(-sum_{k<=i} (x_k - mu_jk)^2 / w_k^2),  Psi_i = sum_j xi_ij^2
    norm:     N_i(s) = s theta_i Psi_i / (2 eps_i^2) + s/2,  theta_i' = h_i s^2 Psi_i / (2 eps_i^2) - sigma_i theta_i,
              projected theta_i <- min(theta_i, theta_max_i)
    weights:  N_i(s) = theta_i . phi_i + s/2, phi_i = (xi_i1..xi_iN, 1),  theta_i' = h_i s phi_i - sigma_i theta_i,
              projected into the ball |theta_i| <= theta_max_i
"""

from __future__ import annotations

from typing import Any

import numpy as np


class NormTwin:
    """network = "norm": a scalar estimate per step, the feature Psi_i."""

    def __init__(self, ref: Any):
        sp, n = ref.spec, ref.n
        self.ref, self.n = ref, n
        self.mu = np.array(sp.rbf.centers, dtype=float).reshape(sp.rbf.nodes, n)  # step i: its first i columns
        w = sp.rbf.widths if sp.rbf.widths is not None else (sp.rbf.width,) * n
        self.w2 = np.array(w, dtype=float) ** 2
        self.cols = sp.rbf.nodes + 1
        self.inv_2eps2 = 1.0 / (2.0 * np.array(sp.control.eps, dtype=float) ** 2)  # 1/(2 eps_i^2)

    def scaled(self, x: np.ndarray) -> np.ndarray:
        """(N, n): column i-1 holds sum_{k<=i} (x_k - mu_jk)^2 / w_k^2 for every node j."""
        return np.cumsum((x - self.mu) ** 2 / self.w2, axis=1)

    def nodes(self, x) -> np.ndarray:
        """(n, N+1): row i-1 is phi_i = (xi_i1, ..., xi_iN, 1) (bias node last)."""
        xi = np.exp(-self.scaled(np.asarray(x, dtype=float).reshape(self.n))).T
        return np.hstack([xi, np.ones((self.n, 1))])

    def features(self, x: np.ndarray) -> dict[str, Any]:
        """What the laws read at x: Psi (n), and the nodes (None here)."""
        return {"Psi": np.exp(-2.0 * self.scaled(x)).sum(axis=0), "nodes": None}

    def rows(self, theta: np.ndarray) -> np.ndarray:
        """The estimates, one entry per step."""
        return theta

    def term(self, i: int, s: float, theta: np.ndarray, feat: dict) -> float:
        """N_i(s)."""
        return float(s * theta[i] * feat["Psi"][i] * self.inv_2eps2[i] + 0.5 * s)

    def rates(self, S: np.ndarray, theta: np.ndarray, feat: dict) -> np.ndarray:
        """theta', flat."""
        r = self.ref
        return r.h * S * S * feat["Psi"] * self.inv_2eps2 - r.sigma * theta

    def project(self, theta: np.ndarray, bound: np.ndarray) -> np.ndarray:
        """The projected estimates (C fmin: a NaN gives theta_max)."""
        return np.fmin(theta, bound)


class WeightsTwin(NormTwin):
    """network = "weights": theta_i in R^{N+1} on the nodes phi_i."""

    def features(self, x: np.ndarray) -> dict[str, Any]:
        return {"Psi": np.exp(-2.0 * self.scaled(x)).sum(axis=0), "nodes": self.nodes(x)}

    def rows(self, theta: np.ndarray) -> np.ndarray:
        return theta.reshape(self.n, self.cols)

    def term(self, i: int, s: float, theta: np.ndarray, feat: dict) -> float:
        return float(theta[i] @ feat["nodes"][i] + 0.5 * s)

    def rates(self, S: np.ndarray, theta: np.ndarray, feat: dict) -> np.ndarray:
        r = self.ref
        return ((r.h * S)[:, None] * feat["nodes"] - r.sigma[:, None] * self.rows(theta)).reshape(-1)

    def project(self, theta: np.ndarray, bound: np.ndarray) -> np.ndarray:
        rows = self.rows(theta).copy()
        for i in range(self.n):
            norm = float(np.sqrt(np.dot(rows[i], rows[i])))
            if norm > bound[i]:
                rows[i] *= bound[i] / norm
        return rows.reshape(-1)
