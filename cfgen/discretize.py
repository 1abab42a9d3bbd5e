"""Sampled-data form: one sample of the controller as an SX function.

    step(state_k, x_k, y_r(k)) -> (u_k, state_{k+1})

u_k is the output at the state before the update; the state is then integrated
over one sample time dt with x and y_r held (zero-order hold). Integrators are
small functions of (derivative Function, state, x, y_r, dt) -> next state, kept
in `INTEGRATORS` so another can be added by name.
"""

from __future__ import annotations

import casadi as ca

from .controller import Controller


def euler(F: ca.Function, s, x, y_r, dt: float):
    """Forward Euler: s + dt F(s)."""
    return s + dt * F(s, x, y_r)


def rk4(F: ca.Function, s, x, y_r, dt: float):
    """Classic fourth-order Runge-Kutta with x and y_r held over the sample."""
    k1 = F(s, x, y_r)
    k2 = F(s + dt / 2 * k1, x, y_r)
    k3 = F(s + dt / 2 * k2, x, y_r)
    k4 = F(s + dt * k3, x, y_r)
    return s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


INTEGRATORS = {"euler": euler, "rk4": rk4}


def step_function(ctrl: Controller, dt: float, integrator: str) -> ca.Function:
    """The SX Function (state, x, y_r) -> (u, next state) for one sample of length dt."""
    s, x, y_r = ctrl.state, ctrl.x, ctrl.y_r
    u = ctrl.output(s, x, y_r)
    nxt = INTEGRATORS[integrator](ctrl.derivative, s, x, y_r, dt)
    return ca.Function("step", [s, x, y_r], [u, nxt], ["state", "x", "y_r"], ["u", "next"], {"cse": True})
