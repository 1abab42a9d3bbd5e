"""The search space of `cfgen tune`: scaled coordinates y <-> the parameter vector p of a
`ParameterLayout` (docs/tuning.md, "What it searches"): positive parameters in decades around
the spec's value within cfgen's accepted ranges, a and b on a zero plateau then in decades, each
RBF range as its center and half-span; every number rounded to DIGITS significant digits. The design
options are a categorical choice beside it (`design_choices`), and the starts include cfgen's own design
rule for the spec's order (`rule_point`)."""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cfgen.core.errors import SpecError
from cfgen.spec import options
from cfgen.spec.limits import RANGES
from cfgen.spec.schema import Spec, from_dict
from cfgen.tune.parameters import ParameterLayout

DIGITS = 6  # significant digits of every tuned number


def round_sig(v: float, digits: int = DIGITS) -> float:
    return 0.0 if v == 0 else float(f"{v:.{digits}g}")


def label(spec: Spec) -> str:
    """The design options of a spec as one word: "standard/exact", "paper/filter/weights"."""
    tail = "" if spec.design.network == "norm" else f"/{spec.design.network}"
    return f"{spec.design.compensation}/{spec.design.reference}{tail}"


def with_network(spec: Spec, network: str) -> Spec:
    """The spec with another [design] network, validated: [initial] theta zeros when the estimates' shape
    differs, and theta_max at the other network's default when it was at this one's (40 for a scalar
    estimate, 1000 for a weight vector: options.Value.theta_max)."""
    if spec.design.network == network:
        return spec
    d = spec.to_dict()
    d.setdefault("design", {})["network"] = network
    own, other = options.of(spec, "network"), options.get("network", network)
    if own.vector != other.vector:
        d.get("initial", {}).pop("theta", None)
    if spec.control.theta_max == (own.theta_max,) * spec.n:
        d["control"].pop("theta_max", None)
    return from_dict(d, source=spec.source)


def with_options(spec: Spec, compensation: str, reference: str, network: str) -> Spec:
    """The spec with these [design] values; the [initial] state of another compensation (its Value.state)
    dropped. SpecError when that spec is not valid (a value's `requires`, the generation budget)."""
    owned = [v.state for c in options.names("compensation") if c != compensation
             and (v := options.get("compensation", c)).state]
    dropped: dict[str, Any] = {k: None for k in owned}  # optional, and refused without its owner
    initial = replace(spec.initial, **dropped)
    sp = replace(spec, design=replace(spec.design, compensation=compensation, reference=reference), initial=initial)
    return with_network(sp, network) if network != spec.design.network else from_dict(sp.to_dict(), source=spec.source)


def design_choices(spec: Spec, keep_design: bool) -> list[tuple[str, Spec]]:
    """The designs searched, as (label, the spec with that design): the spec's own first, then every other
    combination of the registered values (cfgen.spec.options), network by network and in registration
    order, that a value's `requires` allows: compensation x reference with network = "norm", then
    "paper/filter/weights" (the weights require the paper's compensation and filter). A combination whose
    spec is not valid (e.g. beyond the generation budget with the weights' larger state) is no arm.
    --keep-design: the spec's own only."""
    own = (spec.design.compensation, spec.design.reference, spec.design.network)
    out = [(label(spec), spec)]
    if keep_design:
        return out
    for net in options.names("network"):
        needs = options.get("network", net).requires
        for c in options.names("compensation"):
            for r in options.names("reference"):
                if (c, r, net) == own or any({"compensation": c, "reference": r}.get(k, v) != v
                                             for k, v in needs.items()):
                    continue
                try:
                    sp = with_options(spec, c, r, net)
                except SpecError:
                    continue
                out.append((label(sp), sp))
    return out


def unused(spec: Spec) -> set[str]:
    """Parameters the spec's design does not read, as "key[i]" (its values' `ignores`, every entry of a
    "section.key"): they stay at the spec's values."""
    out: set[str] = set()
    for key in options.ignored(spec):
        if key.endswith("]"):
            out.add(key)
            continue
        section, name = key.split(".")
        value = getattr(getattr(spec, section), name)
        out |= {f"{key}[{i}]" for i in range(len(value) if isinstance(value, tuple) else 1)}
    return out


@dataclass(frozen=True)
class Coordinate:
    key: str
    kind: str  # "log": v0 10^y; "zero-log": 0 for y <= 0, else s (10^y - 1); "shift": m0 + r0 y
    base: float
    lo: float
    hi: float
    scale: float = 0.0  # r0 of "shift" (the range's half-span)


class Space:
    """Scaled search coordinates y <-> the parameter vector p of a ParameterLayout. An RBF range (one, or one per
    coordinate) is searched as its center (lo + hi) / 2 ("shift") and half-span (hi - lo) / 2 ("log")."""

    def __init__(self, spec: Spec, layout: ParameterLayout, frozen: Collection[str] = ()):
        self.layout = layout
        self.pairs = layout.range_pairs()
        p0 = layout.values(spec)
        m0, r0 = self._to_centers(p0), {}
        for a, b in self.pairs:
            r0[a] = r0[b] = (p0[b] - p0[a]) / 2
        coords: list[Coordinate] = []
        for j, ((key, i), v) in enumerate(zip(layout.keys, p0, strict=True)):
            if key in ("compensation.a", "compensation.b"):
                coords.append(Coordinate(key, "zero-log", -1.0 if v < 0 else 1.0, -0.5, 3.0))
            elif key == "rbf.range" and i % 2 == 0:  # the center (lo + hi) / 2
                coords.append(Coordinate(key, "shift", m0[j], -1.0, 1.0, r0[j]))
            elif key == "rbf.range":  # the half-span
                coords.append(Coordinate(key, "log", max(r0[j], 1e-6), -1.0, 1.0))
            else:
                base = abs(v) if v != 0 else 0.1
                rg = RANGES[key]
                lo = max(-2.0, math.log10(max(rg.lo, 1e-300) / base))
                hi = min(2.0, math.log10(rg.hi / base))
                coords.append(Coordinate(key, "log", math.copysign(base, v) if v else base, lo, hi))
        self.coords = coords
        self.free = [j for j, (key, i) in enumerate(layout.keys) if f"{key}[{i}]" not in frozen]
        low, high = np.array([c.lo for c in coords]), np.array([c.hi for c in coords])
        self.full0 = np.clip(self._full_y(p0), low, high)  # every coordinate, the frozen ones at the spec's
        self.lower, self.upper = low[self.free], high[self.free]
        self.y0 = self.full0[self.free]

    def _to_centers(self, p: np.ndarray) -> np.ndarray:
        """(lo, hi) -> (center, half-span) of each range."""
        p = np.array(p, dtype=float)
        for lo, hi in self.pairs:
            p[lo], p[hi] = (p[lo] + p[hi]) / 2, (p[hi] - p[lo]) / 2
        return p

    def pick(self, full: np.ndarray) -> np.ndarray:
        """This space's coordinates of a point given in every coordinate (a start shared by the designs)."""
        return np.clip(np.asarray(full, dtype=float)[self.free], self.lower, self.upper)

    def to_p(self, y: np.ndarray) -> np.ndarray:
        full = self.full0.copy()
        full[self.free] = np.clip(np.asarray(y, dtype=float), self.lower, self.upper)
        out = []
        for c, v in zip(self.coords, full, strict=True):
            if c.kind == "log":
                out.append(c.base * 10.0 ** v)
            elif c.kind == "zero-log":
                out.append(0.0 if v <= 0 else c.base * (10.0 ** v - 1.0))
            else:
                out.append(c.base + c.scale * v)
        for lo, hi in self.pairs:  # (center, half-span) -> (lo, hi)
            m, r = out[lo], out[hi]
            out[lo], out[hi] = m - r, m + r
        return np.array([round_sig(v) for v in out])

    def to_y(self, p: np.ndarray) -> np.ndarray:
        return self._full_y(p)[self.free]

    def _full_y(self, p: np.ndarray) -> np.ndarray:
        y = []
        for c, v in zip(self.coords, self._to_centers(p), strict=True):
            if c.kind == "log":
                y.append(math.log10(v / c.base) if v / c.base > 0 else c.lo)
            elif c.kind == "zero-log":
                y.append(math.log10(1.0 + v / c.base) if v / c.base > 0 else 0.0)
            else:
                y.append((v - c.base) / c.scale if c.scale else 0.0)
        return np.array(y)


def rule_point(spec: Spec, layout: ParameterLayout, rule: dict[str, Any], center: float,
               amplitude: float) -> np.ndarray:
    """p of a design rule for the spec's order (`rule`, cfgen's own: `family.design(n)`: its filter, compensation,
    control and RBF numbers), scaled to the spec: the family's reference is sin(t) and its states are of
    order 1, so its RBF width and range (a half-span of 3 around 0) are scaled by s_k = max(amplitude of y_r,
    the state's [uncertainty] scale) and the range is centred on y_r's mid-value for x_1 (0 for the others)."""
    scale = [max(amplitude, sc) for sc in spec.uncertainty.scale]
    lo, hi = rule["rbf"]["range"]
    half, mid = (hi - lo) / 2, (hi + lo) / 2

    def value(key: str, i: int) -> float:
        section, name = key.split(".")
        if key == "rbf.width":
            return float(rule["rbf"]["width"]) * (scale[i] if layout.per_width else max(scale))
        if key == "rbf.range":
            k = i // 2 if layout.per_range else 0
            s = scale[k] if layout.per_range else max(scale)
            m = mid * s + (center if k == 0 else 0.0)
            return m - half * s if i % 2 == 0 else m + half * s
        v = rule[section][name]
        return float(v[i] if isinstance(v, list) else v)

    return np.array([round_sig(value(k, i)) for k, i in layout.keys])
