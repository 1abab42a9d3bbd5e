"""The limits of a spec: the accepted range of every number, and the generation budget.

One table (RANGES) holds every numeric key's range; `spec.py` checks each value against it as
it reads the spec (a SpecError names the key), and docs/limits.md documents it (a test keeps the
two in step). The budget refuses, before anything is built, a spec whose generation would take
minutes and whose C a compiler would hardly finish.
"""

from __future__ import annotations

from dataclasses import dataclass

from cfgen.core.errors import SpecError
from cfgen.core.numbers import fmt


@dataclass(frozen=True)
class Range:
    """Accepted values of one number: lo <= v <= hi (of |v| when `magnitude`), or exactly 0 when `zero`."""

    lo: float
    hi: float
    magnitude: bool = False  # the bounds apply to |v|; v may have either sign
    zero: bool = False  # 0 is accepted besides [lo, hi]

    def check(self, v: float, where: str, index: int | None = None) -> None:
        a = abs(v) if self.magnitude else v
        if (self.zero and v == 0) or self.lo <= a <= self.hi:
            return
        at = f" (index {index})" if index is not None else ""
        what = "|value|" if self.magnitude else "value"
        lo = f"0 or {self.lo:g}" if self.zero else f"{self.lo:g}"
        raise SpecError(where, f"{what} must be in [{lo}, {self.hi:g}], got {fmt(v)}{at} (cfgen's accepted range)")


# Every number of a spec and its accepted range, in one place (docs/limits.md says why). The
# ranges are physically generous, and small enough that no product cfgen forms from them
# (2 beta gamma, dt beta gamma, 2/width^2, h/(2 eps^2), the ZOH matrices, the dt limit) overflows
# or underflows a float: every such product stays far inside [1.2e-38, 3.4e38].
RANGES: dict[str, Range] = {
    "filter.beta": Range(1e-6, 1e7),
    "filter.gamma": Range(1e-6, 1e7),
    "compensation.a": Range(-1e9, 1e9),
    "compensation.b": Range(-1e9, 1e9),
    "compensation.c": Range(1e-9, 1e9),
    "control.k": Range(1e-12, 1e9),
    "control.eps": Range(1e-9, 1e9, magnitude=True),
    "control.sigma": Range(0.0, 1e9),
    "control.h": Range(1e-12, 1e9),
    "control.theta_max": Range(1e-9, 1e9),
    "rbf.width": Range(1e-6, 1e6),
    "rbf.range": Range(-1e6, 1e6),
    "rbf.centers": Range(-1e6, 1e6),
    "initial.x": Range(-1e9, 1e9),
    "initial.z": Range(-1e9, 1e9),
    "initial.phi": Range(-1e9, 1e9),
    "initial.theta": Range(-1e9, 1e9),
    "codegen.dt": Range(1e-7, 10.0),
    "actuator.u_min": Range(-1e12, 1e12),
    "actuator.u_max": Range(-1e12, 1e12),
    "guard.g_floor": Range(1e-30, 1e6, zero=True),
    "guard.x_min": Range(-1e12, 1e12),
    "guard.x_max": Range(-1e12, 1e12),
    "guard.u_abs_max": Range(1e-12, 1e15),
    # plant parameters and the uncertainty of the plant (simulation only: never seen by the controller)
    "plant.parameters": Range(-1e9, 1e9),
    "uncertainty.f_scale": Range(0.0, 100.0),
    "uncertainty.noise": Range(0.0, 1e6),
    "uncertainty.x0_offset": Range(0.0, 1e9),
    "uncertainty.scale": Range(1e-12, 1e6),
    "uncertainty.tolerance": Range(1e-6, 10.0),
}
MAX_RESTART_AFTER = 10**9  # [guard] restart_after: refused samples in a row (the C struct counts them)
MAX_DELAY = 100  # [uncertainty] delay: samples of delay on u, at most
# The generation budget: the RBF sums (n*N*(n+1)/2 Gaussian terms, step i sums over x_1..x_i for
# each of N nodes) times the integrator's cost. Measured (benchmarks/results/budget.md): per
# estimated operation 0.1-0.2 ms of generation, 50 bytes of C and about 1 ms of gcc -O2, growing
# faster than linearly with size (order 32, 1,000 nodes, rk4: 243 s and 742 MB to generate, its C
# not compiled after 900 s). Within the budget a build takes seconds and its C (under 3 MB) compiles
# in about a minute. Past the budget a spec is refused unless [codegen] max_operations raises it.
MAX_OPERATIONS = 50_000
# The most [codegen] max_operations may raise it to: a spec cannot lift its own budget without bound.
# Order 32 with 1,000 nodes (an estimate of 528,000 with euler) generated in 28 s, but gcc -O2 then took
# 271 s and 2.8 GB on its NAME_sim.c (issue #18); the compile timeout (toolchain.COMPILE_TIMEOUT) ends
# any compiler call of verify that still does not finish.
MAX_OPERATIONS_CAP = 200_000


WIDTH_PER_SPACING = 0.01  # rbf.width below this fraction of the center spacing: the kernels would not overlap


def narrow_width(widths, spacings) -> tuple[float, float] | None:
    """The first (width, spacing) of RBF kernels that would not overlap (width < WIDTH_PER_SPACING x
    spacing), else None. One width (all equal) is held against the largest spacing (the paper's
    check); widths per coordinate, coordinate by coordinate."""
    widths, spacings = list(widths), list(spacings)
    if len(set(widths)) == 1:
        widths, spacings = widths[:1], [max(spacings)]
    for w, sp in zip(widths, spacings, strict=True):
        if w < WIDTH_PER_SPACING * sp:
            return w, sp
    return None


def operations_estimate(n: int, nodes: int, cost: float) -> int:
    """Estimated size of the generation for order n, `nodes` RBF nodes and an integrator of cost
    factor `cost` (its `Integrator.cost`, `numerics.integrators.COSTS[name]`)."""
    return round(n * nodes * (n + 1) / 2 * cost)
