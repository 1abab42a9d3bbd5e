"""[design] compensation, in SX: the errors of each step, the term it adds to alpha_i and the rates of
its state (docs/designs.md, "compensation = ...").

One strategy class per value, bound to a model and its state layout by the assembler
(cfgen.design.controller). For step i of the chain `c` (a `controller.Chain`: c.x, c.xc, c.dxc, c.fe,
c.s, c.alpha so far, c.own = this strategy's view of the state) `step` gives (e_i, s_i, extra_i) of

    alpha_i = ( -k_i e_i - N_i(s_i) + x_i^c' + extra_i - f_model_i ) / g_i

and `rates` the rates of its state block once the chain is complete.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca


class NoCompensation:
    """compensation = "none": S_i = x_i - x_i^c, nothing added, no state."""

    block: str | None = None  # the state block it owns
    # its equations in the generated C's comments (templates/controller.c.j2 and .h.j2): the error and
    # alpha_i of step i, its state's rates, what NAME_init_at starts it at, and how it takes the clamp
    chain_doc: tuple[str, ...] = ("S_i     = x_i - x_i^c",
                                  "alpha_i = (-k_i S_i - N_i(S_i) + x_i^c') / g_i(xbar_i),  u = alpha_n")
    rates_doc: tuple[str, ...] = ()
    start_doc = "no compensation signal (S_i = x_i - x_i^c)"
    saturation_doc: tuple[str, ...] = ()  # (): its state's update does not see the clamp

    def __init__(self, model: Any, layout: Any):
        self.model, self.layout, self.cp, self.k = model, layout, model.spec.compensation, model.spec.control.k

    def read(self, st) -> list:
        """Its state's entries in a state vector."""
        return self.layout.take(st, self.block) if self.block else []

    def step(self, c, i: int) -> tuple[Any, Any, Any]:
        """(e_i, s_i, extra_i) of step i (0-based)."""
        e = c.x[i] - c.xc[i]
        return e, e, 0.0

    def numerator(self, net, c, i: int):
        """-k_i e_i - N_i(s_i), as the network writes it out (eq. 14's terms one by one)."""
        return net.less(-self.k[i] * c.e[i], c.s[i], c.theta[i], i)

    def rates(self, c) -> list:
        """The rates of its state block, in layout order."""
        return []

    def linear_rates(self, own, fe) -> list:
        """Its rows of the linear block (own: its state in lin; fe: the filter errors z_{i,1} - v_i)."""
        return []


class Paper(NoCompensation):
    """compensation = "paper" (eq. 23): phi_1..phi_{n+1}, S_i = x_i - x_i^c - phi_i, extra_i = dphi_i."""

    block = "phi"
    chain_doc = ("dphi_i  = a phi_{i+1} + b (z_{i,1} - v_i) - a phi_{i-1} - c phi_i  (phi_0 = 0) eq. 23",
                 "S_i     = x_i - x_i^c - phi_i",
                 "alpha_i = (-k_i S_i - N_i(S_i) + x_i^c' + dphi_i) / g_i(xbar_i),  u = alpha_n")
    rates_doc = ("phi_i' = dphi_i,  phi_{n+1}' = -c phi_{n+1} - a phi_n                          eq. 23",)
    start_doc = "phi_i = x_i - z_{i,1}, so that S_i = 0\n * (eq. 23; phi_{n+1} = 0)"

    def rate(self, phi, i: int, fe):
        """Eq. 23, row i (0-based): dphi_i = a phi_{i+1} + b (z_{i,1} - v_i) - a phi_{i-1} - c phi_i, phi_0 = 0."""
        a, b, c = self.cp.a, self.cp.b, self.cp.c
        prev = phi[i - 1] if i > 0 else 0.0
        return a * phi[i + 1] + b * fe - a * prev - c * phi[i]

    def last(self, phi):
        """Eq. 23, last row: phi_{n+1}' = -c phi_{n+1} - a phi_n."""
        n = len(phi) - 1
        return -self.cp.c * phi[n] - self.cp.a * phi[n - 1]

    def step(self, c, i: int) -> tuple[Any, Any, Any]:
        dphi = self.rate(c.own, i, c.fe[i])
        S = c.x[i] - c.xc[i] - c.own[i]
        return S, S, dphi

    def rates(self, c) -> list:
        return [*c.extra, self.last(c.own)]

    def linear_rates(self, own, fe) -> list:
        return [*(self.rate(own, i, fe[i]) for i in range(len(fe))), self.last(own)]


class Standard(NoCompensation):
    """compensation = "standard" (Farrell et al. 2009): xi_1..xi_n, s_i = x_i - x_i^c - xi_i,
    extra_i = -g_{i-1} s_{i-1}; xi is outside the linear block."""

    block = "xi"
    chain_doc = ("ztilde_i = x_i - x_i^c,  s_i = ztilde_i - xi_i                                Farrell et al. 2009",
                 "alpha_i = (-k_i ztilde_i - N_i(s_i) + x_i^c' - g_{i-1} s_{i-1}) / g_i(xbar_i),  u0 = alpha_n")
    rates_doc = ("xi_i' = -k_i xi_i + g_i (z_{i+1,1} - v_{i+1}) + g_i xi_{i+1},  "
                 "xi_n' = -k_n xi_n + g_n (sat(u0) - u0)",)
    start_doc = "xi_i = x_i - x_i^c, so that the\n * compensated error s_i = 0"
    saturation_doc = ("unclamped u, except xi_n, which absorbs the clamped part: xi_n' = -k_n xi_n + g_n (u - u0)",
                      "(standard compensation: no adaptation windup), and set u_last = u.")

    def step(self, c, i: int) -> tuple[Any, Any, Any]:
        e = c.x[i] - c.xc[i]
        return e, e - c.own[i], (-self.model.g[i - 1] * c.s[i - 1] if i > 0 else 0.0)

    def numerator(self, net, c, i: int):
        """-k_i ztilde_i - N_i(s_i), N_i one term."""
        return -self.k[i] * c.e[i] - net.term(c.s[i], c.theta[i], i)

    def rates(self, c) -> list:
        """xi_i' = -k_i xi_i + g_i (z_{i+1,1} - v_{i+1}) + g_i xi_{i+1}; xi_n' = -k_n xi_n + g_n (sat(u0) - u0)."""
        xi, g, k, n = c.own, self.model.g, self.k, self.model.n
        out = [-k[i] * xi[i] + g[i] * c.fe[i + 1] + g[i] * xi[i + 1] for i in range(n - 1)]
        return [*out, -k[n - 1] * xi[n - 1] + g[n - 1] * self.saturation_gap(c.alpha[-1])]

    def saturation_gap(self, u0):
        """sat(u0) - u0 with the spec's actuator limits (0 without limits: sat is the identity)."""
        act = self.model.spec.actuator
        if not act.limited:
            return 0.0
        u = u0
        if math.isfinite(act.u_max):
            u = ca.fmin(u, act.u_max)
        if math.isfinite(act.u_min):
            u = ca.fmax(u, act.u_min)
        return u - u0
