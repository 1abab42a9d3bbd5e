"""What a `cfgen tune` search found and how its result is judged: the search's `Outcome`, the reference's
`Confirmation` of the chosen candidate, which candidates may replace the spec's own (`candidates`, tried in
`confirmation_ranks`), and the texts of the figures and the verdict. Records and texts only, below the
search (`search.search`, `search.confirm_best`) that makes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from cfgen.spec.schema import Spec
from cfgen.tune.parameters import Evaluation


@dataclass
class Outcome:
    """A search's result: its best feasible candidate and the spec's own, every feasible one, and how it ran."""

    best: Evaluation
    own: Evaluation  # the spec's own parameters (and design)
    design: str  # the label of the best's design
    evaluations: int
    stopped_by: str
    starts: int
    seed: int
    feasible: list[tuple[float, int, Evaluation, str]] = field(default_factory=list)  # (cost, order, ..., design)
    designs: tuple[str, ...] = ()  # the designs searched
    rounds: list[str] = field(default_factory=list)  # what each round of successive halving kept
    spec: Spec | None = None  # the spec as given (its own parameters and design)
    loops: int = 0  # closed loops run by the search (evaluations x scenarios, less what stopped early)


@dataclass(frozen=True)
class Confirmation:
    """The chosen candidate as a validated spec, run by the Python reference at the spec's dt."""

    spec: Spec
    evaluation: Evaluation
    design: str
    reference: dict[str, Any]  # metrics.compute of the reference's sampled loop
    rightmost: str  # check.linearize's description
    dt_limit: float
    own: bool = False  # the spec's own parameters and design, kept: no candidate tracks better


def confirmation_ranks(count: int, tries: int = 3) -> list[int]:
    """The ranks of the feasible candidates tried, best first: the `tries` best, then ranks 4, 8, 16, ...
    (the best's neighbours tend to fail the same way when the search loop's integrator is the explicit
    stand-in of a zoh-* one; further down the ranking are other regions), and the last (often the spec's own)."""
    ranks = list(range(min(tries, count)))
    r = 4
    while r < count:
        ranks.append(r)
        r *= 2
    if count and count - 1 not in ranks:
        ranks.append(count - 1)
    return ranks


def tracks_no_worse(ev: Evaluation, own: Evaluation) -> bool:
    """ev's rms_2nd_half is at most the spec's own; any, when the spec's own is not feasible (it cannot be kept)."""
    return not own.feasible or (ev.run is not None and own.run is not None and ev.rms <= own.rms)


def candidates(out: Outcome) -> list[tuple[float, int, Evaluation, str]]:
    """The feasible candidates that may replace the spec's own, by cost: those that track no worse than it
    (a lower cost from a smaller peak |u| never buys a larger error). The spec's own (order 0) is one."""
    return [c for c in out.feasible if tracks_no_worse(c[2], out.own)]


def number_text(v: Any) -> str:
    """A figure of the reference's metrics, or "-" when it has none."""
    return "-" if v is None else f"{v:.6g}"


def figures(ev: Evaluation) -> str:
    """The tracking figures of a C run: rms and peak on the second half, peak |u| (or why it has none)."""
    r = ev.run
    if r is None or not r.completed:
        return f"no figures ({ev.reason})"
    worst = f" (the worst of {len(ev.runs)} scenarios)" if len(ev.runs) > 1 else ""
    return f"rms_2nd_half {ev.rms:.6g}, peak_2nd_half {ev.peak:.6g}, peak|u| {ev.peak_u:.6g}{worst}"


def verdict(out: Outcome, conf: Confirmation) -> str:
    """The tuned loop against the spec's own, in tracking (rms_2nd_half of the C loop): never "better" when
    it tracks worse."""
    own, r = out.own, conf.evaluation.run
    assert r is not None
    if conf.own:
        return (f"the spec's own parameters and design ({out.designs[0]}) track best: no candidate of "
                f"{out.evaluations} evaluations tracks better within the constraints, so the spec's own are kept")
    if own.run is None or not own.run.completed:
        return f"the spec's own loop fails ({own.reason}); the tuned one meets the constraints"
    a, b = own.rms, conf.evaluation.rms
    how = "better than" if b < a else "as well as" if b == a else "worse than"
    tail = "" if own.feasible else f", which breaks the constraints ({own.reason})"
    return f"the tuned loop tracks {how} the spec's own: rms_2nd_half {a:.6g} -> {b:.6g}{tail}"
