"""`cfgen verify`: a generated folder, compiled, against the independent Python reference.

Three checks, each reported with its largest difference (or count of disagreements):
  - pointwise: output, derivative and plant at random states and inputs, error relative
    to max(1, |reference value|) per component;
  - guard: the status (and safe u) of NAME_output and NAME_step at random points with one
    input made hostile (NaN, infinity, huge, beyond a plausibility limit), against the
    reference's own model of the guard: the count of disagreements, tolerance 0;
  - closed loop: the sampled-data run over `duration` seconds at the folder's dt, C step
    and C plant against the reference's step and plant, same loop, error relative to
    max(1, peak |reference signal|) per signal.
Tolerances depend on the folder's precision (double: 1e-12 pointwise, 1e-9 closed loop).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .binding import CController
from . import designs
from .numbers import relative_error
from .reference import Reference
from .simulation import simulate_sampled
from .spec import Spec

TOLERANCE = {
    # precision: (pointwise, closed loop)
    "double": (1e-12, 1e-9),
    # float32 rounding (6e-8 relative) of terms that cancel: z_{i,2}' = -2 gamma beta z_{i,2}
    # - beta (z_{i,1} - v_i) subtracts terms up to ~1e3 times the result. Measured on the paper
    # example: 9e-5 pointwise (derivative), 6e-6 over the 20 s closed loop.
    "float": (1e-3, 1e-3),
}


# random_points: the range of each state block (None: a block of another design)
RANGES: dict[str | None, tuple[float, float]] = {"z": (-1.0, 1.0), "phi": (-0.5, 0.5), "theta": (0.0, 5.0),
                                                 None: (-1.0, 1.0)}


@dataclass(frozen=True)
class Row:
    check: str
    count: int
    error: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return bool(self.error <= self.tolerance)


@dataclass(frozen=True)
class VerifyReport:
    folder: Path
    spec: Spec
    rows: list[Row]

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows)

    def table(self) -> str:
        head = (f"cfgen verify {self.folder}: '{self.spec.name}', order {self.spec.n}, "
                f"{self.spec.codegen.real}, dt = {self.spec.codegen.dt} s, {self.spec.codegen.integrator}")
        lines = [head, f"  {'check':<34} {'count':>7} {'max rel. error':>15} {'tolerance':>10}  result"]
        for r in self.rows:
            lines.append(f"  {r.check:<34} {r.count:>7} {r.error:>15.3e} {r.tolerance:>10.0e}  "
                         f"{'ok' if r.ok else 'FAIL'}")
        lines.append(f"  verdict: {'PASS' if self.ok else 'FAIL'}")
        return "\n".join(lines)


def random_points(spec: Spec, count: int, seed: int = 0):
    """Random controller states, plant states and references, in ranges the loop visits."""
    rng = np.random.default_rng(seed)
    n, lay = spec.n, designs.layout(spec)
    states = np.empty((count, lay.size))
    for b in lay.blocks:  # drawn block by block, in this order (the same points for a given seed)
        lo, hi = RANGES.get(b.name, RANGES[None])
        states[:, lay.slice(b.name)] = rng.uniform(lo, hi, (count, b.size(n)))
    xs = rng.uniform(-1.5, 1.5, (count, n))
    y_r = rng.uniform(-1.0, 1.0, count)
    u = rng.uniform(-10.0, 10.0, count)
    if spec.design.reference == "exact":  # r = (y_r, y_r'), drawn after the rest (same points otherwise)
        y_r = np.column_stack((y_r, rng.uniform(-1.0, 1.0, count)))
    return states, xs, y_r, u


def pointwise(c: CController, ref: Reference, count: int, seed: int = 0) -> dict[str, float]:
    states, xs, yrs, us = random_points(c.spec, count, seed)
    err = {"output": 0.0, "derivative": 0.0, "plant": 0.0}
    for s, x, yr, u in zip(states, xs, yrs, us, strict=True):
        if c.dtype == np.float32:  # compare at the inputs the float build actually sees
            s, x, yr, u = (np.float32(v).astype(np.float64) for v in (s, x, yr, u))
        pairs: dict[str, tuple[ArrayLike, ArrayLike]] = {
            "output": (c.output(s, x, yr), ref.output(s, x, yr)),
            "derivative": (c.derivative(s, x, yr), ref.derivative(s, x, yr)),
            "plant": (c.plant(x, u), ref.plant(x, u))}
        for key, (cv, rv) in pairs.items():
            err[key] = max(err[key], relative_error(cv, rv, per="value"))
    return err


def hostile_points(spec: Spec, count: int, seed: int = 0):
    """Random points with one input made hostile: NaN, +-inf, a huge value, or (if the spec has
    them) just outside a plausibility limit; every fifth point is left good."""
    states, xs, yrs, _ = random_points(spec, count, seed)
    rng = np.random.default_rng(seed + 1)
    huge = 1e30 if spec.codegen.real == "double" else 1e12  # float: no overflow the double reference misses
    gd = spec.guard
    for k in range(count):
        i, kind = int(rng.integers(spec.n)), int(rng.integers(6))
        if kind == 0:
            xs[k, i] = np.nan
        elif kind == 1:
            xs[k, i] = np.inf * (1 if rng.random() < 0.5 else -1)
        elif kind == 2:
            xs[k, i] = huge * (1 if rng.random() < 0.5 else -1)
        elif kind == 3:
            yrs[k] = np.nan
        elif kind == 4 and gd.x_max is not None:
            xs[k, i] = gd.x_max[i] * 1.01 + 0.01
    return states, xs, yrs


def statuses(c: CController, ref: Reference, count: int, seed: int = 0) -> int:
    """Points where NAME_output or NAME_step (from init) and the reference disagree on the status
    or on the safe u of a refused sample."""
    bad = 0
    for s, x, yr in zip(*hostile_points(c.spec, count, seed), strict=True):
        if c.dtype == np.float32:
            s, x, yr = (np.float32(v).astype(np.float64) for v in (s, x, yr))
        u_c, u_r = c.output(s, x, yr), ref.output(s, x, yr)
        same = c.status == ref.status and (not c.refused or u_c == u_r)
        c.reset()
        ref.reset()
        uc2, _ = c.step(s, x, yr)
        ur2, _ = ref.step(s, x, yr)
        same = same and c.status == ref.status and (not c.refused or uc2 == ur2)
        bad += not same
    return bad


def closed_loop(c: CController, duration: float):
    """Largest scaled differences of x, u and controller state between the C and the reference loops."""
    spec = c.spec
    ref_traj = simulate_sampled(spec, duration)
    c_traj = simulate_sampled(spec, duration, controller=c, plant=c.plant)
    if c_traj.diverged or len(c_traj.t) != len(ref_traj.t):
        return {"x": float("inf"), "u": float("inf"), "state": float("inf")}, ref_traj, c_traj
    out = {key: relative_error(getattr(c_traj, key), getattr(ref_traj, key)) for key in ("x", "u", "state")}
    return out, ref_traj, c_traj


def verify(folder: str | Path, points: int = 1000, duration: float = 20.0, seed: int = 0) -> VerifyReport:
    folder = Path(folder)
    c = CController(folder)
    ref = designs.reference(c.spec)
    tol_point, tol_loop = TOLERANCE[c.spec.codegen.real]
    rows = [Row(f"{k} at random points", points, e, tol_point) for k, e in pointwise(c, ref, points, seed).items()]
    rows.append(Row("guard statuses at hostile points", points, statuses(c, ref, points, seed), 0))
    loop, _, _ = closed_loop(c, duration)
    steps = int(round(duration / c.spec.codegen.dt))
    rows += [Row(f"closed loop {duration:g} s: {k}", steps, e, tol_loop) for k, e in loop.items()]
    return VerifyReport(folder, c.spec, rows)
