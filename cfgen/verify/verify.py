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
Tolerances come from the folder's arithmetic, unit roundoff u (UNIT_ROUNDOFF: 2^-53 double,
2^-24 float). The fixed ones (TOLERANCE: double 1e-12 pointwise, 1e-9 closed loop; float 1e-3)
hold unless the build's rounding allows more:
  - pointwise, a point whose error is above the fixed tolerance is held to ROUNDING_FACTOR times
    its `rounding_bound` (u |value| plus the change of the reference's value when each input alone
    moves by a factor 1 + u): terms that cancel (gravity against a magnetic force in a plant) make
    it large where the value is small. Such rows are marked "+";
  - a loop that amplifies rounding cannot be compared more closely than it agrees with itself: the
    reference is run a second time from x(0) changed by NUDGE (about one rounding of x(0) in the
    build's precision), and a closed-loop tolerance below CONDITION_FACTOR times that run's own
    difference is raised to it (marked "*"). That run is made only when the C is off by more than
    the fixed tolerance. SATURATED against OK is no status disagreement: it follows u.
Each row names the generated file it runs (`FILES`): NAME.c is the firmware's, NAME_sim.c and
NAME_plant.c are simulation only, and the verdict says which disagree. The closed loop runs
over `check.closed_loop_window` (derived from y_r's period and the loop's slowest mode, at least
VERIFY_WINDOW = 20 s, unless given).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from cfgen.core.numbers import relative_error
from cfgen.oracle import twins
from cfgen.oracle.reference import REFUSED, NumpyTwin
from cfgen.oracle.simulation import Trajectory, simulate_sampled, status_name
from cfgen.plan import plan
from cfgen.spec.schema import Spec
from cfgen.verify.binding import CController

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
    files: tuple[str, ...] = ()  # the generated C files the check exercises (`files_of`)

    @property
    def ok(self) -> bool:
        return bool(self.error <= self.tolerance)


# which generated files each check runs: NAME.c is the firmware's, the rest simulation only
FILES = {"output": ("{p}.c",), "derivative": ("{p}_sim.c",), "plant": ("{p}_plant.c",),
         "guard": ("{p}.c",), "closed loop": ("{p}.c", "{p}_plant.c")}


def files_of(spec: Spec, check: str) -> tuple[str, ...]:
    return tuple(f.format(p=spec.name) for f in FILES[check])


@dataclass(frozen=True)
class VerifyReport:
    folder: Path
    spec: Spec
    rows: list[Row]
    footnotes: list[str] = field(default_factory=list)
    window: str = ""  # the closed loop's duration and why (check.Window.text)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows)

    @property
    def verdict(self) -> str:
        """PASS, or FAIL naming the files that disagree: the firmware file NAME.c or only the
        simulation-only files (NAME_sim.c, NAME_plant.c), which a firmware does not link."""
        if self.ok:
            return "verdict: PASS"
        firmware = f"{self.spec.name}.c"
        bad = sorted({f for r in self.rows if not r.ok for f in r.files})
        if firmware in bad and len({r.files for r in self.rows if not r.ok}) == 1 and len(bad) > 1:
            return f"verdict: FAIL (the closed loop of {' and '.join(bad)}; the pointwise checks of each agree)"
        if firmware in bad:
            return f"verdict: FAIL (the firmware file {firmware} disagrees with the reference)"
        return (f"verdict: FAIL (only the simulation-only {', '.join(bad)}; the firmware file {firmware} agrees "
                f"with the reference)")

    def table(self) -> str:
        head = (f"cfgen verify {self.folder}: '{self.spec.name}', order {self.spec.n}, "
                f"{self.spec.codegen.real}, dt = {self.spec.codegen.dt} s, {self.spec.codegen.integrator}")
        lines = [head]
        if self.window:
            lines.append(f"  closed loop over {self.window}")
        w = max([4] + [len(" + ".join(r.files)) for r in self.rows])
        lines.append(f"  {'check':<36} {'file':<{w}} {'count':>7} {'max rel. error':>15} {'tolerance':>10}  result")
        for r in self.rows:
            lines.append(f"  {r.check:<36} {' + '.join(r.files):<{w}} {r.count:>7} {r.error:>15.3e} "
                         f"{r.tolerance:>10.1e}  {'ok' if r.ok else 'FAIL'}")
            if r.note and (not r.ok or r.check.endswith(" +")):
                lines.append(f"    {r.note}")
        lines += [f"  {note}" for note in self.footnotes]
        lines.append(f"  {self.verdict}")
        return "\n".join(lines)


# relative change of x(0) behind a closed loop's own conditioning (`conditioning`): about one
# rounding of x(0) in the build's precision (float: its unit roundoff 2^-24 = 6.0e-8)
NUDGE = {"double": 1e-15, "float": 2.0**-24}
CONDITION_FACTOR = 100.0  # a closed-loop tolerance is at least this times the loop's own difference
SIGNALS = ("x", "u", "state")


def conditioning(spec: Spec, duration: float, run: Trajectory) -> dict[str, float]:
    """Per signal, how far the reference's closed loop moves from `run` when every x_i(0) changes by
    NUDGE max(1, |x_i(0)|), NUDGE of the spec's precision: what rounding alone can do to this loop
    (inf if the nudged run ends early)."""
    nudge = NUDGE[spec.codegen.real]
    x0 = tuple(v + nudge * max(1.0, abs(v)) for v in spec.initial.x)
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
    if plan.of(spec).exact:  # r = (y_r, y_r'): y_r' along the run, perturbed alike
        dy = np.gradient(run.y_r, run.t) if len(run.t) > 1 else np.zeros_like(run.y_r)
        y_r = np.column_stack((y_r, near(dy)[:, 0]))
    return states, xs, y_r, u


# The rounding bound of a float (or double) evaluation: each input and the result rounded once.
UNIT_ROUNDOFF = {"double": 2.0**-53, "float": 2.0**-24}
ROUNDING_FACTOR = 16.0  # a point's derived tolerance: this many times its rounding bound


def rounding_bound(fn, args: tuple, value: ArrayLike, u: float) -> np.ndarray:
    """Per component of value = fn(*args): u |value| + sum over each nonzero input p_j of
    |fn(args with p_j (1 + u)) - value|, by the reference in double: the first-order change of the
    value when each input and the result are rounded once at unit roundoff u. Terms that cancel
    (gravity against a magnetic force, z_{i,2}' of the filters) make it large where the value is small."""
    value = np.atleast_1d(np.asarray(value, dtype=float))
    bound = u * np.abs(value)
    for k, a in enumerate(args):
        flat = np.atleast_1d(np.asarray(a, dtype=float))
        for j in np.flatnonzero(flat):
            moved = flat.copy()
            moved[j] *= 1.0 + u
            new = list(args)
            new[k] = moved if np.ndim(a) else float(moved[0])
            with np.errstate(all="ignore"):
                bound = bound + np.abs(np.atleast_1d(np.asarray(fn(*new), dtype=float)) - value)
    return bound


@dataclass
class Judged:
    """One pointwise check over its points: the largest error, and the point nearest its tolerance."""

    max_error: float = 0.0
    max_tolerance: float = 0.0  # the tolerance of the point with the largest error
    error: float = 0.0  # at the point nearest its tolerance (largest error / tolerance)
    tolerance: float = 0.0
    raised: bool = False  # some point needed its derived (rounding) tolerance

    def add(self, err: np.ndarray, tol: np.ndarray, floor: float) -> None:
        k = int(np.argmax(err / tol)) if err.size else 0
        if err.size and err.max() > self.max_error:
            self.max_error, self.max_tolerance = float(err.max()), float(tol[int(np.argmax(err))])
        self.raised = self.raised or bool(np.any((err > floor) & (err <= tol)))
        if not self.tolerance or (err.size and err[k] / tol[k] > self.error / self.tolerance):
            self.error, self.tolerance = float(err[k]), float(tol[k])


def judge(cv: ArrayLike, rv: ArrayLike, floor: float, bound) -> tuple[np.ndarray, np.ndarray]:
    """Per component: the error relative to max(1, |reference|) and its tolerance, `floor` or, where
    the error is above it, ROUNDING_FACTOR x `bound()` (a `rounding_bound`) on the same scale."""
    rv = np.atleast_1d(np.asarray(rv, dtype=float))
    cv = np.atleast_1d(np.asarray(cv, dtype=float))
    if not np.all(np.isfinite(rv)) or not np.all(np.isfinite(cv)):
        return np.array([math.inf]), np.array([floor])
    scale = np.maximum(1.0, np.abs(rv))
    err = np.abs(cv - rv) / scale
    tol = np.full_like(err, floor)
    if np.any(err > floor):
        tol = np.maximum(tol, ROUNDING_FACTOR * bound() / scale)
    return err, tol


def pointwise_judged(c: CController, ref: NumpyTwin, count: int, seed: int = 0, run: Trajectory | None = None,
                     floor: float | None = None) -> dict[str, Judged]:
    """output, derivative and plant at `random_points`, each point against its own tolerance (`judge`):
    `floor` (default: TOLERANCE of the build's precision) or its rounding bound at the build's unit
    roundoff. A status that differs from the reference's is an error of inf (output)."""
    real = c.spec.codegen.real
    floor = TOLERANCE[real][0] if floor is None else floor
    u = UNIT_ROUNDOFF[real]
    out = {key: Judged() for key in ("output", "derivative", "plant")}
    states, xs, yrs, us = random_points(c.spec, count, seed, run)
    for s, x, yr, uu in zip(states, xs, yrs, us, strict=True):
        if c.dtype == np.float32:  # compare at the inputs the float build actually sees
            s, x, yr, uu = (np.float32(v).astype(np.float64) for v in (s, x, yr, uu))
        u_c, u_r = c.output(s, x, yr), ref.output(s, x, yr)
        refused = bool(ref.status & REFUSED)
        if c.status != ref.status:
            out["output"].add(np.array([math.inf]), np.array([floor]), floor)
            continue
        calls: dict[str, tuple[ArrayLike, Callable[..., ArrayLike], tuple]] = {
            "plant": (c.plant(x, uu), ref.plant, (x, uu))}
        if not refused:  # a refused sample is compared as its status
            calls["output"] = (u_c, ref.output, (s, x, yr))
            calls["derivative"] = (c.derivative(s, x, yr), ref.derivative, (s, x, yr))
        for key, (cv, fn, args) in calls.items():
            rv = u_r if key == "output" else fn(*args)
            out[key].add(*judge(cv, rv, floor, lambda f=fn, a=args, r=rv: rounding_bound(f, a, r, u)), floor)
    return out


def pointwise(c: CController, ref: NumpyTwin, count: int, seed: int = 0,
              run: Trajectory | None = None) -> dict[str, float]:
    """The largest error of output, derivative and plant at `random_points` (`pointwise_judged`)."""
    return {key: j.max_error for key, j in pointwise_judged(c, ref, count, seed, run).items()}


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


def statuses(c: CController, ref: NumpyTwin, count: int, seed: int = 0, run: Trajectory | None = None) -> int:
    """Points where NAME_output or NAME_step (from init) and the reference disagree on the status
    or on the safe u of a refused sample."""
    bad = 0
    for s, x, yr in zip(*hostile_points(c.spec, count, seed, run), strict=True):
        if c.dtype == np.float32:
            s, x, yr = (np.float32(v).astype(np.float64) for v in (s, x, yr))
        u_c, u_r = c.output(s, x, yr), ref.output(s, x, yr)
        same = c.status == ref.status and (not c.refused or u_c == _in_build(c, u_r))
        c.reset()
        ref.reset()
        uc2, _ = c.step(s, x, yr)
        ur2, _ = ref.step(s, x, yr)
        same = same and c.status == ref.status and (not c.refused or uc2 == _in_build(c, ur2))
        bad += not same
    return bad


def _in_build(c: CController, value: float) -> float:
    """`value` as the build's real holds it: a safe u of 0.1 is 0.1f, 0.100000001490116, in a float build."""
    return float(np.float32(value)) if c.dtype == np.float32 else value


def status_disagreements(c_status: np.ndarray, ref_status: np.ndarray) -> np.ndarray:
    """Samples where the C and the reference disagree on the status: one refuses and the other does
    not, or they refuse for different reasons. SATURATED against OK is not one: it follows u, and u is
    compared with its tolerance (a loop that amplifies rounding puts u on either side of a limit)."""
    return np.flatnonzero((c_status != ref_status) & (((c_status | ref_status) & REFUSED) != 0))


def closed_loop(c: CController, duration: float, ref_traj: Trajectory | None = None):
    """Largest scaled differences of x, u and controller state between the C and the reference
    loops (inf where they part: a different length or a sample's status); `diagnose` says why."""
    spec = c.spec
    ref_traj = simulate_sampled(spec, duration) if ref_traj is None else ref_traj
    c_traj = simulate_sampled(spec, duration, controller=c, plant=c.plant)
    m = min(len(c_traj.t), len(ref_traj.t))
    out = {key: relative_error(getattr(c_traj, key)[:m], getattr(ref_traj, key)[:m]) for key in SIGNALS}
    assert c_traj.status is not None and ref_traj.status is not None
    differ = status_disagreements(c_traj.status[:m], ref_traj.status[:m])
    if len(c_traj.t) != len(ref_traj.t) or differ.size or (ref_traj.diverged and c_traj.diverged):
        out = {key: math.inf for key in out}
    return out, ref_traj, c_traj


def diagnose(ref_traj: Trajectory, c_traj: Trajectory, errors: dict[str, float], tolerance: float) -> str:
    """Why a closed-loop comparison fails: the loop diverges on both sides, or the C disagrees
    with the reference (a status, where the runs end, or the values); "" when it passes."""
    m = min(len(c_traj.t), len(ref_traj.t))
    assert c_traj.status is not None and ref_traj.status is not None
    differ = status_disagreements(c_traj.status[:m], ref_traj.status[:m])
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




def _pointwise_rows(c: CController, ref: NumpyTwin, points: int, seed: int, run: Trajectory) -> list[Row]:
    rows = []
    for key, j in pointwise_judged(c, ref, points, seed, run).items():
        note = f"largest error at any point {j.max_error:.3e}" if j.max_error > j.error else ""
        if j.raised:
            note = f"largest error {j.max_error:.3e}, within its point's tolerance {j.max_tolerance:.2e} (+)"
        rows.append(Row(f"{key} at points near the loop" + (" +" if j.raised else ""), points, j.error,
                        j.tolerance, note, files_of(c.spec, key)))
    return rows


def _loop_rows(c: CController, run: Trajectory, duration: float) -> tuple[list[Row], bool]:
    """The closed-loop rows, and whether a tolerance was raised to the loop's own conditioning."""
    tol_loop = TOLERANCE[c.spec.codegen.real][1]
    loop, _, c_traj = closed_loop(c, duration, run)
    # the loop's own conditioning only matters (and costs a reference run) where the C is off by more
    over = any(math.isfinite(e) and e > tol_loop for e in loop.values())
    own = conditioning(c.spec, duration, run) if over and not run.diverged else {key: 0.0 for key in SIGNALS}
    tols = {key: max(tol_loop, CONDITION_FACTOR * own[key]) if math.isfinite(own[key]) else tol_loop
            for key in SIGNALS}
    steps = int(round(duration / c.spec.codegen.dt))
    rows = []
    for key, err in loop.items():
        note = diagnose(run, c_traj, {key: err}, tols[key])
        label = f"closed loop {duration:g} s: {key}" + (" *" if tols[key] > tol_loop else "")
        rows.append(Row(label, steps, err, tols[key], note, files_of(c.spec, "closed loop")))
    return rows, any(tols[key] > tol_loop for key in SIGNALS)


def verify(folder: str | Path, points: int = 1000, duration: float | None = None, seed: int = 0) -> VerifyReport:
    """The report on a generated folder; `duration` None: the derived `check.closed_loop_window`."""
    folder = Path(folder)
    c = CController(folder)
    ref = twins.of(c.spec)
    from cfgen.verify import check  # the linearization (CasADi), only for a derived window

    win = check.closed_loop_window(c.spec, duration)
    run = simulate_sampled(c.spec, win.duration)  # the reference's run: the domain of the points
    rows = _pointwise_rows(c, ref, points, seed, run)
    ref.reset()
    rows.append(Row("guard statuses at hostile points", points, statuses(c, ref, points, seed, run), 0,
                    files=files_of(c.spec, "guard")))
    c.reset()
    ref.reset()
    loop_rows, raised = _loop_rows(c, run, win.duration)
    report = VerifyReport(folder, c.spec, rows + loop_rows, window=win.text())
    u = UNIT_ROUNDOFF[c.spec.codegen.real]
    if any(r.check.endswith(" +") for r in rows):
        report.footnotes.append(f"+ at some points the error is above {TOLERANCE[c.spec.codegen.real][0]:g} and within "
                                f"{ROUNDING_FACTOR:g} x that point's rounding bound: u |value| + the change of the "
                                f"reference's value when each input moves by u = {u:.3g} ({c.spec.codegen.real})")
    if raised:
        report.footnotes.append(f"* tolerance raised to {CONDITION_FACTOR:g} x the loop's own difference when x(0) "
                                f"changes by {NUDGE[c.spec.codegen.real]:.3g}: this loop amplifies rounding")
    return report
