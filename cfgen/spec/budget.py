"""The run-time budget of `cfgen verify`, `check`, `simulate`, `tune` and `robust` (docs/limits.md).

Before a command starts, its work is estimated from the spec and the command's arguments (samples x
cost per sample, summed over the runs it makes), and a command whose estimate exceeds the budget is
refused in one line (SpecError, exit status 2); `--max-work` raises the budget. What cannot be known
beforehand, the steps of the continuous loop's solver (`cfgen simulate`), is metered while it runs
and stopped, in one line, when the total reaches the budget. Anything long reports its progress on
stderr.

    work = budget.verify_work(spec, points, duration)
    budget.refuse_beyond(work, limit)             # SpecError when work.total > limit
    with budget.metered(work, limit):             # progress on stderr; the solver stopped at the limit
        ...                                       # simulation.py calls budget.tick(units)

The unit is about one floating-point operation of C: a sample of the generated step costs its
estimated operations (`limits.operations_estimate`); a sample of the NumPy reference, an interpreted
loop, costs REFERENCE_UNITS per state and per unit of integrator cost besides. The estimate depends
on the spec and the arguments only, never on the machine, so the same command is refused or run
everywhere.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

from cfgen.core.errors import SpecError
from cfgen.core.numbers import fmt
from cfgen.numerics.integrators import COSTS as INTEGRATOR_COST
from cfgen.spec.limits import operations_estimate
from cfgen.spec.schema import Spec

MAX_WORK = 1e11  # the default budget, in units (about 100 s of work where 1 unit takes 1 ns)
REFERENCE_UNITS = 1e5  # one sample of the reference loop, per state and per unit of integrator cost
PYTHON_UNITS = 1e4  # what Python does per sample around a compiled loop (the reference input y_r(t_k))
PLANT_UNITS = 40  # the C plant per state and sample: RK4 (4 stages) x SUBSTEPS, about one operation each
SUBSTEPS = 10  # RK4 sub-steps of the plant per sample (simulation.simulate_sampled)
EVALUATIONS_PER_POINT = 6  # verify: output, derivative, plant, and the guard's output and step, per point
CONFIRMATIONS = 2  # tune: reference runs that confirm the best candidates (tune.confirm_best; the first
# usually does, and any further one is metered)
GRID_STEP = 1e-3  # cfgen simulate reports the continuous loop on a 1 ms grid (at most GRID_POINTS points)
GRID_POINTS = 20000
LONG = 5e9  # estimated units above which a command reports its progress
PROGRESS_SECONDS = 10.0  # between progress lines


@dataclass(frozen=True)
class Work:
    """The estimated work of one command: (what, units) per part."""

    command: str
    parts: tuple[tuple[str, float], ...]

    @property
    def total(self) -> float:
        return sum(units for _, units in self.parts)

    def largest(self) -> str:
        return max(self.parts, key=lambda p: p[1])[0] if self.parts else "nothing"


def samples(spec: Spec, duration: float) -> int:
    """Samples of a sampled-data run of `duration` seconds at the spec's dt (both ends)."""
    return int(round(duration / spec.codegen.dt)) + 1


def step_units(spec: Spec) -> float:
    """One sample of the generated C: the step's estimated operations and the plant's RK4."""
    cg = spec.codegen
    return float(operations_estimate(spec.n, spec.rbf.nodes, INTEGRATOR_COST[cg.integrator])) + PLANT_UNITS * spec.n


def reference_units(spec: Spec) -> float:
    """One sample of the NumPy reference's sampled loop (one evaluation of its continuous loop is one
    euler sample: `evaluation_units`)."""
    return REFERENCE_UNITS * (spec.n + 1) * INTEGRATOR_COST[spec.codegen.integrator] + step_units(spec)


def evaluation_units(spec: Spec) -> float:
    """One evaluation of the reference: the controller's signals and rates and the plant, at one point."""
    return REFERENCE_UNITS * (spec.n + 1) + step_units(spec)


def _run(spec: Spec, duration: float, what: str) -> tuple[str, float]:
    k = samples(spec, duration)
    return f"{what}: {k:,} samples of dt = {fmt(spec.codegen.dt)} s over {fmt(duration)} s", k * reference_units(spec)


def _c_run(spec: Spec, duration: float, what: str, python: bool = True) -> tuple[str, float]:
    k = samples(spec, duration)
    per = step_units(spec) + (PYTHON_UNITS if python else 0.0)
    return f"{what}: {k:,} samples of dt = {fmt(spec.codegen.dt)} s over {fmt(duration)} s", k * per


def check_work(spec: Spec, duration: float) -> Work:
    """`cfgen check`: the reference's sampled run, and its reference inputs again for the metrics."""
    run = _run(spec, duration, "the reference's sampled loop")
    return Work("check", (run, ("the metrics' reference inputs", samples(spec, duration) * PYTHON_UNITS)))


def verify_work(spec: Spec, points: int, duration: float) -> Work:
    """`cfgen verify`: the reference's run and, when the C is off, the same run nudged; the points; the C's run."""
    return Work("verify", (_run(spec, duration, "the reference's closed loop"),
                           _run(spec, duration, "the reference's nudged closed loop (when the C is off)"),
                           (f"{points:,} points", points * EVALUATIONS_PER_POINT * evaluation_units(spec)),
                           _c_run(spec, duration, "the C closed loop")))


def grid_points(duration: float) -> int:
    """Reporting points of cfgen simulate's continuous run (simulate.grid)."""
    return min(int(round(duration / GRID_STEP)), GRID_POINTS) + 1


def simulate_work(specs: Sequence[Spec], duration: float, with_c: bool) -> Work:
    """`cfgen simulate`: per variant, the continuous run's u at every reporting point (its solver is
    metered while it runs: `metered`) and, with --c, the C's sampled run."""
    parts = []
    for sp in specs:
        parts.append((f"the continuous loop's {grid_points(duration):,} reporting points",
                      grid_points(duration) * evaluation_units(sp)))
        if with_c:
            parts.append(_c_run(sp, duration, "the C's sampled loop"))
    return Work("simulate", tuple(parts))


def tune_work(spec: Spec, duration: float, evaluations: int) -> Work:
    """`cfgen tune`: every evaluation's compiled loop, and the reference runs that confirm the best."""
    what, per_run = _c_run(spec, duration, "one compiled loop", python=False)
    run, units = _run(spec, duration, "one reference run")
    return Work("tune", ((f"{evaluations:,} evaluations x {what}", evaluations * per_run),
                         (f"{CONFIRMATIONS} confirmations x {run}", CONFIRMATIONS * units)))


def tune_evaluations_within(spec: Spec, duration: float, runs: int, limit: float, wanted: int) -> int:
    """The most evaluations, up to `wanted`, whose `cfgen tune` work (`runs` compiled loops each) fits `limit`
    (0 when not even one does)."""
    fixed = tune_work(spec, duration, 0).total
    per = tune_work(spec, duration, runs).total - fixed
    return max(0, min(wanted, int((limit - fixed) // per) if per > 0 else wanted))


def robust_work(spec: Spec, plants: int, duration: float) -> Work:
    """`cfgen robust`: every drawn plant's compiled loop, and the nominal plant's with its trace."""
    what, per_run = _c_run(spec, duration, "one compiled loop", python=False)
    return Work("robust", ((f"{plants:,} plants x {what}", plants * per_run), ("the nominal plant", per_run)))


def refuse_beyond(work: Work, limit: float) -> None:
    """SpecError, one line, when the estimate exceeds the budget `limit`."""
    if work.total > limit:
        raise SpecError(f"cfgen {work.command}", (
            f"about {work.total:.3g} units of work, beyond the budget of {limit:.3g} (mostly {work.largest()}); "
            f"shorten --duration{', lower --evaluations' if work.command == 'tune' else ''}, raise codegen.dt, or "
            "raise --max-work (docs/limits.md)"))


class Meter:
    """The work of a running command: progress on stderr when it is long, and a stop at the budget."""

    def __init__(self, work: Work, limit: float, stream=None):
        self.work, self.limit, self.done = work, limit, 0.0
        self.stream = sys.stderr if stream is None else stream
        self.start = self.last = time.monotonic()
        self.long = work.total > LONG

    def tick(self, units: float, what: str = "") -> None:
        self.done += units
        if self.done > self.limit:
            raise SpecError(f"cfgen {self.work.command}", (
                f"{what or 'the run'} passed the budget of {self.limit:.3g} units of work (estimated before the "
                f"start: {self.work.total:.3g}); shorten --duration or raise --max-work (docs/limits.md)"))
        now = time.monotonic()
        if now - self.last >= PROGRESS_SECONDS and (self.long or self.done > self.work.total):
            self.last = now
            share = f"{100 * self.done / self.work.total:.0f}% of the estimate" if self.done <= self.work.total \
                else f"beyond the estimate ({what or 'the run'})"
            print(f"cfgen: {self.work.command}: {share}, {100 * self.done / self.limit:.0f}% of the budget, "
                  f"{now - self.start:.0f} s", file=self.stream, flush=True)


_meter: Meter | None = None


@contextmanager
def metered(work: Work, limit: float) -> Iterator[Meter]:
    """Meter what runs inside (`tick`); one meter at a time (a command's)."""
    global _meter
    outer, _meter = _meter, Meter(work, limit)
    try:
        yield _meter
    finally:
        _meter = outer


def tick(units: float, what: str = "") -> None:
    """Count `units` of work against the running command's meter, if any (a no-op outside a command)."""
    if _meter is not None:
        _meter.tick(units, what)


@contextmanager
def within(work: Work, limit: float) -> Iterator[Meter]:
    """A command's budget: refused before it starts when the estimate exceeds `limit` (--max-work),
    else metered while it runs."""
    if not limit > 0:
        raise SpecError("--max-work", f"must be > 0, got {limit:g}")
    refuse_beyond(work, limit)
    with metered(work, limit) as meter:
        yield meter
