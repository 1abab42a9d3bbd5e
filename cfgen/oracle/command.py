"""The NumPy twin of [design] reference, written from docs/designs.md ("Commands"), not from the SX code.

    filter:  x_i^c = z_{i,1}, x_i^c' = beta_i z_{i,2}, filter i's input v_i (v_1 = y_r, v_i = alpha_{i-1})
    exact:   x_1^c = y_r, x_1^c' = y_r' (the input r = (y_r, y_r')); filter 1 absent, row r of z is filter r + 2

Filter i (eq. 3): z_{i,1}' = beta_i z_{i,2},  z_{i,2}' = -2 gamma_i beta_i z_{i,2} - beta_i (z_{i,1} - v_i).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class FilterTwin:
    """reference = "filter": every step's command comes out of its filter."""

    lag = 0  # steps without a filter (at the start of the chain)

    def __init__(self, ref: Any):
        self.ref, lay = ref, ref.layout
        self.rows = ref.n - self.lag
        has_z = any(b.name == "z" for b in lay.blocks)
        self._z1 = lay.slice("z", 0) if has_z else slice(0, 0)
        self._z2 = lay.slice("z", 1) if has_z else slice(0, 0)
        self.beta, self.gamma = ref.beta[self.lag:], ref.gamma[self.lag:]  # by filter row

    def split(self, r) -> tuple[float, float]:
        """(y_r, y_r') of the controller's reference input (y_r' unknown: NaN, unused)."""
        return float(r), math.nan

    def read(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(z_{r,1}, z_{r,2}) by filter row."""
        return s[self._z1], s[self._z2]

    def command(self, i: int, v_i: float, z, y_r: float, dy_r: float) -> tuple[float, float, float]:
        """(x_i^c, x_i^c', z_{i,1} - v_i) of step i (0-based)."""
        row = i - self.lag
        if row < 0:
            return y_r, dy_r, 0.0
        z1, z2 = z
        return float(z1[row]), float(self.beta[row] * z2[row]), float(z1[row] - v_i)

    def rates(self, ds: np.ndarray, s: np.ndarray, v: np.ndarray) -> None:
        """Eq. 3 for every filter into ds, v their inputs by row."""
        z1, z2 = self.read(s)
        ds[self._z1] = self.beta * z2
        ds[self._z2] = -2.0 * self.gamma * self.beta * z2 - self.beta * (z1 - v)

    def linear(self, A: np.ndarray, B: np.ndarray) -> None:
        """Eq. 3's rows of lin' = A lin + B v (v: the filters' inputs by row)."""
        lay = self.ref.layout
        for row in range(self.rows):
            z1, z2 = lay.index("z", row, 0), lay.index("z", row, 1)
            A[z1, z2] = self.beta[row]
            A[z2, z2], A[z2, z1], B[z2, row] = -2.0 * self.gamma[row] * self.beta[row], -self.beta[row], self.beta[row]

    def filter_error_column(self, i: int) -> tuple[int, int] | None:
        """(index of z_{i,1} in the state, column of v_i in B), or None where step i has no filter."""
        row = i - self.lag
        return None if row < 0 else (self.ref.layout.index("z", row, 0), row)

    def start_input(self, r) -> tuple[float, float]:
        """(y_r, x_1^c') at a consistent start: filter 1 at rest at its input, so x_1^c' = 0."""
        return float(r), 0.0

    def place_start(self, s: np.ndarray, z1: list[float]) -> None:
        """Set the filters of a consistent start: z_{i,1} = v_i (given for every step), z_{i,2} = 0."""
        s[self._z1] = z1[self.lag:]

    def reference_input(self, t: float) -> Any:
        """The controller's reference input at time t: y_r(t)."""
        return self.ref.reference(t)


class ExactTwin(FilterTwin):
    """reference = "exact": step 1 takes r = (y_r, y_r') itself; filters 2..n as with "filter"."""

    lag = 1

    def __init__(self, ref: Any):
        super().__init__(ref)
        self._dyr = ref.spec.y_r.derivative("t").numpy(["t"])  # y_r' (cfgen.spec.expr, not CasADi)

    def split(self, r) -> tuple[float, float]:
        return float(r[0]), float(r[1])

    def start_input(self, r) -> tuple[float, float]:
        return float(r[0]), float(r[1])

    def reference_input(self, t: float) -> Any:
        return np.array([self.ref.reference(t), float(self._dyr(np.float64(t)))])
