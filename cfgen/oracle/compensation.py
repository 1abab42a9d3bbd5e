"""The NumPy twin of [design] compensation, written from docs/designs.md ("compensation = ..." and
"A consistent start"), not from the SX code. Step i's law, with e_i and s_i as each value defines them:

    alpha_i = ( -k_i e_i - N_i(s_i) + x_i^c' + extra_i - f_model_i ) / g_i

    none:      e_i = s_i = x_i - x_i^c                                   extra_i = 0
    paper:     e_i = s_i = S_i = x_i - x_i^c - phi_i                     extra_i = dphi_i (eq. 23)
    standard:  e_i = ztilde_i = x_i - x_i^c, s_i = ztilde_i - xi_i       extra_i = -g_{i-1} s_{i-1}
"""

from __future__ import annotations

from typing import Any

import numpy as np


class NoneTwin:
    """compensation = "none": no compensation signals."""

    block: str | None = None

    def __init__(self, ref: Any):
        self.ref = ref
        self._own = ref.layout.slice(self.block) if self.block else slice(0, 0)

    def read(self, s: np.ndarray) -> list[float]:
        """Its signals in the state s."""
        return s[self._own].tolist()

    def errors(self, i: int, ztilde: float, fe_i: float, own: list, s: list, g: list) -> tuple[float, float, float]:
        """(e_i, s_i, extra_i) of step i, given x_i - x_i^c, the filter error and the s_j of the steps before."""
        return ztilde, ztilde, 0.0

    def rates(self, own: list, extra: list, fe: list, alpha: list, u: float, g: list) -> np.ndarray:
        """The rates of its signals (in state order)."""
        return np.zeros(0)

    def write(self, ds: np.ndarray, rates: np.ndarray) -> None:
        """Put its rates into the state derivative ds."""
        ds[self._own] = rates

    def linear(self, A: np.ndarray, B: np.ndarray, command: Any) -> None:
        """Its rows of lin' = A lin + B v, if its signals are in the linear block."""

    def start(self, i: int, e: float, own: list) -> float:
        """A consistent start: set its signal i so that step i's compensated error is as small as it can make
        it; returns that s_i."""
        return e

    def start_law(self, i: int, e: float, net: float, dxc: float, fm: float, g: float, x: np.ndarray,
                  own: list) -> float:
        """alpha_i at a consistent start (net: N_i(s_i))."""
        return (-self.ref.k[i] * e - net + dxc - fm) / g

    def place_start(self, s: np.ndarray, own: list) -> None:
        """Write its signals of a consistent start into s."""
        if self.block:
            s[self._own] = own


class PaperTwin(NoneTwin):
    """compensation = "paper" (eq. 23): phi_1..phi_{n+1}, phi_0 = 0."""

    block = "phi"

    def dphi(self, phi: list, i: int, fe_i: float) -> float:
        """dphi_i = a (phi_{i+1} - phi_{i-1}) + b (z_{i,1} - v_i) - c phi_i."""
        r = self.ref
        below = phi[i - 1] if i > 0 else 0.0
        return r.a * (phi[i + 1] - below) + r.b * fe_i - r.c * phi[i]

    def errors(self, i: int, ztilde: float, fe_i: float, own: list, s: list, g: list) -> tuple[float, float, float]:
        S = ztilde - own[i]
        return S, S, self.dphi(own, i, fe_i)

    def rates(self, own: list, extra: list, fe: list, alpha: list, u: float, g: list) -> np.ndarray:
        n = self.ref.n
        return np.array([*extra, -self.ref.c * own[n] - self.ref.a * own[n - 1]])  # phi_{n+1}' last

    def linear(self, A: np.ndarray, B: np.ndarray, command: Any) -> None:
        r, lay, n = self.ref, self.ref.layout, self.ref.n
        for i in range(n + 1):
            p = lay.index("phi", i)
            A[p, p] = -r.c
            if i > 0:
                A[p, p - 1] = -r.a
            if i < n:
                A[p, p + 1] = r.a
                filt = command.filter_error_column(i)
                if filt is not None:  # b (z_{i,1} - v_i) of an existing filter
                    A[p, filt[0]] += r.b
                    B[p, filt[1]] -= r.b

    def start(self, i: int, e: float, own: list) -> float:
        own[i] = e  # S_i = e_i - phi_i = 0
        return 0.0

    def start_law(self, i: int, e: float, net: float, dxc: float, fm: float, g: float, x: np.ndarray,
                  own: list) -> float:
        """With S_i = 0 and the filter at its input, alpha_i g_i = x_i^c' - N_i(0) - f_model_i + dphi_i, and
        dphi_i reads phi_{i+1} = x_{i+1} - alpha_i: alpha_i (g_i + a) = rest + a x_{i+1} (i < n)."""
        r = self.ref
        below = own[i - 1] if i > 0 else 0.0
        rest = -net + dxc - r.a * below - r.c * own[i] - fm
        return (rest + r.a * x[i + 1]) / (g + r.a) if i < r.n - 1 else rest / g

    def place_start(self, s: np.ndarray, own: list) -> None:
        s[self._own] = [*own[: self.ref.n], 0.0]  # phi_{n+1} = 0


class StandardTwin(NoneTwin):
    """compensation = "standard" (Farrell et al. 2009): xi_1..xi_n."""

    block = "xi"

    def errors(self, i: int, ztilde: float, fe_i: float, own: list, s: list, g: list) -> tuple[float, float, float]:
        return ztilde, ztilde - own[i], (-g[i - 1] * s[i - 1] if i > 0 else 0.0)

    def rates(self, own: list, extra: list, fe: list, alpha: list, u: float, g: list) -> np.ndarray:
        """xi_i' = -k_i xi_i + g_i (z_{i+1,1} - v_{i+1} + xi_{i+1}); xi_n' = -k_n xi_n + g_n (u - u0)."""
        k, n = self.ref.k, self.ref.n
        out = [-k[i] * own[i] + g[i] * (fe[i + 1] + own[i + 1]) for i in range(n - 1)]
        return np.array([*out, -k[n - 1] * own[n - 1] + g[n - 1] * (u - alpha[n - 1])])

    def start(self, i: int, e: float, own: list) -> float:
        own[i] = e  # s_i = e_i - xi_i = 0, so g_{i-1} s_{i-1} = 0 too
        return 0.0
