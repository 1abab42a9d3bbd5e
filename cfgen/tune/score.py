"""The scenarios a `cfgen tune` candidate is scored on, and the robust verdict (docs/tuning.md, "Robust
tuning").

A robust tune (the default) scores every candidate on the fixed scenarios of the spec's uncertainty,
`uncertainty.corners` (nominal, each end of f_scale, the seeded noise runs, the delay, the x(0) offsets,
the parameters' ends, the disturbance), each a row of doubles that the one compiled loop takes as runtime
data (`parametric.Loop.row`); `--nominal` scores the nominal plant alone. The verdict: the tuned loop
tracks when, under every scenario, its C loop completes within the constraints and its peak |y - y_r| on
the scored window (t >= T/2) is within the spec's [uncertainty] tolerance x the reference's amplitude
there (half its peak-to-peak; `campaign.run.window`, the rule of `cfgen robust`). Beside them: the
cheap checks that screen a candidate before its C loops (the dt limit, the RBF overlap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cfgen.campaign import loop as campaign_loop
from cfgen.campaign.run import window
from cfgen.design import flat
from cfgen.numerics import integrators
from cfgen.spec.limits import narrow_width
from cfgen.spec.schema import Spec, grid_spacing
from cfgen.spec.uncertainty import Scenario, corners
from cfgen.tune.parameters import ParameterLayout

NOT_TRACKED = 3  # exit status of a robust `cfgen tune` whose verdict is that the tuned loop does not track


@dataclass(frozen=True)
class Scenarios:
    """The plants a candidate runs on, in order (the nominal first), and the verdict's threshold."""

    labels: tuple[str, ...]
    rows: tuple[np.ndarray, ...]
    tolerance: float  # [uncertainty] tolerance, a fraction of the amplitude
    amplitude: float  # of y_r on the scored window
    robust: bool  # the spec's corners (else the nominal plant alone)
    center: float = 0.0  # y_r's mid-value on the scored window (where the design rule's RBF range is centred)
    needs: tuple[float, ...] = ()  # exact tracking's peak |u| on the scored window per scenario (nan: not computed)

    @property
    def threshold(self) -> float:
        return self.tolerance * self.amplitude

    def __len__(self) -> int:
        return len(self.rows)


def chosen(spec: Spec, robust: bool = True) -> list[Scenario]:
    """The scenarios a candidate runs: the corners of the spec's uncertainty (robust) or the nominal plant
    (cheap: no sampling of y_r, so the CLI counts them before its work budget)."""
    return corners(spec.uncertainty, spec.plant.parameters) if robust else [Scenario("nominal")]


def scenarios(spec: Spec, duration: float, robust: bool = True) -> Scenarios:
    """The `chosen` scenarios as the loop's rows, with the verdict's amplitude on the scored window."""
    chosen_ = chosen(spec, robust)
    rows = tuple(np.array(campaign_loop.row(spec, s), dtype=np.float64) for s in chosen_)
    steps, tail_from, amplitude = window(spec, duration)
    t = np.arange(tail_from, steps) * spec.codegen.dt
    y = np.broadcast_to(np.asarray(spec.y_r.numpy(["t"])(t), dtype=float), t.shape)
    return Scenarios(tuple(s.label for s in chosen_), rows, spec.uncertainty.tolerance, amplitude, robust,
                     0.5 * float(y.max() + y.min()) if np.all(np.isfinite(y)) else 0.0,
                     tuple(exact_need(spec, s, tail_from * spec.codegen.dt, duration) for s in chosen_))


def exact_need(spec: Spec, s: Scenario, start: float, end: float) -> float:
    """The peak |u| of exact tracking on [start, end] for a scenario that changes only f's scale (cfgen.design.flat:
    what any controller needs on that plant); nan for the others (noise, delay, offsets, parameters,
    disturbance) or when the recursion has no finite value."""
    if s.noise or s.delay or s.x0_offset or s.disturbance or s.parameters:
        return math.nan
    try:
        need = flat.peak_input(spec, start, end, s.f_scale, points=2001)
    except (RuntimeError, ZeroDivisionError):  # a CasADi evaluation that fails
        return math.nan
    return need if math.isfinite(need) else math.nan


@dataclass(frozen=True)
class Verdict:
    tracks: bool
    text: str


def verdict(sc: Scenarios, feasible: bool, reason: str, peaks: list[float], rms: list[float],
            u_bound: float = math.inf) -> Verdict:
    """Whether a candidate (its feasibility and the peak and RMS error of each scenario's run, in order) tracks
    within tolerance x amplitude under every scenario, in one sentence with its worst figures; a scenario
    whose exact tracking needs more than u_bound (the bound on |u|) is named as beyond any controller."""
    n = len(sc)
    bound = (f"within {sc.tolerance:g} x the amplitude ({sc.threshold:.4g}: peak |y - y_r| on the second half) "
             f"under every scenario ({n}: {', '.join(sc.labels)})")
    if not feasible or len(peaks) < n:
        return Verdict(False, f"the tuned loop does NOT track {bound}: {reason}")
    j, k = int(np.argmax(peaks)), int(np.argmax(rms))
    worst = f"worst peak {peaks[j]:.6g} ({sc.labels[j]}), worst rms {rms[k]:.6g} ({sc.labels[k]})"
    if peaks[j] <= sc.threshold:
        return Verdict(True, f"the tuned loop tracks {bound}: {worst}")
    over = [i for i, v in enumerate(peaks) if v > sc.threshold]
    return Verdict(False, f"the tuned loop does NOT track {bound}: beyond it under "
                   f"{', '.join(sc.labels[i] for i in over)}; its best worst-case figures: {worst}"
                   f"{beyond_any(sc, over, u_bound)}")


def beyond_any(sc: Scenarios, over: list[int], u_bound: float) -> str:
    """"; no controller tracks f x 2 within |u| <= 12: exact tracking needs 21.6" for the scenarios of `over`
    whose exact tracking needs more than u_bound ("" when none does)."""
    needs = sc.needs or (math.nan,) * len(sc)
    out = [f"{sc.labels[i]} within |u| <= {u_bound:g}: exact tracking needs {needs[i]:.3g}" for i in over
           if needs[i] > u_bound]  # nan compares False
    return f"; no controller tracks {'; nor '.join(out)}" if out else ""


def dt_failure(eigs: np.ndarray, sigma: np.ndarray, dt: float, names: tuple[str, ...]) -> float:
    """0 when every integrator `names` is stable at dt on the loop's eigenvalues (`eigs`, and the estimates'
    -sigma), else the worst excess (> 0): |R(dt lambda)| - 1 by the integrator's own stability function
    (integrators.stability_gain of its tableau), or dt / dt_max - 1 for one without a tableau. An
    integrator that solves the linear block exactly (the zoh family) sees -sigma only."""
    worst = 0.0
    for name in names:
        method = integrators.get(name)
        exact = isinstance(method, integrators.ExactLinear)
        lam = -np.asarray(sigma, dtype=complex) if exact else np.concatenate([eigs, -np.asarray(sigma)])
        tableau = getattr(method, "tableau", None)
        for z in lam[lam != 0]:
            if tableau is not None:
                worst = max(worst, integrators.stability_gain(tableau, dt * complex(z)) - 1.0 + 1e-15)
            else:
                limit = method.dt_max(complex(z), False)
                worst = max(worst, dt / limit - 1.0 if limit > 0 else math.inf)
    return max(worst, 0.0) if worst > 0 else 0.0


def rbf_overlap(layout: ParameterLayout, p: np.ndarray, nodes: int) -> bool:
    """The ranges of p ordered (lo < hi) and its widths overlapping as spec.py accepts them
    (limits.narrow_width)."""
    cw = [layout.coordinate(p, k) for k in range(layout.n)]
    if not all(hi > lo for _, lo, hi in cw):
        return False
    return narrow_width([w for w, _, _ in cw], [grid_spacing(lo, hi, nodes) for _, lo, hi in cw]) is None
