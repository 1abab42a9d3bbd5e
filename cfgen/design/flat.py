"""The input that makes the plant track y_r exactly: what any controller needs, whatever its design.

The plant is strict-feedback (eq. 1): x_i' = f_i(xbar_i) + g_i(xbar_i) x_{i+1}, x_{n+1} = u. Along
x_1(t) = y_r(t) exactly, every state is a function of t alone,

    x_1 = y_r,   x_{i+1} = (x_i' - f_i(xbar_i)) / g_i(xbar_i),   u = (x_n' - f_n(xbar_n)) / g_n(xbar_n),

each x_i' by CasADi's chain rule in t (y_r is the spec's expression). With the model error of
`cfgen robust` (f_scale s scales the unknown part: f_i -> f_model_i + s (f_i - f_model_i)), the same
recursion gives the input for that plant. If its peak exceeds the actuator's bound, no controller
tracks that plant within the bound: the limit is the plant's, not the design's (docs/robustness.md).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from cfgen.design import model
from cfgen.spec.schema import Spec


def trajectory(spec: Spec, f_scale: float = 1.0) -> ca.Function:
    """t -> (x(t), u(t)) of exact tracking, the plant's parameters at their nominal values."""
    m = model.build(spec)
    n, x, t = m.n, m.x, m.t
    states = [m.y_r]
    for i in range(n):
        along = ca.vertcat(*states, *([0.0] * (n - len(states))))  # f_i, g_i read xbar_i only
        known = 0.0 if m.f_model is None else m.f_model[i]
        f = known + f_scale * (m.f[i] - known)
        f_t, g_t = (ca.substitute(e, x, along) for e in (f, m.g[i]))
        states.append((ca.jacobian(states[i], t) - f_t) / g_t)
    return ca.Function("exact_tracking", [t], [ca.vertcat(*states[:n]), states[n]], ["t"], ["x", "u"])


def peak_input(spec: Spec, start: float, end: float, f_scale: float = 1.0, points: int = 4001) -> float:
    """The largest |u| of exact tracking over [start, end] (inf where it is not finite)."""
    fn = trajectory(spec, f_scale).map(points)
    u = np.asarray(fn(np.linspace(start, end, points))[1], dtype=float).ravel()
    return float(np.max(np.abs(u))) if np.all(np.isfinite(u)) else float("inf")
