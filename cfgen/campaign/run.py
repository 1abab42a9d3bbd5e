"""A campaign: draw the plants, run their closed loops on threads or a Dask cluster, gather.

    c = run.campaign(folder, samples=10_000, seed=1, jobs=2)          # this machine's cores
    c = run.campaign(folder, samples=10_000, seed=1, scheduler="tcp://host:8786")
    c.results[i]      # the i-th plant's figures (stats.RESULT), whatever ran it
    one = run.case(folder, seed=1, index=i)                         # that plant alone, with its trace

Plant i of seed S is `uncertainty.draw(spec.uncertainty, parameters, S, i)`: a function of (S, i)
alone, so the results, and the report, are the same on one thread, on two, or on a cluster. The
nominal plant runs first, alone. Rows go out in batches (BATCH plants per Dask task, which costs
about a millisecond to schedule against milliseconds per loop), each batch's results land at its
own rows.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cfgen.campaign import loop, worker
from cfgen.spec import uncertainty
from cfgen.spec.folder import load_spec
from cfgen.spec.schema import Spec
from cfgen.spec.uncertainty import Scenario, draw

BATCH = 256          # plants per Dask task
DURATION = 20.0      # seconds of closed loop per plant, by default
RESULT = ("peak_error", "rms_error", "peak_u", "refused", "saturated", "diverged", "steps")


@dataclass(frozen=True)
class Case:
    """One plant's closed loop."""

    index: int                 # -1: the nominal plant
    scenario: Scenario
    figures: dict[str, float]  # RESULT -> value
    trace: np.ndarray | None = None  # (steps, 4): t, x_1, y_r, u

    @property
    def diverged(self) -> bool:
        return bool(self.figures["diverged"])


@dataclass(frozen=True)
class Campaign:
    spec: Spec
    folder: Path
    samples: int
    seed: int
    duration: float
    steps: int
    tail_from: int            # the second half: samples from here on are scored
    amplitude: float          # of the reference on that window
    scenarios: list[Scenario]
    results: np.ndarray       # (samples, len(RESULT))
    nominal: Case
    library: Path             # the campaign library its plants ran in

    def trace(self, index: int) -> Case:
        """Plant `index` again, alone, with its trajectory (the same library: the same figures)."""
        return _one(self.library, self.spec, index, self.scenarios[index], self.steps, self.tail_from, trace=True)

    @property
    def threshold(self) -> float:
        return self.spec.uncertainty.tolerance * self.amplitude

    def success(self) -> np.ndarray:
        """A plant tracks: it did not diverge, no sample was refused, and its peak error on the
        second half is within tolerance x amplitude."""
        r = self.results
        return (r[:, 5] == 0) & (r[:, 3] == 0) & (r[:, 0] <= self.threshold)


def window(spec: Spec, duration: float) -> tuple[int, int, float]:
    """(steps, tail_from, amplitude): the samples of `duration`, the first of its second half, and
    the reference's amplitude there (half its peak-to-peak; for a constant reference its magnitude,
    or 1 when that is 0)."""
    dt = spec.codegen.dt
    steps = int(round(duration / dt)) + 1
    tail_from = steps // 2
    t = np.arange(tail_from, steps) * dt
    y = np.broadcast_to(np.asarray(spec.y_r.numpy(["t"])(t), dtype=float), t.shape)
    amp = 0.5 * float(y.max() - y.min())
    if amp <= 1e-12 * max(1.0, float(np.abs(y).max())):
        amp = float(np.abs(y).max()) or 1.0
    return steps, tail_from, amp


def _figures(values: np.ndarray) -> dict[str, float]:
    return {k: float(v) for k, v in zip(RESULT, values, strict=True)}


def _one(lib: Path, spec: Spec, index: int, sc: Scenario, steps: int, tail_from: int, trace: bool) -> Case:
    row = np.array(loop.row(spec, sc))
    if trace:
        res, tr = worker.trace_row(str(lib), row, steps, tail_from)
        return Case(index, sc, _figures(res), tr)
    return Case(index, sc, _figures(worker.run_rows(str(lib), row, steps, tail_from)[0]))


def _scenario(spec: Spec, seed: int, index: int) -> Scenario:
    return Scenario("nominal") if index < 0 else draw(spec.uncertainty, spec.plant.parameters, seed, index)


def case(folder: Path | str, seed: int, index: int, workdir: Path | str, duration: float = DURATION,
         trace: bool = True) -> Case:
    """Plant `index` of campaign `seed` alone (index -1: the nominal plant), with its trajectory."""
    folder = Path(folder)
    spec = load_spec(folder)
    steps, tail_from, _ = window(spec, duration)
    return _one(loop.build(folder, workdir).path, spec, index, _scenario(spec, seed, index), steps, tail_from, trace)


def corners(folder: Path | str, workdir: Path | str, duration: float = DURATION) -> list[Case]:
    """The fixed scenarios of the folder's uncertainty (`uncertainty.corners`), each a closed loop of
    `duration` (cfgen robust's default: `check.duration_of`)."""
    folder = Path(folder)
    spec = load_spec(folder)
    lib = loop.build(folder, workdir)
    steps, tail_from, _ = window(spec, duration)
    scs = uncertainty.corners(spec.uncertainty, spec.plant.parameters)
    out = worker.run_rows(str(lib.path), np.array([loop.row(spec, s) for s in scs]), steps, tail_from)
    return [Case(i, s, _figures(r)) for i, (s, r) in enumerate(zip(scs, out, strict=True))]


def campaign(folder: Path | str, samples: int, seed: int, workdir: Path | str, jobs: int | None = None,
             scheduler: str | None = None, duration: float = DURATION,
             progress: Callable[[int, int], None] | None = None) -> Campaign:
    """Run `samples` plants of the folder's uncertainty (see the module's docstring)."""
    folder = Path(folder)
    spec = load_spec(folder)
    lib = loop.build(folder, workdir)
    steps, tail_from, amp = window(spec, duration)
    scenarios = [draw(spec.uncertainty, spec.plant.parameters, seed, i) for i in range(samples)]
    rows = np.array([loop.row(spec, s) for s in scenarios], dtype=np.float64).reshape(samples, lib.row_width)
    nominal = _one(lib.path, spec, -1, _scenario(spec, seed, -1), steps, tail_from, trace=True)
    if scheduler is not None:
        results = _on_cluster(lib.path, rows, steps, tail_from, scheduler, progress)
    else:
        results = _on_threads(lib.path, rows, steps, tail_from, jobs or os.cpu_count() or 1, progress)
    return Campaign(spec, folder, samples, seed, duration, steps, tail_from, amp, scenarios, results, nominal,
                    lib.path)


def _batches(count: int, size: int) -> list[slice]:
    return [slice(a, min(a + size, count)) for a in range(0, count, size)]


def _on_threads(lib: Path, rows: np.ndarray, steps: int, tail_from: int, jobs: int,
                progress: Callable[[int, int], None] | None) -> np.ndarray:
    out = np.zeros((rows.shape[0], len(RESULT)))
    size = max(1, min(BATCH, math.ceil(rows.shape[0] / (4 * jobs))))  # a few batches per thread: progress
    done = 0
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        parts = _batches(rows.shape[0], size)
        futures = [pool.submit(worker.run_rows, str(lib), rows[s], steps, tail_from) for s in parts]
        for s, fut in zip(parts, futures, strict=True):
            out[s] = fut.result()
            done += s.stop - s.start
            if progress:
                progress(done, rows.shape[0])
    return out


def _on_cluster(lib: Path, rows: np.ndarray, steps: int, tail_from: int, address: str,
                progress: Callable[[int, int], None] | None) -> np.ndarray:
    """Batches of BATCH plants as tasks of a running Dask cluster; the library goes to every worker
    once, as bytes (a worker needs numpy, not CasADi, and not cfgen: the task's code travels too)."""
    try:
        import cloudpickle
        from distributed import Client, as_completed
    except ImportError:
        raise RuntimeError("--scheduler needs Dask's distributed (pip install 'cfgen[cluster]')") from None
    cloudpickle.register_pickle_by_value(worker)
    out = np.zeros((rows.shape[0], len(RESULT)))
    with Client(address, timeout=30) as client:
        blob = client.scatter(Path(lib).read_bytes(), broadcast=True)
        parts = _batches(rows.shape[0], BATCH)
        futures = {client.submit(worker.run_batch, blob, rows[s], steps, tail_from, pure=False): s for s in parts}
        done = 0
        for fut in as_completed(futures):
            s = futures[fut]
            out[s] = fut.result()
            done += s.stop - s.start
            if progress:
                progress(done, rows.shape[0])
    return out


def progress_bar(stream=sys.stderr) -> Callable[[int, int], None]:
    """A progress bar on stderr: redrawn in place on a terminal, a line per tenth otherwise."""
    tty = stream.isatty()
    shown = [-1]

    def show(done: int, total: int) -> None:
        tenth = 10 * done // max(1, total)
        if tty:
            bar = "#" * (30 * done // max(1, total))
            stream.write(f"\rcfgen robust: [{bar:<30}] {done}/{total} plants")
            if done == total:
                stream.write("\n")
        elif tenth != shown[0]:
            stream.write(f"cfgen robust: {done}/{total} plants\n")
        shown[0] = tenth
        stream.flush()

    return show
