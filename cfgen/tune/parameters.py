"""The parameter vector p of `cfgen tune`, what one closed loop of it returns, and a candidate's evaluation.

`ParameterLayout` says where each tunable parameter of a spec sits in p (beta[n], gamma[n], a, b, c,
k[n], eps[n], sigma[n], h[n], the RBF width or widths, and the range's ends when the centers come
from a range) and maps p back to a spec; `Run` is the figures of one closed loop of the parametric C
(`parametric.Loop.run`); `Evaluation` is one candidate's cost and runs (`search.TuneProblem`). Records
and their arithmetic only: the search space (`space`) and the
scoring (`score`) read them without the parametric loop's CasADi build.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cfgen.spec.schema import Spec, from_dict

PER_STEP = ("filter.beta", "filter.gamma")
CONTROL = ("control.k", "control.eps", "control.sigma", "control.h")
STATUS = {0: "completed", 1: "diverged", 2: "refused", 3: "u beyond bound"}


@dataclass(frozen=True)
class ParameterLayout:
    """Where each tunable parameter sits in p, for a spec of order n."""

    n: int
    ranged: bool  # RBF centers from [rbf] range (lo, hi tunable) rather than listed
    per_width: bool = False  # [rbf] width given per coordinate (n widths), else one
    per_range: bool = False  # [rbf] range given per coordinate (n pairs lo_k, hi_k), else one

    @property
    def keys(self) -> list[tuple[str, int]]:
        """(key, index) per entry of p: ("filter.beta", 0), ..., ("rbf.range", 1)."""
        n = self.n
        out = [(k, i) for k in PER_STEP for i in range(n)]
        out += [("compensation.a", 0), ("compensation.b", 0), ("compensation.c", 0)]
        out += [(k, i) for k in CONTROL for i in range(n)]
        out += [("rbf.width", k) for k in range(n if self.per_width else 1)]
        if self.ranged:
            out += [("rbf.range", j) for j in range(2 * (n if self.per_range else 1))]
        return out

    @property
    def size(self) -> int:
        return len(self.keys)

    def index(self, key: str) -> list[int]:
        return [j for j, (k, _) in enumerate(self.keys) if k == key]

    def range_pairs(self) -> list[tuple[int, int]]:
        """The indices in p of (lo, hi) of each RBF range (one, or one per coordinate; none without one)."""
        r = self.index("rbf.range")
        return list(zip(r[0::2], r[1::2], strict=True))

    def coordinate(self, p: Any, k: int) -> tuple[Any, Any, Any]:
        """(width, lo, hi) of RBF coordinate k (0-based) in p; lo, hi None without a range."""
        w = self.index("rbf.width")
        pairs = self.range_pairs()
        lo, hi = (p[j] for j in pairs[k if self.per_range else 0]) if pairs else (None, None)
        return p[w[k if self.per_width else 0]], lo, hi

    def values(self, spec: Spec) -> np.ndarray:
        """p of the spec's own parameters."""
        d = _flat(spec)
        return np.array([d[k][i] for k, i in self.keys], dtype=float)

    def spec_dict(self, spec: Spec, p: np.ndarray) -> dict:
        """The spec's content (Spec.to_dict) with the parameters p (the RBF width and range per coordinate
        when the layout has them so, as the spec's file gives them)."""
        d = spec.to_dict()
        vals: dict[str, list[float]] = {}
        for (k, _), v in zip(self.keys, p, strict=True):
            vals.setdefault(k, []).append(float(v))
        for key, v in vals.items():
            section, name = key.split(".")
            if key == "rbf.range":
                d[section][name] = [v[j:j + 2] for j in range(0, len(v), 2)] if self.per_range else v
            elif key == "rbf.width":
                d[section][name] = v if self.per_width else v[0]
            else:
                d[section][name] = v[0] if key in ("compensation.a", "compensation.b", "compensation.c") else v
        return d

    def apply(self, spec: Spec, p: np.ndarray) -> Spec:
        """A validated spec with the parameters p (a SpecError when they are out of range)."""
        return from_dict(self.spec_dict(spec, p), source=spec.source)


def layout_of(spec: Spec) -> ParameterLayout:
    rb = spec.rbf
    per_range = rb.range is not None and isinstance(rb.range[0], tuple)
    return ParameterLayout(spec.n, rb.range is not None, rb.widths is not None, per_range)


def _flat(spec: Spec) -> dict[str, list[float]]:
    fp, cp, kp, rb = spec.filter, spec.compensation, spec.control, spec.rbf
    d = {"filter.beta": list(fp.beta), "filter.gamma": list(fp.gamma), "compensation.a": [cp.a],
         "compensation.b": [cp.b], "compensation.c": [cp.c], "control.k": list(kp.k), "control.eps": list(kp.eps),
         "control.sigma": list(kp.sigma), "control.h": list(kp.h),
         "rbf.width": list(rb.widths) if rb.widths is not None else [rb.width]}
    if rb.range is not None:
        d["rbf.range"] = list(rb.range_values())
    return d


@dataclass(frozen=True)
class Run:
    """The figures of one closed loop of the parametric C (`parametric.Loop.run`)."""

    status: int  # 0 completed, 1 diverged, 2 refused, 3 |u| beyond the bound
    samples: int  # samples reached (steps + 1 when completed)
    rms: float  # RMS of y - y_r over t >= t_half
    peak: float  # peak |y - y_r| over t >= t_half
    peak_u: float  # peak |u| applied (after the actuator clamp), whole run
    u_max: float  # largest alpha_n (commanded, before the clamp)
    u_min: float  # smallest alpha_n
    peak_x: float
    saturated: int
    applied_max: float = math.nan  # largest u applied (after the clamp)
    applied_min: float = math.nan  # smallest u applied
    traj: np.ndarray | None = None  # (samples, n + 1): x and u per sample, when asked for

    @property
    def completed(self) -> bool:
        return self.status == 0

    @property
    def what(self) -> str:
        return STATUS.get(self.status, f"status {self.status}")


@dataclass(frozen=True)
class Evaluation:
    """One candidate p: its cost, whether it is feasible (else the first constraint it fails), its runs."""

    p: np.ndarray
    cost: float
    feasible: bool
    reason: str  # "" when feasible, else the first failed constraint
    run: Run | None = None  # the nominal scenario's
    rightmost: float = math.nan  # largest real part of the linearized loop
    runs: tuple[Run, ...] = ()  # every scenario's, in order (fewer when one failed: the rest not run)
    worst: str = ""  # the scenario that sets the cost, or that failed

    def _late(self, name: str) -> float:
        return max((getattr(r, name) for r in self.runs or (self.run,) if r is not None), default=math.nan)

    @property
    def rms(self) -> float:
        """The worst rms_2nd_half over the scenarios run (the nominal's alone when there is one)."""
        return self._late("rms")

    @property
    def peak(self) -> float:
        return self._late("peak")

    @property
    def peak_u(self) -> float:
        return self._late("peak_u")

    def summary(self) -> str:
        if self.run is None or not self.run.completed:
            return f"cost {self.cost:.6g} ({self.reason})"
        tail = "" if self.feasible else f"; {self.reason}"
        where = f", worst of {len(self.runs)} scenarios: {self.worst}" if len(self.runs) > 1 else ""
        return (f"cost {self.cost:.6g} (rms {self.rms:.4g}, peak {self.peak:.4g}, peak|u| {self.peak_u:.4g}"
                f"{where}{tail})")
