"""`cfgen verify`: a generated folder, compiled, against the independent Python reference.

Points are drawn from the loop's own domain, never from a fixed box (`domain_points`): samples
of the reference's sampled-data run over `duration` seconds (controller state, x, y_r, u), each
perturbed by a few percent of that signal's span along the run, x clipped to the spec's [guard]
x_min, x_max when it gives them.

Three checks, each reported with its largest difference (or count of disagreements):
  - pointwise: output, derivative and plant at those points, error relative to max(1,
    |reference value|) per component; where the reference's guard refuses the sample, the C
    must refuse it with the same status (the values are not compared); a non-finite reference
    value elsewhere is a failure (inf);
  - guard: the status (and safe u) of NAME_output and NAME_step at random points with one
    input made hostile (NaN, infinity, huge, beyond a plausibility limit), against the
    reference's own model of the guard: the count of disagreements, tolerance 0;
  - closed loop: the sampled-data run over `duration` seconds at the folder's dt, C step
    and C plant against the reference's step and plant, same loop, error relative to
    max(1, peak |reference signal|) per signal, and the status of every sample. A failure says
    whether the loop diverges (C and reference alike: the design, not the C) or the C
    disagrees with the reference.
Tolerances depend on the folder's precision (double: 1e-12 pointwise, 1e-9 closed loop). A loop
that amplifies rounding cannot be compared more closely than it agrees with itself: the reference
is run a second time from x(0) changed by NUDGE of each value, and a closed-loop tolerance below
CONDITION_FACTOR times that run's own difference is raised to it (the report says so). That run
is made only when the C is off by more than the fixed tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import designs
from .binding import CController
from .numbers import relative_error
from .reference import REFUSED, Reference
from .simulation import Trajectory, simulate_sampled, status_name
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
    note: str = ""  # why it failed, when that is more than the number
    @property
    def ok(self) -> bool:
        return bool(self.error <= self.tolerance)


@dataclass(frozen=True)
class VerifyReport:
    folder: Path
    spec: Spec
    rows: list[Row]
    footnotes: list[str] = field(default_factory=list)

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
            if r.note and not r.ok:
                lines.append(f"    {r.note}")
        lines += [f"  {note}" for note in self.footnotes]
        lines.append(f"  verdict: {'PASS' if self.ok else 'FAIL'}")
        return "\n".join(lines)


NUDGE = 1e-15  # relative change of x(0) behind a closed loop's own conditioning (`conditioning`)
CONDITION_FACTOR = 100.0  # a closed-loop tolerance is at least this times the loop's own difference
SIGNALS = ("x", "u", "state")


def conditioning(spec: Spec, duration: float, run: Trajectory) -> dict[str, float]:
    """Per signal, how far the reference's closed loop moves from `run` when every x_i(0) changes by
    NUDGE max(1, |x_i(0)|): what rounding alone can do to this loop (inf if the nudged run ends early)."""
    x0 = tuple(v + NUDGE * max(1.0, abs(v)) for v in spec.initial.x)
    nudged = simulate_sampled(replace(spec, initial=replace(spec.initial, x=x0)), duration)
    if len(nudged.t) != len(run.t):
        return {key: math.inf for key in SIGNALS}
    return {key: relative_error(getattr(nudged, key), getattr(run, key)) for key in SIGNALS}


PERTURBATION = 0.05  # of each signal's span along the run (at least 1e-3 max(1, |value|))
DOMAIN_RUN = 2.0  # seconds of the reference's run that gives the points when no run is passed


def random_points(spec: Spec, count: int, seed: int = 0, run: Trajectory | None = None):
    """`domain_points` of `run`, by default the reference's sampled run of DOMAIN_RUN seconds."""
    return domain_points(spec, simulate_sampled(spec, DOMAIN_RUN) if run is None else run, count, seed)


def domain_points(spec: Spec, run: Trajectory, count: int, seed: int = 0):
    """Controller states, plant states, references and inputs near the reference's closed-loop
    run: random samples of `run` (finite ones its guard accepted, else the first), each signal perturbed by
    PERTURBATION x its span along the run, x clipped to the [guard] x_min, x_max if given."""
    rng = np.random.default_rng(seed)
    good = np.isfinite(run.x).all(axis=1) & np.isfinite(run.state).all(axis=1) & np.isfinite(run.u)
    if run.status is not None:
        good &= (run.status & REFUSED) == 0
    ok = np.flatnonzero(good) if good.any() else np.arange(1)  # none: the initial sample
    ks = rng.choice(ok, count)

    def near(a: np.ndarray) -> np.ndarray:
        a = a.reshape(len(a), -1)
        span = np.ptp(a[ok], axis=0)
        scale = np.maximum(span, 1e-3 * np.maximum(1.0, np.max(np.abs(a[ok]), axis=0)))
        return a[ks] + PERTURBATION * scale * rng.standard_normal((count, a.shape[1]))

    states, xs, y_r, u = near(run.state), near(run.x), near(run.y_r)[:, 0], near(run.u)[:, 0]
    gd = spec.guard
    if gd.x_min is not None or gd.x_max is not None:
        lo = np.array(gd.x_min if gd.x_min is not None else [-np.inf] * spec.n)
        hi = np.array(gd.x_max if gd.x_max is not None else [np.inf] * spec.n)
        xs = np.clip(xs, lo, hi)
    if spec.design.reference == "exact":  # r = (y_r, y_r'): y_r' along the run, perturbed alike
        dy = np.gradient(run.y_r, run.t) if len(run.t) > 1 else np.zeros_like(run.y_r)
        y_r = np.column_stack((y_r, near(dy)[:, 0]))
    return states, xs, y_r, u


def pointwise(c: CController, ref: Reference, count: int, seed: int = 0,
              run: Trajectory | None = None) -> dict[str, float]:
    states, xs, yrs, us = random_points(c.spec, count, seed, run)
    err = {"output": 0.0, "derivative": 0.0, "plant": 0.0}
    for s, x, yr, u in zip(states, xs, yrs, us, strict=True):
        if c.dtype == np.float32:  # compare at the inputs the float build actually sees
            s, x, yr, u = (np.float32(v).astype(np.float64) for v in (s, x, yr, u))
        u_c, u_r = c.output(s, x, yr), ref.output(s, x, yr)
        refused = bool(ref.status & REFUSED)
        if c.status != ref.status:
            err["output"] = math.inf
            continue
        pairs: dict[str, tuple[ArrayLike, ArrayLike]] = {"plant": (c.plant(x, u), ref.plant(x, u))}
        if not refused:  # a refused sample is compared as its status
            pairs["output"] = (u_c, u_r)
            pairs["derivative"] = (c.derivative(s, x, yr), ref.derivative(s, x, yr))
        for key, (cv, rv) in pairs.items():
            err[key] = max(err[key], compare(cv, rv))
    return err


def compare(c_value: ArrayLike, ref_value: ArrayLike) -> float:
    """relative_error per value, and inf when the reference's value is not finite."""
    if not np.all(np.isfinite(np.asarray(ref_value, dtype=float))):
        return math.inf
    return relative_error(c_value, ref_value, per="value")


def hostile_points(spec: Spec, count: int, seed: int = 0, run: Trajectory | None = None):
    """`random_points` with one input made hostile: NaN, +-inf, a huge value, or (if the spec has
    them) just outside a plausibility limit; every fifth point is left good."""
    states, xs, yrs, _ = random_points(spec, count, seed, run)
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


def statuses(c: CController, ref: Reference, count: int, seed: int = 0, run: Trajectory | None = None) -> int:
    """Points where NAME_output or NAME_step (from init) and the reference disagree on the status
    or on the safe u of a refused sample."""
    bad = 0
    for s, x, yr in zip(*hostile_points(c.spec, count, seed, run), strict=True):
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


def closed_loop(c: CController, duration: float, ref_traj: Trajectory | None = None):
    """Largest scaled differences of x, u and controller state between the C and the reference
    loops (inf where they part: a different length or a sample's status); `diagnose` says why."""
    spec = c.spec
    ref_traj = simulate_sampled(spec, duration) if ref_traj is None else ref_traj
    c_traj = simulate_sampled(spec, duration, controller=c, plant=c.plant)
    m = min(len(c_traj.t), len(ref_traj.t))
    out = {key: relative_error(getattr(c_traj, key)[:m], getattr(ref_traj, key)[:m]) for key in SIGNALS}
    assert c_traj.status is not None and ref_traj.status is not None
    differ = np.flatnonzero(c_traj.status[:m] != ref_traj.status[:m])
    if len(c_traj.t) != len(ref_traj.t) or differ.size or (ref_traj.diverged and c_traj.diverged):
        out = {key: math.inf for key in out}
    return out, ref_traj, c_traj


def diagnose(ref_traj: Trajectory, c_traj: Trajectory, errors: dict[str, float], tolerance: float) -> str:
    """Why a closed-loop comparison fails: the loop diverges on both sides, or the C disagrees
    with the reference (a status, where the runs end, or the values); "" when it passes."""
    m = min(len(c_traj.t), len(ref_traj.t))
    assert c_traj.status is not None and ref_traj.status is not None
    differ = np.flatnonzero(c_traj.status[:m] != ref_traj.status[:m])
    note = ""
    if ref_traj.diverged and c_traj.diverged and len(c_traj.t) == len(ref_traj.t) and not differ.size:
        note = (f"the loop diverges, C and reference alike (reference: {ref_traj.message}): the design or its "
                f"tuning, not the C")
    elif differ.size:
        k = int(differ[0])
        note = (f"the C disagrees with the reference: status {status_name(int(c_traj.status[k]))} against "
                f"{status_name(int(ref_traj.status[k]))} at t = {ref_traj.t[k]:g}")
    elif len(c_traj.t) != len(ref_traj.t) or c_traj.diverged != ref_traj.diverged:
        note = (f"the C disagrees with the reference: C {c_traj.message or 'ran to the end'}; "
                f"reference {ref_traj.message or 'ran to the end'}")
    elif any(e > tolerance for e in errors.values()):
        note = "the C disagrees with the reference (both loops bounded)"
    return note


def verify(folder: str | Path, points: int = 1000, duration: float = 20.0, seed: int = 0) -> VerifyReport:
    folder = Path(folder)
    c = CController(folder)
    ref = designs.reference(c.spec)
    tol_point, tol_loop = TOLERANCE[c.spec.codegen.real]
    run = simulate_sampled(c.spec, duration)  # the reference's run: the domain of the points
    rows = [Row(f"{k} at points near the loop", points, e, tol_point)
            for k, e in pointwise(c, ref, points, seed, run).items()]
    ref.reset()
    rows.append(Row("guard statuses at hostile points", points, statuses(c, ref, points, seed, run), 0))
    c.reset()
    ref.reset()
    loop, _, c_traj = closed_loop(c, duration, run)
    # the loop's own conditioning only matters (and costs a reference run) where the C is off by more
    over = any(math.isfinite(e) and e > tol_loop for e in loop.values())
    own = conditioning(c.spec, duration, run) if over and not run.diverged else {key: 0.0 for key in SIGNALS}
    tols = {key: max(tol_loop, CONDITION_FACTOR * own[key]) if math.isfinite(own[key]) else tol_loop
            for key in SIGNALS}
    steps = int(round(duration / c.spec.codegen.dt))
    for key, err in loop.items():
        note = diagnose(run, c_traj, {key: err}, tols[key])
        raised = tols[key] > tol_loop
        label = f"closed loop {duration:g} s: {key}" + (" *" if raised else "")
        rows.append(Row(label, steps, err, tols[key], note))
    report = VerifyReport(folder, c.spec, rows)
    if any(tols[key] > tol_loop for key in SIGNALS):
        report.footnotes.append(f"* tolerance raised to {CONDITION_FACTOR:g} x the loop's own difference when x(0) "
                                f"changes by {NUDGE:g}: this loop amplifies rounding")
    return report
