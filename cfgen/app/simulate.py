"""`cfgen simulate`: run the closed loop of a spec, write its figures and metrics.

Each run is one of
  - the continuous-time reference: `simulation.simulate_continuous` (solve_ivp, tight
    tolerances), reported on a 1 ms grid (or 20,000 points for runs longer than 20 s);
  - the generated C in sampled-data form (`with_c`): the spec's C generated into a temporary
    folder, compiled and loaded (`binding.CController`) and run by
    `simulation.simulate_sampled` with the C step and the C plant, at the spec's dt.

Variants: `groups` are `--set` groups (see `overrides`). Without `compare` they are all applied
to the spec, one variant; with `compare` the spec itself and each group applied to it
separately are the variants, overlaid in one figure set and side by side in the table.

A run is diverged when it stopped early (non-finite values, |x| or the controller state beyond
the limits of `simulation`) or, sampled, when the controller refused a sample (its status &
ERR_MASK: ERR_INPUT, ERR_GAIN, ERR_NONFINITE, ERR_U_RANGE); `cfgen simulate` then exits 1.

The output folder gets metrics.json (every run's metrics, see `metrics`) and, unless
`plots=False`, the five figures of `plots`. It is written like a build's (cfgen.core.output,
docs/output.md): refused before any run when it is not cfgen's (with force: moved aside whole),
then made whole in memory (a figure that fails leaves nothing written) and swapped in whole,
never through a symbolic link.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cfgen.core import output
from cfgen.core.errors import SpecError
from cfgen.oracle import metrics
from cfgen.oracle.simulation import Trajectory, simulate_continuous, simulate_sampled
from cfgen.spec import overrides
from cfgen.spec.schema import Spec

GRID_POINTS = 20000  # reporting points of a continuous run longer than 20 s


@dataclass
class Run:
    """One run of `cfgen simulate`: a variant's trajectory (the continuous reference's, or the sampled C
    loop's) and its metrics, for the table and the figures."""

    variant: str  # which spec variant ("base" or the --set text); runs of one variant share a colour
    label: str  # legend and table column
    spec: Spec
    traj: Trajectory
    sampled: bool  # the sampled-data C loop (else the continuous reference)
    v: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 0)))  # filter inputs, (K, n), set by _finish
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        if self.sampled:
            return f"generated C, sampled at dt = {self.spec.codegen.dt:g} s ({self.spec.codegen.integrator})"
        return "reference, continuous time"


def grid(duration: float) -> np.ndarray:
    """Reporting times of a continuous run: 1 ms steps, or GRID_POINTS steps for long runs."""
    step = 1e-3 if duration <= 20.0 else duration / GRID_POINTS
    k = int(round(duration / step))
    return np.linspace(0.0, k * step, k + 1)


def _finish(run: Run, duration: float) -> Run:
    run.v = metrics.filter_inputs(run.spec, run.traj)
    run.metrics = metrics.compute(run.spec, run.traj, duration, run.v)
    return run


def reference_run(spec: Spec, duration: float, variant: str = "base", label: str = "reference") -> Run:
    """The continuous-time closed loop by the NumPy reference."""
    traj = simulate_continuous(spec, duration, t_eval=grid(duration))
    return _finish(Run(variant, label, spec, traj, sampled=False), duration)


def c_run(spec: Spec, duration: float, variant: str = "base", label: str = "generated C") -> Run:
    """The generated C, compiled and loaded, in the sampled-data loop (C step, C plant, RK4 between samples)."""
    from cfgen import generate
    from cfgen.verify.binding import CController

    with tempfile.TemporaryDirectory(prefix="cfgen-sim-") as tmp:
        folder = Path(tmp) / spec.name
        generate.build(spec, folder)
        ctrl = CController(folder, workdir=tmp)
        traj = simulate_sampled(spec, duration, controller=ctrl, plant=ctrl.plant)
    return _finish(Run(variant, label, spec, traj, sampled=True), duration)


def variants(base: Spec, groups: list[str], compare: bool) -> list[tuple[str, Spec]]:
    """(name, spec) of every variant: all groups applied together, or with compare the base and each group."""
    if not compare:
        return [(overrides.label(groups) if groups else "base", overrides.apply(base, groups))]
    if not groups:
        raise SpecError("--compare", "needs at least one --set to compare with the spec")
    return [("base", base)] + [(overrides.label([g]), overrides.apply(base, [g])) for g in groups]


@dataclass
class Result:
    name: str
    duration: float
    runs: list[Run]
    files: list[Path]
    notes: list[str] = field(default_factory=list)  # the output folder's: leftovers cleaned, a folder moved aside

    def to_json(self) -> dict[str, Any]:
        return {"spec": self.name, "duration": self.duration, "runs": [
            {"label": r.label, "variant": r.variant, "kind": r.kind, "dt": r.spec.codegen.dt,
             "spec": r.spec.to_dict(), "metrics": r.metrics} for r in self.runs]}

    def table(self) -> str:
        lines = [f"cfgen simulate '{self.name}': {self.duration:g} s"]
        for r in self.runs:
            lines.append(f"  {r.label}: {r.kind}" + (f"  DIVERGED: {r.traj.message}" if r.traj.diverged else ""))
        body = metrics.table([(r.label, r.metrics) for r in self.runs])
        return "\n".join(lines + ["  " + line for line in body.splitlines()])

    @property
    def diverged(self) -> bool:
        """Whether any run diverged: stopped early, or (a sampled run) had a sample refused."""
        return any(r.traj.diverged for r in self.runs)


def simulate(base: Spec, duration: float = 20.0, out: Path | None = None, groups: Sequence[str] = (),
             compare: bool = False, with_c: bool = False, plots: bool = True, force: bool = False) -> Result:
    """Run every variant (and its C loop with `with_c`); write metrics.json and figures as the folder
    `out` (default out/NAME), whole, by the rules of cfgen.core.output (force: a folder in the way is moved
    aside whole)."""
    if not duration > 0:
        raise SpecError("--duration", f"must be > 0, got {duration:g}")
    out = Path("out") / base.name if out is None else Path(out)
    notes = output.prepare(out, force)  # refuse the folder before any work
    specs = variants(base, list(groups), compare)
    runs: list[Run] = []
    for name, sp in specs:
        prefix = "" if len(specs) == 1 else f"{name}, "
        runs.append(reference_run(sp, duration, name, f"{prefix}reference"))
        if with_c:
            runs.append(c_run(sp, duration, name, f"{prefix}C, dt = {sp.codegen.dt:g}"))
    result = Result(base.name, float(duration), runs, [])
    files = {"metrics.json": (json.dumps(result.to_json(), indent=2) + "\n").encode()}
    if plots:
        from cfgen.app import plots as plotting  # matplotlib only when figures are wanted

        title = base.name if specs[0][0] == "base" else f"{base.name}, {specs[0][0]}"
        files.update(plotting.render(runs, title))
    written = output.write_folder(files, out, force)
    result.files, result.notes = written.files, notes + written.notes
    return result
